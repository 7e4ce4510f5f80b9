#pragma once

// The picture of an answer, for users who look before they read: the photo with the city
// model's outline drawn from the sensor pose (red) and from the estimate (blue), the unsure
// most likely pose when there is one (amber), a legend, and a north-up map inset with each
// pose's view wedge and the estimate's 2-sigma error ellipse. citypose-localize draws it from
// its map, citypose-client from the server's GET /v1/buildings.

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/geo/camera.h"
#include "core/geo/local_frame.h"
#include "core/map/building.h"

namespace citypose {

struct OverlayPose {
  LatLon position;
  double height_above_ground_m = 1.6;
  Eigen::Matrix3d world_from_cam = Eigen::Matrix3d::Identity();  // ENU at `position`
};

struct PoseOverlay {
  OverlayPose sensor;
  OverlayPose estimate;
  // The estimator's most likely pose when it was not sure enough to return it.
  std::optional<OverlayPose> unsure;
  // The estimate's 1-sigma error ellipse (drawn at 2 sigma in the inset); none when the
  // semi-major axis is not a positive finite number.
  double ellipse_semi_major_m = 0.0;
  double ellipse_semi_minor_m = 0.0;
  double ellipse_major_axis_heading_deg = 0.0;  // clockwise from north
  // The legend's estimate line, e.g. "LOCALIZED, confidence 0.99, +-0.4 m (1 sigma)".
  std::string estimate_label;
};

// The legend's estimate line both tools write: "LOCALIZED, confidence 0.99, +-0.4 m (1 sigma)";
// without the accuracy part when `accuracy_m` is not finite.
std::string EstimateLegend(const std::string& status, double confidence, double accuracy_m);

// How far round the sensor the callers fetch buildings: the outline is drawn up to 400 m
// (DrawModelOutline), and the far corners' façades need a little more map.
inline constexpr double kPoseOverlayBuildingsRadiusM = 450.0;

// `photo` 8-bit grey or BGR of `camera`'s size; `buildings` round the sensor
// (kPoseOverlayBuildingsRadiusM). InvalidArgument for a photo or camera that do not match.
StatusOr<cv::Mat> DrawPoseOverlay(const cv::Mat& photo, const PinholeCamera& camera,
                                  const std::vector<Building>& buildings,
                                  const PoseOverlay& overlay);

// Draws it and writes it to `path` (PNG, JPEG, ... by its extension): InvalidArgument for an
// extension OpenCV has no writer for, Internal when the file cannot be written.
Status WritePoseOverlay(const std::string& path, const cv::Mat& photo, const PinholeCamera& camera,
                        const std::vector<Building>& buildings, const PoseOverlay& overlay);

}  // namespace citypose
