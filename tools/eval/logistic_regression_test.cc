#include "tools/eval/logistic_regression.h"

#include <gtest/gtest.h>

#include <random>

namespace citypose::eval {
namespace {

TEST(FitLogisticRegression, RecoversTheWeightsItWasSampledFrom) {
  std::mt19937 rng(7);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const int n = 20000;
  Eigen::MatrixXd x(n, 3);
  std::vector<int> y(n);
  const Eigen::Vector3d truth(-0.5, 2.0, -1.0);
  for (int i = 0; i < n; ++i) {
    x.row(i) << 1.0, normal(rng), normal(rng);
    const double p = 1.0 / (1.0 + std::exp(-x.row(i).dot(truth)));
    y[i] = uniform(rng) < p ? 1 : 0;
  }
  LogisticFitOptions options;
  options.l2 = 0.0;
  StatusOr<LogisticFit> fit = FitLogisticRegression(x, y, options);
  ASSERT_TRUE(fit.ok()) << fit.status().ToString();
  EXPECT_NEAR(fit->weights[0], truth[0], 0.08);
  EXPECT_NEAR(fit->weights[1], truth[1], 0.1);
  EXPECT_NEAR(fit->weights[2], truth[2], 0.08);
  EXPECT_GT(fit->mean_log_loss, 0.0);
  EXPECT_LT(fit->mean_log_loss, std::log(2.0));
}

TEST(FitLogisticRegression, SeparableDataStaysFiniteWithTheRidge) {
  Eigen::MatrixXd x(4, 2);
  x << 1, -2, 1, -1, 1, 1, 1, 2;
  const std::vector<int> y = {0, 0, 1, 1};
  StatusOr<LogisticFit> fit = FitLogisticRegression(x, y);
  ASSERT_TRUE(fit.ok()) << fit.status().ToString();
  EXPECT_TRUE(fit->weights.allFinite());
  EXPECT_GT(fit->weights[1], 0.5);
  EXPECT_NEAR(fit->weights[0], 0.0, 1e-6);  // symmetric data: no bias
}

TEST(FitLogisticRegression, RejectsBadInput) {
  Eigen::MatrixXd x(2, 2);
  x << 1, 0, 1, 1;
  EXPECT_FALSE(FitLogisticRegression(x, {0}).ok());        // one label per sample
  EXPECT_FALSE(FitLogisticRegression(x, {0, 2}).ok());     // labels are 0 or 1
  EXPECT_FALSE(FitLogisticRegression(Eigen::MatrixXd(0, 2), {}).ok());
  x(1, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(FitLogisticRegression(x, {0, 1}).ok());
}

}  // namespace
}  // namespace citypose::eval
