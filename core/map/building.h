#pragma once

// The 2.5D city model's unit: one extruded polygon (a building or a building:part) in WGS84.

#include <cstdint>
#include <string_view>
#include <vector>

#include "core/geo/local_frame.h"

namespace citypose {

// Where a building's height came from (README "Building heights" states the rule).
enum class HeightSource : uint8_t {
  kHeightTag = 0,          // `height`
  kBuildingHeightTag = 1,  // `building:height`
  kLevels = 2,             // `building:levels` (+ `roof:levels`) x floor height
  kDefault = 3,            // none of the above: the configured default
};
inline constexpr int kNumHeightSources = 4;
std::string_view HeightSourceName(HeightSource source);

enum class BuildingOrigin : uint8_t {
  kOsmWay = 0,
  kOsmRelation = 1,  // type=multipolygon (or type=building outline) relation
  kGeoJson = 2,      // a GeoJSON feature; id = feature index unless the feature has an id
  kSynthetic = 3,
};

// A ring is a closed polygon boundary; the closing vertex is NOT repeated.
using Ring = std::vector<LatLon>;

struct Building {
  // Index of this building in its map (dense, 0..N-1). Tiles refer to buildings by it, so a
  // building touching several tiles is de-duplicated on query by this key.
  uint32_t index = 0;
  int64_t source_id = 0;  // OSM way/relation id, or GeoJSON feature id
  BuildingOrigin origin = BuildingOrigin::kOsmWay;
  bool is_part = false;    // OSM building:part
  // An outline whose footprint contains building:part polygons: by the Simple 3D Buildings
  // convention the parts describe the 3D shape, so the estimator uses the parts instead.
  bool has_parts = false;
  // rings[0] is the outer boundary (counter-clockwise seen from above), rings[1..] the holes
  // (clockwise). Validated on import: >= 3 distinct vertices, non-zero area, no
  // self-intersection.
  std::vector<Ring> rings;
  double height_m = 0.0;      // top of the extrusion above ground
  double min_height_m = 0.0;  // bottom of the extrusion above ground (raised parts, bridges)
  HeightSource height_source = HeightSource::kDefault;
};

struct LatLonBox {
  double min_lat = 90.0;
  double min_lon = 180.0;
  double max_lat = -90.0;
  double max_lon = -180.0;

  bool empty() const { return min_lat > max_lat || min_lon > max_lon; }
  void Extend(const LatLon& p);
  void Extend(const LatLonBox& b);
  bool Contains(const LatLon& p) const;
};

LatLonBox BoundsOf(const Building& building);

}  // namespace citypose
