// Wahba's problem (rotation_from_directions.h): exact recovery, the equal-weight compromise
// between directions that are not orthogonal, weights, and the degenerate inputs.

#include "core/estimate/rotation_from_directions.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "core/geo/rotation.h"

namespace citypose {
namespace {

Eigen::Matrix3d SomeRotation() {
  return (Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()) *
          Eigen::AngleAxisd(-0.2, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

TEST(RotationFromDirectionsTest, ExactDirectionsGiveTheRotation) {
  const Eigen::Matrix3d world_from_cam = SomeRotation();
  for (int count : {2, 3}) {
    std::vector<DirectionPair> pairs;
    for (int k = 0; k < count; ++k) {
      const Eigen::Vector3d world = Eigen::Matrix3d::Identity().col(k);
      pairs.push_back({world, world_from_cam.transpose() * world, 1.0 + k});
    }
    const std::optional<Eigen::Matrix3d> r = RotationFromDirections(pairs);
    ASSERT_TRUE(r.has_value()) << count;
    EXPECT_LT(RotationAngleBetweenDeg(*r, world_from_cam), 1e-9) << count;
    EXPECT_NEAR(r->determinant(), 1.0, 1e-12);
  }
}

TEST(RotationFromDirectionsTest, EqualWeightsShareTheDisagreement) {
  // The camera sees the x direction rotated by 2 degrees about z, the y direction exactly: with
  // equal weights the frame splits the difference (1 degree), with a heavy y it follows y.
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX();
  const Eigen::Vector3d y = Eigen::Vector3d::UnitY();
  const Eigen::Vector3d x_seen = Eigen::AngleAxisd(DegToRad(2.0), Eigen::Vector3d::UnitZ()) * x;
  std::optional<Eigen::Matrix3d> r = RotationFromDirections({{x, x_seen, 1.0}, {y, y, 1.0}});
  ASSERT_TRUE(r.has_value());
  EXPECT_NEAR(RotationAngleBetweenDeg(*r, Eigen::Matrix3d::Identity()), 1.0, 1e-6);
  r = RotationFromDirections({{x, x_seen, 1.0}, {y, y, 1e6}});
  ASSERT_TRUE(r.has_value());
  EXPECT_LT(RotationAngleBetweenDeg(*r, Eigen::Matrix3d::Identity()), 1e-3);
}

TEST(RotationFromDirectionsTest, NeverAReflection) {
  // Three directions seen mirrored: the best orthogonal matrix is a reflection; the solver
  // must return the best proper rotation instead.
  std::vector<DirectionPair> pairs = {{Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitX(), 1.0},
                                      {Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitY(), 1.0},
                                      {Eigen::Vector3d::UnitZ(), -Eigen::Vector3d::UnitZ(), 1.0}};
  const std::optional<Eigen::Matrix3d> r = RotationFromDirections(pairs);
  ASSERT_TRUE(r.has_value());
  EXPECT_NEAR(r->determinant(), 1.0, 1e-12);
}

TEST(RotationFromDirectionsTest, DegenerateInputsGiveNothing) {
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX();
  EXPECT_FALSE(RotationFromDirections({}).has_value());
  EXPECT_FALSE(RotationFromDirections({{x, x, 1.0}}).has_value());
  EXPECT_FALSE(RotationFromDirections({{x, x, 1.0}, {-x, -x, 2.0}}).has_value());  // parallel
  EXPECT_FALSE(RotationFromDirections(
                   {{x, x, 1.0}, {Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitY(), 0.0}})
                   .has_value());
  EXPECT_FALSE(
      RotationFromDirections(
          {{x, x, 1.0}, {Eigen::Vector3d::UnitY(), Eigen::Vector3d(std::nan(""), 0.0, 0.0), 1.0}})
          .has_value());
  EXPECT_FALSE(
      RotationFromDirections({{x, x, 1.0}, {Eigen::Vector3d::Zero(), x, 1.0}}).has_value());
}

}  // namespace
}  // namespace citypose
