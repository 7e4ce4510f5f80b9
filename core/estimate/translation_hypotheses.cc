#include "core/estimate/translation_hypotheses.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <utility>

#include "core/estimate/translation_from_two_corners.h"

namespace citypose {
namespace {

double Cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

}  // namespace

bool TranslationHypothesisOptions::IsValid(std::string* error) const {
  const auto fail = [error](const char* why) {
    if (error != nullptr) *error = why;
    return false;
  };
  if (!(search_radius_m > 0.0 && search_radius_m <= 200.0))
    return fail("search_radius_m in (0, 200]");
  if (!(min_corner_distance_m >= 0.0 && max_corner_distance_m > min_corner_distance_m)) {
    return fail("corner distance band must be non-empty and non-negative");
  }
  if (!(fov_margin_deg >= 0.0 && fov_margin_deg < 45.0)) return fail("fov_margin_deg in [0, 45)");
  if (!(start_neighbourhood_m >= 0.0)) return fail("start_neighbourhood_m must be >= 0");
  if (max_corners < 2) return fail("max_corners must be >= 2");
  if (!(min_bearing_separation_deg > 0.0 && min_bearing_separation_deg < 45.0)) {
    return fail("min_bearing_separation_deg in (0, 45)");
  }
  if (!(min_depth_m > 0.0)) return fail("min_depth_m must be > 0");
  if (!(min_wall_clearance_m >= 0.0)) return fail("min_wall_clearance_m must be >= 0");
  return true;
}

std::vector<uint32_t> CandidateCorners(const LocalMap& map, const Eigen::Vector2d& start,
                                       double heading_rad, const PinholeCamera& upright_camera,
                                       const TranslationHypothesisOptions& options) {
  const Eigen::Vector2d forward(std::sin(heading_rad), std::cos(heading_rad));
  const double half_fov =
      std::atan(std::max(upright_camera.cx + 0.5, upright_camera.width - 0.5 - upright_camera.cx) /
                upright_camera.fx);
  std::vector<std::pair<double, uint32_t>> found;
  for (uint32_t i = 0; i < map.corners.size(); ++i) {
    const Corner& c = map.corners[i];
    if (!c.IsSilhouetteCandidate()) continue;
    const Eigen::Vector2d v = c.position - start;
    const double dist = v.norm();
    if (dist < options.min_corner_distance_m || dist > options.max_corner_distance_m) continue;
    // Within the start's neighbourhood the bearing to a corner at `dist` moves by up to
    // asin(r / dist) (all of it when the corner is closer than r).
    const double spread = options.start_neighbourhood_m >= dist
                              ? std::numbers::pi
                              : std::asin(options.start_neighbourhood_m / dist);
    const double angle = std::atan2(Cross(forward, v), forward.dot(v));  // + is left
    if (std::abs(angle) > half_fov + spread + options.fov_margin_deg * std::numbers::pi / 180.0) {
      continue;
    }
    if (!map.index.Visible(start, c.position)) continue;
    found.emplace_back(dist, i);
  }
  std::sort(found.begin(), found.end());
  if (static_cast<int>(found.size()) > options.max_corners) found.resize(options.max_corners);
  std::vector<uint32_t> out;
  out.reserve(found.size());
  for (const auto& f : found) out.push_back(f.second);
  return out;
}

bool NearAWall(const LocalMap& map, const Eigen::Vector2d& p, double clearance_m) {
  if (!(clearance_m > 0.0)) return false;
  bool near = false;
  map.index.ForEachFacadeNear(p, clearance_m, [&](uint32_t) { near = true; });
  return near;
}

void GenerateTranslationHypotheses(const LocalMap& map, const Eigen::Vector2d& start,
                                   const Eigen::Vector2d& sensor, double heading_rad,
                                   const PinholeCamera& upright_camera,
                                   const std::vector<int>& columns,
                                   const TranslationHypothesisOptions& options, int start_id,
                                   std::vector<TranslationHypothesis>* out,
                                   HypothesisStats* stats) {
  const std::vector<uint32_t> corners =
      CandidateCorners(map, start, heading_rad, upright_camera, options);
  stats->corners += static_cast<int>(corners.size());
  std::vector<Eigen::Vector2d> bearings;
  for (int u : columns) {
    bearings.push_back(ColumnBearing(heading_rad, u, upright_camera.fx, upright_camera.cx));
  }
  const double min_sin = std::sin(options.min_bearing_separation_deg * std::numbers::pi / 180.0);
  const double r2 = options.search_radius_m * options.search_radius_m;
  for (size_t a = 0; a < corners.size(); ++a) {
    for (size_t b = 0; b < corners.size(); ++b) {
      if (a == b) continue;
      const Eigen::Vector2d& ca = map.corners[corners[a]].position;
      const Eigen::Vector2d& cb = map.corners[corners[b]].position;
      // Left-right order seen from the start: corner a must be left of corner b (it goes with
      // the left column). Checked before solving; a solution in front of the camera for both
      // corners has the same order by construction.
      if (Cross(ca - start, cb - start) >= 0.0) continue;
      for (size_t i = 0; i < columns.size(); ++i) {
        for (size_t j = i + 1; j < columns.size(); ++j) {
          const std::optional<TwoCornerSolution> s = TranslationFromTwoCorners(
              bearings[i], ca, bearings[j], cb, min_sin, options.min_depth_m);
          if (!s.has_value()) continue;
          ++stats->solved;
          if ((s->position - sensor).squaredNorm() > r2) {
            ++stats->outside_radius;
            continue;
          }
          if (map.index.BuildingContaining(s->position).has_value()) {
            ++stats->inside_building;
            continue;
          }
          if (!map.index.Visible(s->position, ca) || !map.index.Visible(s->position, cb)) {
            ++stats->occluded;
            continue;
          }
          if (NearAWall(map, s->position, options.min_wall_clearance_m)) {
            ++stats->inside_building;
            continue;
          }
          ++stats->accepted;
          out->push_back({s->position, columns[i], columns[j], corners[a], corners[b], start_id});
        }
      }
    }
  }
}

}  // namespace citypose
