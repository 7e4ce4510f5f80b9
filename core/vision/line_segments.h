#pragma once

// 2D line segments from a photo: the raw material of the orientation stage (paper §3.1).
// OpenCV's LSD (von Gioi et al., a-contrario, no parameters to tune) or ximgproc's
// FastLineDetector (Lee et al., about 2-3x faster); bench/orientation_eval.cc compares them.

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "core/base/status.h"

namespace citypose {

enum class LineDetector {
  kLsd,               // cv::createLineSegmentDetector (OpenCV >= 4.6)
  kFastLineDetector,  // cv::ximgproc::createFastLineDetector
};
const char* LineDetectorName(LineDetector detector);  // "lsd", "fld"

// Endpoints in the pixel frame of the image given to DetectLineSegments (pixel centres at
// integer coordinates, DESIGN.md §2), whatever the working scale.
struct LineSegment {
  Eigen::Vector2d a = Eigen::Vector2d::Zero();
  Eigen::Vector2d b = Eigen::Vector2d::Zero();
  double Length() const { return (b - a).norm(); }
};

struct LineSegmentOptions {
  LineDetector detector = LineDetector::kLsd;
  // The image is resized by this factor before detection (in (0, 1]); segments are mapped back.
  // Detection cost grows with the pixel count, and the orientation stage only needs long lines.
  double working_scale = 1.0;
  // Segments shorter than this (in input-image pixels) are dropped.
  double min_length_px = 0.0;
  // Images whose longer side exceeds this are downscaled further before detection: LSD's cost
  // grows with the pixel count (one core: 28 ms at 640x480, 65 ms at 1024x768, ~300 ms at
  // 1920x1080) while the orientation stage's accuracy barely moves down to 640 px (York Urban,
  // 1024x768 input: rotation median 0.85 deg at full size, 0.84 at 640 px, but only 80% under
  // 2 deg at 512 px against 88% at 640; bench/orientation_eval.cc).
  int max_working_side_px = 640;
  // LSD only: the reduction to the working scale is done by LSD's own Gaussian sub-sampling
  // (one anti-aliasing step, no separate resize); false: an area resize, then LSD's usual 0.8.
  bool lsd_subsampling = true;

  bool IsValid(std::string* error) const;
};

// Accepts 8-bit grey, BGR or BGRA images. InvalidArgument for an empty or unsupported image;
// Internal when OpenCV fails (its exceptions stop here).
StatusOr<std::vector<LineSegment>> DetectLineSegments(const cv::Mat& image,
                                                      const LineSegmentOptions& options);

}  // namespace citypose
