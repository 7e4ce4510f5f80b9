#pragma once

// The city model as the estimator and the server see it: neighbourhood queries in a local ENU
// frame (LocalMap: façades, corners, ray-cast index) and WGS84 footprints for overlays, over the
// shared TileCache.
//
// A CityMap is a cheap handle (it shares its cache): copies answer from the same tiles. Every
// method is const and thread-safe; concurrent queries only contend on the cache's short lock.

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/geo/local_frame.h"
#include "core/map/building.h"
#include "core/map/local_map.h"
#include "core/map/tile_cache.h"
#include "core/map/tile_source.h"

namespace citypose {

struct CityMapOptions {
  // Used when the CityMap makes its own cache (the TileSource constructor).
  TileCacheOptions cache;
  // How neighbourhoods are built; radius_m is set by each query.
  LocalMapOptions local_map;
  // A point is covered when it lies within the map's bounds (of all building vertices) grown
  // by this much: a camera in the street beyond the last building still sees buildings.
  double coverage_margin_m = 100.0;
  // Larger query radii are refused (InvalidArgument): the tile count grows with its square.
  double max_query_radius_m = 2000.0;

  bool IsValid(std::string* why) const;
};

class CityMap {
 public:
  // Makes a TileCache (options.cache) in front of `source`.
  static StatusOr<CityMap> Create(std::shared_ptr<const TileSource> source,
                                  const CityMapOptions& options = {});
  // Shares an existing cache (e.g. one the server also reports on).
  static StatusOr<CityMap> Create(std::shared_ptr<TileCache> cache,
                                  const CityMapOptions& options = {});

  // True when `p` is a valid position within the map's coverage (see CityMapOptions).
  bool Covers(const LatLon& p) const;
  // OK when covered; InvalidArgument for an invalid position; FailedPrecondition otherwise,
  // with a message that says where the coverage is (bounds, distance, building count).
  Status CheckCoverage(const LatLon& p) const;

  // The buildings whose footprint comes within radius_m of `center`, in an ENU frame about
  // `center` (height 0: ground at z = 0), de-duplicated across tiles, ordered by
  // Building::index (outlines with parts skipped per options.local_map), with the FacadeIndex
  // built. Errors: InvalidArgument (bad center or radius), FailedPrecondition (not covered),
  // or the tile source's error (e.g. DataLoss from a damaged map pack).
  StatusOr<LocalMap> QueryNeighbourhood(const LatLon& center, double radius_m) const;

  // The same selection in WGS84, every building (outlines with parts and parts alike; see
  // Building::has_parts / is_part), ordered by Building::index; for the GeoJSON overlay route.
  // Same errors as QueryNeighbourhood, except that an uncovered point gives an empty list.
  StatusOr<std::vector<Building>> BuildingsWithin(const LatLon& center, double radius_m) const;

  const MapSummary& summary() const { return cache_->source().summary(); }
  TileCacheStats cache_stats() const { return cache_->stats(); }
  const std::shared_ptr<TileCache>& cache() const { return cache_; }
  const CityMapOptions& options() const { return options_; }

 private:
  CityMap(std::shared_ptr<TileCache> cache, const CityMapOptions& options)
      : cache_(std::move(cache)), options_(options) {}

  // Tiles touching the disc, and pointers to the distinct buildings (by Building::index) whose
  // bounding box comes near it; `tiles` keeps the pointed-to buildings alive.
  Status Gather(const LatLon& center, double radius_m,
                std::vector<std::shared_ptr<const Tile>>* tiles,
                std::vector<const Building*>* candidates) const;
  Status ValidateQuery(const LatLon& center, double radius_m) const;

  std::shared_ptr<TileCache> cache_;
  CityMapOptions options_;
};

}  // namespace citypose
