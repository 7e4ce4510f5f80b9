#include "client/answer_overlay.h"

#include <cmath>
#include <string>

#include "core/geo/rotation.h"

namespace citypose::client {
namespace {

using nlohmann::json;

bool Number(const json& object, const char* key, double* out) {
  if (!object.is_object()) return false;
  const auto it = object.find(key);
  if (it == object.end() || !it->is_number()) return false;
  *out = it->get<double>();
  return std::isfinite(*out);
}

StatusOr<OverlayPose> PoseFrom(const json& response, const char* name) {
  const auto it = response.find(name);
  if (it == response.end() || !it->is_object()) {
    return InvalidArgumentError(std::string("the answer has no ") + name);
  }
  OverlayPose pose;
  if (!Number(*it, "latitude", &pose.position.lat) ||
      !Number(*it, "longitude", &pose.position.lon)) {
    return InvalidArgumentError(std::string("the answer's ") + name + " has no position");
  }
  Number(*it, "heightAboveGroundM", &pose.height_above_ground_m);
  const json orientation = it->value("orientation", json::object());
  const json q = orientation.value("quaternion", json::object());
  QuaternionWxyz wxyz;
  if (!Number(q, "w", &wxyz.w) || !Number(q, "x", &wxyz.x) || !Number(q, "y", &wxyz.y) ||
      !Number(q, "z", &wxyz.z) || !RotationFromQuaternion(wxyz, &pose.world_from_cam)) {
    return InvalidArgumentError(std::string("the answer's ") + name +
                                ".orientation.quaternion is missing or not a rotation");
  }
  return pose;
}

}  // namespace

StatusOr<PoseOverlay> PoseOverlayFromResponse(const json& response) {
  if (!response.is_object()) return InvalidArgumentError("the answer is not a JSON object");
  PoseOverlay overlay;
  StatusOr<OverlayPose> sensor = PoseFrom(response, "sensorPose");
  if (!sensor.ok()) return sensor.status();
  StatusOr<OverlayPose> estimate = PoseFrom(response, "pose");
  if (!estimate.ok()) return estimate.status();
  overlay.sensor = *sensor;
  overlay.estimate = *estimate;
  const json quality = response.value("quality", json::object());
  const json ellipse = quality.value("errorEllipse", json::object());
  double major = 0, minor = 0, heading = 0;
  if (Number(ellipse, "semiMajorM", &major) && Number(ellipse, "semiMinorM", &minor)) {
    Number(ellipse, "majorAxisHeadingDeg", &heading);  // absent: 0, the proto3 default
    overlay.ellipse_semi_major_m = major;
    overlay.ellipse_semi_minor_m = minor;
    overlay.ellipse_major_axis_heading_deg = heading;
  }
  double confidence = 0, accuracy = std::nan("");
  Number(quality, "confidence", &confidence);
  Number(quality, "horizontalAccuracyM", &accuracy);
  const std::string status = quality.contains("status") && quality["status"].is_string()
                                 ? quality["status"].get<std::string>()
                                 : "?";
  overlay.estimate_label = EstimateLegend(status, confidence, accuracy);
  return overlay;
}

}  // namespace citypose::client
