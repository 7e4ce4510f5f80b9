#include "core/estimate/pose_scorer.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace citypose {

bool PoseScorerOptions::IsValid(std::string* error) const {
  const auto fail = [error](const char* why) {
    if (error != nullptr) *error = why;
    return false;
  };
  if (column_step_px < 1 || column_step_px > 64) return fail("scorer column_step_px in [1, 64]");
  if (!(min_probability > 0.0 && min_probability < 0.5)) {
    return fail("scorer min_probability in (0, 0.5)");
  }
  if (!(max_distance_m > 0.0)) return fail("scorer max_distance_m must be > 0");
  if (!(below_horizon_weight >= 0.0 && below_horizon_weight <= 1.0)) {
    return fail("scorer below_horizon_weight in [0, 1]");
  }
  return true;
}

StatusOr<PoseScorer> PoseScorer::Create(const cv::Mat& facade_probability,
                                        const cv::Mat& valid_mask,
                                        const PinholeCamera& upright_camera, double camera_height_m,
                                        const PoseScorerOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError(error);
  if (!upright_camera.IsValid(&error)) return InvalidArgumentError("camera: " + error);
  const cv::Size size(upright_camera.width, upright_camera.height);
  if (facade_probability.type() != CV_32FC1 || facade_probability.size() != size) {
    return InvalidArgumentError("scorer: façade probability must be CV_32FC1 of the camera size");
  }
  if (!valid_mask.empty() && (valid_mask.type() != CV_8UC1 || valid_mask.size() != size)) {
    return InvalidArgumentError("scorer: valid mask must be CV_8UC1 of the camera size");
  }
  if (!std::isfinite(camera_height_m)) return InvalidArgumentError("camera height not finite");
  PoseScorer s;
  s.camera_ = upright_camera;
  s.camera_height_m_ = camera_height_m;
  s.options_ = options;
  for (int u = 0; u < size.width; u += options.column_step_px) {
    s.columns_.push_back(u);
    s.slopes_.push_back((u - upright_camera.cx) / upright_camera.fx);
  }
  const int h = size.height;
  const int n = static_cast<int>(s.columns_.size());
  s.prefix_.assign(static_cast<size_t>(n) * (h + 1), 0.0);
  s.outside_.assign(n, 0.0);
  const float lo = static_cast<float>(options.min_probability);
  const float hi = static_cast<float>(1.0 - options.min_probability);
  // Two logs per pixel dominated Create(); p quantised to 1/4096 changes eq. 10 by far less
  // than any classifier's calibration error.
  constexpr int kLevels = 4096;
  std::vector<double> lut_out(kLevels + 1), lut_d(kLevels + 1);
  for (int i = 0; i <= kLevels; ++i) {
    const double q = std::clamp(static_cast<double>(i) / kLevels, static_cast<double>(lo),
                                static_cast<double>(hi));
    lut_out[i] = std::log1p(-q);
    lut_d[i] = std::log(q) - lut_out[i];
  }
  // Row-major pass (cache-friendly reads), accumulating into each column's prefix array.
  std::vector<double> running(n, 0.0);
  for (int v = 0; v < h; ++v) {
    const float* p = facade_probability.ptr<float>(v);
    const uint8_t* m = valid_mask.empty() ? nullptr : valid_mask.ptr<uint8_t>(v);
    const double w = v > upright_camera.cy ? options.below_horizon_weight : 1.0;
    for (int k = 0; k < n; ++k) {
      const int u = s.columns_[k];
      double d = 0.0;
      if (m == nullptr || m[u] != 0) {
        const float q = std::clamp(p[u], 0.0f, 1.0f);
        const int i = static_cast<int>(q * kLevels + 0.5f);
        const double log_out = w * lut_out[i];
        d = w * lut_d[i];
        s.outside_[k] += log_out;
        s.upper_bound_ += std::max(log_out, log_out + d);
      }
      running[k] += d;
      s.prefix_[static_cast<size_t>(k) * (h + 1) + v + 1] = running[k];
    }
  }
  s.upper_bound_ *= options.column_step_px;
  return s;
}

double PoseScorer::Prefix(int k, double y) const {
  const int h = camera_.height;
  const double* p = &prefix_[static_cast<size_t>(k) * (h + 1)];
  const double x = y + 0.5;  // pixel v covers [v - 0.5, v + 0.5): x in [0, h]
  if (!(x > 0.0)) return 0.0;
  if (x >= h) return p[h];
  const int i = static_cast<int>(x);
  return p[i] + (x - i) * (p[i + 1] - p[i]);
}

void PoseScorer::ColumnInterval(const ColumnCast& cast, double* top, double* bottom) const {
  if (!cast.nearest.has_value() || !std::isfinite(cast.top_tan)) {
    *top = 0.0;
    *bottom = 0.0;
    return;
  }
  *top = camera_.cy - camera_.fy * cast.top_tan;
  *bottom = camera_.cy - camera_.fy * cast.foot_tan;
}

double PoseScorer::Score(const FacadeIndex& index, const Eigen::Vector2d& position,
                         double heading_rad, int stride, double row_shift_px,
                         double row_slope) const {
  if (stride < 1) stride = 1;
  const Eigen::Vector2d forward(std::sin(heading_rad), std::cos(heading_rad));
  const Eigen::Vector2d right(std::cos(heading_rad), -std::sin(heading_rad));
  std::vector<double> slopes;
  const std::vector<double>* use = &slopes_;
  if (stride > 1) {
    for (size_t k = 0; k < slopes_.size(); k += stride) slopes.push_back(slopes_[k]);
    use = &slopes;
  }
  std::vector<ColumnCast> casts;
  index.CastColumns(position, forward, right, *use, camera_height_m_, options_.max_distance_m,
                    &casts);
  double total = 0.0;
  for (size_t j = 0; j < casts.size(); ++j) {
    const int k = static_cast<int>(j) * stride;
    total += outside_[k];
    double top = 0.0;
    double bottom = 0.0;
    ColumnInterval(casts[j], &top, &bottom);
    if (bottom > top) {
      const double shift = row_shift_px + row_slope * (columns_[k] - camera_.cx);
      total += Prefix(k, bottom + shift) - Prefix(k, top + shift);
    }
  }
  return total * stride * options_.column_step_px;
}

}  // namespace citypose
