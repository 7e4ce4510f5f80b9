#include "core/estimate/orientation.h"

#include <chrono>

namespace citypose {
namespace {

using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

}  // namespace

bool OrientationOptions::IsValid(std::string* error) const {
  return vertical.IsValid(error) && yaw.IsValid(error);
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
