#include "client/answer_overlay.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/geo/rotation.h"
#include "proto/localize_codec.h"

namespace citypose::client {
namespace {

using nlohmann::json;
using ::testing::HasSubstr;

// An answer as the server writes it (the codec's own writer), read back for the overlay.
TEST(PoseOverlayFromResponse, ReadsThePosesAndTheEllipseTheServerWrites) {
  SensorPose sensor;
  sensor.position = {40.72, -73.99};
  sensor.world_from_cam = WorldFromCamFromHeadingPitchRoll({130.0, 5.0, -1.0});
  LocalizeResult result;
  result.status = LocalizeStatus::kLocalized;
  result.position = {40.72004, -73.98995};
  result.height_above_ground_m = 1.6;
  result.world_from_cam = WorldFromCamFromHeadingPitchRoll({132.5, 4.0, -0.5});
  result.confidence = 0.97;
  result.position_covariance << 1.0, 0.0, 0.0, 0.04;  // 1 m east, 0.2 m north
  const json response = json::parse(wire::WriteLocalizeResponse(result, sensor, {}));

  StatusOr<PoseOverlay> overlay = PoseOverlayFromResponse(response);
  ASSERT_TRUE(overlay.ok()) << overlay.status().message();
  EXPECT_NEAR(overlay->sensor.position.lat, 40.72, 1e-8);
  EXPECT_NEAR(overlay->estimate.position.lon, -73.98995, 1e-8);
  EXPECT_NEAR(overlay->estimate.height_above_ground_m, 1.6, 1e-9);
  EXPECT_LT(RotationAngleBetweenDeg(overlay->sensor.world_from_cam, sensor.world_from_cam), 1e-4);
  EXPECT_LT(RotationAngleBetweenDeg(overlay->estimate.world_from_cam, result.world_from_cam), 1e-4);
  EXPECT_NEAR(overlay->ellipse_semi_major_m, 1.0, 1e-3);
  EXPECT_NEAR(overlay->ellipse_semi_minor_m, 0.2, 1e-3);
  EXPECT_NEAR(overlay->ellipse_major_axis_heading_deg, 90.0, 1e-3);  // long east-west
  EXPECT_THAT(overlay->estimate_label, HasSubstr("LOCALIZED, confidence 0.97, +-1.0 m"));
  EXPECT_FALSE(overlay->unsure.has_value());
}

TEST(PoseOverlayFromResponse, SaysWhichFieldIsMissing) {
  EXPECT_FALSE(PoseOverlayFromResponse(json::array()).ok());
  StatusOr<PoseOverlay> r = PoseOverlayFromResponse(json{{"pose", json::object()}});
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("sensorPose"));
  const json pose = {{"latitude", 47.0},
                     {"longitude", 8.0},
                     {"orientation", {{"quaternion", {{"w", 0}, {"x", 0}, {"y", 0}, {"z", 0}}}}}};
  r = PoseOverlayFromResponse(json{{"sensorPose", pose}, {"pose", pose}});
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("quaternion"));
}

}  // namespace
}  // namespace citypose::client
