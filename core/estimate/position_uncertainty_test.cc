#include "core/estimate/position_uncertainty.h"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <string>

namespace citypose {
namespace {

// L(p) = c + b.p - 0.5 p^T A p sampled on the stencil: central differences are exact for a
// quadratic, so the curvature must be A to rounding.
TEST(PositionUncertaintyTest, CurvatureFromStencilIsExactForAQuadratic) {
  Eigen::Matrix2d a;
  a << 40.0, -12.0, -12.0, 9.0;
  const Eigen::Vector2d b(3.0, -1.5);
  for (double h : {0.25, 1.0, 2.0}) {
    LikelihoodStencil f;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        const Eigen::Vector2d p = h * Eigen::Vector2d(i - 1, j - 1);
        f[i][j] = -1234.5 + b.dot(p) - 0.5 * p.dot(a * p);
      }
    }
    const Eigen::Matrix2d c = CurvatureFromStencil(f, h);
    EXPECT_NEAR((c - a).norm(), 0.0, 1e-9) << "h " << h << "\n" << c;
  }
}

TEST(PositionUncertaintyTest, NonFiniteSamplesGiveNoInformation) {
  LikelihoodStencil f = {{-1, -1, -1}, {-1, 0, -1}, {-1, -1, -1}};
  EXPECT_GT(CurvatureFromStencil(f, 1.0).norm(), 0.0);
  f[0][2] = -std::numeric_limits<double>::infinity();
  EXPECT_EQ(CurvatureFromStencil(f, 1.0), Eigen::Matrix2d::Zero());
  f[0][2] = std::nan("");
  EXPECT_EQ(CurvatureFromStencil(f, 1.0), Eigen::Matrix2d::Zero());
  f[0][2] = -1.0;
  EXPECT_EQ(CurvatureFromStencil(f, 0.0), Eigen::Matrix2d::Zero());
}

TEST(PositionUncertaintyTest, CovarianceCombinesThePhotoTheFixAndTheFloor) {
  PositionUncertaintyCalibration calibration;
  calibration.temperature = 100.0;
  calibration.floor_m = 0.2;
  // No curvature: the fix's accuracy (plus the floor) in every direction.
  Eigen::Matrix2d cov = PositionCovariance(Eigen::Matrix2d::Zero(), 10.0, calibration);
  EXPECT_NEAR(cov(0, 0), 100.0 + 0.04, 1e-9);
  EXPECT_NEAR(cov(1, 1), 100.0 + 0.04, 1e-9);
  EXPECT_NEAR(cov(0, 1), 0.0, 1e-12);
  // Curvature 1e4 east only (tempered: 100 nats/m^2): 1 / (100 + 0.01) east, the fix north.
  Eigen::Matrix2d curvature = Eigen::Matrix2d::Zero();
  curvature(0, 0) = 1e4;
  cov = PositionCovariance(curvature, 10.0, calibration);
  EXPECT_NEAR(cov(0, 0), 1.0 / (100.0 + 0.01) + 0.04, 1e-9);
  EXPECT_NEAR(cov(1, 1), 100.0 + 0.04, 1e-9);
  // A negative curvature (a saddle, or the winner not quite at the top) is no information,
  // not negative variance.
  curvature(1, 1) = -5e3;
  const Eigen::Matrix2d saddle = PositionCovariance(curvature, 10.0, calibration);
  EXPECT_NEAR((saddle - cov).norm(), 0.0, 1e-9);
  // A higher temperature trusts the photo less.
  calibration.temperature = 1000.0;
  EXPECT_GT(PositionCovariance(curvature, 10.0, calibration)(0, 0), cov(0, 0));
  // The fix bounds a direction the photo does not constrain; a bad accuracy falls back to 10 m.
  EXPECT_NEAR(PositionCovariance(Eigen::Matrix2d::Zero(), 3.0, calibration)(1, 1), 9.0 + 0.04,
              1e-9);
  EXPECT_NEAR(PositionCovariance(Eigen::Matrix2d::Zero(), std::nan(""), calibration)(1, 1),
              100.0 + 0.04, 1e-9);
}

TEST(PositionUncertaintyTest, EllipseAxesAndHeading) {
  Eigen::Matrix2d cov;
  cov << 9.0, 0.0, 0.0, 1.0;  // long east-west
  ErrorEllipse e = EllipseFromCovariance(cov);
  EXPECT_NEAR(e.semi_major_m, 3.0, 1e-9);
  EXPECT_NEAR(e.semi_minor_m, 1.0, 1e-9);
  EXPECT_NEAR(e.major_axis_heading_deg, 90.0, 1e-9);
  cov << 1.0, 0.0, 0.0, 4.0;  // long north-south
  e = EllipseFromCovariance(cov);
  EXPECT_NEAR(e.semi_major_m, 2.0, 1e-9);
  EXPECT_NEAR(std::fmod(e.major_axis_heading_deg + 1.0, 180.0) - 1.0, 0.0, 1e-9);
  // Major axis along north-east (heading 45): rotate diag(4, 1) by 45 degrees.
  const double s = std::sqrt(0.5);
  Eigen::Matrix2d r;
  r << s, -s, s, s;
  cov = r * Eigen::Vector2d(4.0, 1.0).asDiagonal() * r.transpose();
  e = EllipseFromCovariance(cov);
  EXPECT_NEAR(e.semi_major_m, 2.0, 1e-9);
  EXPECT_NEAR(e.semi_minor_m, 1.0, 1e-9);
  EXPECT_NEAR(e.major_axis_heading_deg, 45.0, 1e-6);
  EXPECT_GE(e.major_axis_heading_deg, 0.0);
  EXPECT_LT(e.major_axis_heading_deg, 180.0);
}

TEST(PositionUncertaintyTest, MahalanobisDistance) {
  Eigen::Matrix2d cov;
  cov << 4.0, 0.0, 0.0, 1.0;
  EXPECT_NEAR(MahalanobisSquared({2.0, 0.0}, cov), 1.0, 1e-12);
  EXPECT_NEAR(MahalanobisSquared({0.0, 2.0}, cov), 4.0, 1e-12);
  EXPECT_TRUE(std::isinf(MahalanobisSquared({1.0, 0.0}, Eigen::Matrix2d::Zero())));
}

TEST(PositionUncertaintyTest, CalibrationChecks) {
  std::string why;
  EXPECT_TRUE(PositionUncertaintyCalibration().IsValid(&why)) << why;
  PositionUncertaintyCalibration c;
  c.temperature = 0.0;
  EXPECT_FALSE(c.IsValid(&why));
  EXPECT_NE(why.find("temperature"), std::string::npos);
  c = {};
  c.floor_m = -0.1;
  EXPECT_FALSE(c.IsValid(&why));
  c.floor_m = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(c.IsValid(nullptr));
}

}  // namespace
}  // namespace citypose
