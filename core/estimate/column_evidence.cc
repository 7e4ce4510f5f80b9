#include "core/estimate/column_evidence.h"

#include <algorithm>
#include <boost/math/distributions/gamma.hpp>
#include <cmath>
#include <numeric>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace citypose {

bool ColumnEvidenceOptions::IsValid(std::string* error) const {
  const auto fail = [error](const char* why) {
    if (error != nullptr) *error = why;
    return false;
  };
  if (!(min_facade_probability >= 0.0 && min_facade_probability <= 1.0)) {
    return fail("column min_facade_probability must be in [0, 1]");
  }
  if (!(inlier_probability > 0.0 && inlier_probability < 1.0)) {
    return fail("column inlier_probability must be in (0, 1)");
  }
  if (smooth_radius_px < 0 || smooth_radius_px > 20) return fail("smooth_radius_px in [0, 20]");
  if (nms_radius_px < 1 || nms_radius_px > 200) return fail("nms_radius_px in [1, 200]");
  if (max_candidates < 2 || max_candidates > 64) return fail("max_candidates in [2, 64]");
  if (window_dilation_px < 0 || window_dilation_px > 20)
    return fail("window_dilation_px in [0, 20]");
  if (!(probability_gradient_weight >= 0.0 && probability_gradient_weight <= 100.0)) {
    return fail("probability_gradient_weight in [0, 100]");
  }
  return true;
}

StatusOr<ColumnEvidence> ComputeColumnEvidence(const cv::Mat& upright_grey,
                                               const cv::Mat& facade_probability,
                                               const cv::Mat& window_mask,
                                               const cv::Mat& valid_mask,
                                               const ColumnEvidenceOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError(error);
  if (upright_grey.empty() || upright_grey.channels() != 1 ||
      (upright_grey.depth() != CV_8U && upright_grey.depth() != CV_32F)) {
    return InvalidArgumentError("column evidence needs a CV_8UC1 or CV_32FC1 grey image");
  }
  const cv::Size size = upright_grey.size();
  if (facade_probability.type() != CV_32FC1 || facade_probability.size() != size) {
    return InvalidArgumentError("façade probability must be CV_32FC1 of the image's size");
  }
  for (const cv::Mat* m : {&window_mask, &valid_mask}) {
    if (!m->empty() && (m->type() != CV_8UC1 || m->size() != size)) {
      return InvalidArgumentError("window and valid masks must be CV_8UC1 of the image's size");
    }
  }
  cv::Mat grey;
  upright_grey.convertTo(grey, CV_32F);
  cv::Mat gx;
  cv::Sobel(grey, gx, CV_32F, 1, 0, 3);
  // The mask: façade, not window, inside the photo (and not on the photo's warped border,
  // where the replicated border still bends gradients).
  cv::Mat mask = facade_probability >= options.min_facade_probability;
  if (!window_mask.empty()) {
    cv::Mat windows = window_mask != 0;
    if (options.window_dilation_px > 0) {
      const int k = 2 * options.window_dilation_px + 1;
      cv::dilate(windows, windows, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)));
    }
    mask.setTo(0, windows);
  }
  if (!valid_mask.empty()) {
    cv::Mat eroded;
    cv::erode(valid_mask, eroded, cv::Mat(), cv::Point(-1, -1), 2);
    mask.setTo(0, eroded == 0);
  }
  cv::Mat px;
  if (options.probability_gradient_weight > 0.0) {
    // Scaled like a grey-level Sobel response: a 0 -> 1 step in p counts as a 255 step in grey.
    cv::Sobel(facade_probability, px, CV_32F, 1, 0, 3, 255.0 * options.probability_gradient_weight);
  }
  const cv::Mat* valid = valid_mask.empty() ? nullptr : &valid_mask;
  std::vector<double> raw(size.width, 0.0);
  for (int v = 0; v < size.height; ++v) {
    const float* g = gx.ptr<float>(v);
    const uint8_t* m = mask.ptr<uint8_t>(v);
    const float* q = px.empty() ? nullptr : px.ptr<float>(v);
    const uint8_t* in = valid == nullptr ? nullptr : valid->ptr<uint8_t>(v);
    for (int u = 0; u < size.width; ++u) {
      if (m[u] != 0) raw[u] += std::abs(g[u]);
      // The photo's own border is no silhouette: only where the pixel and its neighbours are
      // inside the photo.
      if (q != nullptr && (in == nullptr || (in[u] != 0 && u > 0 && u + 1 < size.width &&
                                             in[u - 1] != 0 && in[u + 1] != 0))) {
        raw[u] += std::abs(q[u]);
      }
    }
  }
  ColumnEvidence out;
  out.sums.assign(size.width, 0.0);
  for (int u = 0; u < size.width; ++u) {
    double s = 0.0;
    int n = 0;
    for (int k = -options.smooth_radius_px; k <= options.smooth_radius_px; ++k) {
      const int w = u + k;
      if (w < 0 || w >= size.width) continue;
      s += raw[w];
      ++n;
    }
    out.sums[u] = s / n;
  }
  // Method-of-moments Gamma fit over the columns that see façade at all (a column of pure sky
  // is a structural zero, not a weak edge).
  double mean = 0.0;
  int n = 0;
  for (double s : out.sums) {
    if (s > 0.0) {
      mean += s;
      ++n;
    }
  }
  if (n < 8) return out;
  mean /= n;
  double var = 0.0;
  for (double s : out.sums) {
    if (s > 0.0) var += (s - mean) * (s - mean);
  }
  var /= (n - 1);
  if (!(mean > 0.0 && var > 0.0)) return out;
  out.gamma_shape = mean * mean / var;
  out.gamma_scale = var / mean;
  // Boost.Math reports domain errors through its policy; with a positive finite shape and scale
  // and p in (0, 1) the quantile cannot fail, but keep exceptions from crossing our API anyway.
  try {
    const boost::math::gamma_distribution<double> gamma(out.gamma_shape, out.gamma_scale);
    out.threshold = boost::math::quantile(gamma, options.inlier_probability);
  } catch (const std::exception&) {
    return InternalError("Gamma quantile failed for the column sums");
  }
  // Local maxima above the threshold (ties: the leftmost), strongest first.
  std::vector<int> peaks;
  for (int u = 0; u < size.width; ++u) {
    const double s = out.sums[u];
    if (s <= out.threshold) continue;
    bool is_max = true;
    for (int k = -options.nms_radius_px; k <= options.nms_radius_px && is_max; ++k) {
      const int w = u + k;
      if (k == 0 || w < 0 || w >= size.width) continue;
      if (out.sums[w] > s || (out.sums[w] == s && w < u)) is_max = false;
    }
    if (is_max) peaks.push_back(u);
  }
  std::sort(peaks.begin(), peaks.end(), [&](int a, int b) { return out.sums[a] > out.sums[b]; });
  if (static_cast<int>(peaks.size()) > options.max_candidates) {
    peaks.resize(options.max_candidates);
  }
  std::sort(peaks.begin(), peaks.end());
  out.columns = peaks;
  for (int u : peaks) out.strengths.push_back(out.sums[u]);
  return out;
}

}  // namespace citypose
