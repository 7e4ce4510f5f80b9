#include "core/map/local_map.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <utility>

#include "core/geo/planar.h"
#include "core/map/enu_projector.h"

namespace citypose {
namespace {

using Ring2d = std::vector<Eigen::Vector2d>;

constexpr double kDegToRad = std::numbers::pi / 180.0;

double Cross(const Eigen::Vector2d& u, const Eigen::Vector2d& v) {
  return u.x() * v.y() - u.y() * v.x();
}

// Merges edges shorter than min_edge (the two ends become their midpoint) and removes vertices
// turning by less than max_turn. Returns the number of vertices removed.
size_t SimplifyRing(Ring2d* ring, double min_edge, double max_turn) {
  const size_t before = ring->size();
  if (min_edge > 0.0 && ring->size() >= 2) {
    // In place: `kept` vertices so far are ring[0, kept).
    Ring2d& r = *ring;
    const double min2 = min_edge * min_edge;
    size_t kept = 0;
    for (size_t i = 0; i < r.size(); ++i) {
      if (kept > 0 && (r[i] - r[kept - 1]).squaredNorm() < min2) {
        r[kept - 1] = 0.5 * (r[kept - 1] + r[i]);
      } else {
        r[kept++] = r[i];
      }
    }
    while (kept >= 2 && (r[kept - 1] - r[0]).squaredNorm() < min2) {
      r[0] = 0.5 * (r[0] + r[kept - 1]);
      --kept;
    }
    r.resize(kept);
  }
  if (max_turn > 0.0) {
    const double sin_max = std::sin(max_turn);
    bool changed = true;
    while (changed && ring->size() > 3) {
      changed = false;
      for (size_t i = 0; i < ring->size() && ring->size() > 3; ++i) {
        const size_t n = ring->size();
        const Eigen::Vector2d& prev = (*ring)[(i + n - 1) % n];
        const Eigen::Vector2d& cur = (*ring)[i];
        const Eigen::Vector2d& next = (*ring)[(i + 1) % n];
        const Eigen::Vector2d e_in = cur - prev;
        const Eigen::Vector2d e_out = next - cur;
        const double norms = e_in.norm() * e_out.norm();
        // Straight on (not a spike doubling back): |sin turn| small and cos turn > 0.
        if (norms > 0.0 && std::abs(Cross(e_in, e_out)) < sin_max * norms &&
            e_in.dot(e_out) > 0.0) {
          ring->erase(ring->begin() + static_cast<std::ptrdiff_t>(i));
          changed = true;
          --i;
        }
      }
    }
  }
  return before - ring->size();
}

}  // namespace

bool LocalMapOptions::IsValid(std::string* why) const {
  auto fail = [&](const char* message) {
    if (why != nullptr) *why = message;
    return false;
  };
  if (!std::isfinite(min_edge_length_m) || min_edge_length_m < 0.0) {
    return fail("min_edge_length_m must be finite and >= 0");
  }
  if (!std::isfinite(collinear_tolerance_deg) || collinear_tolerance_deg < 0.0 ||
      collinear_tolerance_deg >= 45.0) {
    return fail("collinear_tolerance_deg must be in [0, 45)");
  }
  if (!std::isfinite(min_convex_turn_deg) || min_convex_turn_deg < 0.0 ||
      min_convex_turn_deg >= 180.0) {
    return fail("min_convex_turn_deg must be in [0, 180)");
  }
  if (!std::isfinite(shared_corner_tolerance_m) || shared_corner_tolerance_m < 0.0) {
    return fail("shared_corner_tolerance_m must be finite and >= 0");
  }
  if (std::isnan(radius_m) || radius_m < 0.0) return fail("radius_m must be >= 0 (or +inf)");
  return index.IsValid(why);
}

double SignedArea2(const Ring2d& ring) {
  double area2 = 0.0;
  const size_t n = ring.size();
  for (size_t i = 0; i < n; ++i) area2 += Cross(ring[i], ring[(i + 1) % n]);
  return area2;
}

double DistanceToFootprint(const Eigen::Vector2d& point, const std::vector<Ring2d>& rings) {
  if (rings.empty()) return std::numeric_limits<double>::infinity();
  double nearest = std::numeric_limits<double>::infinity();
  bool inside = false;  // even-odd over all rings = outer minus holes
  for (const Ring2d& ring : rings) {
    const size_t n = ring.size();
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector2d& a = ring[i];
      const Eigen::Vector2d& b = ring[(i + 1) % n];
      nearest = std::min(nearest, PointSegmentDistance(point, a, b));
      if ((a.y() > point.y()) != (b.y() > point.y()) &&
          point.x() < a.x() + (point.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y())) {
        inside = !inside;
      }
    }
  }
  return inside ? 0.0 : nearest;
}

StatusOr<LocalMap> BuildLocalMap(const LocalEnuFrame& frame,
                                 const std::vector<const Building*>& buildings,
                                 const LocalMapOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return InvalidArgumentError("LocalMapOptions: " + why);
  LocalMap map(frame);
  LocalMapStats& stats = map.stats;
  const EnuProjector projector(frame);
  const double max_turn = options.collinear_tolerance_deg * kDegToRad;
  const double min_convex = options.min_convex_turn_deg * kDegToRad;
  map.buildings.reserve(buildings.size());
  size_t vertices = 0;
  for (const Building* building : buildings) {
    if (building == nullptr) continue;
    for (const Ring& ring : building->rings) vertices += ring.size();
  }
  map.facades.reserve(vertices);
  map.corners.reserve(vertices);

  for (const Building* building : buildings) {
    if (building == nullptr) continue;
    ++stats.input_buildings;
    if (options.skip_outlines_with_parts && building->has_parts) {
      ++stats.skipped_outlines_with_parts;
      continue;
    }
    if (!std::isfinite(building->height_m) || !std::isfinite(building->min_height_m)) {
      return InvalidArgumentError("building " + std::to_string(building->index) +
                                  " has a non-finite height");
    }
    LocalBuilding local;
    local.index = building->index;
    local.source_id = building->source_id;
    local.origin = building->origin;
    local.is_part = building->is_part;
    local.height_m = building->height_m;
    local.min_height_m = building->min_height_m;
    local.rings.reserve(building->rings.size());
    bool outer_ok = true;
    for (size_t r = 0; r < building->rings.size(); ++r) {
      Ring2d ring;
      ring.reserve(building->rings[r].size());
      for (const LatLon& p : building->rings[r]) {
        if (!IsValidLatLon(p.lat, p.lon)) {
          return InvalidArgumentError("building " + std::to_string(building->index) +
                                      " has an invalid coordinate");
        }
        ring.push_back(projector.Project(p));
      }
      stats.removed_vertices += SimplifyRing(&ring, options.min_edge_length_m, max_turn);
      if (ring.size() < 3 || SignedArea2(ring) == 0.0) {
        if (r == 0) outer_ok = false;
        if (r == 0) break;
        continue;  // a hole that vanished: the building stays
      }
      const bool ccw = SignedArea2(ring) > 0.0;
      if (ccw != (r == 0)) {
        std::reverse(ring.begin(), ring.end());
        ++stats.fixed_orientation;
      }
      local.rings.push_back(std::move(ring));
    }
    if (!outer_ok || local.rings.empty()) {
      ++stats.skipped_degenerate;
      continue;
    }
    local.distance_m = DistanceToFootprint(Eigen::Vector2d::Zero(), local.rings);
    if (local.distance_m > options.radius_m) {
      ++stats.skipped_outside_radius;
      continue;
    }

    const uint32_t slot = static_cast<uint32_t>(map.buildings.size());
    local.first_facade = static_cast<uint32_t>(map.facades.size());
    local.first_corner = static_cast<uint32_t>(map.corners.size());
    local.min_corner = local.rings[0][0];
    local.max_corner = local.rings[0][0];
    for (uint32_t r = 0; r < local.rings.size(); ++r) {
      const Ring2d& ring = local.rings[r];
      const uint32_t n = static_cast<uint32_t>(ring.size());
      const uint32_t ring_first = static_cast<uint32_t>(map.facades.size());
      for (uint32_t i = 0; i < n; ++i) {
        Facade f;
        f.a = ring[i];
        f.b = ring[(i + 1) % n];
        const Eigen::Vector2d e = f.b - f.a;
        f.length_m = e.norm();
        f.normal = Eigen::Vector2d(e.y(), -e.x()) / f.length_m;
        f.height_m = local.height_m;
        f.min_height_m = local.min_height_m;
        f.building = slot;
        f.ring = r;
        map.facades.push_back(f);
        local.min_corner = local.min_corner.cwiseMin(ring[i]);
        local.max_corner = local.max_corner.cwiseMax(ring[i]);
      }
      for (uint32_t i = 0; i < n; ++i) {
        Corner c;
        c.position = ring[i];
        c.facade_in = ring_first + (i + n - 1) % n;
        c.facade_out = ring_first + i;
        c.building = slot;
        c.height_m = local.height_m;
        c.min_height_m = local.min_height_m;
        const Eigen::Vector2d e_in = ring[i] - ring[(i + n - 1) % n];
        const Eigen::Vector2d e_out = ring[(i + 1) % n] - ring[i];
        c.turn_rad = std::atan2(Cross(e_in, e_out), e_in.dot(e_out));
        c.convex = c.turn_rad >= min_convex;
        map.corners.push_back(c);
      }
    }
    local.num_facades = static_cast<uint32_t>(map.facades.size()) - local.first_facade;
    local.num_corners = static_cast<uint32_t>(map.corners.size()) - local.first_corner;
    map.buildings.push_back(std::move(local));
  }

  StatusOr<FacadeIndex> index = FacadeIndex::Build(map.facades, options.index);
  if (!index.ok()) return index.status();
  map.index = std::move(index).value();

  if (options.shared_corner_tolerance_m > 0.0) {
    for (Corner& c : map.corners) {
      if (!c.convex) continue;  // only silhouette candidates need the check
      map.index.ForEachFacadeNear(c.position, options.shared_corner_tolerance_m, [&](uint32_t id) {
        if (map.facades[id].building != c.building) c.shared = true;
      });
    }
  }
  return map;
}

}  // namespace citypose
