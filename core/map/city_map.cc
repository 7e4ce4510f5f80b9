#include "core/map/city_map.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include "core/map/enu_projector.h"
#include "core/map/tiling.h"

namespace citypose {
namespace {

// Degrees -> metres scales vary by ~1e-4 relative across a few kilometres; the bounding-box
// prefilter keeps anything within this factor (plus 1 m) so that only the exact footprint
// distance in BuildLocalMap / BuildingsWithin decides.
constexpr double kPrefilterSlack = 1.01;

// Distance in metres from `p` to a lat/lon box, by the local scales (0 inside).
double ApproxDistanceToBox(const LatLon& p, const LatLonBox& box, double m_per_deg_lat,
                           double m_per_deg_lon) {
  const double dlat = std::max({0.0, box.min_lat - p.lat, p.lat - box.max_lat});
  const double dlon = std::max({0.0, box.min_lon - p.lon, p.lon - box.max_lon});
  const double north = dlat * m_per_deg_lat;
  const double east = dlon * m_per_deg_lon;
  return std::sqrt(north * north + east * east);  // std::hypot is ~10x slower and not needed
}

std::string FormatLatLon(const LatLon& p) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "(%.6f, %.6f)", p.lat, p.lon);
  return buffer;
}

}  // namespace

bool CityMapOptions::IsValid(std::string* why) const {
  if (!cache.IsValid(why)) return false;
  if (!local_map.IsValid(why)) return false;
  if (!std::isfinite(coverage_margin_m) || coverage_margin_m < 0.0) {
    if (why != nullptr) *why = "coverage_margin_m must be finite and >= 0";
    return false;
  }
  if (!std::isfinite(max_query_radius_m) || max_query_radius_m <= 0.0) {
    if (why != nullptr) *why = "max_query_radius_m must be finite and > 0";
    return false;
  }
  return true;
}

StatusOr<CityMap> CityMap::Create(std::shared_ptr<const TileSource> source,
                                  const CityMapOptions& options) {
  if (!source) return InvalidArgumentError("CityMap needs a tile source");
  std::string why;
  if (!options.IsValid(&why)) return InvalidArgumentError("CityMapOptions: " + why);
  StatusOr<std::shared_ptr<TileCache>> cache = TileCache::Create(std::move(source), options.cache);
  if (!cache.ok()) return cache.status();
  return CityMap(std::move(cache).value(), options);
}

StatusOr<CityMap> CityMap::Create(std::shared_ptr<TileCache> cache, const CityMapOptions& options) {
  if (!cache) return InvalidArgumentError("CityMap needs a tile cache");
  std::string why;
  if (!options.IsValid(&why)) return InvalidArgumentError("CityMapOptions: " + why);
  return CityMap(std::move(cache), options);
}

bool CityMap::Covers(const LatLon& p) const { return CheckCoverage(p).ok(); }

Status CityMap::CheckCoverage(const LatLon& p) const {
  if (!IsValidLatLon(p.lat, p.lon)) {
    return InvalidArgumentError("position " + FormatLatLon(p) + " is not a valid WGS84 point");
  }
  const MapSummary& s = summary();
  if (s.bounds.empty() || s.num_buildings == 0) {
    return FailedPreconditionError("no map coverage at " + FormatLatLon(p) +
                                   ": the map has no buildings");
  }
  const EnuProjector scale(p);
  const double distance =
      ApproxDistanceToBox(p, s.bounds, scale.metres_per_deg_lat(), scale.metres_per_deg_lon());
  if (distance <= options_.coverage_margin_m) return Status::Ok();
  char buffer[320];
  std::snprintf(buffer, sizeof(buffer),
                "no map coverage at %s: the map covers lat [%.6f, %.6f], lon [%.6f, %.6f] "
                "(%zu buildings, plus a %.0f m margin); this point is %.1f km outside",
                FormatLatLon(p).c_str(), s.bounds.min_lat, s.bounds.max_lat, s.bounds.min_lon,
                s.bounds.max_lon, s.num_buildings, options_.coverage_margin_m,
                (distance - options_.coverage_margin_m) / 1000.0);
  return FailedPreconditionError(buffer);
}

Status CityMap::ValidateQuery(const LatLon& center, double radius_m) const {
  if (!IsValidLatLon(center.lat, center.lon)) {
    return InvalidArgumentError("query center " + FormatLatLon(center) +
                                " is not a valid WGS84 point");
  }
  if (!std::isfinite(radius_m) || radius_m <= 0.0 || radius_m > options_.max_query_radius_m) {
    return InvalidArgumentError("query radius must be in (0, " +
                                std::to_string(options_.max_query_radius_m) + "] m");
  }
  return Status::Ok();
}

Status CityMap::Gather(const LatLon& center, double radius_m,
                       std::vector<std::shared_ptr<const Tile>>* tiles,
                       std::vector<const Building*>* candidates) const {
  const EnuProjector scale(center);
  const double keep = radius_m * kPrefilterSlack + 1.0;
  for (const TileId& id : TilesWithinRadius(center, radius_m, summary().zoom)) {
    StatusOr<std::shared_ptr<const Tile>> tile = cache_->Get(id);
    if (!tile.ok()) {
      if (tile.status().code() == StatusCode::kNotFound) continue;  // an empty area
      return tile.status();
    }
    for (const Building& b : (*tile)->buildings) {
      if (ApproxDistanceToBox(center, BoundsOf(b), scale.metres_per_deg_lat(),
                              scale.metres_per_deg_lon()) <= keep) {
        candidates->push_back(&b);
      }
    }
    tiles->push_back(std::move(tile).value());
  }
  // A building on a tile border is in each tile it touches.
  std::sort(candidates->begin(), candidates->end(),
            [](const Building* a, const Building* b) { return a->index < b->index; });
  candidates->erase(
      std::unique(candidates->begin(), candidates->end(),
                  [](const Building* a, const Building* b) { return a->index == b->index; }),
      candidates->end());
  return Status::Ok();
}

StatusOr<LocalMap> CityMap::QueryNeighbourhood(const LatLon& center, double radius_m) const {
  if (Status status = ValidateQuery(center, radius_m); !status.ok()) return status;
  if (Status status = CheckCoverage(center); !status.ok()) return status;
  std::vector<std::shared_ptr<const Tile>> tiles;
  std::vector<const Building*> candidates;
  if (Status status = Gather(center, radius_m, &tiles, &candidates); !status.ok()) return status;
  LocalMapOptions options = options_.local_map;
  options.radius_m = radius_m;
  return BuildLocalMap(LocalEnuFrame(center), candidates, options);
}

StatusOr<std::vector<Building>> CityMap::BuildingsWithin(const LatLon& center,
                                                         double radius_m) const {
  if (Status status = ValidateQuery(center, radius_m); !status.ok()) return status;
  std::vector<Building> out;
  if (!Covers(center)) return out;
  std::vector<std::shared_ptr<const Tile>> tiles;
  std::vector<const Building*> candidates;
  if (Status status = Gather(center, radius_m, &tiles, &candidates); !status.ok()) return status;
  const EnuProjector projector(center);
  std::vector<std::vector<Eigen::Vector2d>> rings;
  for (const Building* b : candidates) {
    rings.clear();
    for (const Ring& ring : b->rings) {
      std::vector<Eigen::Vector2d>& local = rings.emplace_back();
      local.reserve(ring.size());
      for (const LatLon& p : ring) local.push_back(projector.Project(p));
    }
    if (DistanceToFootprint(Eigen::Vector2d::Zero(), rings) <= radius_m) out.push_back(*b);
  }
  return out;
}

}  // namespace citypose
