#pragma once

// What the HTTP service needs from the map and the estimator, as one interface: the real one
// (city_map_backend.h) wraps CityMap + Localize(); tests substitute slow or failing ones to
// drive the queue, deadline and shutdown paths deterministically.

#include <cstdint>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/estimate/localize_types.h"
#include "core/map/building.h"

namespace citypose::server {

struct MapInfo {
  bool loaded = false;
  std::string source;  // the --map argument
  size_t buildings = 0;
  size_t tiles = 0;
  int zoom = 0;
  LatLonBox bounds;
  std::vector<std::pair<std::string, size_t>> height_sources;  // name -> buildings
};

struct CacheInfo {
  uint64_t hits = 0;
  uint64_t misses = 0;
  uint64_t evictions = 0;
  uint64_t bytes = 0;
  uint64_t max_bytes = 0;
  uint64_t tiles = 0;
};

class Backend {
 public:
  virtual ~Backend() = default;

  virtual MapInfo map_info() const = 0;
  virtual CacheInfo cache_info() const = 0;
  // OK, or FailedPrecondition saying where coverage is. Cheap: called on the I/O thread so a
  // request outside the map never takes a worker.
  virtual Status CheckCoverage(const LatLon& position) const = 0;
  // Footprints within radius_m of `center`, WGS84.
  virtual StatusOr<std::vector<Building>> BuildingsWithin(const LatLon& center,
                                                          double radius_m) const = 0;
  // Runs on a worker. Thread-safe.
  virtual StatusOr<LocalizeResult> Localize(const LocalizeQuery& query) const = 0;
};

}  // namespace citypose::server
