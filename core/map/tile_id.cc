#include "core/map/tile_id.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace citypose {

std::string TileId::ToString() const {
  return std::to_string(z) + "/" + std::to_string(x) + "/" + std::to_string(y);
}

uint64_t TileId::Key() const {
  return (static_cast<uint64_t>(z) << 58) | (static_cast<uint64_t>(x) << 29) | y;
}

TileId TileId::FromKey(uint64_t key) {
  const uint64_t mask = (uint64_t{1} << 29) - 1;
  return {static_cast<int>(key >> 58), static_cast<uint32_t>((key >> 29) & mask),
          static_cast<uint32_t>(key & mask)};
}

TileId TileContaining(const LatLon& p, int z) {
  const double n = std::ldexp(1.0, z);
  const double lat = std::clamp(p.lat, -kMaxMercatorLat, kMaxMercatorLat) * std::numbers::pi / 180.0;
  const double fx = (p.lon + 180.0) / 360.0 * n;
  const double fy = (1.0 - std::asinh(std::tan(lat)) / std::numbers::pi) / 2.0 * n;
  const double max_index = n - 1;
  return {z, static_cast<uint32_t>(std::clamp(std::floor(fx), 0.0, max_index)),
          static_cast<uint32_t>(std::clamp(std::floor(fy), 0.0, max_index))};
}

namespace {
LatLon TileCorner(int z, double x, double y) {
  const double n = std::ldexp(1.0, z);
  const double lon = x / n * 360.0 - 180.0;
  const double lat = std::atan(std::sinh(std::numbers::pi * (1.0 - 2.0 * y / n))) * 180.0 /
                     std::numbers::pi;
  return {lat, lon};
}
}  // namespace

LatLon TileNorthWest(const TileId& id) { return TileCorner(id.z, id.x, id.y); }
LatLon TileSouthEast(const TileId& id) { return TileCorner(id.z, id.x + 1.0, id.y + 1.0); }

}  // namespace citypose
