#include "core/geo/rotation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace citypose {
namespace {

Eigen::Vector3d OpticalAxis(const HeadingPitchRoll& hpr) {
  return WorldFromCamFromHeadingPitchRoll(hpr).col(2);
}

TEST(HeadingPitchRoll, ZeroLooksNorthWithImageDownBeingWorldDown) {
  const Eigen::Matrix3d r = WorldFromCamFromHeadingPitchRoll({0, 0, 0});
  EXPECT_TRUE(r.col(0).isApprox(Eigen::Vector3d(1, 0, 0)));   // camera x = east
  EXPECT_TRUE(r.col(1).isApprox(Eigen::Vector3d(0, 0, -1)));  // camera y = down
  EXPECT_TRUE(r.col(2).isApprox(Eigen::Vector3d(0, 1, 0)));   // camera z = north
}

TEST(HeadingPitchRoll, Heading90LooksEast) {
  EXPECT_TRUE(OpticalAxis({90, 0, 0}).isApprox(Eigen::Vector3d(1, 0, 0), 1e-12));
  EXPECT_TRUE(OpticalAxis({180, 0, 0}).isApprox(Eigen::Vector3d(0, -1, 0), 1e-12));
  EXPECT_TRUE(OpticalAxis({270, 0, 0}).isApprox(Eigen::Vector3d(-1, 0, 0), 1e-12));
}

TEST(HeadingPitchRoll, Pitch10LooksUp) {
  const Eigen::Vector3d axis = OpticalAxis({0, 10, 0});
  EXPECT_NEAR(axis.z(), std::sin(DegToRad(10)), 1e-12);
  EXPECT_NEAR(axis.y(), std::cos(DegToRad(10)), 1e-12);
  EXPECT_NEAR(axis.x(), 0.0, 1e-12);
}

TEST(HeadingPitchRoll, Roll10DropsTheImagesRightSide) {
  const Eigen::Matrix3d r = WorldFromCamFromHeadingPitchRoll({0, 0, 10});
  // Camera x (image right) points below the horizon by 10 degrees.
  EXPECT_NEAR(r.col(0).z(), -std::sin(DegToRad(10)), 1e-12);
  // The optical axis is unchanged by roll.
  EXPECT_TRUE(r.col(2).isApprox(Eigen::Vector3d(0, 1, 0), 1e-12));
  // A point to the right of the image centre at camera height is seen lower in a rolled image.
}

TEST(HeadingPitchRoll, RoundTripsTo1e9) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> heading(0, 360), pitch(-89, 89), roll(-179, 179);
  for (int i = 0; i < 1000; ++i) {
    const HeadingPitchRoll in{heading(rng), pitch(rng), roll(rng)};
    const HeadingPitchRoll out =
        HeadingPitchRollFromWorldFromCam(WorldFromCamFromHeadingPitchRoll(in));
    EXPECT_NEAR(WrapDeg180(out.heading_deg - in.heading_deg), 0.0, 1e-9);
    EXPECT_NEAR(out.pitch_deg, in.pitch_deg, 1e-9);
    EXPECT_NEAR(WrapDeg180(out.roll_deg - in.roll_deg), 0.0, 1e-9);
  }
}

TEST(HeadingPitchRoll, StraightUpKeepsTheMatrix) {
  const Eigen::Matrix3d r = WorldFromCamFromHeadingPitchRoll({37, 90, 5});
  const Eigen::Matrix3d back =
      WorldFromCamFromHeadingPitchRoll(HeadingPitchRollFromWorldFromCam(r));
  EXPECT_LT(RotationAngleBetweenDeg(r, back), 1e-6);
}

TEST(PitchRollFromDownInCam, RecoversPitchAndRollOfAnyRotationWhateverTheScale) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> heading(0, 360), pitch(-89, 89), roll(-179, 179);
  for (int i = 0; i < 1000; ++i) {
    const HeadingPitchRoll in{heading(rng), pitch(rng), roll(rng)};
    const Eigen::Matrix3d world_from_cam = WorldFromCamFromHeadingPitchRoll(in);
    // An accelerometer reads gravity in g, so the scale is arbitrary.
    const Eigen::Vector3d down_in_cam = world_from_cam.transpose() * Eigen::Vector3d(0, 0, -9.81);
    double p = 0, r = 0;
    ASSERT_TRUE(PitchRollFromDownInCam(down_in_cam, &p, &r));
    EXPECT_NEAR(p, in.pitch_deg, 1e-9);
    EXPECT_NEAR(WrapDeg180(r - in.roll_deg), 0.0, 1e-9);
  }
  double p = 0, r = 0;
  ASSERT_TRUE(PitchRollFromDownInCam({0, 1, 0}, &p, &r));  // level: gravity is image-down
  EXPECT_DOUBLE_EQ(p, 0.0);
  EXPECT_DOUBLE_EQ(r, 0.0);
  ASSERT_TRUE(PitchRollFromDownInCam({0, 0.8, -0.6}, &p, &r));  // looking up: gravity backwards
  EXPECT_NEAR(p, 36.8699, 1e-4);
}

TEST(PitchRollFromDownInCam, RejectsZeroAndNaN) {
  double p = 5, r = 6;
  EXPECT_FALSE(PitchRollFromDownInCam(Eigen::Vector3d::Zero(), &p, &r));
  EXPECT_FALSE(PitchRollFromDownInCam({std::nan(""), 1, 0}, &p, &r));
  EXPECT_FALSE(PitchRollFromDownInCam({INFINITY, 1, 0}, &p, &r));
  EXPECT_EQ(p, 5);
  EXPECT_EQ(r, 6);
}

TEST(Quaternion, RoundTripsAndNamesFieldsNotPositions) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> angle(-180, 180);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Matrix3d r =
        WorldFromCamFromHeadingPitchRoll({angle(rng), angle(rng) / 2.1, angle(rng)});
    Eigen::Matrix3d back;
    ASSERT_TRUE(RotationFromQuaternion(QuaternionFromRotation(r), &back));
    EXPECT_LT((r - back).cwiseAbs().maxCoeff(), 1e-9);
  }
  // 90 degrees about world z: w = cos 45, z = sin 45 (not x).
  const QuaternionWxyz q = QuaternionFromRotation(RotationZ(DegToRad(90)));
  EXPECT_NEAR(q.w, std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(q.z, std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(q.x, 0.0, 1e-12);
}

TEST(Quaternion, RejectsZeroAndNaN) {
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  EXPECT_FALSE(RotationFromQuaternion({0, 0, 0, 0}, &r));
  EXPECT_FALSE(RotationFromQuaternion({std::nan(""), 0, 0, 0}, &r));
  EXPECT_TRUE(RotationFromQuaternion({2, 0, 0, 0}, &r));  // normalised
  EXPECT_TRUE(r.isIdentity(1e-12));
}

TEST(RotationAngle, MatchesKnownAngles) {
  EXPECT_NEAR(RotationAngleBetweenDeg(Eigen::Matrix3d::Identity(), RotationZ(DegToRad(30))), 30,
              1e-9);
  EXPECT_NEAR(RotationAngleBetweenDeg(RotationX(0.001), RotationX(0.002)), RadToDeg(0.001), 1e-9);
  EXPECT_NEAR(RotationAngleBetweenDeg(Eigen::Matrix3d::Identity(), RotationX(DegToRad(180))), 180,
              1e-6);
}

TEST(Wrap, Ranges) {
  EXPECT_DOUBLE_EQ(WrapDeg360(-10), 350);
  EXPECT_DOUBLE_EQ(WrapDeg360(720), 0);
  EXPECT_DOUBLE_EQ(WrapDeg180(190), -170);
  EXPECT_DOUBLE_EQ(WrapDeg180(-180), 180);
}

TEST(AngleBetweenDirections, IsTheAngleAndSurvivesRounding) {
  EXPECT_NEAR(AngleBetweenDirectionsDeg(Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY()), 90.0,
              1e-12);
  EXPECT_NEAR(AngleBetweenDirectionsDeg(Eigen::Vector3d::UnitZ(), -Eigen::Vector3d::UnitZ()), 180.0,
              1e-12);
  // A dot product a rounding above 1 is clamped, not NaN.
  const Eigen::Vector3d a = Eigen::Vector3d(1.0, 1e-9, 0.0).normalized() * (1.0 + 1e-15);
  EXPECT_TRUE(std::isfinite(AngleBetweenDirectionsDeg(a, a)));
  EXPECT_NEAR(AngleBetweenDirectionsDeg(a, a), 0.0, 1e-5);
}

}  // namespace
}  // namespace citypose
