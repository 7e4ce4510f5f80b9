#pragma once

// A TileSource over buildings held in memory: what the server uses when started on an .osm /
// GeoJSON file instead of a map pack, and what tests use. All tiles are built up front, so
// LoadTile() is a lookup and never fails for a tile the map has.

#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/base/status.h"
#include "core/map/building.h"
#include "core/map/tile_id.h"
#include "core/map/tile_source.h"

namespace citypose {

struct InMemoryTileSourceOptions {
  int zoom = kDefaultTileZoom;  // slippy zoom of the tiles, 0..kMaxTileZoom

  bool IsValid(std::string* error) const;
};

class InMemoryTileSource final : public TileSource {
 public:
  // Tiles `buildings` (which must pass ValidateMapBuildings, see tiling.h: dense indices, valid
  // coordinates); InvalidArgument names the first bad building or option.
  static StatusOr<std::shared_ptr<InMemoryTileSource>> Create(
      std::vector<Building> buildings, const InMemoryTileSourceOptions& options = {});

  const MapSummary& summary() const override { return summary_; }
  const std::vector<TileId>& tile_ids() const override { return tile_ids_; }
  bool HasTile(const TileId& id) const override;
  // Returns the shared, immutable tile (no copy); NotFound for a tile without buildings.
  StatusOr<std::shared_ptr<const Tile>> LoadTile(const TileId& id) const override;

  // Every building once, ordered by Building::index.
  const std::vector<Building>& buildings() const { return buildings_; }

 private:
  InMemoryTileSource() = default;

  MapSummary summary_;
  std::vector<Building> buildings_;
  std::vector<TileId> tile_ids_;
  std::unordered_map<TileId, std::shared_ptr<const Tile>, TileIdHash> tiles_;
};

}  // namespace citypose
