#include "tools/eval/logistic_regression.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

namespace citypose::eval {
namespace {

double Sigmoid(double z) { return 1.0 / (1.0 + std::exp(-std::clamp(z, -50.0, 50.0))); }

}  // namespace

StatusOr<LogisticFit> FitLogisticRegression(const Eigen::MatrixXd& x, const std::vector<int>& y,
                                            const LogisticFitOptions& options) {
  const Eigen::Index n = x.rows();
  const Eigen::Index d = x.cols();
  if (n == 0 || d == 0) return InvalidArgumentError("logistic fit: no samples or no terms");
  if (static_cast<Eigen::Index>(y.size()) != n) {
    return InvalidArgumentError("logistic fit: one label per sample");
  }
  if (!x.allFinite()) return InvalidArgumentError("logistic fit: non-finite input");
  if (!(options.l2 >= 0.0) || options.max_iterations < 1) {
    return InvalidArgumentError("logistic fit: l2 >= 0 and max_iterations >= 1");
  }
  Eigen::VectorXd target(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (y[i] != 0 && y[i] != 1) return InvalidArgumentError("logistic fit: labels are 0 or 1");
    target[i] = y[i];
  }
  Eigen::VectorXd ridge = Eigen::VectorXd::Constant(d, options.l2 * static_cast<double>(n));
  ridge[0] = 0.0;
  LogisticFit fit;
  fit.weights = Eigen::VectorXd::Zero(d);
  for (int it = 0; it < options.max_iterations; ++it) {
    const Eigen::VectorXd z = x * fit.weights;
    Eigen::VectorXd p(n), w(n);
    for (Eigen::Index i = 0; i < n; ++i) {
      p[i] = Sigmoid(z[i]);
      w[i] = std::max(p[i] * (1.0 - p[i]), 1e-12);
    }
    const Eigen::VectorXd gradient =
        x.transpose() * (p - target) + ridge.cwiseProduct(fit.weights);
    Eigen::MatrixXd hessian = x.transpose() * w.asDiagonal() * x;
    hessian.diagonal() += ridge;
    hessian.diagonal().array() += 1e-9;  // a constant column alongside the bias, say
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(hessian);
    if (ldlt.info() != Eigen::Success) {
      return InvalidArgumentError("logistic fit: the Hessian cannot be solved");
    }
    const Eigen::VectorXd step = ldlt.solve(gradient);
    if (!step.allFinite()) return InvalidArgumentError("logistic fit: the Newton step diverged");
    fit.weights -= step;
    fit.iterations = it + 1;
    if (step.norm() < options.tolerance) break;
  }
  const Eigen::VectorXd z = x * fit.weights;
  double loss = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double p = std::clamp(Sigmoid(z[i]), 1e-15, 1.0 - 1e-15);
    loss -= target[i] * std::log(p) + (1.0 - target[i]) * std::log(1.0 - p);
  }
  fit.mean_log_loss = loss / static_cast<double>(n);
  return fit;
}

}  // namespace citypose::eval
