#include "core/estimate/upright_rectification.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/geo/rotation.h"

namespace citypose {
namespace {

cv::Mat ToCv(const Eigen::Matrix3d& m) {
  cv::Mat out(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out.at<double>(r, c) = m(r, c);
  }
  return out;
}

}  // namespace

bool UprightOptions::IsValid(std::string* error) const {
  if (!(max_abs_pitch_deg > 0.0 && max_abs_pitch_deg < 80.0)) {
    if (error != nullptr) *error = "upright max_abs_pitch_deg must be in (0, 80)";
    return false;
  }
  return true;
}

StatusOr<UprightView> MakeUprightView(const PinholeCamera& camera,
                                      const Eigen::Matrix3d& world_from_cam,
                                      const UprightOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError(error);
  if (!camera.IsValid(&error)) return InvalidArgumentError("camera: " + error);
  if (!world_from_cam.allFinite()) return InvalidArgumentError("rotation is not finite");
  const Eigen::Vector3d forward = world_from_cam.col(2);
  const double horizontal = std::hypot(forward.x(), forward.y());
  const double pitch = std::atan2(forward.z(), horizontal);
  if (std::abs(pitch) > DegToRad(options.max_abs_pitch_deg)) {
    return FailedPreconditionError("the camera looks too steeply up or down for an upright view");
  }
  UprightView view;
  view.heading_rad = std::atan2(forward.x(), forward.y());
  view.pitch_rad = pitch;
  view.camera = camera;
  view.camera.cy = camera.cy + camera.fy * std::tan(pitch);
  Eigen::Matrix3d b;
  b << 1, 0, 0, 0, 0, 1, 0, -1, 0;
  view.world_from_upright = RotationZ(-view.heading_rad) * b;
  view.upright_from_photo =
      view.camera.K() * view.world_from_upright.transpose() * world_from_cam * camera.K().inverse();
  return view;
}

cv::Mat WarpToUpright(const cv::Mat& photo_image, const UprightView& view, int interpolation,
                      bool replicate, double border_value) {
  cv::Mat out;
  cv::warpPerspective(photo_image, out, ToCv(view.upright_from_photo),
                      cv::Size(view.camera.width, view.camera.height), interpolation,
                      replicate ? cv::BORDER_REPLICATE : cv::BORDER_CONSTANT,
                      cv::Scalar::all(border_value));
  return out;
}

UprightMaps MakeUprightMaps(const cv::Size& photo_size, const UprightView& view) {
  const int w = view.camera.width;
  const int h = view.camera.height;
  const Eigen::Matrix3d photo_from_upright = view.upright_from_photo.inverse();
  cv::Mat mx(h, w, CV_32F), my(h, w, CV_32F);
  UprightMaps maps;
  maps.valid.create(h, w, CV_8U);
  for (int v = 0; v < h; ++v) {
    float* px = mx.ptr<float>(v);
    float* py = my.ptr<float>(v);
    uint8_t* ok = maps.valid.ptr<uint8_t>(v);
    // Row-incremental homogeneous coordinates: one division per pixel.
    Eigen::Vector3d q = photo_from_upright * Eigen::Vector3d(0.0, v, 1.0);
    const Eigen::Vector3d du = photo_from_upright.col(0);
    for (int u = 0; u < w; ++u, q += du) {
      const double x = q.x() / q.z();
      const double y = q.y() / q.z();
      const bool inside = q.z() > 0.0 && x >= -0.5 && y >= -0.5 && x <= photo_size.width - 0.5 &&
                          y <= photo_size.height - 0.5;
      // Outside points keep their (clamped) coordinates so a replicated border continues the
      // nearest photo edge instead of one corner pixel.
      const double far = 4.0 * (photo_size.width + photo_size.height);
      px[u] = static_cast<float>(q.z() > 0.0 ? std::clamp(x, -far, far) : -far);
      py[u] = static_cast<float>(q.z() > 0.0 ? std::clamp(y, -far, far) : -far);
      ok[u] = inside ? 255 : 0;
    }
  }
  cv::convertMaps(mx, my, maps.map1, maps.map2, CV_16SC2);
  return maps;
}

cv::Mat RemapToUpright(const cv::Mat& photo_image, const UprightMaps& maps, int interpolation,
                       bool replicate, double border_value) {
  cv::Mat out;
  cv::remap(photo_image, out, maps.map1, maps.map2, interpolation,
            replicate ? cv::BORDER_REPLICATE : cv::BORDER_CONSTANT, cv::Scalar::all(border_value));
  return out;
}

cv::Mat UprightValidMask(const cv::Size& photo_size, const UprightView& view) {
  const cv::Mat ones(photo_size, CV_8U, cv::Scalar(255));
  return WarpToUpright(ones, view, cv::INTER_NEAREST, false, 0.0);
}

}  // namespace citypose
