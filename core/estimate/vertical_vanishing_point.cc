#include "core/estimate/vertical_vanishing_point.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numeric>

#include "core/geo/rotation.h"

namespace citypose {
namespace {

struct Candidate {
  int index;  // into the input segments
  Eigen::Vector3d normal;
  double weight;  // segment length: longer segments have better-determined planes
};

// Elevation of the viewing ray through `pixel`, degrees (positive above the horizon).
double RayElevationDeg(const Eigen::Vector2d& pixel, const PinholeCamera& camera,
                       const Eigen::Matrix3d& world_from_cam) {
  const Eigen::Vector3d ray = (world_from_cam * camera.BackProject(pixel)).normalized();
  return RadToDeg(std::asin(std::clamp(ray.z(), -1.0, 1.0)));
}

// Unsigned angle in [0, 90] degrees between the segment and the image line from its midpoint to
// the homogeneous vanishing point v (v.z() == 0: a point at infinity).
double AngleToVanishingPointDeg(const LineSegment& s, const Eigen::Vector3d& v) {
  const Eigen::Vector2d mid = 0.5 * (s.a + s.b);
  const Eigen::Vector2d to_v(v.x() - v.z() * mid.x(), v.y() - v.z() * mid.y());
  const Eigen::Vector2d dir = s.b - s.a;
  const double denominator = to_v.norm() * dir.norm();
  if (!(denominator > 0.0)) return 90.0;
  const double c = std::abs(to_v.dot(dir)) / denominator;
  return RadToDeg(std::acos(std::clamp(c, 0.0, 1.0)));
}

// DirectionInPlanes on the inliers, weights length^weight_power.
Eigen::Vector3d RefineDirection(const std::vector<Candidate>& candidates,
                                const std::vector<int>& inliers, double weight_power) {
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (int k : inliers) {
    const double w = std::pow(candidates[k].weight, weight_power);
    scatter += w * candidates[k].normal * candidates[k].normal.transpose();
  }
  return DirectionInPlanes(scatter);
}

}  // namespace

bool VerticalOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (!(min_length_px >= 0.0 && std::isfinite(min_length_px))) {
    return fail("vertical min_length_px must be finite and >= 0");
  }
  if (!(horizon_margin_deg >= 0.0 && horizon_margin_deg <= 90.0)) {
    return fail("vertical horizon_margin_deg must be in [0, 90]");
  }
  if (!(candidate_angle_deg > 0.0 && candidate_angle_deg <= 45.0)) {
    return fail("vertical candidate_angle_deg must be in (0, 45]");
  }
  if (!(sigma_deg > 0.0 && sigma_deg <= 10.0)) return fail("vertical sigma_deg must be in (0, 10]");
  if (max_candidates < 2) return fail("vertical max_candidates must be >= 2");
  if (min_inliers < 2) return fail("vertical min_inliers must be >= 2");
  if (!(max_correction_deg > 0.0 && max_correction_deg <= 90.0)) {
    return fail("vertical max_correction_deg must be in (0, 90]");
  }
  if (refine_iterations < 0 || refine_iterations > 100) {
    return fail("vertical refine_iterations must be in [0, 100]");
  }
  if (!(refine_weight_power >= 0.0 && refine_weight_power <= 4.0)) {
    return fail("vertical refine_weight_power must be in [0, 4]");
  }
  return true;
}

Eigen::Vector3d DirectionInPlanes(const Eigen::Matrix3d& scatter, double total_weight,
                                  double* conditioning) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(scatter);
  if (conditioning != nullptr) {
    *conditioning = total_weight > 0.0 ? solver.eigenvalues()(1) / total_weight : 0.0;
  }
  return solver.eigenvectors().col(0);
}

Eigen::Vector3d InterpretationPlaneNormal(const LineSegment& segment, const PinholeCamera& camera) {
  const Eigen::Vector3d n = camera.BackProject(segment.a).cross(camera.BackProject(segment.b));
  const double norm = n.norm();
  if (!(norm > 1e-12)) return Eigen::Vector3d::Zero();
  return n / norm;
}

Eigen::Matrix3d AlignVertical(const Eigen::Matrix3d& world_from_cam,
                              const Eigen::Vector3d& up_in_cam) {
  const Eigen::Vector3d up_now = (world_from_cam * up_in_cam).normalized();
  const Eigen::Matrix3d correction =
      Eigen::Quaterniond::FromTwoVectors(up_now, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return correction * world_from_cam;
}

StatusOr<VerticalEstimate> EstimateVerticalVanishingPoint(
    const std::vector<LineSegment>& segments, const PinholeCamera& camera,
    const Eigen::Matrix3d& sensor_world_from_cam, const VerticalOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError(error);
  if (!camera.IsValid(&error)) return InvalidArgumentError("camera: " + error);
  if (!sensor_world_from_cam.allFinite()) {
    return InvalidArgumentError("sensor rotation is not finite");
  }

  VerticalEstimate estimate;
  estimate.world_from_cam = sensor_world_from_cam;
  const Eigen::Vector3d sensor_up = sensor_world_from_cam.transpose() * Eigen::Vector3d::UnitZ();
  // The sensor's vertical vanishing point (homogeneous; at infinity when the camera is level).
  const Eigen::Vector3d sensor_vp = camera.K() * sensor_up;

  // The paper's three filters.
  std::vector<Candidate> candidates;
  for (int i = 0; i < static_cast<int>(segments.size()); ++i) {
    const LineSegment& s = segments[i];
    const double length = s.Length();
    if (!(length >= options.min_length_px)) continue;
    if (options.drop_below_horizon &&
        RayElevationDeg(s.a, camera, sensor_world_from_cam) < -options.horizon_margin_deg &&
        RayElevationDeg(s.b, camera, sensor_world_from_cam) < -options.horizon_margin_deg) {
      continue;
    }
    if (AngleToVanishingPointDeg(s, sensor_vp) > options.candidate_angle_deg) continue;
    const Eigen::Vector3d n = InterpretationPlaneNormal(s, camera);
    if (n.isZero()) continue;
    candidates.push_back({i, n, length});
  }
  // The pair search runs on the longest max_candidates; the inliers are then selected from all.
  std::vector<Candidate> all_candidates = candidates;
  if (static_cast<int>(candidates.size()) > options.max_candidates) {
    std::partial_sort(candidates.begin(), candidates.begin() + options.max_candidates,
                      candidates.end(),
                      [](const Candidate& x, const Candidate& y) { return x.weight > y.weight; });
    candidates.resize(options.max_candidates);
  }
  if (!options.refine_on_all_candidates) all_candidates = candidates;
  estimate.candidates = static_cast<int>(candidates.size());
  if (estimate.candidates < options.min_inliers) {
    estimate.reason = "too few vertical line segments (" + std::to_string(estimate.candidates) +
                      " candidates, need " + std::to_string(options.min_inliers) + ")";
    return estimate;
  }

  const double sin_sigma = std::sin(DegToRad(options.sigma_deg));
  const double cos_max_correction = std::cos(DegToRad(options.max_correction_deg));
  const int n = estimate.candidates;

  // Exhaustive pair search, MSAC-scored (truncated quadratic, length-weighted): counting alone
  // cannot tell a hypothesis that fits 20 lines at 0.9 sigma from one that fits them at 0.1.
  double best_score = 0.0;
  Eigen::Vector3d best_d = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      Eigen::Vector3d d = candidates[i].normal.cross(candidates[j].normal);
      const double norm = d.norm();
      if (!(norm > 1e-3)) continue;  // nearly the same plane: the intersection is unstable
      d /= norm;
      if (d.dot(sensor_up) < 0.0) d = -d;
      if (d.dot(sensor_up) < cos_max_correction) continue;
      double score = 0.0;
      for (int k = 0; k < n; ++k) {
        const double r = candidates[k].normal.dot(d) / sin_sigma;
        if (std::abs(r) < 1.0) score += candidates[k].weight * (1.0 - r * r);
      }
      if (score > best_score) {
        best_score = score;
        best_d = d;
      }
    }
  }
  if (best_d.isZero()) {
    estimate.reason = "no pair of vertical segments agrees with the sensor's gravity";
    return estimate;
  }

  // Least-squares refinement on the inliers, re-selecting them as the direction moves.
  Eigen::Vector3d d = best_d;
  std::vector<int> inliers;
  const int n_all = static_cast<int>(all_candidates.size());
  for (int iteration = 0; iteration <= options.refine_iterations; ++iteration) {
    inliers.clear();
    for (int k = 0; k < n_all; ++k) {
      if (std::abs(all_candidates[k].normal.dot(d)) < sin_sigma) inliers.push_back(k);
    }
    if (iteration == options.refine_iterations || static_cast<int>(inliers.size()) < 2) break;
    Eigen::Vector3d refined = RefineDirection(all_candidates, inliers, options.refine_weight_power);
    if (refined.dot(sensor_up) < 0.0) refined = -refined;
    d = refined;
  }
  if (static_cast<int>(inliers.size()) < options.min_inliers) {
    estimate.reason = "too few vertical line segments agree (" + std::to_string(inliers.size()) +
                      " inliers, need " + std::to_string(options.min_inliers) + ")";
    return estimate;
  }
  if (d.dot(sensor_up) < cos_max_correction) {
    estimate.reason = "the vertical from the lines is too far from the sensor's gravity";
    return estimate;
  }

  double sum_sq = 0.0;
  for (int k : inliers) {
    const double r = RadToDeg(std::asin(std::min(1.0, std::abs(all_candidates[k].normal.dot(d)))));
    sum_sq += r * r;
    estimate.inlier_indices.push_back(all_candidates[k].index);
  }
  std::sort(estimate.inlier_indices.begin(), estimate.inlier_indices.end());
  estimate.found = true;
  estimate.up_in_cam = d;
  estimate.inliers = static_cast<int>(inliers.size());
  estimate.inlier_rms_deg = std::sqrt(sum_sq / inliers.size());
  estimate.correction_deg = AngleBetweenDirectionsDeg(d, sensor_up);
  estimate.world_from_cam = AlignVertical(sensor_world_from_cam, d);
  return estimate;
}

}  // namespace citypose
