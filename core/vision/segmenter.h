#pragma once

// Semantic segmentation of a photo into the classes the translation stage needs (paper §3.2):
// per-pixel probabilities of façade, sky, roof, vegetation and ground scored by eq. 10, and a
// window mask so the column-gradient step (§3.2.1) can ignore window edges.
//
// A segmenter works at a resolution it chooses (usually far below the photo's) and says so in
// the result; the helpers here bring its maps back to any size, so callers never assume one.

#include <array>
#include <cstdint>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <span>
#include <string>
#include <utility>

#include "core/base/status.h"

namespace citypose {

// Class ids of the label images (DESIGN.md §4). kWindow is exclusive in label images (a window
// pixel is not also façade there), but in probabilities a window is part of the façade surface.
enum class SegClass : uint8_t {
  kOther = 0,
  kFacade = 1,
  kSky = 2,
  kRoof = 3,
  kVegetation = 4,
  kGround = 5,
  kWindow = 6,
};
inline constexpr int kNumSegClasses = 6;   // other .. ground: the ones that sum to 1
inline constexpr int kNumSegLabelIds = 7;  // plus window, for label images
const char* SegClassName(SegClass c);      // "other", "facade", ..., "window"

struct SegmentationResult {
  // The segmenter's own working resolution: maps below are this size. Maps cover the whole
  // input image; pixel centres map affinely ((u + 0.5) * in / work - 0.5), as cv::resize does.
  cv::Size working_size;
  cv::Size input_size;
  // probabilities[c] for c = other, façade (including its windows and doors), sky, roof,
  // vegetation, ground; CV_32F, sum to 1 at every pixel.
  std::array<cv::Mat, kNumSegClasses> probabilities;
  // p(window), CV_32F, <= p(façade): the part of the façade probability that is windows.
  cv::Mat window_probability;
  // CV_8U ids of DESIGN.md §4 at the working size: argmax of probabilities, with façade pixels
  // where windows are the larger part of the façade mass written as kWindow.
  cv::Mat labels;

  const cv::Mat& probability(SegClass c) const {
    return probabilities[static_cast<int>(c == SegClass::kWindow ? SegClass::kFacade : c)];
  }

  // Bilinear upsampling of one map (CV_32F) to `size` (usually input_size): smooth enough for
  // log p in eq. 10, and exact at pixel centres under the mapping above.
  cv::Mat ProbabilityAt(SegClass c, cv::Size size) const;
  // The class-id image at `size`: argmax of the upsampled probabilities (sharper boundaries than
  // upsampling `labels` with nearest neighbour), windows as above.
  cv::Mat LabelsAt(cv::Size size) const;
};

// Builds `labels` from probabilities and window_probability (argmax; façade -> window when
// p(window) > p(façade) / 2). Shared by every backend so they label the same way.
cv::Mat ArgmaxLabels(const std::array<cv::Mat, kNumSegClasses>& probabilities,
                     const cv::Mat& window_probability);

// Snaps class maps to the photo's colour edges: each map (CV_32F, any one size) is upsampled to
// the guide's size and filtered with a guided filter (He et al., ECCV 2010; OpenCV ximgproc)
// of `radius` px and regulariser `eps` (colours in [0, 1]: edges weaker than about sqrt(eps)
// are smoothed over), clamped at 0 (the filter is affine per window and can overshoot at strong
// edges) and renormalised to sum to 1. `guide_bgr` is the photo as 8-bit BGR at the wanted size.
// For segmenters whose maps are coarser than the boundaries eq. 10 is decided on.
void SnapProbabilitiesToEdges(const cv::Mat& guide_bgr, int radius, double eps,
                              std::span<cv::Mat> maps);

// A colour per label id (BGR) for overlays; the LabelMeFacade palette where classes match.
cv::Vec3b SegClassColor(int label_id);
// Blends the label colours over the photo (alpha in [0, 1]); both must have the same size.
cv::Mat DrawSegmentationOverlay(const cv::Mat& bgr, const cv::Mat& labels, double alpha = 0.5);

class Segmenter;

// A backend's Create result as the interface, for callers that pick among backends: one error
// path instead of one per backend.
template <typename Backend>
StatusOr<std::unique_ptr<Segmenter>> AsSegmenter(StatusOr<std::unique_ptr<Backend>> created) {
  if (!created.ok()) return created.status();
  return std::unique_ptr<Segmenter>(std::move(created).value());
}

// Thread-safe: Segment is const and keeps no per-call state, so the server's workers share one
// instance. Accepts 8-bit BGR (or grey / BGRA) photos of any size and aspect; InvalidArgument for
// empty or unsupported images, Internal when the backend fails (OpenCV exceptions stop inside).
class Segmenter {
 public:
  virtual ~Segmenter() = default;
  virtual StatusOr<SegmentationResult> Segment(const cv::Mat& bgr) const = 0;
  virtual std::string name() const = 0;
};

}  // namespace citypose
