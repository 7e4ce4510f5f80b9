#pragma once

// Binary logistic regression by Newton's method (iteratively reweighted least squares), for
// fitting the translation confidence (core/estimate/translation_confidence.h) to evaluation
// runs. Column 0 of the design matrix is taken as the bias and is not regularised.

#include <Eigen/Core>
#include <vector>

#include "core/base/status.h"

namespace citypose::eval {

struct LogisticFitOptions {
  // Ridge penalty l2 * n * |w[1:]|^2 / 2: keeps the weights finite on separable data and
  // shrinks terms the data say little about. 0.01 barely moves well-determined weights.
  double l2 = 0.01;
  int max_iterations = 50;
  double tolerance = 1e-10;  // on the Newton step's norm
};

struct LogisticFit {
  Eigen::VectorXd weights;
  double mean_log_loss = 0.0;  // nats per sample, without the penalty
  int iterations = 0;
};

// x: one row per sample; y: 0 or 1 per sample. InvalidArgument for mismatched sizes, no
// samples, non-finite inputs, or a Hessian that cannot be solved.
StatusOr<LogisticFit> FitLogisticRegression(const Eigen::MatrixXd& x, const std::vector<int>& y,
                                            const LogisticFitOptions& options = {});

}  // namespace citypose::eval
