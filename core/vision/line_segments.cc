#include "core/vision/line_segments.h"

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc/fast_line_detector.hpp>

namespace citypose {
namespace {

// LSD's own Gaussian subsampling (the method's anti-aliasing step, von Gioi et al. §4).
constexpr double kLsdInternalScale = 0.8;

// Pixel centres at integer coordinates: the continuous coordinate u + 0.5 scales, so a point
// at u_s in an image resized by s is at (u_s + 0.5) / s - 0.5 in the original.
double ToOriginal(double u_scaled, double scale) { return (u_scaled + 0.5) / scale - 0.5; }

}  // namespace

const char* LineDetectorName(LineDetector detector) {
  switch (detector) {
    case LineDetector::kLsd:
      return "lsd";
    case LineDetector::kFastLineDetector:
      return "fld";
  }
  return "lsd";
}

bool LineSegmentOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (detector != LineDetector::kLsd && detector != LineDetector::kFastLineDetector) {
    return fail("line detector is unknown");
  }
  if (!(working_scale > 0.0 && working_scale <= 1.0)) {
    return fail("line working_scale must be in (0, 1]");
  }
  if (!(min_length_px >= 0.0) || !std::isfinite(min_length_px)) {
    return fail("line min_length_px must be finite and >= 0");
  }
  if (max_working_side_px < 64) return fail("line max_working_side_px must be >= 64");
  if (min_working_side_px < 0 || min_working_side_px > max_working_side_px) {
    return fail("line min_working_side_px must be in [0, max_working_side_px]");
  }
  return true;
}

StatusOr<std::vector<LineSegment>> DetectLineSegments(const cv::Mat& image,
                                                      const LineSegmentOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError(error);
  if (image.empty()) return InvalidArgumentError("image is empty");
  if (image.depth() != CV_8U ||
      (image.channels() != 1 && image.channels() != 3 && image.channels() != 4)) {
    return InvalidArgumentError("image must be 8-bit grey, BGR or BGRA");
  }
  try {
    cv::Mat grey;
    if (image.channels() == 3) {
      cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
    } else if (image.channels() == 4) {
      cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
    } else {
      grey = image;
    }
    const int longer_side = std::max(grey.cols, grey.rows);
    double scale = std::min(options.working_scale,
                            static_cast<double>(options.max_working_side_px) / longer_side);
    if (options.min_working_side_px > 0 && longer_side * scale < options.min_working_side_px) {
      scale = static_cast<double>(options.min_working_side_px) / longer_side;
    }
    // LSD: its own Gaussian sub-sampling (the method's anti-aliasing) does the whole reduction,
    // at kLsdInternalScale * scale, instead of an area resize followed by a second sub-sampling
    // (the same effective resolution; the area resize alone cost ~2 ms of ~25 at 1024x768).
    const bool lsd_sampling =
        options.detector == LineDetector::kLsd && options.lsd_subsampling && scale < 1.0;
    cv::Mat working = grey;
    if (scale < 1.0 && !lsd_sampling) {
      // INTER_AREA averages whole source pixels, the anti-aliased downscale line detectors want.
      cv::resize(grey, working, cv::Size(), scale, scale, cv::INTER_AREA);
    } else if (scale > 1.0) {
      cv::resize(grey, working, cv::Size(), scale, scale, cv::INTER_LINEAR);
    }
    // cv::resize rounds the size; the effective per-axis factors are what map coordinates back.
    const double sx = static_cast<double>(working.cols) / grey.cols;
    const double sy = static_cast<double>(working.rows) / grey.rows;

    std::vector<cv::Vec4f> raw;
    double detector_scale = 1.0;
    if (options.detector == LineDetector::kLsd) {
      detector_scale = lsd_sampling ? kLsdInternalScale * scale : kLsdInternalScale;
      cv::Ptr<cv::LineSegmentDetector> lsd =
          cv::createLineSegmentDetector(cv::LSD_REFINE_STD, detector_scale);
      lsd->detect(working, raw);
      // OpenCV's LSD divides by its internal scale without the half-pixel shift (measured on a
      // step edge: 0.13 px bias at scale 0.8); undo that so endpoints are in centre-at-integer
      // coordinates of `working`.
    } else {
      // Length threshold 10 px at the working scale, the ximgproc default; finer filtering is
      // min_length_px below. FLD's Canny edges sit on pixel centres (no sub-pixel offset).
      cv::Ptr<cv::ximgproc::FastLineDetector> fld = cv::ximgproc::createFastLineDetector();
      fld->detect(working, raw);
    }

    std::vector<LineSegment> segments;
    segments.reserve(raw.size());
    for (const cv::Vec4f& v : raw) {
      LineSegment s;
      const double ax = ToOriginal(v[0] * detector_scale, detector_scale);
      const double ay = ToOriginal(v[1] * detector_scale, detector_scale);
      const double bx = ToOriginal(v[2] * detector_scale, detector_scale);
      const double by = ToOriginal(v[3] * detector_scale, detector_scale);
      s.a = {ToOriginal(ax, sx), ToOriginal(ay, sy)};
      s.b = {ToOriginal(bx, sx), ToOriginal(by, sy)};
      if (!s.a.allFinite() || !s.b.allFinite()) continue;
      if (s.Length() < options.min_length_px) continue;
      segments.push_back(s);
    }
    return segments;
  } catch (const cv::Exception& e) {
    return InternalError(std::string("line detection failed: ") + e.what());
  }
}

}  // namespace citypose
