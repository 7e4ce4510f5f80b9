#pragma once

// Synthetic buildings for the map and estimator tests (header-only, test use only).
// Tests must not depend on the OSM importer, so they make their own footprints.

#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <vector>

#include <Eigen/Core>

#include "core/geo/local_frame.h"
#include "core/map/building.h"
#include "core/map/tile_id.h"

namespace citypose::testing {

// The WGS84 position of tile-space point (fx, fy) at zoom z (tile (x, y) = [x,x+1] x [y,y+1]).
inline LatLon LatLonFromTileSpace(double fx, double fy, int z) {
  const double n = std::ldexp(1.0, z);
  return {std::atan(std::sinh(std::numbers::pi * (1.0 - 2.0 * fy / n))) * 180.0 / std::numbers::pi,
          fx / n * 360.0 - 180.0};
}

// A ring from tile-space points (tiling ignores orientation; tile-space y points south).
inline Ring RingFromTileSpace(const std::vector<std::pair<double, double>>& points, int z) {
  Ring ring;
  for (const auto& [fx, fy] : points) ring.push_back(LatLonFromTileSpace(fx, fy, z));
  return ring;
}

inline Building MakeBuilding(uint32_t index, std::vector<Ring> rings, double height_m = 10.0) {
  Building b;
  b.index = index;
  b.source_id = 1000 + index;
  b.origin = BuildingOrigin::kSynthetic;
  b.rings = std::move(rings);
  b.height_m = height_m;
  b.height_source = HeightSource::kDefault;
  return b;
}

// A building from a footprint in the ENU frame `frame` (metres, counter-clockwise, ground z=0).
inline Building MakeEnuBuilding(const LocalEnuFrame& frame, uint32_t index,
                                const std::vector<Eigen::Vector2d>& footprint, double height_m) {
  Ring ring;
  for (const Eigen::Vector2d& p : footprint) {
    const Wgs84Point w = frame.Wgs84FromEnu({p.x(), p.y(), 0.0});
    ring.push_back({w.lat, w.lon});
  }
  Building b = MakeBuilding(index, {ring}, height_m);
  // The estimator tests' scenes take façade appearance from the id: keep it index + 1 so their
  // rendered photos stay the ones the tests were validated on.
  b.source_id = index + 1;
  return b;
}

// An axis-aligned box in degrees, counter-clockwise.
inline Building MakeBox(uint32_t index, double lat, double lon, double dlat, double dlon,
                        double height_m = 10.0) {
  return MakeBuilding(
      index, {{{lat, lon}, {lat, lon + dlon}, {lat + dlat, lon + dlon}, {lat + dlat, lon}}},
      height_m);
}

// A synthetic city: `count` buildings on a jittered grid of blocks around (lat, lon), with
// 4..12 vertices (rounded to 1e-7 degrees like OSM), some courtyards (holes), varied heights,
// parts and height sources. Deterministic for a seed.
inline std::vector<Building> MakeSyntheticCity(size_t count, uint32_t seed, double lat = 40.7203,
                                               double lon = -73.9890) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto q = [](double deg) { return std::round(deg * 1e7) / 1e7; };
  std::vector<Building> buildings;
  const int side = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(count))));
  const double pitch = 0.0003;  // ~33 m between building centres
  for (size_t i = 0; i < count; ++i) {
    const double clat = lat + (static_cast<int>(i) / side - side / 2) * pitch;
    const double clon = lon + (static_cast<int>(i) % side - side / 2) * pitch * 1.3;
    const double r = 0.00004 + 0.00008 * unit(rng);
    const int vertices = 4 + static_cast<int>(unit(rng) * 9);
    Ring outer;
    for (int k = 0; k < vertices; ++k) {
      const double a = 2.0 * std::numbers::pi * k / vertices;
      const double rr = r * (0.8 + 0.2 * unit(rng));
      outer.push_back({q(clat + rr * std::sin(a)), q(clon + rr * 1.3 * std::cos(a))});
    }
    std::vector<Ring> rings{outer};
    if (unit(rng) < 0.1) {  // a clockwise courtyard
      const double h = r * 0.3;
      rings.push_back({{q(clat - h), q(clon - h)},
                       {q(clat + h), q(clon - h)},
                       {q(clat + h), q(clon + h)},
                       {q(clat - h), q(clon + h)}});
    }
    Building b = MakeBuilding(static_cast<uint32_t>(i), std::move(rings),
                              std::round((3.0 + 60.0 * unit(rng)) * 100.0) / 100.0);
    b.source_id = 100000 + static_cast<int64_t>(i) * 7 - static_cast<int64_t>(unit(rng) * 3);
    b.origin = unit(rng) < 0.2 ? BuildingOrigin::kOsmRelation : BuildingOrigin::kOsmWay;
    b.is_part = unit(rng) < 0.1;
    b.has_parts = !b.is_part && unit(rng) < 0.05;
    b.min_height_m = b.is_part ? std::round(unit(rng) * 500.0) / 100.0 : 0.0;
    b.height_source = static_cast<HeightSource>(static_cast<int>(unit(rng) * kNumHeightSources));
    buildings.push_back(std::move(b));
  }
  return buildings;
}

}  // namespace citypose::testing
