#pragma once

// Where tiles come from: an in-memory map built from an OSM/GeoJSON import, or a map pack file.
// Both answer LoadTile() from any thread; the TileCache (tile_cache.h) sits in front of them.

#include <array>
#include <cstddef>
#include <memory>
#include <vector>

#include "core/base/status.h"
#include "core/map/building.h"
#include "core/map/tile_id.h"

namespace citypose {

// One slippy tile's buildings: every building whose footprint touches the tile (so a building
// on a tile border is in several tiles; queries de-duplicate by Building::index).
struct Tile {
  TileId id;
  std::vector<Building> buildings;

  // Heap bytes this tile holds (what the cache's byte budget counts).
  size_t ByteSize() const;
};

struct MapSummary {
  int zoom = kDefaultTileZoom;
  size_t num_buildings = 0;  // distinct buildings (parts included)
  size_t num_tiles = 0;      // non-empty tiles
  LatLonBox bounds;          // of all building vertices
  std::array<size_t, kNumHeightSources> height_sources{};  // buildings per HeightSource
};

class TileSource {
 public:
  virtual ~TileSource() = default;
  virtual const MapSummary& summary() const = 0;
  // Every non-empty tile, sorted.
  virtual const std::vector<TileId>& tile_ids() const = 0;
  virtual bool HasTile(const TileId& id) const = 0;
  // Thread-safe. NotFound for a tile the map does not have (an empty area is not an error for
  // callers that query neighbourhoods: they skip it), DataLoss for a damaged pack.
  virtual StatusOr<std::shared_ptr<const Tile>> LoadTile(const TileId& id) const = 0;
};

}  // namespace citypose
