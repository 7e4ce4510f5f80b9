#include "core/estimate/translation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <tuple>

#include "core/geo/planar.h"
#include "core/geo/rotation.h"

namespace citypose {
namespace {

using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

struct Scored {
  Eigen::Vector2d position;
  double heading;
  double score;
  double base_heading = 0.0;  // the heading hypothesis the search started from
  double pitch = 0.0;         // residual tilt of the upright view (radians), see PoseScorer::Score
  double roll = 0.0;
};

// Most likely first.
void SortByScore(std::vector<Scored>* scored) {
  std::sort(scored->begin(), scored->end(),
            [](const Scored& a, const Scored& b) { return a.score > b.score; });
}

// Greedy selection of the best hypotheses that are pairwise farther apart than `distinct_m`.
std::vector<Scored> BestDistinct(std::vector<Scored> all, int count, double distinct_m) {
  SortByScore(&all);
  std::vector<Scored> out;
  const double d2 = distinct_m * distinct_m;
  for (const Scored& s : all) {
    if (static_cast<int>(out.size()) >= count) break;
    bool near = false;
    for (const Scored& o : out) {
      if (o.base_heading == s.base_heading && (o.position - s.position).squaredNorm() < d2) {
        near = true;
        break;
      }
    }
    if (!near) out.push_back(s);
  }
  return out;
}

void SortByColumnsAndCorners(std::vector<TranslationHypothesis>* hypotheses) {
  std::sort(hypotheses->begin(), hypotheses->end(),
            [](const TranslationHypothesis& a, const TranslationHypothesis& b) {
              return std::tie(a.column1, a.column2, a.corner1, a.corner2) <
                     std::tie(b.column1, b.column2, b.corner1, b.corner2);
            });
}

// How strong a hypothesis' column pair is: what ranks hypotheses for the cuts below.
double PairStrength(const std::vector<double>& strength_of, const TranslationHypothesis& h) {
  return strength_of[h.column1] + strength_of[h.column2];
}

// Keeps one hypothesis per cell_m square of positions, the one whose column pair is strongest
// (`strength_of` per image column; ties: the first), and returns the rest in the (columns,
// corners) order they are deduplicated in.
void MergeNearbyHypotheses(double cell_m, const std::vector<double>& strength_of,
                           std::vector<TranslationHypothesis>* hypotheses) {
  // (cell x, cell y, -strength, index): each key computed once, the index keeps ties stable.
  std::vector<std::tuple<int64_t, int64_t, double, size_t>> keys;
  keys.reserve(hypotheses->size());
  for (size_t i = 0; i < hypotheses->size(); ++i) {
    const TranslationHypothesis& h = (*hypotheses)[i];
    keys.emplace_back(static_cast<int64_t>(std::floor(h.position.x() / cell_m)),
                      static_cast<int64_t>(std::floor(h.position.y() / cell_m)),
                      -PairStrength(strength_of, h), i);
  }
  std::sort(keys.begin(), keys.end());
  std::vector<TranslationHypothesis> kept;
  for (size_t k = 0; k < keys.size(); ++k) {
    const bool first_in_cell = k == 0 || std::get<0>(keys[k]) != std::get<0>(keys[k - 1]) ||
                               std::get<1>(keys[k]) != std::get<1>(keys[k - 1]);
    if (first_in_cell) kept.push_back((*hypotheses)[std::get<3>(keys[k])]);
  }
  *hypotheses = std::move(kept);
  SortByColumnsAndCorners(hypotheses);
}

}  // namespace

bool TranslationOptions::IsValid(std::string* error) const {
  if (!upright.IsValid(error) || !columns.IsValid(error) || !hypotheses.IsValid(error) ||
      !scorer.IsValid(error)) {
    return false;
  }
  const auto fail = [error](const char* why) {
    if (error != nullptr) *error = why;
    return false;
  };
  if (num_circle_starts < 0 || num_circle_starts > 32) return fail("num_circle_starts in [0, 32]");
  if (!(start_circle_radius_m >= 0.0 && start_circle_radius_m <= 100.0)) {
    return fail("start_circle_radius_m in [0, 100]");
  }
  if (coarse_stride < 1 || coarse_stride > 32) return fail("coarse_stride in [1, 32]");
  if (max_screened < 1) return fail("max_screened must be >= 1");
  if (!(hypothesis_merge_m >= 0.0 && hypothesis_merge_m <= 5.0)) {
    return fail("hypothesis_merge_m in [0, 5]");
  }
  if (!(grid_spacing_m == 0.0 || (grid_spacing_m >= 0.25 && grid_spacing_m <= 50.0)) ||
      grid_keep < 1) {
    return fail("grid_spacing_m is 0 (off) or in [0.25, 50], grid_keep >= 1");
  }
  if (num_rescored < 1 || num_refined < 1 || num_refined > num_rescored) {
    return fail("need 1 <= num_refined <= num_rescored");
  }
  if (!(distinct_m > 0.0)) return fail("distinct_m must be > 0");
  if (!(refine_step_m > 0.0 && refine_min_step_m > 0.0 && refine_min_step_m <= refine_step_m)) {
    return fail("refine steps must be positive, min <= initial");
  }
  if (!(refine_yaw_step_deg >= 0.0 && refine_min_yaw_step_deg > 0.0)) {
    return fail("refine yaw steps must be non-negative, min positive");
  }
  if (refine_max_evaluations < 0) return fail("refine_max_evaluations must be >= 0");
  if (!(restart_radius_m > 0.0 && restart_radius_m <= 20.0) || restart_directions < 0 ||
      restart_directions > 64) {
    return fail("restart_radius_m in (0, 20], restart_directions in [0, 64]");
  }
  if (refine_stride < 1 || refine_stride > 32) return fail("refine_stride in [1, 32]");
  if (prescreen_stride < 1 || prescreen_stride > 64) return fail("prescreen_stride in [1, 64]");
  if (prescreen_keep < 1) return fail("prescreen_keep must be >= 1");
  if (!(screening_distance_m > 0.0)) return fail("screening_distance_m must be > 0");
  if (!(max_yaw_change_deg >= 0.0)) return fail("max_yaw_change_deg must be >= 0");
  if (!(refine_tilt_step_deg >= 0.0 && refine_min_tilt_step_deg > 0.0 &&
        max_tilt_change_deg >= 0.0)) {
    return fail("tilt refinement steps and range must be non-negative (min step positive)");
  }
  if (!(runner_up_separation_m > 0.0)) return fail("runner_up_separation_m must be > 0");
  if (!(sensor_accuracy_m > 0.0 && std::isfinite(sensor_accuracy_m))) {
    return fail("sensor_accuracy_m must be finite and > 0");
  }
  if (!(edge_agreement_tolerance > 0.0 && edge_agreement_tolerance < 0.5)) {
    return fail("edge_agreement_tolerance in (0, 0.5)");
  }
  if (!(map_radius_m > 0.0 && map_radius_m <= 2000.0)) return fail("map_radius_m in (0, 2000]");
  if (!confidence.IsValid(error)) return false;
  if (!(uncertainty_step_m > 0.0 && uncertainty_step_m <= 5.0)) {
    return fail("uncertainty_step_m in (0, 5]");
  }
  if (!uncertainty.IsValid(error)) return false;
  if (!ridge.IsValid(error)) return false;
  return true;
}

FacadeProbabilityMap FacadeProbabilityFromLabels(const cv::Mat& labels, double p_facade) {
  FacadeProbabilityMap out;
  out.facade.create(labels.size(), CV_32F);
  out.window_mask.create(labels.size(), CV_8U);
  for (int v = 0; v < labels.rows; ++v) {
    const uint8_t* l = labels.ptr<uint8_t>(v);
    float* p = out.facade.ptr<float>(v);
    uint8_t* w = out.window_mask.ptr<uint8_t>(v);
    for (int u = 0; u < labels.cols; ++u) {
      const bool facade = l[u] == 1 || l[u] == 6;
      const bool open = l[u] == 2 || l[u] == 5;  // sky, ground
      p[u] = static_cast<float>(facade ? p_facade : (open ? 1.0 - p_facade : 0.5));
      w[u] = l[u] == 6 ? 255 : 0;
    }
  }
  return out;
}

StatusOr<TranslationEstimate> EstimateTranslation(
    const cv::Mat& photo, const FacadeProbabilityMap& probability, const PinholeCamera& camera,
    const Eigen::Matrix3d& world_from_cam, double camera_height_m,
    const Eigen::Vector2d& sensor_position, const LocalMap& map, const TranslationOptions& options,
    const BudgetCheck& check_budget, std::span<const double> alternative_heading_offsets_rad) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError("translation options: " + error);
  const cv::Size size(camera.width, camera.height);
  if (photo.empty() || photo.size() != size || photo.depth() != CV_8U) {
    return InvalidArgumentError("translation: photo must be 8-bit and of the camera's size");
  }
  if (probability.facade.type() != CV_32FC1 || probability.facade.size() != size) {
    return InvalidArgumentError("translation: p(façade) must be CV_32FC1 of the photo's size");
  }
  if (!probability.window_mask.empty() &&
      (probability.window_mask.type() != CV_8UC1 || probability.window_mask.size() != size)) {
    return InvalidArgumentError("translation: window mask must be CV_8UC1 of the photo's size");
  }
  if (!sensor_position.allFinite() || !std::isfinite(camera_height_m)) {
    return InvalidArgumentError("translation: sensor position and height must be finite");
  }
  const auto budget = [&](const char* stage) {
    return check_budget ? check_budget(stage) : Status::Ok();
  };

  TranslationEstimate est;
  est.position = sensor_position;
  est.ridge.position = sensor_position;
  est.world_from_cam = world_from_cam;
  est.position_covariance =
      options.sensor_accuracy_m * options.sensor_accuracy_m * Eigen::Matrix2d::Identity();

  // 1. Upright view.
  Clock::time_point start = Clock::now();
  StatusOr<UprightView> view = MakeUprightView(camera, world_from_cam, options.upright);
  if (!view.ok()) {
    if (view.status().code() != StatusCode::kFailedPrecondition) return view.status();
    est.message = view.status().message();
    return est;
  }
  cv::Mat grey;
  if (photo.channels() == 1) {
    grey = photo;
  } else {
    cv::cvtColor(photo, grey, photo.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  }
  const UprightMaps maps = MakeUprightMaps(size, *view);
  const cv::Mat upright_grey = RemapToUpright(grey, maps, cv::INTER_LINEAR, true);
  // Replicated border: outside the photo the scorer ignores p (valid mask), and the column
  // evidence must not see the photo's border as a step in p.
  const cv::Mat upright_p = RemapToUpright(probability.facade, maps, cv::INTER_LINEAR, true);
  const cv::Mat upright_windows =
      probability.window_mask.empty()
          ? cv::Mat()
          : RemapToUpright(probability.window_mask, maps, cv::INTER_NEAREST);
  const cv::Mat& valid = maps.valid;
  est.timings_ms.emplace_back("upright", MsSince(start));

  // 2. Candidate columns.
  if (Status s = budget("column evidence"); !s.ok()) return s;
  start = Clock::now();
  StatusOr<ColumnEvidence> evidence =
      ComputeColumnEvidence(upright_grey, upright_p, upright_windows, valid, options.columns);
  if (!evidence.ok()) return evidence.status();
  StatusOr<PoseScorer> scorer =
      PoseScorer::Create(upright_p, valid, view->camera, camera_height_m, options.scorer);
  if (!scorer.ok()) return scorer.status();
  est.timings_ms.emplace_back("columns", MsSince(start));
  est.counters["candidateColumns"] = static_cast<double>(evidence->columns.size());

  // 3. Hypotheses from the seven starts.
  if (Status s = budget("translation hypotheses"); !s.ok()) return s;
  start = Clock::now();
  const double heading = view->heading_rad;
  // The heading hypotheses: the input's, then the alternatives farther than twice the
  // refinement's yaw range from every one before them (offsets wrapped), and at most 45 degrees
  // from the input's (beyond, the search wedge below would take in most of the map).
  const double max_yaw = DegToRad(options.max_yaw_change_deg);
  std::vector<double> headings = {heading};
  double widest_offset = 0.0;  // widens the search wedge below
  for (double offset : alternative_heading_offsets_rad) {
    if (!std::isfinite(offset)) continue;
    const double wrapped = std::remainder(offset, 2.0 * std::numbers::pi);
    if (std::abs(wrapped) > std::numbers::pi / 4.0) continue;
    // Within +-45 degrees of `heading`, so plain differences need no wrapping.
    const double h = heading + wrapped;
    bool distinct = true;
    for (double other : headings) distinct = distinct && std::abs(h - other) > 2.0 * max_yaw;
    if (!distinct) continue;
    headings.push_back(h);
    widest_offset = std::max(widest_offset, std::abs(wrapped));
  }
  est.counters["headingHypotheses"] = static_cast<double>(headings.size());
  std::vector<Eigen::Vector2d> starts = {sensor_position};
  for (int k = 0; k < options.num_circle_starts; ++k) {
    const double a = 2.0 * std::numbers::pi * k / options.num_circle_starts;
    starts.push_back(sensor_position +
                     options.start_circle_radius_m * Eigen::Vector2d(std::cos(a), std::sin(a)));
  }
  // A start inside a building sees only its walls from inside: skip it.
  std::vector<bool> start_inside(starts.size());
  for (size_t k = 0; k < starts.size(); ++k) {
    start_inside[k] = map.index.BuildingContaining(starts[k]).has_value();
  }
  std::vector<double> strength_of(camera.width, 0.0);
  for (size_t i = 0; i < evidence->columns.size(); ++i) {
    strength_of[evidence->columns[i]] = evidence->strengths[i];
  }
  std::vector<std::vector<TranslationHypothesis>> hypotheses_by_heading(headings.size());
  HypothesisStats stats;
  double total_hypotheses = 0.0;
  double merged_hypotheses = 0.0;  // MergeNearbyHypotheses' drops, over the headings
  for (size_t hi = 0; hi < headings.size(); ++hi) {
    std::vector<TranslationHypothesis>& hypotheses = hypotheses_by_heading[hi];
    if (evidence->columns.size() >= 2) {
      for (size_t k = 0; k < starts.size(); ++k) {
        if (start_inside[k]) continue;
        GenerateTranslationHypotheses(map, starts[k], sensor_position, headings[hi], view->camera,
                                      evidence->columns, options.hypotheses, static_cast<int>(k),
                                      &hypotheses, &stats);
      }
    }
    // The same (columns, corners) from several starts is one hypothesis.
    SortByColumnsAndCorners(&hypotheses);
    hypotheses.erase(
        std::unique(hypotheses.begin(), hypotheses.end(),
                    [](const TranslationHypothesis& a, const TranslationHypothesis& b) {
                      return a.column1 == b.column1 && a.column2 == b.column2 &&
                             a.corner1 == b.corner1 && a.corner2 == b.corner2;
                    }),
        hypotheses.end());
    if (options.hypothesis_merge_m > 0.0) {
      const size_t before = hypotheses.size();
      MergeNearbyHypotheses(options.hypothesis_merge_m, strength_of, &hypotheses);
      merged_hypotheses += static_cast<double>(before - hypotheses.size());
    }
    total_hypotheses += static_cast<double>(hypotheses.size());
    if (static_cast<int>(hypotheses.size()) > options.max_screened) {
      // Keep the hypotheses whose columns are the strongest edges.
      std::stable_sort(hypotheses.begin(), hypotheses.end(),
                       [&](const TranslationHypothesis& a, const TranslationHypothesis& b) {
                         return PairStrength(strength_of, a) > PairStrength(strength_of, b);
                       });
      hypotheses.resize(options.max_screened);
    }
  }
  est.counters["cornerCandidates"] = stats.corners;
  est.counters["pairsSolved"] = stats.solved;
  est.counters["rejectedOutsideRadius"] = stats.outside_radius;
  est.counters["rejectedInsideBuilding"] = stats.inside_building;
  est.counters["rejectedOccluded"] = stats.occluded;
  est.counters["translationHypotheses"] = total_hypotheses;
  est.counters["mergedHypotheses"] = merged_hypotheses;
  est.timings_ms.emplace_back("hypotheses", MsSince(start));

  // 4. Screening on coarse columns; the starts compete too (a photo the corners do not explain
  //    still has a most likely start), then the best distinct ones on all scored columns.
  if (Status s = budget("scoring"); !s.ok()) return s;
  start = Clock::now();
  // The scorer's ray casts only need the façades inside the view wedge of the whole search
  // region (CastColumns' cost grows with the façades it is given, and a 400 m neighbourhood
  // has 5-10x more than the wedge). Apex moved back so the wedge holds every search
  // position's view, half-angle widened by the yaw refinement's range.
  const double half_fov =
      std::atan(std::max(view->camera.cx + 0.5, camera.width - 0.5 - view->camera.cx) /
                view->camera.fx) +
      DegToRad(options.max_yaw_change_deg + 1.0) + widest_offset;
  FacadeIndex wedge_index;
  // Screening casts only against the façades within screening_distance_m: CastColumns' cost
  // is linear (plus a sort) in the façades it is given, whatever the column count, and the
  // far ones change only the tops of a few columns, the same for neighbouring hypotheses.
  FacadeIndex screening_index;
  {
    const Eigen::Vector2d forward(std::sin(heading), std::cos(heading));
    const double reach = options.hypotheses.search_radius_m + options.refine_step_m * 4.0;
    const double back = half_fov < 1.5 ? reach / std::sin(half_fov) : reach;
    const Eigen::Vector2d apex = sensor_position - back * forward;
    const auto rotate = [](const Eigen::Vector2d& v, double a) {
      return Eigen::Vector2d(std::cos(a) * v.x() - std::sin(a) * v.y(),
                             std::sin(a) * v.x() + std::cos(a) * v.y());
    };
    const Eigen::Vector2d left = rotate(forward, half_fov);
    const Eigen::Vector2d right = rotate(forward, -half_fov);
    const double cos_half = std::cos(half_fov);
    const auto inside = [&](const Eigen::Vector2d& p) {
      const Eigen::Vector2d v = p - apex;
      const double n = v.norm();
      return n == 0.0 || v.dot(forward) >= cos_half * n;
    };
    std::vector<Facade> subset;
    std::vector<Facade> near_subset;
    const double near_reach = options.screening_distance_m + options.hypotheses.search_radius_m;
    for (const Facade& f : map.facades) {
      double t = 0.0;
      bool front = false;
      const bool keep = inside(f.a) || inside(f.b) ||
                        (IntersectRaySegment(apex, left, f.a, f.b, &t, &front) && t >= 0.0) ||
                        (IntersectRaySegment(apex, right, f.a, f.b, &t, &front) && t >= 0.0);
      if (!keep) continue;
      subset.push_back(f);
      if (PointSegmentDistance(sensor_position, f.a, f.b) <= near_reach) near_subset.push_back(f);
    }
    est.counters["screenedFacades"] = static_cast<double>(near_subset.size());
    StatusOr<FacadeIndex> near_built = FacadeIndex::Build(near_subset);
    if (!near_built.ok()) return near_built.status();
    screening_index = std::move(near_built).value();
    est.counters["scoredFacades"] = static_cast<double>(subset.size());
    StatusOr<FacadeIndex> built = FacadeIndex::Build(subset);
    if (!built.ok()) return built.status();
    wedge_index = std::move(built).value();
  }
  const FacadeIndex& scored_index = half_fov < 1.5 ? wedge_index : map.index;
  const FacadeIndex& coarse_index = half_fov < 1.5 ? screening_index : map.index;
  std::vector<Scored> screened;
  // Where a start may be placed: in the search disc, outside the buildings.
  const auto in_search_area = [&](const Eigen::Vector2d& p) {
    return (p - sensor_position).norm() <= options.hypotheses.search_radius_m &&
           !map.index.BuildingContaining(p).has_value();
  };
  // Every heading's starts are screened; its grid points and eq. 9 hypotheses are pooled over
  // the headings and, where many, pre-screened on a sparser column subset first (a hypothesis
  // that explains the photo badly on every 16th column does so on every 4th too, and the
  // scoring stage's cost is linear in hypotheses x columns). So each more heading costs its
  // hypotheses' and grid points' pre-screening, its starts and grid_keep grid points, but the
  // screened hypotheses stay at most prescreen_keep.
  struct Candidate {
    Eigen::Vector2d position;
    double heading;
    size_t order;  // screened in the order generated
  };
  // The grid: every grid_spacing_m over the search disc, outside the buildings and off the
  // walls (the same points for every heading).
  std::vector<Eigen::Vector2d> grid_points;
  if (options.grid_spacing_m > 0.0) {
    const double r = options.hypotheses.search_radius_m;
    const int n = static_cast<int>(std::floor(r / options.grid_spacing_m));
    for (int i = -n; i <= n; ++i) {
      for (int j = -n; j <= n; ++j) {
        const Eigen::Vector2d p = sensor_position + options.grid_spacing_m * Eigen::Vector2d(i, j);
        if (in_search_area(p) && !NearAWall(map, p, options.hypotheses.min_wall_clearance_m)) {
          grid_points.push_back(p);
        }
      }
    }
  }
  std::vector<std::pair<double, Candidate>> grid, pooled;
  size_t pooled_hypotheses = 0;
  for (const auto& h : hypotheses_by_heading) pooled_hypotheses += h.size();
  const bool prescreen = static_cast<int>(pooled_hypotheses) > options.prescreen_keep;
  for (size_t hi = 0; hi < headings.size(); ++hi) {
    const double h0 = headings[hi];
    for (size_t k = 0; k < starts.size(); ++k) {
      if (start_inside[k]) continue;
      screened.push_back(
          {starts[k], h0, scorer->Score(coarse_index, starts[k], h0, options.coarse_stride), h0});
    }
    for (const Eigen::Vector2d& p : grid_points) {
      grid.push_back({scorer->Score(coarse_index, p, h0, options.prescreen_stride),
                      Candidate{p, h0, grid.size()}});
    }
    for (const TranslationHypothesis& hyp : hypotheses_by_heading[hi]) {
      pooled.push_back(
          {prescreen ? scorer->Score(coarse_index, hyp.position, h0, options.prescreen_stride)
                     : 0.0,
           Candidate{hyp.position, h0, pooled.size()}});
    }
  }
  // The `keep` most likely on the sparse columns, back in the order generated.
  const auto keep_best = [](std::vector<std::pair<double, Candidate>>* v, size_t keep) {
    if (v->size() <= keep) return;
    std::nth_element(v->begin(), v->begin() + static_cast<std::ptrdiff_t>(keep), v->end(),
                     [](const auto& a, const auto& b) { return a.first > b.first; });
    v->resize(keep);
    std::sort(v->begin(), v->end(),
              [](const auto& a, const auto& b) { return a.second.order < b.second.order; });
  };
  if (options.grid_spacing_m > 0.0) est.counters["gridStarts"] = static_cast<double>(grid.size());
  keep_best(&grid, static_cast<size_t>(options.grid_keep) * headings.size());
  if (prescreen) keep_best(&pooled, static_cast<size_t>(options.prescreen_keep));
  est.counters["prescreenedOut"] = static_cast<double>(pooled_hypotheses - pooled.size());
  screened.reserve(screened.size() + grid.size() + pooled.size());
  for (const auto* list : {&grid, &pooled}) {
    for (const auto& [unused, c] : *list) {
      screened.push_back({c.position, c.heading,
                          scorer->Score(coarse_index, c.position, c.heading, options.coarse_stride),
                          c.heading});
    }
  }
  std::vector<Scored> best = BestDistinct(screened, options.num_rescored, options.distinct_m);
  for (Scored& s : best) s.score = scorer->Score(scored_index, s.position, s.heading);
  SortByScore(&best);
  est.sensor_log_likelihood = scorer->Score(scored_index, sensor_position, heading);
  est.timings_ms.emplace_back("scoring", MsSince(start));
  est.counters["scoredHypotheses"] = static_cast<double>(screened.size());
  if (best.empty()) {
    est.message = "no position outside the buildings to score";
    return est;
  }

  // 5. Pattern search on (x, y, yaw) from the best few.
  if (Status s = budget("refinement"); !s.ok()) return s;
  start = Clock::now();
  int evaluations = 0;
  const double max_tilt = DegToRad(options.max_tilt_change_deg);
  const double fy = view->camera.fy;
  // Row shift and slope of a residual pitch / roll (first order; see PoseScorer::Score).
  // The search steps compare neighbouring poses on the near façades (what moves between them);
  // the refined poses are then scored on everything.
  const auto score_on = [&](const FacadeIndex& index, const Scored& s, int stride) {
    return scorer->Score(index, s.position, s.heading, stride, fy * std::tan(s.pitch), -s.roll);
  };
  const auto score_at = [&](const Scored& s, int stride) {
    return score_on(coarse_index, s, stride);
  };
  const auto refine = [&](Scored* s) {
    double step = options.refine_step_m;
    double yaw_step = DegToRad(options.refine_yaw_step_deg);
    double tilt_step = DegToRad(options.refine_tilt_step_deg);
    const double min_yaw_step = DegToRad(options.refine_min_yaw_step_deg);
    const double min_tilt_step = DegToRad(options.refine_min_tilt_step_deg);
    s->score = score_at(*s, options.refine_stride);
    int used = 1;
    while (used < options.refine_max_evaluations &&
           (step >= options.refine_min_step_m || yaw_step >= min_yaw_step ||
            (tilt_step > 0.0 && tilt_step >= min_tilt_step))) {
      Scored best_move = *s;
      // (dx, dy, dyaw, dpitch, droll)
      const double moves[10][5] = {{step, 0, 0, 0, 0},      {-step, 0, 0, 0, 0},
                                   {0, step, 0, 0, 0},      {0, -step, 0, 0, 0},
                                   {0, 0, yaw_step, 0, 0},  {0, 0, -yaw_step, 0, 0},
                                   {0, 0, 0, tilt_step, 0}, {0, 0, 0, -tilt_step, 0},
                                   {0, 0, 0, 0, tilt_step}, {0, 0, 0, 0, -tilt_step}};
      for (const auto& m : moves) {
        if ((m[0] != 0.0 || m[1] != 0.0) && step < options.refine_min_step_m) continue;
        if (m[2] != 0.0 && yaw_step < min_yaw_step) continue;
        if ((m[3] != 0.0 || m[4] != 0.0) && tilt_step < min_tilt_step) continue;
        if (m[0] == 0.0 && m[1] == 0.0 && m[2] == 0.0 && m[3] == 0.0 && m[4] == 0.0) continue;
        Scored c = *s;
        c.position += Eigen::Vector2d(m[0], m[1]);
        c.heading += m[2];
        c.pitch += m[3];
        c.roll += m[4];
        if (std::abs(c.heading - c.base_heading) > max_yaw) continue;
        if (std::abs(c.pitch) > max_tilt || std::abs(c.roll) > max_tilt) continue;
        if ((c.position - sensor_position).norm() > options.hypotheses.search_radius_m) continue;
        if (m[0] != 0.0 || m[1] != 0.0) {
          if (map.index.BuildingContaining(c.position).has_value()) continue;
        }
        c.score = score_at(c, options.refine_stride);
        ++used;
        if (c.score > best_move.score) best_move = c;
      }
      if (best_move.score > s->score) {
        *s = best_move;
      } else {
        step *= 0.5;
        yaw_step *= 0.5;
        tilt_step *= 0.5;
      }
    }
    evaluations += used;
  };
  const int refined = std::min<int>(options.num_refined, static_cast<int>(best.size()));
  for (int k = 0; k < refined; ++k) {
    refine(&best[k]);
    best[k].score = score_on(scored_index, best[k], 1);
  }
  SortByScore(&best);
  est.timings_ms.emplace_back("refinement", MsSince(start));

  // 6. Restarts on a circle around the winner (TranslationOptions::restart_radius_m).
  if (options.restart_directions > 0) {
    if (Status s = budget("restarts"); !s.ok()) return s;
    start = Clock::now();
    const Scored winner = best.front();
    int improved = 0;
    for (int k = 0; k < options.restart_directions; ++k) {
      const double angle = 2.0 * std::numbers::pi * k / options.restart_directions;
      Scored c = winner;
      c.position += options.restart_radius_m * Eigen::Vector2d(std::cos(angle), std::sin(angle));
      if (!in_search_area(c.position)) continue;
      refine(&c);
      c.score = score_on(scored_index, c, 1);
      if (c.score > winner.score) ++improved;
      // Kept beside the old winner, not in its place: if a restart walks more than
      // runner_up_separation_m away, the old winner is the runner-up the margin must see.
      best.push_back(c);
    }
    SortByScore(&best);
    est.counters["restartsImproved"] = static_cast<double>(improved);
    est.timings_ms.emplace_back("restarts", MsSince(start));
  }
  // Pattern-search evaluations of the refinement and the restarts.
  est.counters["refineEvaluations"] = evaluations;

  const Scored& winner = best.front();
  est.position = winner.position;
  est.yaw_correction_rad = winner.heading - heading;
  est.pitch_correction_rad = winner.pitch;
  est.roll_correction_rad = winner.roll;
  // The photo's rotation relative to the upright view it was warped into is exact
  // (upright_from_photo); the refinement says the upright view itself was pitched by `pitch`
  // and rolled by `roll` and had heading heading + yaw: world_from_photo =
  // [Rz(-heading') B Rx(pitch) Rz(roll)] * world_from_upright^T * world_from_cam.
  {
    Eigen::Matrix3d b;
    b << 1, 0, 0, 0, 0, 1, 0, -1, 0;
    const Eigen::Matrix3d true_world_from_upright =
        RotationZ(-winner.heading) * b * RotationX(winner.pitch) * RotationZ(winner.roll);
    est.world_from_cam =
        true_world_from_upright * view->world_from_upright.transpose() * world_from_cam;
  }
  est.log_likelihood = winner.score;
  // The error ellipse: eq. 10 on all scored columns on a 3x3 stencil round the winner, at its
  // heading and tilt.
  bool stencil_complete = true;  // no sample inside a building (the ridge correction needs all)
  {
    if (Status s = budget("uncertainty"); !s.ok()) return s;
    start = Clock::now();
    LikelihoodStencil f;
    const double h = options.uncertainty_step_m;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        Scored c = winner;
        c.position += h * Eigen::Vector2d(i - 1, j - 1);
        // From inside a building the rays hit the inside of its walls: no likelihood of a
        // camera there. Missing samples are mirrored (CurvatureFromStencil).
        f[i][j] = (i == 1 && j == 1) ? winner.score
                  : map.index.BuildingContaining(c.position).has_value()
                      ? std::numeric_limits<double>::quiet_NaN()
                      : score_on(scored_index, c, 1);
      }
    }
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) stencil_complete = stencil_complete && std::isfinite(f[i][j]);
    }
    est.curvature = CurvatureFromStencil(f, h);
    est.position_covariance =
        PositionCovariance(est.curvature, options.sensor_accuracy_m, options.uncertainty);
    est.counters["curvatureEE"] = est.curvature(0, 0);
    est.counters["curvatureEN"] = est.curvature(0, 1);
    est.counters["curvatureNN"] = est.curvature(1, 1);
    est.timings_ms.emplace_back("uncertainty", MsSince(start));
  }
  // The runner-up: the best hypothesis well away from the winner, over refined and screened
  // (screened scores are coarse estimates of the same sum, comparable by construction).
  double runner_up = -std::numeric_limits<double>::infinity();
  const double sep2 = options.runner_up_separation_m * options.runner_up_separation_m;
  for (const Scored& s : best) {
    if ((s.position - winner.position).squaredNorm() > sep2 ||
        s.base_heading != winner.base_heading)
      runner_up = std::max(runner_up, s.score);
  }
  est.runner_up_log_likelihood = std::isfinite(runner_up) ? runner_up : est.sensor_log_likelihood;
  est.margin_per_column = (est.log_likelihood - est.runner_up_log_likelihood) / camera.width;
  est.deficit_per_column = (scorer->UpperBound() - est.log_likelihood) / camera.width;
  // Edge agreement: the photo's strongest vertical edges (the candidate columns) against the
  // winner's model edges (columns where the nearest façade changes). Evidence eq. 10 does not
  // use once the hypotheses are made, and independent of how the classifier's boundaries sit.
  {
    const Eigen::Vector2d forward(std::sin(winner.heading), std::cos(winner.heading));
    const Eigen::Vector2d right(std::cos(winner.heading), -std::sin(winner.heading));
    std::vector<double> slopes(camera.width);
    for (int u = 0; u < camera.width; ++u) slopes[u] = (u - view->camera.cx) / view->camera.fx;
    std::vector<ColumnCast> casts;
    scored_index.CastColumns(winner.position, forward, right, slopes, camera_height_m,
                             options.scorer.max_distance_m, &casts);
    std::vector<int> edges;
    for (int u = 1; u < camera.width; ++u) {
      const uint32_t a = casts[u - 1].nearest ? casts[u - 1].nearest->facade : kNoFacade;
      const uint32_t b = casts[u].nearest ? casts[u].nearest->facade : kNoFacade;
      if (a != b) edges.push_back(u);
    }
    const double tol = options.edge_agreement_tolerance * camera.width;
    int agreeing = 0;
    for (int c : evidence->columns) {
      const auto it = std::lower_bound(edges.begin(), edges.end(), c);
      const bool near = (it != edges.end() && *it - c <= tol) ||
                        (it != edges.begin() && c - *std::prev(it) <= tol);
      agreeing += near ? 1 : 0;
    }
    est.edge_agreement =
        evidence->columns.empty() ? 0.0 : static_cast<double>(agreeing) / evidence->columns.size();
  }
  est.counters["edgeAgreement"] = est.edge_agreement;
  // The confidence's inputs (translation_confidence.h), also reported as counters so that
  // evaluations can refit it (citypose-fit-confidence reads them from eval.csv).
  TranslationConfidenceFeatures features;
  features.margin_per_column = est.margin_per_column;
  features.deficit_per_column = est.deficit_per_column;
  features.edge_agreement = est.edge_agreement;
  features.offset_from_sensor_m = (est.position - sensor_position).norm();
  features.sensor_accuracy_m = options.sensor_accuracy_m;
  // What the refinement turned, from the heading hypothesis it started at.
  features.yaw_correction_deg = RadToDeg(winner.heading - winner.base_heading);
  features.gain_over_sensor_per_column =
      (est.log_likelihood - est.sensor_log_likelihood) / camera.width;
  est.counters["offsetFromSensorM"] = features.offset_from_sensor_m;
  est.counters["yawCorrectionDeg"] = features.yaw_correction_deg;
  est.counters["sensorAccuracyM"] = features.sensor_accuracy_m;
  est.counters["gainOverSensorPerColumn"] = features.gain_over_sensor_per_column;
  est.confidence = options.confidence.Confidence(features);
  est.localized = options.confidence.Localizes(features);
  // A missing stencil sample leaves its direction without information, which would read as a
  // ridge; and the corrected position must be a place a camera can be. Neither happened on the
  // 750 fitting and validation renders; both are guards.
  if (!est.localized && stencil_complete) {
    const RidgeCorrection ridge =
        CorrectAcrossRidge(sensor_position, est.position, est.curvature, est.confidence,
                           options.sensor_accuracy_m, options.uncertainty, options.ridge);
    if (ridge.applies && !map.index.BuildingContaining(ridge.position).has_value()) {
      est.ridge = ridge;
    }
  }
  est.counters["ridgeCorrection"] = est.ridge.applies ? 1.0 : 0.0;
  char buffer[320];
  char most_likely_text[160];
  std::snprintf(most_likely_text, sizeof(most_likely_text),
                "%.1f m from the sensor, yaw %+.2f deg, tilt %+.2f/%+.2f deg, confidence %.2f",
                features.offset_from_sensor_m, RadToDeg(est.yaw_correction_rad),
                RadToDeg(est.pitch_correction_rad), RadToDeg(est.roll_correction_rad),
                est.confidence);
  if (est.localized) {
    std::snprintf(buffer, sizeof(buffer), "translation found: %s", most_likely_text);
  } else if (est.ridge.applies) {
    std::snprintf(buffer, sizeof(buffer),
                  "translation unsure of the place (most likely %s), sensor position corrected "
                  "%.1f m across the one façade it pins",
                  most_likely_text, (est.ridge.position - sensor_position).norm());
  } else {
    std::snprintf(buffer, sizeof(buffer), "translation unsure, sensor position kept: %s",
                  most_likely_text);
  }
  est.message = buffer;
  return est;
}

}  // namespace citypose
