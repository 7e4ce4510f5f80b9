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
  // FastLineDetector at about 1024 px is the default on the numbers of bench/orientation_eval.cc
  // (York Urban, 51 real photos x 3, 640x480 photos upsampled to 1024x768): vertical median
  // 0.34 deg and 98 % under 2 deg, rotation 0.65 deg, orientation stage 16 ms of one core,
  // against LSD at 640 px (the previous default) 0.49 deg, 94 %, 0.72 deg and 21 ms. On
  // rendered scenes the two are even (Lower East Side / Heidelberg validation, 100 each,
  // rotation < 1 deg 88 / 62 % against 92 / 62 %; positions within 1 / 2 / 4 m 45 / 66 / 71
  // and 54 / 61 / 67 % against 49 / 63 / 68 and 51 / 61 / 64 %).
  LineDetector detector = LineDetector::kFastLineDetector;
  // The image is resized by this factor before detection (in (0, 1]); segments are mapped back.
  // Detection cost grows with the pixel count, and the orientation stage only needs long lines.
  double working_scale = 1.0;
  // Segments shorter than this (in input-image pixels) are dropped.
  double min_length_px = 0.0;
  // Images whose longer side exceeds this are downscaled further before detection: the cost
  // grows with the pixel count (LSD on one core: 28 ms at 640x480, 65 ms at 1024x768, ~300 ms
  // at 1920x1080; FLD about 15 ms at 1024x768).
  int max_working_side_px = 1024;
  // Images whose longer side is below this are upsampled (bilinear) before detection (0: never).
  // FLD's thresholds are fixed in pixels (10 px length, Canny 50/50 on a 3x3 Sobel): on York
  // Urban's 640x480 photos it finds 96 % of the verticals within 2 deg when they are first
  // upsampled to 1024 px, 92 % at their own size.
  int min_working_side_px = 1024;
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
