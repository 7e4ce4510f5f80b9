#include "core/estimate/position_uncertainty.h"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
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

// Samples inside a building are missing: each is replaced by its mirror through the centre,
// exact for a quadratic with its maximum at the centre; with a sample and its mirror both
// missing, only what they measure is lost.
TEST(PositionUncertaintyTest, MissingSamplesAreMirroredOrGiveNoInformation) {
  Eigen::Matrix2d a;
  a << 30.0, 8.0, 8.0, 12.0;
  LikelihoodStencil f;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      const Eigen::Vector2d p(i - 1.0, j - 1.0);
      f[i][j] = -50.0 - 0.5 * p.dot(a * p);  // maximum at the centre
    }
  }
  const double nan = std::nan("");
  LikelihoodStencil g;
  std::copy(&f[0][0], &f[0][0] + 9, &g[0][0]);
  g[2][1] = nan;                                       // east
  g[0][0] = -std::numeric_limits<double>::infinity();  // south-west
  EXPECT_NEAR((CurvatureFromStencil(g, 1.0) - a).norm(), 0.0, 1e-9);
  // East and west both missing: no east-west information, north-south kept.
  g[0][1] = nan;
  Eigen::Matrix2d c = CurvatureFromStencil(g, 1.0);
  EXPECT_EQ(c(0, 0), 0.0);
  EXPECT_NEAR(c(1, 1), a(1, 1), 1e-9);
  EXPECT_NEAR(c(0, 1), a(0, 1), 1e-9);  // the diagonals are still there (one mirrored)
  // A diagonal and its mirror missing: no cross term.
  std::copy(&f[0][0], &f[0][0] + 9, &g[0][0]);
  g[2][2] = g[0][0] = nan;
  c = CurvatureFromStencil(g, 1.0);
  EXPECT_EQ(c(0, 1), 0.0);
  EXPECT_NEAR(c(0, 0), a(0, 0), 1e-9);
  // No centre or no step: nothing.
  std::copy(&f[0][0], &f[0][0] + 9, &g[0][0]);
  g[1][1] = nan;
  EXPECT_EQ(CurvatureFromStencil(g, 1.0), Eigen::Matrix2d::Zero());
  EXPECT_EQ(CurvatureFromStencil(f, 0.0), Eigen::Matrix2d::Zero());
  EXPECT_TRUE(CurvatureFromStencil(f, 1.0).allFinite());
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

// One wall along a 30-degree line (heading 30): eq. 10 pins the distance to it (across) and not
// the position along it. The corrected position takes the most likely one's across coordinate
// and keeps the sensor's along; its covariance is the fix's sigma along.
TEST(PositionUncertaintyTest, RidgeCorrectionMovesAcrossTheRidgeOnly) {
  const double a = 30.0 * std::numbers::pi / 180.0;
  const Eigen::Vector2d along(std::sin(a), std::cos(a));  // (east, north)
  const Eigen::Vector2d across(std::cos(a), -std::sin(a));
  const Eigen::Matrix2d ridge =
      5000.0 * across * across.transpose() + 20.0 * along * along.transpose();
  PositionUncertaintyCalibration calibration;
  calibration.temperature = 1000.0;
  calibration.floor_m = 0.3;
  const RidgeCorrectionOptions options;
  const Eigen::Vector2d sensor(2.0, -1.0);
  const Eigen::Vector2d most_likely = sensor + 3.0 * across + 8.0 * along;
  const RidgeCorrection r =
      CorrectAcrossRidge(sensor, most_likely, ridge, 0.3, 10.0, calibration, options);
  ASSERT_TRUE(r.applies);
  EXPECT_NEAR(std::abs(r.across.dot(across)), 1.0, 1e-12);
  EXPECT_NEAR((r.position - (sensor + 3.0 * across)).norm(), 0.0, 1e-9);
  // Along: the fix's 10 m and the floor; across: the photo's 1 / (5000 / 1000) and the floor.
  EXPECT_NEAR(along.dot(r.covariance * along), 100.0 + 0.09, 1e-9);
  EXPECT_NEAR(across.dot(r.covariance * across), 1.0 / 5.0 + 0.09, 1e-9);
  EXPECT_NEAR(along.dot(r.covariance * across), 0.0, 1e-9);

  // A peak (both directions pinned) is the gate's decision, not a ridge.
  const Eigen::Matrix2d peak =
      5000.0 * across * across.transpose() + 2000.0 * along * along.transpose();
  EXPECT_FALSE(
      CorrectAcrossRidge(sensor, most_likely, peak, 0.3, 10.0, calibration, options).applies);
  // A ridge the photo pins less than 10x better than the fix: 50 / 1000 < 10 / 10^2.
  const Eigen::Matrix2d faint = 50.0 * across * across.transpose();
  const RidgeCorrection none =
      CorrectAcrossRidge(sensor, most_likely, faint, 0.3, 10.0, calibration, options);
  EXPECT_FALSE(none.applies);
  EXPECT_EQ(none.position, sensor);
  // ... but enough for a fix that claims 50 m.
  EXPECT_TRUE(
      CorrectAcrossRidge(sensor, most_likely, faint, 0.3, 50.0, calibration, options).applies);
  // Under the least confidence (0.2), or no confidence at all: the sensor position.
  EXPECT_FALSE(
      CorrectAcrossRidge(sensor, most_likely, ridge, 0.19, 10.0, calibration, options).applies);
  EXPECT_FALSE(
      CorrectAcrossRidge(sensor, most_likely, ridge, std::nan(""), 10.0, calibration, options)
          .applies);
  // Off, or inputs that are not finite: the sensor position.
  RidgeCorrectionOptions off;
  off.enabled = false;
  EXPECT_FALSE(CorrectAcrossRidge(sensor, most_likely, ridge, 0.3, 10.0, calibration, off).applies);
  Eigen::Matrix2d nan = ridge;
  nan(0, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(
      CorrectAcrossRidge(sensor, most_likely, nan, 0.3, 10.0, calibration, options).applies);
  EXPECT_FALSE(
      CorrectAcrossRidge(sensor, most_likely, ridge, 0.3, 0.0, calibration, options).applies);
  EXPECT_FALSE(CorrectAcrossRidge(sensor, Eigen::Vector2d(std::nan(""), 0.0), ridge, 0.3, 10.0,
                                  calibration, options)
                   .applies);
  // A saddle's negative curvature counts as no information, not as a sharper ridge.
  const Eigen::Matrix2d saddle =
      5000.0 * across * across.transpose() - 900.0 * along * along.transpose();
  EXPECT_TRUE(
      CorrectAcrossRidge(sensor, most_likely, saddle, 0.3, 10.0, calibration, options).applies);
}

TEST(PositionUncertaintyTest, RidgeOptionsChecks) {
  std::string why;
  EXPECT_TRUE(RidgeCorrectionOptions{}.IsValid(&why)) << why;
  RidgeCorrectionOptions o;
  o.min_confidence = 1.5;
  EXPECT_FALSE(o.IsValid(&why));
  o = {};
  o.min_anisotropy = 0.5;
  EXPECT_FALSE(o.IsValid(&why));
  o = {};
  o.min_information_ratio = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("min_information_ratio"), std::string::npos) << why;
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
