#include "core/synth/pose_overlay.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <utility>

#include "core/synth/osm_scene_loader.h"
#include "core/synth/scene_geometry.h"
#include "core/synth/scene_renderer.h"

namespace citypose {
namespace {

// The evaluator's triptychs use red for the sensor and blue for the estimate; the same here so
// the pictures of every tool read alike (a lighter blue: it has to stand out on façades and sky).
const cv::Scalar kSensorColour(40, 40, 230);
const cv::Scalar kEstimateColour(255, 170, 0);
// The translation's most likely pose when it was unsure (the estimate then keeps the sensor
// position): drawn so a user sees what the estimator did not dare to answer.
const cv::Scalar kUnsureColour(0, 200, 255);
const cv::Scalar kWhite(255, 255, 255);
const cv::Scalar kBlack(0, 0, 0);

CameraPose PoseInFrame(const LocalEnuFrame& frame, const OverlayPose& p) {
  CameraPose pose;
  // The rotation is ENU at `position`, used as-is in the frame at the sensor: over the metres
  // between the two the ENU axes turn by microradians.
  pose.world_from_cam = p.world_from_cam;
  pose.cam_in_world = frame.EnuFromWgs84(p.position);
  pose.cam_in_world.z() = p.height_above_ground_m;  // the model's ground is z = 0
  return pose;
}

void Text(cv::Mat* img, const std::string& text, cv::Point at, double scale,
          const cv::Scalar& colour = kBlack, int thickness = 1) {
  cv::putText(*img, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, thickness, cv::LINE_AA);
}

// Top-down footprints round the two poses, north up, each pose as a dot and a view wedge: shows
// which way the correction moved the camera, which the outlines alone hide.
//
// The estimate carries its 2-sigma error ellipse (quality.errorEllipse): a long ellipse along a
// wall says the photo fixed the distance to it, not the position along it.
void DrawMapInset(const SceneModel& model, const PinholeCamera& camera, const CameraPose& sensor,
                  const CameraPose& estimate, const std::optional<CameraPose>& unsure,
                  const PoseOverlay& overlay, cv::Mat* image) {
  const int size = std::max(120, std::min(image->cols, image->rows) / 3);
  const int margin = std::max(6, size / 30);
  const cv::Rect where(image->cols - size - margin, image->rows - size - margin, size, size);
  if (where.x < 0 || where.y < 0) return;  // a tiny photo: no room for a map
  cv::Mat inset(size, size, CV_8UC3, cv::Scalar(245, 245, 245));
  const Eigen::Vector2d s = sensor.cam_in_world.head<2>();
  const Eigen::Vector2d e = estimate.cam_in_world.head<2>();
  Eigen::Vector2d lo = s.cwiseMin(e);
  Eigen::Vector2d hi = s.cwiseMax(e);
  if (unsure.has_value()) {
    lo = lo.cwiseMin(unsure->cam_in_world.head<2>());
    hi = hi.cwiseMax(unsure->cam_in_world.head<2>());
  }
  const Eigen::Vector2d centre = 0.5 * (lo + hi);
  const double extent = std::max(120.0, (hi - lo).norm() + 60.0);  // metres across
  const double scale = size / extent;
  auto to_px = [&](const Eigen::Vector2d& p) {
    return cv::Point(static_cast<int>(std::lround((p.x() - centre.x()) * scale + size / 2.0)),
                     static_cast<int>(std::lround(size / 2.0 - (p.y() - centre.y()) * scale)));
  };
  for (const ExtrudedBuilding& b : model.buildings) {
    std::vector<std::vector<cv::Point>> polys;
    for (const auto& ring : b.rings) {
      std::vector<cv::Point> poly;
      for (const Eigen::Vector2d& p : ring) poly.push_back(to_px(p));
      if (poly.size() >= 3) polys.push_back(std::move(poly));
    }
    if (polys.empty()) continue;
    cv::fillPoly(inset, polys, cv::Scalar(200, 200, 200), cv::LINE_AA);
    cv::polylines(inset, polys, true, cv::Scalar(110, 110, 110), 1, cv::LINE_AA);
  }
  const double half_fov = std::atan2(0.5 * camera.width, camera.fx);
  auto wedge = [&](const CameraPose& p, const cv::Scalar& colour) {
    const Eigen::Vector3d axis = p.world_from_cam.col(2);  // the optical axis in ENU
    const double yaw = std::atan2(axis.y(), axis.x());     // counter-clockwise from east
    const cv::Point c = to_px(p.cam_in_world.head<2>());
    const double wedge_m = 0.15 * extent;
    for (double d : {-half_fov, half_fov}) {
      const Eigen::Vector2d tip = p.cam_in_world.head<2>() +
                                  wedge_m * Eigen::Vector2d(std::cos(yaw + d), std::sin(yaw + d));
      cv::line(inset, c, to_px(tip), colour, 2, cv::LINE_AA);
    }
    cv::circle(inset, c, 4, colour, cv::FILLED, cv::LINE_AA);
  };
  wedge(sensor, kSensorColour);
  if (unsure.has_value()) wedge(*unsure, kUnsureColour);
  if (std::isfinite(overlay.ellipse_semi_major_m) && overlay.ellipse_semi_major_m > 0.0 &&
      std::isfinite(overlay.ellipse_semi_minor_m) &&
      std::isfinite(overlay.ellipse_major_axis_heading_deg)) {
    // cv::ellipse angles are clockwise from the image x axis; the map's y axis points up.
    const double h = overlay.ellipse_major_axis_heading_deg * std::numbers::pi / 180.0;
    const double angle = std::atan2(-std::cos(h), std::sin(h)) * 180.0 / std::numbers::pi;
    const auto px = [&](double m) {
      return std::max(1, static_cast<int>(std::lround(2.0 * m * scale)));
    };
    cv::ellipse(inset, to_px(estimate.cam_in_world.head<2>()),
                cv::Size(px(overlay.ellipse_semi_major_m), px(overlay.ellipse_semi_minor_m)), angle,
                0.0, 360.0, kEstimateColour, 1, cv::LINE_AA);
  }
  wedge(estimate, kEstimateColour);
  const int bar = static_cast<int>(std::lround(20.0 * scale));
  cv::line(inset, {8, size - 10}, {8 + bar, size - 10}, kBlack, 2);
  Text(&inset, "20 m", {12 + bar, size - 6}, 0.4);
  Text(&inset, "N", {size - 16, 16}, 0.45);
  cv::rectangle(inset, {0, 0}, {size - 1, size - 1}, kBlack, 1);
  inset.copyTo((*image)(where));
}

}  // namespace

std::string EstimateLegend(const std::string& status, double confidence, double accuracy_m) {
  char label[160];
  if (std::isfinite(accuracy_m)) {
    std::snprintf(label, sizeof(label), "%s, confidence %.2f, +-%.1f m (1 sigma)", status.c_str(),
                  confidence, accuracy_m);
  } else {
    std::snprintf(label, sizeof(label), "%s, confidence %.2f", status.c_str(), confidence);
  }
  return label;
}

StatusOr<cv::Mat> DrawPoseOverlay(const cv::Mat& photo, const PinholeCamera& camera,
                                  const std::vector<Building>& buildings,
                                  const PoseOverlay& overlay) {
  std::string error;
  if (!camera.IsValid(&error)) return InvalidArgumentError("overlay camera: " + error);
  if (photo.empty() || photo.depth() != CV_8U || (photo.channels() != 1 && photo.channels() != 3) ||
      photo.cols != camera.width || photo.rows != camera.height) {
    return InvalidArgumentError("overlay photo must be 8-bit grey or BGR of the camera's size");
  }
  const LocalEnuFrame frame(overlay.sensor.position);
  // No buildings round the sensor is a picture too (poses, legend, an empty inset).
  SceneModel model = SceneModelFromBuildings(frame, buildings);
  std::optional<SceneGeometry> geometry;
  if (!model.buildings.empty()) {
    StatusOr<SceneGeometry> built = SceneGeometry::Build(std::move(model));
    if (!built.ok()) return built.status();
    geometry = std::move(built).value();
  }
  const CameraPose sensor_pose = PoseInFrame(frame, overlay.sensor);
  const CameraPose estimate_pose = PoseInFrame(frame, overlay.estimate);
  std::optional<CameraPose> unsure_pose;
  if (overlay.unsure.has_value()) unsure_pose = PoseInFrame(frame, *overlay.unsure);

  cv::Mat out;
  if (photo.channels() == 1) {
    cv::cvtColor(photo, out, cv::COLOR_GRAY2BGR);
  } else {
    out = photo.clone();
  }
  // Sensor first, so where the two agree the estimate's colour is the one on top.
  if (geometry.has_value()) {
    if (Status s = DrawModelOutline(*geometry, sensor_pose, camera, kSensorColour, &out); !s.ok()) {
      return s;
    }
    if (unsure_pose.has_value()) {
      if (Status s = DrawModelOutline(*geometry, *unsure_pose, camera, kUnsureColour, &out);
          !s.ok()) {
        return s;
      }
    }
    if (Status s = DrawModelOutline(*geometry, estimate_pose, camera, kEstimateColour, &out);
        !s.ok()) {
      return s;
    }
  }
  DrawMapInset(geometry.has_value() ? geometry->model() : SceneModel{}, camera, sensor_pose,
               estimate_pose, unsure_pose, overlay, &out);

  // Legend, scaled with the photo so it stays legible on 4000-pixel phone images.
  const double font = std::clamp(out.cols / 1600.0, 0.4, 1.6);
  const int line = static_cast<int>(std::lround(28 * font / 0.6));
  std::vector<std::pair<std::string, cv::Scalar>> rows = {
      {"sensor pose", kSensorColour}, {"estimate: " + overlay.estimate_label, kEstimateColour}};
  if (unsure_pose.has_value()) {
    char distance[96];
    std::snprintf(distance, sizeof(distance), "most likely, not returned (%.1f m from the sensor)",
                  (unsure_pose->cam_in_world - sensor_pose.cam_in_world).head<2>().norm());
    rows.emplace_back(distance, kUnsureColour);
  }
  int width = 0;
  for (const auto& [label, colour] : rows) {
    int baseline = 0;
    width =
        std::max(width, cv::getTextSize(label, cv::FONT_HERSHEY_SIMPLEX, font, 1, &baseline).width);
  }
  const int swatch = line / 2;
  const cv::Rect box(6, 6, std::min(out.cols - 12, width + swatch + 3 * swatch / 2 + 12),
                     std::min(out.rows - 12, static_cast<int>(rows.size()) * line + 10));
  if (box.width > 0 && box.height > 0) {
    cv::Mat roi = out(box);
    cv::addWeighted(roi, 0.25, cv::Mat(roi.size(), roi.type(), kWhite), 0.75, 0.0, roi);
    int y = box.y + 5;
    for (const auto& [label, colour] : rows) {
      cv::rectangle(out, {box.x + 6, y + (line - swatch) / 2},
                    {box.x + 6 + swatch, y + (line + swatch) / 2}, colour, cv::FILLED);
      Text(&out, label, {box.x + 12 + 3 * swatch / 2, y + line / 2 + swatch / 2}, font);
      y += line;
    }
  }
  return out;
}

Status WritePoseOverlay(const std::string& path, const cv::Mat& photo, const PinholeCamera& camera,
                        const std::vector<Building>& buildings, const PoseOverlay& overlay) {
  StatusOr<cv::Mat> drawn = DrawPoseOverlay(photo, camera, buildings, overlay);
  if (!drawn.ok()) return drawn.status();
  // imwrite throws for an extension it has no writer for, and returns false for a bad path.
  try {
    if (!cv::imwrite(path, *drawn)) return InternalError("cannot write " + path);
  } catch (const cv::Exception& e) {
    return InvalidArgumentError("cannot write " + path + ": " + e.what());
  }
  return Status::Ok();
}

}  // namespace citypose
