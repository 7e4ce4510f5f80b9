#pragma once

// Candidate image columns for vertical building edges (paper §3.2.1): in the upright image,
// per-column sums of horizontal gradient magnitude over façade pixels that are not windows,
// thresholded with a Gamma distribution fitted to this image's column sums, then non-maximum
// suppression.
//
// Why a per-image Gamma fit: column sums are non-negative, right-skewed and scale with the
// photo's contrast and façade share, so a fixed threshold would keep every column of a sharp
// photo and none of a hazy one. The quantile at a fixed inlier probability keeps "the unusually
// strong columns of this photo". Windows are excluded because window frames are vertical edges
// that are not building corners (the map has no windows); off-façade pixels (sky, trees, cars,
// poles) are excluded because their edges are not in the model either.

#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "core/base/status.h"

namespace citypose {

struct ColumnEvidenceOptions {
  // A pixel counts as façade when p(façade) is at least this.
  double min_facade_probability = 0.5;
  // Gamma quantile: columns above it are candidates. 0.9 keeps about the top tenth of columns
  // before suppression (a 1024-px photo has 5-15 building edges).
  double inlier_probability = 0.9;
  // Column sums are smoothed over 2 * smooth_radius_px + 1 columns first: an edge blurred over
  // two columns should count once, at its centre.
  int smooth_radius_px = 1;
  // A candidate must be the maximum within this many columns either side.
  int nms_radius_px = 6;
  // The strongest this many survive (hypotheses grow with its square).
  int max_candidates = 14;
  // Window masks are grown by this much: a window's frame and reveal are façade in the labels
  // but carry the window's vertical edges.
  int window_dilation_px = 3;
  // Beyond the paper: the horizontal gradient of p(façade) itself (scaled to grey levels,
  // counted over all pixels) is added to the column sums. A building's silhouette against the
  // sky or against a farther, differently classified surface is exactly where p changes across
  // columns, while façade texture leaves p flat. 0 gives the paper's image-gradient evidence.
  double probability_gradient_weight = 1.0;

  bool IsValid(std::string* error) const;
};

struct ColumnEvidence {
  std::vector<double> sums;  // per column of the upright image, smoothed
  double gamma_shape = 0.0;  // method-of-moments fit over the columns with a positive sum
  double gamma_scale = 0.0;
  double threshold = 0.0;  // the quantile at inlier_probability
  // Candidate columns, ascending u (left to right), and their (smoothed) sums.
  std::vector<int> columns;
  std::vector<double> strengths;
};

// `upright_grey`: CV_8UC1 or CV_32FC1 upright image; `facade_probability`: CV_32FC1 of the same
// size; `window_mask`: CV_8UC1 (non-zero = window) or empty; `valid_mask`: CV_8UC1 (non-zero =
// inside the photo) or empty. InvalidArgument for bad options or mismatched inputs. An image
// with no façade gives no candidates (not an error).
StatusOr<ColumnEvidence> ComputeColumnEvidence(const cv::Mat& upright_grey,
                                               const cv::Mat& facade_probability,
                                               const cv::Mat& window_mask,
                                               const cv::Mat& valid_mask,
                                               const ColumnEvidenceOptions& options = {});

}  // namespace citypose
