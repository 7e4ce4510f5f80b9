#pragma once

// Standard slippy-map tiles (z/x/y, Web Mercator, x east, y south, as OSM tile servers use), so
// citypose's tiles line up with every other OSM tool.

#include <cstdint>
#include <functional>
#include <string>

#include "core/geo/local_frame.h"

namespace citypose {

inline constexpr int kDefaultTileZoom = 17;
inline constexpr int kMaxTileZoom = 22;
// Web Mercator's latitude limit; tiles do not exist beyond it.
inline constexpr double kMaxMercatorLat = 85.0511287798066;

struct TileId {
  int z = 0;
  uint32_t x = 0;
  uint32_t y = 0;

  auto operator<=>(const TileId&) const = default;
  // "z/x/y"
  std::string ToString() const;
  // A single 64-bit key: z in the top 6 bits, then x and y (29 bits each).
  uint64_t Key() const;
  static TileId FromKey(uint64_t key);
};

// The tile containing (lat, lon) at zoom z; lat is clamped to the Mercator limit.
TileId TileContaining(const LatLon& p, int z);
// The tile's north-west corner (x, y) and south-east corner (x + 1, y + 1).
LatLon TileNorthWest(const TileId& id);
LatLon TileSouthEast(const TileId& id);

struct TileIdHash {
  size_t operator()(const TileId& id) const { return std::hash<uint64_t>()(id.Key()); }
};

}  // namespace citypose
