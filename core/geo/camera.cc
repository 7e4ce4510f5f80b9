#include "core/geo/camera.h"

#include <cmath>

#include "core/geo/rotation.h"

namespace citypose {

PinholeCamera PinholeCamera::FromHorizontalFov(int width, int height, double horizontal_fov_deg) {
  PinholeCamera camera;
  camera.width = width;
  camera.height = height;
  camera.fx = (width / 2.0) / std::tan(DegToRad(horizontal_fov_deg) / 2.0);
  camera.fy = camera.fx;
  camera.cx = (width - 1) / 2.0;
  camera.cy = (height - 1) / 2.0;
  return camera;
}

bool PinholeCamera::IsValid(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (width <= 0 || height <= 0) return fail("image size must be positive");
  if (!std::isfinite(fx) || !std::isfinite(fy) || fx <= 0 || fy <= 0) {
    return fail("focal lengths must be positive and finite");
  }
  if (!std::isfinite(cx) || !std::isfinite(cy)) return fail("principal point must be finite");
  return true;
}

Eigen::Matrix3d PinholeCamera::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

double PinholeCamera::HorizontalFovDeg() const {
  return RadToDeg(2.0 * std::atan((width / 2.0) / fx));
}

std::optional<Eigen::Vector2d> PinholeCamera::Project(const Eigen::Vector3d& x_in_cam,
                                                      double min_depth) const {
  if (!(x_in_cam.z() > min_depth)) return std::nullopt;
  return Eigen::Vector2d(fx * x_in_cam.x() / x_in_cam.z() + cx,
                         fy * x_in_cam.y() / x_in_cam.z() + cy);
}

Eigen::Vector3d PinholeCamera::BackProject(const Eigen::Vector2d& pixel) const {
  return {(pixel.x() - cx) / fx, (pixel.y() - cy) / fy, 1.0};
}

PinholeCamera PinholeCamera::Scaled(double scale) const {
  PinholeCamera c = *this;
  c.width = static_cast<int>(std::lround(width * scale));
  c.height = static_cast<int>(std::lround(height * scale));
  c.fx = fx * scale;
  c.fy = fy * scale;
  // Pixel centres at integers: continuous coordinate u_c = u + 0.5 scales, so
  // u' = (u + 0.5) * s - 0.5.
  c.cx = (cx + 0.5) * scale - 0.5;
  c.cy = (cy + 0.5) * scale - 0.5;
  return c;
}

bool PinholeCamera::InImage(const Eigen::Vector2d& pixel) const {
  return pixel.x() >= -0.5 && pixel.y() >= -0.5 && pixel.x() < width - 0.5 &&
         pixel.y() < height - 0.5;
}

}  // namespace citypose
