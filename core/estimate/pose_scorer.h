#pragma once

// The pose likelihood of paper §3.2.2, eq. 10: log p(façade) summed over the pixels the model
// covers, log(1 - p(façade)) over the rest, evaluated in the upright image.
//
// Why per-column prefix sums: in the upright image an extruded 2.5D model seen from eye height
// covers, in each column, one interval from the nearest wall's foot up to the highest roof edge
// in that column's vertical plane (DESIGN.md §1). With D = log p - log(1 - p) and its prefix
// sums P per column,
//
//   L = sum_columns [ sum_rows log(1 - p) + P(bottom) - P(top) ],
//
// the first term does not depend on the pose, and a hypothesis costs one 2D ray cast per
// column (FacadeIndex::CastColumns) plus two look-ups, instead of a rendered mask. The interval
// ends are fractional rows and P is interpolated linearly between pixel borders, so L is
// continuous in the pose and the local refinement can follow it.
//
// Each pixel counts once, as eq. 10 has it. A robust per-column version (a column's shortfall d
// from its best possible sum counted as c log(1 + d / c), so that one badly segmented column
// cannot outvote the rest) was measured and not kept: c = 100 nats lost 3 / 4 / 1 points within
// 1 / 2 / 4 m at the true rotation (100 Lower East Side validation renders), and c = 300-3000
// stayed within two points of eq. 10 there and in Heidelberg, with no consistent gain: the
// misses seem to be regions the classifier gets wrong over many columns, not single columns.
// The same on the rows below the horizon alone (where the Lower East Side misses lose most):
// c = 30 and 100 nats stayed within two points of eq. 10 in both cities.
//
// A term for the model's vertical edges was measured and not kept: w * log(min(3, s / s_q) +
// 0.05) added per column where the nearest façade changes, s the photo's column evidence within
// 4 px (column_evidence.h) and s_q its Gamma quantile. On the validation misses 1 m or more off
// (a temporary diagnostic, the true rotation) the truth scored higher by it than the answer in
// 15 of 22 Heidelberg and 17 of 22 Lower East Side scenes. But in the search the 400 validation
// renders' most likely positions at the true rotation moved within a point for w <= 300 nats
// (w = 30 / 100 / 300 / 1000: 76.2 / 82.5 / 87.0, 77.5 / 83.2 / 86.2, 76.5 / 83.2 / 86.5,
// 74.2 / 81.0 / 85.8 % within 1 / 2 / 4 m against 76.5 / 82.8 / 86.8); Localize() at w = 300
// gained 0.8 / 1.2 / 1.5 points unrefitted, but the 100 Manhattan fitting renders lost 4 points
// within 1 m at the true rotation (150 Monaco: +0.7 / -0.7 / +0.7).
//
// Roofs (eq. 12) are not modelled: from 1.6 m the flat roofs of a 2.5D model are not visible,
// so p(roof) would only add a term that is zero for every hypothesis.
//
// Thread-safety: immutable after Create(); Score() is const and may run concurrently.

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/geo/camera.h"
#include "core/map/facade_index.h"

namespace citypose {

struct PoseScorerOptions {
  // Columns scored: every column_step_px-th of the upright image (stride multiplies this in
  // Score). 2 px at 1024 wide: 512 rays, and the likelihood still resolves 0.1 deg of yaw.
  int column_step_px = 2;
  // p(façade) is clamped to [min_probability, 1 - min_probability]: a classifier that is sure
  // and wrong on a few pixels must not veto a pose. 0.005, 0.01 and 0.04 were measured with the
  // shipped patch classifier (citypose-eval-translation, true rotation, two or four sets of 100
  // validation renders): within a point or two of 0.02 either way, no consistent gain. A
  // constant b added to log p - log(1 - p) (a prior for or against the model covering a pixel)
  // lost: b = +0.2 gave 75.8 / 80.8 / 84.5 % at the true rotation and 65.0 / 74.5 / 80.0 % for
  // Localize() within 1 / 2 / 4 m, b = -0.2 71.5 / 79.8 / 85.8 and 63.8 / 74.2 / 80.8 %, against
  // 76.5 / 82.8 / 86.8 and 67.5 / 76.2 / 82.5 % (the 4 validation sets pooled). Sharpening or
  // flattening p first (p^k / (p^k + (1 - p)^k), before the clamp) did not help either: k = 2
  // gave 76.8 / 82.2 / 87.0 and 66.8 / 77.5 / 83.2 %, k = 0.6 76.2 / 82.8 / 86.5 and 66.0 /
  // 73.5 / 80.0 % (confidence not refitted).
  double min_probability = 0.02;
  double max_distance_m = 400.0;
  // Weight of the pixels below the horizon (upright rows under cy): the wall feet and the ground.
  // A classifier's façade/ground boundary is far noisier than its skyline (measured on rendered
  // scenes: +-10 px against +-2 px), and the foot row moves only ~f c / d^2 px per metre of
  // distance, so noisy feet pull the position by metres. 1 = eq. 10 as published.
  double below_horizon_weight = 1.0;

  bool IsValid(std::string* error) const;
};

class PoseScorer {
 public:
  // `facade_probability`: CV_32FC1 in the upright view (camera's size); `valid_mask`: CV_8UC1,
  // non-zero where the upright pixel comes from the photo (others contribute to no term), or
  // empty (all valid). InvalidArgument for mismatched inputs or options.
  static StatusOr<PoseScorer> Create(const cv::Mat& facade_probability, const cv::Mat& valid_mask,
                                     const PinholeCamera& upright_camera, double camera_height_m,
                                     const PoseScorerOptions& options = {});

  // Eq. 10 for an upright camera at `position` (ENU, height camera_height_m) with heading
  // `heading_rad` (clockwise from north), over every stride-th scored column, scaled by the
  // stride so strides are comparable (an estimate of the full sum).
  //
  // row_shift_px and row_slope move every column's model interval by
  // row_shift_px + row_slope * (u - cx) rows: to first order what a small pitch (shift =
  // fy * tan(dpitch)) and roll (slope = -droll) error of the upright view does, so the
  // refinement can absorb the orientation stage's residual tilt without re-warping the photo.
  double Score(const FacadeIndex& index, const Eigen::Vector2d& position, double heading_rad,
               int stride = 1, double row_shift_px = 0.0, double row_slope = 0.0) const;

  // The per-column model interval [top, bottom) in fractional rows of `casts` as Score uses it
  // (exposed for tests and overlays); empty (top >= bottom) when the column sees no model.
  void ColumnInterval(const ColumnCast& cast, double* top, double* bottom) const;

  // The largest value Score could take (stride 1): every pixel on its likelier side. The
  // deficit of a pose, (UpperBound() - Score()) / width, is how much of the photo its model
  // leaves unexplained, whatever the photo's content.
  double UpperBound() const { return upper_bound_; }

  int num_columns() const { return static_cast<int>(columns_.size()); }
  const std::vector<int>& columns() const { return columns_; }
  const PinholeCamera& camera() const { return camera_; }

 private:
  PoseScorer() = default;
  // Integral of D over rows [-0.5, y] of scored column k (linear within a pixel).
  double Prefix(int k, double y) const;

  PinholeCamera camera_;
  double camera_height_m_ = 1.6;
  PoseScorerOptions options_;
  std::vector<int> columns_;     // upright u of each scored column
  std::vector<double> slopes_;   // (u - cx) / fx
  std::vector<double> prefix_;   // per scored column, height + 1 values
  std::vector<double> outside_;  // per scored column, sum of log(1 - p) over valid rows
  double upper_bound_ = 0.0;
};

}  // namespace citypose
