#include "core/estimate/orientation.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>

#include "core/estimate/rotation_from_directions.h"
#include "core/geo/rotation.h"

namespace citypose {
namespace {

using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// One line constraint for the joint refinement: the world direction `direction` must lie in the
// plane with camera-frame normal `normal`.
struct LineConstraint {
  Eigen::Vector3d normal;
  Eigen::Vector3d direction;
  double weight;
};

// Gauss-Newton on SO(3): minimises sum w rho(n . R^T D) with R = world_from_cam perturbed on the
// camera side, R exp([x]); the residual's Jacobian is d(n . (R^T D - x × R^T D))/dx =
// -(R^T D) × n. Robust losses by iteratively reweighted least squares with scale `scale`
// (sine of an angle): Cauchy rho'(r)/r = 1 / (1 + (r/c)^2), Huber min(1, c / |r|).
Eigen::Matrix3d RefineRotation(const std::vector<LineConstraint>& constraints,
                               const Eigen::Matrix3d& world_from_cam, int iterations,
                               OrientationOptions::JointLoss loss, double scale) {
  Eigen::Matrix3d r = world_from_cam;
  for (int iteration = 0; iteration < iterations; ++iteration) {
    Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (const LineConstraint& c : constraints) {
      const Eigen::Vector3d d = r.transpose() * c.direction;
      const Eigen::Vector3d jacobian = -d.cross(c.normal);
      const double residual = c.normal.dot(d);
      double w = c.weight;
      if (loss == OrientationOptions::JointLoss::kCauchy) {
        const double u = residual / scale;
        w /= 1.0 + u * u;
      } else if (loss == OrientationOptions::JointLoss::kHuber && std::abs(residual) > scale) {
        w *= scale / std::abs(residual);
      }
      h += w * jacobian * jacobian.transpose();
      g += w * jacobian * residual;
    }
    Eigen::LDLT<Eigen::Matrix3d> ldlt(h);
    if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-9)) break;  // direction unobservable
    const Eigen::Vector3d x = -ldlt.solve(g);
    if (!x.allFinite()) break;
    const double angle = x.norm();
    if (angle > 0.0) r = r * Eigen::AngleAxisd(angle, x / angle).toRotationMatrix();
    if (angle < 1e-10) break;
  }
  return r;
}

// DirectionInPlanes (eq. 2's least squares) on a group's constraints, signed to agree with
// `near`.
Eigen::Vector3d DirectionFromPlanes(const std::vector<LineConstraint>& group,
                                    const Eigen::Vector3d& near, double* conditioning) {
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  double total = 0.0;
  for (const LineConstraint& c : group) {
    scatter += c.weight * c.normal * c.normal.transpose();
    total += c.weight;
  }
  Eigen::Vector3d d = DirectionInPlanes(scatter, total, conditioning);
  if (d.dot(near) < 0.0) d = -d;
  return d;
}

// The constraints' world directions, parallel ones (within 1 degree) as one: the index of each
// constraint's direction in *directions.
std::vector<int> GroupByDirection(const std::vector<LineConstraint>& constraints,
                                  std::vector<Eigen::Vector3d>* directions) {
  const double cos_parallel = std::cos(DegToRad(1.0));
  directions->clear();
  std::vector<int> group(constraints.size());
  for (size_t i = 0; i < constraints.size(); ++i) {
    size_t g = 0;
    while (g < directions->size() &&
           !(std::abs((*directions)[g].dot(constraints[i].direction)) > cos_parallel)) {
      ++g;
    }
    if (g == directions->size()) directions->push_back(constraints[i].direction.normalized());
    group[i] = static_cast<int>(g);
  }
  return group;
}

// Each direction on its own, then the frame (Wahba). Groups are the constraints' world
// directions (parallel ones together); a group whose fitted direction is farther than
// `max_deg` from where the current rotation puts it is left out.
std::optional<Eigen::Matrix3d> RefineByVanishingDirections(
    const std::vector<LineConstraint>& constraints, const Eigen::Matrix3d& world_from_cam,
    int min_group_lines, double max_deg, double group_prior_lines, double min_conditioning) {
  std::vector<Eigen::Vector3d> group_direction;
  const std::vector<int> group_of = GroupByDirection(constraints, &group_direction);
  std::vector<std::vector<LineConstraint>> groups(group_direction.size());
  for (size_t i = 0; i < constraints.size(); ++i) groups[group_of[i]].push_back(constraints[i]);
  std::vector<DirectionPair> pairs;
  const double cos_max = std::cos(DegToRad(max_deg));
  for (size_t g = 0; g < groups.size(); ++g) {
    const bool vertical = std::abs(group_direction[g].z()) > 0.5;
    if (static_cast<int>(groups[g].size()) < (vertical ? 2 : min_group_lines)) continue;
    const Eigen::Vector3d predicted = world_from_cam.transpose() * group_direction[g];
    double conditioning = 0.0;
    const Eigen::Vector3d d = DirectionFromPlanes(groups[g], predicted, &conditioning);
    if (!(d.dot(predicted) > cos_max)) continue;
    const double count = static_cast<double>(groups[g].size());
    const double weight = count / (count + group_prior_lines) *
                          std::min(1.0, conditioning / std::max(min_conditioning, 1e-12));
    if (!(weight > 0.0)) continue;
    pairs.push_back({group_direction[g], d, weight});
  }
  if (pairs.size() < 2) return std::nullopt;
  return RotationFromDirections(pairs);
}

// Per-segment data the re-selection needs, computed once.
struct SegmentGeometry {
  Eigen::Vector3d normal;  // eq. 1 plane normal, camera frame (zero: degenerate)
  Eigen::Vector3d ray_a;   // K^-1 p, camera frame, for the horizon and facing tests
  Eigen::Vector3d ray_mid;
  Eigen::Vector3d ray_b;
  Eigen::Vector2d mid;
  Eigen::Vector2d direction;  // b - a, pixels
  double length;
};

std::vector<SegmentGeometry> Geometry(const std::vector<LineSegment>& segments,
                                      const PinholeCamera& camera) {
  std::vector<SegmentGeometry> geometry;
  geometry.reserve(segments.size());
  for (const LineSegment& s : segments) {
    const Eigen::Vector2d mid = 0.5 * (s.a + s.b);
    geometry.push_back({InterpretationPlaneNormal(s, camera), camera.BackProject(s.a).normalized(),
                        camera.BackProject(mid).normalized(), camera.BackProject(s.b).normalized(),
                        mid, s.b - s.a, s.Length()});
  }
  return geometry;
}

// The inliers of rotation r among all segments (vertical: consistent with the vertical vanishing
// point and passing the vertical stage's filters; horizontal: the yaw stage's candidates, each
// explained by the facing façade of `facade_normals` it fits best) as line constraints, and
// their MSAC score (weights length^power).
double SelectInliers(const std::vector<SegmentGeometry>& geometry, const PinholeCamera& camera,
                     const Eigen::Matrix3d& r, const YawEstimate& yaw,
                     const std::vector<std::vector<Eigen::Vector2d>>& facade_normals,
                     const OrientationOptions& options, std::vector<LineConstraint>* constraints) {
  constraints->clear();
  double score = 0.0;
  const double power = options.yaw.score_weight_power;
  const Eigen::Vector3d up_in_cam = r.transpose() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d vp = camera.K() * up_in_cam;
  const double sin_v = std::sin(DegToRad(options.vertical.sigma_deg));
  const double cos_candidate = std::cos(DegToRad(options.vertical.candidate_angle_deg));
  const double sin_horizon = std::sin(DegToRad(options.vertical.horizon_margin_deg));
  for (const SegmentGeometry& g : geometry) {
    if (!(g.length >= options.vertical.min_length_px) || g.normal.isZero()) continue;
    const double residual = std::abs(g.normal.dot(up_in_cam));
    if (!(residual < sin_v)) continue;
    const Eigen::Vector2d to_vp(vp.x() - vp.z() * g.mid.x(), vp.y() - vp.z() * g.mid.y());
    if (!(std::abs(to_vp.dot(g.direction)) >= cos_candidate * to_vp.norm() * g.length)) continue;
    if (options.vertical.drop_below_horizon && (r * g.ray_a).z() < -sin_horizon &&
        (r * g.ray_b).z() < -sin_horizon) {
      continue;
    }
    const double u = residual / sin_v;
    score += std::pow(g.length, power) * (1.0 - u * u);
    constraints->push_back(
        {g.normal, Eigen::Vector3d::UnitZ(), std::pow(g.length, options.joint_line_weight_power)});
  }
  const double sin_h = std::sin(DegToRad(options.yaw.sigma_deg));
  for (size_t k = 0; k < yaw.lines.size() && k < facade_normals.size(); ++k) {
    const int i = yaw.lines[k].index;
    if (i < 0 || i >= static_cast<int>(geometry.size())) continue;
    const SegmentGeometry& g = geometry[i];
    if (g.normal.isZero()) continue;
    const Eigen::Vector2d ray = (r * g.ray_mid).head<2>();
    double best = sin_h;
    Eigen::Vector3d best_direction = Eigen::Vector3d::Zero();
    for (const Eigen::Vector2d& n : facade_normals[k]) {
      if (!(ray.dot(n) < 0.0)) continue;  // the camera must look against the façade
      const Eigen::Vector3d direction(n.y(), -n.x(), 0.0);
      const double residual = std::abs(g.normal.dot(r.transpose() * direction));
      if (residual < best) {
        best = residual;
        best_direction = direction;
      }
    }
    if (best_direction.isZero()) continue;
    const double u = best / sin_h;
    score += std::pow(g.length, power) * (1.0 - u * u);
    constraints->push_back(
        {g.normal, best_direction, std::pow(g.length, options.joint_line_weight_power)});
  }
  return score;
}

}  // namespace

bool OrientationOptions::IsValid(std::string* error) const {
  if (!vertical.IsValid(error) || !yaw.IsValid(error)) return false;
  if (joint_iterations < 0 || joint_iterations > 100) {
    if (error != nullptr) *error = "joint_iterations must be in [0, 100]";
    return false;
  }
  if (joint_method != JointMethod::kLineLeastSquares &&
      joint_method != JointMethod::kVanishingDirections) {
    if (error != nullptr) *error = "joint_method is unknown";
    return false;
  }
  if (!(joint_line_weight_power >= 0.0 && joint_line_weight_power <= 4.0)) {
    if (error != nullptr) *error = "joint_line_weight_power must be in [0, 4]";
    return false;
  }
  if (joint_loss != JointLoss::kSquared && joint_loss != JointLoss::kCauchy &&
      joint_loss != JointLoss::kHuber) {
    if (error != nullptr) *error = "joint_loss is unknown";
    return false;
  }
  if (!(joint_loss_scale_deg > 0.0 && joint_loss_scale_deg <= 10.0)) {
    if (error != nullptr) *error = "joint_loss_scale_deg must be in (0, 10]";
    return false;
  }
  if (joint_gauss_newton_iterations < 1 || joint_gauss_newton_iterations > 100) {
    if (error != nullptr) *error = "joint_gauss_newton_iterations must be in [1, 100]";
    return false;
  }
  if (joint_peaks < 1) {
    if (error != nullptr) *error = "joint_peaks must be >= 1";
    return false;
  }
  if (joint_min_group_lines < 2) {
    if (error != nullptr) *error = "joint_min_group_lines must be >= 2";
    return false;
  }
  if (!(max_joint_change_deg >= 0.0 && max_joint_change_deg <= 90.0)) {
    if (error != nullptr) *error = "max_joint_change_deg must be in [0, 90]";
    return false;
  }
  if (!manhattan.IsValid(error)) return false;
  if (!(max_manhattan_vertical_change_deg >= 0.0 && max_manhattan_vertical_change_deg <= 90.0)) {
    if (error != nullptr) *error = "max_manhattan_vertical_change_deg must be in [0, 90]";
    return false;
  }
  return true;
}

bool RefineOrientationJointly(const std::vector<LineSegment>& segments, const PinholeCamera& camera,
                              const VerticalEstimate& vertical, const YawEstimate& yaw,
                              const OrientationOptions& options, Eigen::Matrix3d* world_from_cam,
                              double* change_deg) {
  const bool by_directions =
      options.joint_method == OrientationOptions::JointMethod::kVanishingDirections;
  const double loss_scale = std::sin(DegToRad(options.joint_loss_scale_deg));
  auto fit = [&](const std::vector<LineConstraint>& constraints,
                 const Eigen::Matrix3d& r) -> std::optional<Eigen::Matrix3d> {
    if (by_directions) {
      return RefineByVanishingDirections(
          constraints, r, options.joint_min_group_lines, 2.0 * options.max_joint_change_deg,
          options.joint_group_prior_lines, options.joint_full_weight_conditioning);
    }
    if (!options.joint_normalise_groups) {
      return RefineRotation(constraints, r, options.joint_gauss_newton_iterations,
                            options.joint_loss, loss_scale);
    }
    // Each world direction's constraints sum to one weight: a direction counts alike however
    // many lines it has.
    std::vector<LineConstraint> normalised = constraints;
    std::vector<Eigen::Vector3d> directions;
    const std::vector<int> group = GroupByDirection(constraints, &directions);
    std::vector<double> totals(directions.size(), 0.0);
    for (size_t i = 0; i < constraints.size(); ++i) totals[group[i]] += constraints[i].weight;
    for (size_t i = 0; i < normalised.size(); ++i) normalised[i].weight /= totals[group[i]];
    return RefineRotation(normalised, r, options.joint_gauss_newton_iterations, options.joint_loss,
                          loss_scale);
  };
  if (options.joint_reselect && !yaw.peaks.empty()) {
    const std::vector<SegmentGeometry> geometry = Geometry(segments, camera);
    std::vector<LineConstraint> constraints;
    double best_score = -1.0;
    Eigen::Matrix3d best = *world_from_cam;
    const int peaks = std::min<int>(options.joint_peaks, static_cast<int>(yaw.peaks.size()));
    for (int p = 0; p < peaks; ++p) {
      const YawPeak& peak = yaw.peaks[p];
      const Eigen::Matrix3d start = RotationZ(peak.correction_rad) * yaw.world_from_cam_v;
      Eigen::Matrix3d r = start;
      double score =
          SelectInliers(geometry, camera, r, yaw, peak.facade_normals, options, &constraints);
      for (int iteration = 0; iteration < options.joint_iterations; ++iteration) {
        const std::optional<Eigen::Matrix3d> frame = fit(constraints, r);
        if (!frame.has_value()) break;
        if (!(RotationAngleBetweenDeg(*frame, start) <= options.max_joint_change_deg)) break;
        const double moved = RotationAngleBetweenDeg(*frame, r);
        r = *frame;
        score = SelectInliers(geometry, camera, r, yaw, peak.facade_normals, options, &constraints);
        if (moved < 1e-4) break;
      }
      if (score > best_score) {
        best_score = score;
        best = r;
      }
    }
    const double change = RotationAngleBetweenDeg(best, *world_from_cam);
    if (change_deg != nullptr) *change_deg = change;
    *world_from_cam = best;
    return true;
  }
  // Without re-selection: the two stages' inliers. Least squares over all lines: length^2
  // weights, the plane normal's noise is about sigma_px / length. By directions:
  // length^power inside each direction's fit.
  auto weight = [&](const LineSegment& s) {
    return by_directions ? std::pow(s.Length(), options.joint_line_weight_power)
                         : s.Length() * s.Length();
  };
  std::vector<LineConstraint> constraints;
  for (int i : vertical.inlier_indices) {
    if (i < 0 || i >= static_cast<int>(segments.size())) return false;
    const LineSegment& s = segments[i];
    constraints.push_back(
        {InterpretationPlaneNormal(s, camera), Eigen::Vector3d::UnitZ(), weight(s)});
  }
  for (size_t k = 0; k < yaw.inlier_indices.size() && k < yaw.inlier_facade_normals.size(); ++k) {
    const int i = yaw.inlier_indices[k];
    if (i < 0 || i >= static_cast<int>(segments.size())) return false;
    const LineSegment& s = segments[i];
    const Eigen::Vector2d& n = yaw.inlier_facade_normals[k];
    constraints.push_back(
        {InterpretationPlaneNormal(s, camera), Eigen::Vector3d(n.y(), -n.x(), 0.0), weight(s)});
  }
  const std::optional<Eigen::Matrix3d> fitted = fit(constraints, *world_from_cam);
  if (!fitted.has_value()) {
    if (change_deg != nullptr) *change_deg = 0.0;
    return false;
  }
  const Eigen::Matrix3d refined = *fitted;
  const double change = RotationAngleBetweenDeg(refined, *world_from_cam);
  if (change_deg != nullptr) *change_deg = change;
  if (!(change <= options.max_joint_change_deg)) return false;
  *world_from_cam = refined;
  return true;
}

bool RefineVerticalByManhattanFrame(const std::vector<LineSegment>& segments,
                                    const PinholeCamera& camera, const VerticalEstimate& vertical,
                                    const OrientationOptions& options, Eigen::Vector3d* up_in_cam,
                                    int* horizontal_lines) {
  if (!vertical.found) return false;
  // The frame comes from the lines themselves, so the yaw it implies is within the heading
  // window of the frame's estimate: no multi-start, no prior.
  YawOptions yaw_options = options.yaw;
  yaw_options.max_correction_deg = options.manhattan.refine_window_deg;
  yaw_options.start_range_deg = 0.0;
  yaw_options.heading_prior_sigma_deg = 0.0;
  const std::vector<HorizontalLine> lines =
      HorizontalLines(segments, camera, vertical.world_from_cam, yaw_options);
  const std::optional<ManhattanHeading> heading =
      EstimateManhattanHeading(lines, options.manhattan);
  if (!heading.has_value()) return false;
  const std::vector<std::vector<Eigen::Vector2d>> normals(lines.size(),
                                                          ManhattanFacadeNormals(heading->psi_rad));
  StatusOr<YawEstimate> frame = SolveYaw(lines, normals, vertical.world_from_cam, yaw_options);
  if (!frame.ok() || !frame->found) return false;
  Eigen::Matrix3d refined = frame->world_from_cam;
  if (!RefineOrientationJointly(segments, camera, vertical, *frame, options, &refined, nullptr)) {
    return false;
  }
  const Eigen::Vector3d up = (refined.transpose() * Eigen::Vector3d::UnitZ()).normalized();
  const double change = AngleBetweenDirectionsDeg(up, vertical.up_in_cam);
  if (!(change <= options.max_manhattan_vertical_change_deg)) return false;
  *up_in_cam = up;
  if (horizontal_lines != nullptr) *horizontal_lines = frame->inliers;
  return true;
}

StatusOr<OrientationEstimate> EstimateOrientation(const std::vector<LineSegment>& segments,
                                                  const PinholeCamera& camera,
                                                  const Eigen::Matrix3d& sensor_world_from_cam,
                                                  const FacadeRayCast& cast,
                                                  const OrientationOptions& options) {
  std::vector<FacadeRayCast> casts;
  if (cast) casts.push_back(cast);
  return EstimateOrientation(segments, camera, sensor_world_from_cam, casts, options);
}

StatusOr<OrientationEstimate> EstimateOrientation(const std::vector<LineSegment>& segments,
                                                  const PinholeCamera& camera,
                                                  const Eigen::Matrix3d& sensor_world_from_cam,
                                                  const std::vector<FacadeRayCast>& casts,
                                                  const OrientationOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError(error);
  OrientationEstimate result;
  result.world_from_cam = sensor_world_from_cam;
  result.line_segments = static_cast<int>(segments.size());

  Clock::time_point start = Clock::now();
  StatusOr<VerticalEstimate> vertical =
      EstimateVerticalVanishingPoint(segments, camera, sensor_world_from_cam, options.vertical);
  if (!vertical.ok()) return vertical.status();
  result.timings_ms.emplace_back("vertical", MsSince(start));
  result.vertical = std::move(vertical).value();
  result.vertical_corrected = result.vertical.found;
  const Eigen::Matrix3d world_from_cam_v = result.vertical.world_from_cam;
  result.world_from_cam = world_from_cam_v;

  std::string yaw_message;
  if (!casts.empty()) {
    start = Clock::now();
    StatusOr<YawEstimate> yaw =
        EstimateYawFromFacades(segments, camera, world_from_cam_v, casts, options.yaw);
    if (!yaw.ok()) return yaw.status();
    result.timings_ms.emplace_back("yaw", MsSince(start));
    result.yaw = std::move(yaw).value();
    result.yaw_corrected = result.yaw.found;
    if (result.yaw.found) {
      result.world_from_cam = result.yaw.world_from_cam;
    } else {
      yaw_message = "heading kept from the sensor: " + result.yaw.reason;
    }
  } else {
    yaw_message = "heading kept from the sensor: no map façades to align with";
  }

  if (options.joint_refinement && result.vertical_corrected && result.yaw_corrected) {
    start = Clock::now();
    Eigen::Matrix3d refined = result.world_from_cam;
    if (RefineOrientationJointly(segments, camera, result.vertical, result.yaw, options, &refined,
                                 &result.joint_change_deg)) {
      result.world_from_cam = refined;
      result.jointly_refined = true;
    }
    result.timings_ms.emplace_back("joint", MsSince(start));
  }

  if (options.manhattan_without_facades && result.vertical_corrected && !result.yaw_corrected) {
    start = Clock::now();
    Eigen::Vector3d up = result.vertical.up_in_cam;
    if (RefineVerticalByManhattanFrame(segments, camera, result.vertical, options, &up,
                                       &result.manhattan_lines)) {
      // The heading stays where the vertical stage left it (the sensor's).
      result.world_from_cam = AlignVertical(world_from_cam_v, up);
      result.manhattan_refined = true;
    }
    result.timings_ms.emplace_back("manhattan", MsSince(start));
  }

  const std::string vertical_lines =
      std::to_string(result.vertical.inliers) + " vertical" +
      (result.manhattan_refined
           ? " and " + std::to_string(result.manhattan_lines) + " Manhattan-frame horizontal"
           : std::string());
  if (result.vertical_corrected && result.yaw_corrected) {
    result.message = "rotation corrected from " + std::to_string(result.vertical.inliers) +
                     " vertical and " + std::to_string(result.yaw.inliers) +
                     " façade line segments";
  } else if (result.vertical_corrected) {
    result.message =
        "pitch and roll corrected from " + vertical_lines + " line segments; " + yaw_message;
  } else if (result.yaw_corrected) {
    result.message = "pitch and roll kept from the sensor (" + result.vertical.reason +
                     "); heading corrected from " + std::to_string(result.yaw.inliers) +
                     " façade line segments";
  } else {
    result.message = "sensor rotation kept: " + result.vertical.reason + "; " + yaw_message;
  }
  return result;
}

StatusOr<OrientationEstimate> EstimateOrientationFromImage(
    const cv::Mat& image, const PinholeCamera& camera, const Eigen::Matrix3d& sensor_world_from_cam,
    const FacadeRayCast& cast, const LineSegmentOptions& line_options,
    const OrientationOptions& options) {
  const Clock::time_point start = Clock::now();
  StatusOr<std::vector<LineSegment>> segments = DetectLineSegments(image, line_options);
  if (!segments.ok()) return segments.status();
  const double lines_ms = MsSince(start);
  StatusOr<OrientationEstimate> result =
      EstimateOrientation(*segments, camera, sensor_world_from_cam, cast, options);
  if (!result.ok()) return result.status();
  result->timings_ms.insert(result->timings_ms.begin(), {"lines", lines_ms});
  return result;
}

}  // namespace citypose
