#include "core/vision/segmenter.h"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc/edge_filter.hpp>

namespace citypose {

const char* SegClassName(SegClass c) {
  switch (c) {
    case SegClass::kOther:
      return "other";
    case SegClass::kFacade:
      return "facade";
    case SegClass::kSky:
      return "sky";
    case SegClass::kRoof:
      return "roof";
    case SegClass::kVegetation:
      return "vegetation";
    case SegClass::kGround:
      return "ground";
    case SegClass::kWindow:
      return "window";
  }
  return "other";
}

cv::Mat SegmentationResult::ProbabilityAt(SegClass c, cv::Size size) const {
  const cv::Mat& source = c == SegClass::kWindow ? window_probability : probability(c);
  if (source.empty() || source.size() == size) return source.clone();
  cv::Mat out;
  cv::resize(source, out, size, 0, 0, cv::INTER_LINEAR);
  return out;
}

cv::Mat SegmentationResult::LabelsAt(cv::Size size) const {
  if (size == working_size || probabilities[0].empty()) return labels.clone();
  std::array<cv::Mat, kNumSegClasses> up;
  for (int c = 0; c < kNumSegClasses; ++c) {
    cv::resize(probabilities[c], up[c], size, 0, 0, cv::INTER_LINEAR);
  }
  cv::Mat window;
  cv::resize(window_probability, window, size, 0, 0, cv::INTER_LINEAR);
  return ArgmaxLabels(up, window);
}

cv::Mat ArgmaxLabels(const std::array<cv::Mat, kNumSegClasses>& probabilities,
                     const cv::Mat& window_probability) {
  const cv::Size size = probabilities[0].size();
  cv::Mat labels(size, CV_8U);
  const bool has_window = !window_probability.empty();
  for (int y = 0; y < size.height; ++y) {
    std::array<const float*, kNumSegClasses> rows;
    for (int c = 0; c < kNumSegClasses; ++c) rows[c] = probabilities[c].ptr<float>(y);
    const float* w = has_window ? window_probability.ptr<float>(y) : nullptr;
    uint8_t* out = labels.ptr<uint8_t>(y);
    for (int x = 0; x < size.width; ++x) {
      int best = 0;
      for (int c = 1; c < kNumSegClasses; ++c) {
        if (rows[c][x] > rows[best][x]) best = c;
      }
      if (best == static_cast<int>(SegClass::kFacade) && w != nullptr &&
          w[x] > 0.5f * rows[best][x]) {
        best = static_cast<int>(SegClass::kWindow);
      }
      out[x] = static_cast<uint8_t>(best);
    }
  }
  return labels;
}

void SnapProbabilitiesToEdges(const cv::Mat& guide_bgr, int radius, double eps,
                              std::span<cv::Mat> maps) {
  cv::Mat guide;
  guide_bgr.convertTo(guide, CV_32F, 1.0 / 255.0);
  cv::Ptr<cv::ximgproc::GuidedFilter> filter = cv::ximgproc::createGuidedFilter(guide, radius, eps);
  cv::Mat sum = cv::Mat::zeros(guide_bgr.size(), CV_32F);
  for (cv::Mat& m : maps) {
    cv::Mat up;
    cv::resize(m, up, guide_bgr.size(), 0, 0, cv::INTER_LINEAR);
    filter->filter(up, m);
    cv::max(m, 0.0, m);
    sum += m;
  }
  cv::max(sum, 1e-6, sum);
  for (cv::Mat& m : maps) cv::divide(m, sum, m);
}

cv::Vec3b SegClassColor(int label_id) {
  // BGR. Façade, sky, vegetation, window and ground follow LabelMeFacade's palette (building,
  // sky, vegetation, window, road) so overlays read like the dataset's own labels.
  switch (label_id) {
    case 1:
      return {0, 0, 128};
    case 2:
      return {128, 128, 0};
    case 3:
      return {0, 128, 255};
    case 4:
      return {0, 128, 0};
    case 5:
      return {0, 64, 128};
    case 6:
      return {128, 0, 0};
    default:
      return {0, 0, 0};
  }
}

cv::Mat DrawSegmentationOverlay(const cv::Mat& bgr, const cv::Mat& labels, double alpha) {
  cv::Mat colour(labels.size(), CV_8UC3);
  for (int y = 0; y < labels.rows; ++y) {
    const uint8_t* in = labels.ptr<uint8_t>(y);
    cv::Vec3b* out = colour.ptr<cv::Vec3b>(y);
    for (int x = 0; x < labels.cols; ++x) out[x] = SegClassColor(in[x]);
  }
  cv::Mat blended;
  cv::addWeighted(bgr, 1.0 - alpha, colour, alpha, 0.0, blended);
  return blended;
}

}  // namespace citypose
