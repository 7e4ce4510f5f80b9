#pragma once

// A virtual upright camera for the translation stage (paper §3.2, "rectify the image so vertical
// 3D lines are vertical"): same centre and heading as the photo, zero pitch and roll, so every
// vertical 3D line is one image column and every column is one vertical plane through the
// camera. Both the column evidence (vertical building edges) and the scorer's column-interval
// fact (DESIGN.md §1) need exactly that.
//
// Why a homography warp and not per-column geometry in the photo: with pitch the photo's
// vertical lines converge, so "a column" of the photo is a different vertical plane at every
// row; summing gradients or probabilities along it would need a per-pixel resampling anyway.
// A pure rotation about the camera centre is one 3x3 homography, cv::warpPerspective applies it
// in a few milliseconds, and afterwards everything is contiguous column arithmetic (prefix sums).
//
// The virtual camera keeps fx, fy, cx and the image size, and moves cy by fy * tan(pitch) so the
// photo's centre stays near the upright image's centre: a photo pitched up 15 degrees would
// otherwise lose its top quarter out of the upright frame.

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <string>

#include "core/base/status.h"
#include "core/geo/camera.h"

namespace citypose {

struct UprightOptions {
  // Photos pitched further than this (from horizontal) are refused: near the zenith or nadir an
  // upright view of the same size holds little of the photo, and heading is ill-defined.
  double max_abs_pitch_deg = 45.0;

  bool IsValid(std::string* error) const;
};

struct UprightView {
  PinholeCamera camera;      // the virtual upright camera (pixels of the upright image)
  double heading_rad = 0.0;  // clockwise from north, of the photo's optical axis
  double pitch_rad = 0.0;    // of the photo, for the message and the cy shift
  // Camera to ENU of the upright camera: Rz(-heading) * B (DESIGN.md §2 with pitch = roll = 0).
  Eigen::Matrix3d world_from_upright = Eigen::Matrix3d::Identity();
  // Pixels of the photo -> pixels of the upright image (homogeneous): K_u R_u^T R K^-1.
  Eigen::Matrix3d upright_from_photo = Eigen::Matrix3d::Identity();
};

// InvalidArgument for an invalid camera, options or a rotation that is not finite;
// FailedPrecondition when the optical axis is steeper than options.max_abs_pitch_deg.
StatusOr<UprightView> MakeUprightView(const PinholeCamera& camera,
                                      const Eigen::Matrix3d& world_from_cam,
                                      const UprightOptions& options = {});

// The per-pixel sampling map of the warp, computed once and applied to several images (the
// grey photo, p(façade), the window mask): cv::remap with a fixed-point map is several times
// cheaper than a cv::warpPerspective per image.
struct UprightMaps {
  cv::Mat map1;   // CV_16SC2 (cv::convertMaps)
  cv::Mat map2;   // CV_16UC1
  cv::Mat valid;  // CV_8UC1, 255 where the upright pixel comes from inside the photo
};
UprightMaps MakeUprightMaps(const cv::Size& photo_size, const UprightView& view);
cv::Mat RemapToUpright(const cv::Mat& photo_image, const UprightMaps& maps, int interpolation,
                       bool replicate = false, double border_value = 0.0);

// Warps a photo-sized image (any depth/channels) into the upright view. Pixels that come from
// outside the photo get `border_value` (use cv::BORDER_REPLICATE through `replicate` for
// intensity images, so the photo's border adds no artificial gradient).
cv::Mat WarpToUpright(const cv::Mat& photo_image, const UprightView& view, int interpolation,
                      bool replicate = false, double border_value = 0.0);

// CV_8U, 255 where the upright pixel comes from inside the photo, 0 elsewhere.
cv::Mat UprightValidMask(const cv::Size& photo_size, const UprightView& view);

}  // namespace citypose
