#include "core/estimate/orientation.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <chrono>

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

// Gauss-Newton on SO(3): minimises sum w (n . R^T D)^2 with R = world_from_cam perturbed on the
// camera side, R exp([x]); the residual's Jacobian is d(n . (R^T D - x × R^T D))/dx =
// -(R^T D) × n.
Eigen::Matrix3d RefineRotation(const std::vector<LineConstraint>& constraints,
                               const Eigen::Matrix3d& world_from_cam, int iterations) {
  Eigen::Matrix3d r = world_from_cam;
  for (int iteration = 0; iteration < iterations; ++iteration) {
    Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (const LineConstraint& c : constraints) {
      const Eigen::Vector3d d = r.transpose() * c.direction;
      const Eigen::Vector3d jacobian = -d.cross(c.normal);
      h += c.weight * jacobian * jacobian.transpose();
      g += c.weight * jacobian * c.normal.dot(d);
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

}  // namespace

bool OrientationOptions::IsValid(std::string* error) const {
  if (!vertical.IsValid(error) || !yaw.IsValid(error)) return false;
  if (joint_iterations < 0 || joint_iterations > 100) {
    if (error != nullptr) *error = "joint_iterations must be in [0, 100]";
    return false;
  }
  if (!(max_joint_change_deg >= 0.0 && max_joint_change_deg <= 90.0)) {
    if (error != nullptr) *error = "max_joint_change_deg must be in [0, 90]";
    return false;
  }
  return true;
}

bool RefineOrientationJointly(const std::vector<LineSegment>& segments, const PinholeCamera& camera,
                              const VerticalEstimate& vertical, const YawEstimate& yaw,
                              const OrientationOptions& options, Eigen::Matrix3d* world_from_cam,
                              double* change_deg) {
  std::vector<LineConstraint> constraints;
  // Length^2 weights: the plane normal's noise is about sigma_px / length.
  for (int i : vertical.inlier_indices) {
    if (i < 0 || i >= static_cast<int>(segments.size())) return false;
    const LineSegment& s = segments[i];
    constraints.push_back(
        {InterpretationPlaneNormal(s, camera), Eigen::Vector3d::UnitZ(), s.Length() * s.Length()});
  }
  for (size_t k = 0; k < yaw.inlier_indices.size() && k < yaw.inlier_facade_normals.size(); ++k) {
    const int i = yaw.inlier_indices[k];
    if (i < 0 || i >= static_cast<int>(segments.size())) return false;
    const LineSegment& s = segments[i];
    const Eigen::Vector2d& n = yaw.inlier_facade_normals[k];
    constraints.push_back({InterpretationPlaneNormal(s, camera),
                           Eigen::Vector3d(n.y(), -n.x(), 0.0), s.Length() * s.Length()});
  }
  const Eigen::Matrix3d refined =
      RefineRotation(constraints, *world_from_cam, options.joint_iterations);
  const double change = RotationAngleBetweenDeg(refined, *world_from_cam);
  if (change_deg != nullptr) *change_deg = change;
  if (!(change <= options.max_joint_change_deg)) return false;
  *world_from_cam = refined;
  return true;
}

StatusOr<OrientationEstimate> EstimateOrientation(const std::vector<LineSegment>& segments,
                                                  const PinholeCamera& camera,
                                                  const Eigen::Matrix3d& sensor_world_from_cam,
                                                  const FacadeRayCast& cast,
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
  if (cast) {
    start = Clock::now();
    StatusOr<YawEstimate> yaw =
        EstimateYawFromFacades(segments, camera, world_from_cam_v, cast, options.yaw);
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

  if (result.vertical_corrected && result.yaw_corrected) {
    result.message = "rotation corrected from " + std::to_string(result.vertical.inliers) +
                     " vertical and " + std::to_string(result.yaw.inliers) +
                     " façade line segments";
  } else if (result.vertical_corrected) {
    result.message = "pitch and roll corrected from " + std::to_string(result.vertical.inliers) +
                     " vertical line segments; " + yaw_message;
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
