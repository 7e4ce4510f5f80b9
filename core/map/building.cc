#include "core/map/building.h"

#include <algorithm>

namespace citypose {

std::string_view HeightSourceName(HeightSource source) {
  switch (source) {
    case HeightSource::kHeightTag: return "height";
    case HeightSource::kBuildingHeightTag: return "building:height";
    case HeightSource::kLevels: return "levels";
    case HeightSource::kDefault: return "default";
  }
  return "unknown";
}

void LatLonBox::Extend(const LatLon& p) {
  min_lat = std::min(min_lat, p.lat);
  max_lat = std::max(max_lat, p.lat);
  min_lon = std::min(min_lon, p.lon);
  max_lon = std::max(max_lon, p.lon);
}

void LatLonBox::Extend(const LatLonBox& b) {
  if (b.empty()) return;
  Extend(LatLon{b.min_lat, b.min_lon});
  Extend(LatLon{b.max_lat, b.max_lon});
}

bool LatLonBox::Contains(const LatLon& p) const {
  return p.lat >= min_lat && p.lat <= max_lat && p.lon >= min_lon && p.lon <= max_lon;
}

LatLonBox BoundsOf(const Building& building) {
  LatLonBox box;
  for (const Ring& ring : building.rings) {
    for (const LatLon& p : ring) box.Extend(p);
  }
  return box;
}

}  // namespace citypose
