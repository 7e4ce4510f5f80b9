#pragma once

// Pinhole camera, OpenCV axes (x right, y down, z forward), pixel centres at integer
// coordinates: pixel = K * X_cam / Z_cam, and an exactly centred principal point is
// ((W-1)/2, (H-1)/2). Lens distortion is assumed already removed.

#include <Eigen/Core>
#include <optional>
#include <string>

namespace citypose {

struct PinholeCamera {
  int width = 0;   // pixels
  int height = 0;  // pixels
  double fx = 0.0;
  double fy = 0.0;
  double cx = 0.0;
  double cy = 0.0;

  // A camera with the principal point at the image centre and the given horizontal field of
  // view (degrees, in (0, 180)); square pixels.
  static PinholeCamera FromHorizontalFov(int width, int height, double horizontal_fov_deg);

  // Positive finite focal lengths, positive size, finite principal point.
  bool IsValid(std::string* error) const;

  Eigen::Matrix3d K() const;
  double HorizontalFovDeg() const;

  // Projects a point in camera coordinates; nullopt when it is not in front (z <= min_depth).
  std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& x_in_cam,
                                         double min_depth = 1e-9) const;
  // The viewing ray through a pixel, as a camera-frame direction with z = 1.
  Eigen::Vector3d BackProject(const Eigen::Vector2d& pixel) const;
  // The same camera for an image resized by `scale` (pixel centres stay consistent).
  PinholeCamera Scaled(double scale) const;
  bool InImage(const Eigen::Vector2d& pixel) const;
};

// A camera pose in the world (ENU): rotation world_from_cam and the camera centre.
struct CameraPose {
  Eigen::Matrix3d world_from_cam = Eigen::Matrix3d::Identity();
  Eigen::Vector3d cam_in_world = Eigen::Vector3d::Zero();

  Eigen::Vector3d CamFromWorld(const Eigen::Vector3d& x_in_world) const {
    return world_from_cam.transpose() * (x_in_world - cam_in_world);
  }
  Eigen::Vector3d WorldFromCam(const Eigen::Vector3d& x_in_cam) const {
    return world_from_cam * x_in_cam + cam_in_world;
  }
};

}  // namespace citypose
