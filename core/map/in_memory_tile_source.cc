#include "core/map/in_memory_tile_source.h"

#include <algorithm>
#include <utility>

#include "core/map/tiling.h"

namespace citypose {

bool InMemoryTileSourceOptions::IsValid(std::string* error) const {
  if (zoom < 0 || zoom > kMaxTileZoom) {
    if (error) {
      *error =
          "zoom must be in [0, " + std::to_string(kMaxTileZoom) + "], got " + std::to_string(zoom);
    }
    return false;
  }
  return true;
}

StatusOr<std::shared_ptr<InMemoryTileSource>> InMemoryTileSource::Create(
    std::vector<Building> buildings, const InMemoryTileSourceOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError("InMemoryTileSourceOptions: " + error);
  if (Status status = ValidateMapBuildings(buildings); !status.ok()) return status;

  // Validation proved the indices are a permutation of 0..N-1, so sorting makes
  // buildings_[i].index == i, which callers can use to look a building up by index.
  std::sort(buildings.begin(), buildings.end(),
            [](const Building& a, const Building& b) { return a.index < b.index; });

  std::shared_ptr<InMemoryTileSource> source(new InMemoryTileSource());
  source->summary_.zoom = options.zoom;
  source->summary_.num_buildings = buildings.size();
  for (const Building& b : buildings) {
    source->summary_.bounds.Extend(BoundsOf(b));
    ++source->summary_.height_sources[static_cast<size_t>(b.height_source)];
  }

  const auto assignment = AssignBuildingsToTiles(buildings, options.zoom);
  source->tile_ids_.reserve(assignment.size());
  source->tiles_.reserve(assignment.size());
  for (const auto& [id, positions] : assignment) {
    auto tile = std::make_shared<Tile>();
    tile->id = id;
    tile->buildings.reserve(positions.size());
    for (uint32_t pos : positions) tile->buildings.push_back(buildings[pos]);
    source->tile_ids_.push_back(id);
    source->tiles_.emplace(id, std::move(tile));
  }
  source->summary_.num_tiles = source->tile_ids_.size();
  source->buildings_ = std::move(buildings);
  return source;
}

bool InMemoryTileSource::HasTile(const TileId& id) const { return tiles_.contains(id); }

StatusOr<std::shared_ptr<const Tile>> InMemoryTileSource::LoadTile(const TileId& id) const {
  auto it = tiles_.find(id);
  if (it == tiles_.end()) return NotFoundError("no buildings in tile " + id.ToString());
  return it->second;
}

}  // namespace citypose
