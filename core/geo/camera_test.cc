#include "core/geo/camera.h"

#include <gtest/gtest.h>

#include "core/geo/rotation.h"

namespace citypose {
namespace {

TEST(PinholeCamera, CentredPrincipalPointAndFov) {
  const PinholeCamera c = PinholeCamera::FromHorizontalFov(1024, 768, 63.0);
  EXPECT_DOUBLE_EQ(c.cx, 511.5);
  EXPECT_DOUBLE_EQ(c.cy, 383.5);
  EXPECT_NEAR(c.HorizontalFovDeg(), 63.0, 1e-9);
  std::string error;
  EXPECT_TRUE(c.IsValid(&error)) << error;
}

TEST(PinholeCamera, ProjectAndBackProjectAreInverse) {
  const PinholeCamera c{1024, 768, 880, 880, 511.5, 383.5};
  const Eigen::Vector3d x(1.5, -0.7, 12.0);
  const auto pixel = c.Project(x);
  ASSERT_TRUE(pixel.has_value());
  EXPECT_TRUE((c.BackProject(*pixel) * x.z()).isApprox(x, 1e-12));
  EXPECT_FALSE(c.Project({0, 0, -1}).has_value());
  // The optical axis hits the principal point.
  EXPECT_TRUE(c.Project({0, 0, 5})->isApprox(Eigen::Vector2d(511.5, 383.5)));
}

TEST(PinholeCamera, ScalingKeepsPixelCentresConsistent) {
  const PinholeCamera c = PinholeCamera::FromHorizontalFov(1024, 768, 60.0);
  const PinholeCamera half = c.Scaled(0.5);
  EXPECT_EQ(half.width, 512);
  EXPECT_DOUBLE_EQ(half.cx, 255.5);  // still exactly centred
  EXPECT_NEAR(half.HorizontalFovDeg(), 60.0, 1e-9);
}

TEST(PinholeCamera, RejectsBadIntrinsics) {
  std::string error;
  EXPECT_FALSE((PinholeCamera{640, 480, 0, 500, 320, 240}).IsValid(&error));
  EXPECT_FALSE(error.empty());
  EXPECT_FALSE((PinholeCamera{0, 480, 500, 500, 320, 240}).IsValid(&error));
  EXPECT_FALSE((PinholeCamera{640, 480, 500, 500, std::nan(""), 240}).IsValid(&error));
}

TEST(CameraPose, PointAheadOfAnEastFacingCameraProjectsToTheCentre) {
  CameraPose pose;
  pose.world_from_cam = WorldFromCamFromHeadingPitchRoll({90, 0, 0});
  pose.cam_in_world = {0, 0, 1.6};
  const PinholeCamera c = PinholeCamera::FromHorizontalFov(640, 480, 60);
  const auto pixel = c.Project(pose.CamFromWorld({20, 0, 1.6}));
  ASSERT_TRUE(pixel.has_value());
  EXPECT_NEAR(pixel->x(), 319.5, 1e-9);
  EXPECT_NEAR(pixel->y(), 239.5, 1e-9);
  // A point north of the line of sight (to the camera's left) is left of centre; the ground is
  // below the centre.
  EXPECT_LT(c.Project(pose.CamFromWorld({20, 3, 1.6}))->x(), 319.5);
  EXPECT_GT(c.Project(pose.CamFromWorld({20, 0, 0}))->y(), 239.5);
}

}  // namespace
}  // namespace citypose
