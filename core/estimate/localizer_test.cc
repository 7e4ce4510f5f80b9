#include "core/estimate/localizer.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/geo/rotation.h"

namespace citypose {
namespace {

// Localize() only reads the map through its reference; until core/map/city_map.h lands these
// tests exercise the stages that run before the map is touched.
const CityMap& NoMap() {
  alignas(64) static const unsigned char kNever[64] = {};
  return *reinterpret_cast<const CityMap*>(kNever);
}

LocalizeQuery ValidQuery() {
  LocalizeQuery query;
  query.image = cv::Mat(480, 640, CV_8UC3, cv::Scalar(90, 90, 90));
  query.camera = PinholeCamera::FromHorizontalFov(640, 480, 60.0);
  query.sensor.position = {40.7203, -73.9890};
  query.sensor.world_from_cam = WorldFromCamFromHeadingPitchRoll({130.0, 5.0, -1.0});
  query.mode = EstimateMode::kOrientation;
  return query;
}

TEST(LocalizerTest, ValidQueryPasses) { EXPECT_TRUE(ValidateLocalizeQuery(ValidQuery()).ok()); }

TEST(LocalizerTest, RejectsEmptyImage) {
  LocalizeQuery query = ValidQuery();
  query.image = cv::Mat();
  EXPECT_EQ(Localize(query, NoMap(), {}).status().code(), StatusCode::kInvalidArgument);
}

TEST(LocalizerTest, RejectsIntrinsicsForAnotherImageSize) {
  LocalizeQuery query = ValidQuery();
  query.camera = PinholeCamera::FromHorizontalFov(1280, 960, 60.0);
  Status status = ValidateLocalizeQuery(query);
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("1280x960"), std::string::npos) << status.message();
}

TEST(LocalizerTest, RejectsBadIntrinsicsAndPose) {
  LocalizeQuery query = ValidQuery();
  query.camera.fx = -1.0;
  EXPECT_EQ(ValidateLocalizeQuery(query).code(), StatusCode::kInvalidArgument);
  query = ValidQuery();
  query.sensor.world_from_cam(0, 0) = 2.0;
  EXPECT_EQ(ValidateLocalizeQuery(query).code(), StatusCode::kInvalidArgument);
  query = ValidQuery();
  query.sensor.position.lat = 95.0;
  EXPECT_EQ(ValidateLocalizeQuery(query).code(), StatusCode::kInvalidArgument);
}

TEST(LocalizerTest, RejectsInvalidOptions) {
  LocalizerOptions options;
  options.map_radius_m = -1.0;
  EXPECT_EQ(Localize(ValidQuery(), NoMap(), options).status().code(), StatusCode::kInvalidArgument);
}

TEST(LocalizerTest, HonoursCancellationAndDeadline) {
  LocalizeQuery query = ValidQuery();
  std::atomic<bool> cancelled{true};
  query.cancelled = &cancelled;
  EXPECT_EQ(Localize(query, NoMap(), {}).status().code(), StatusCode::kCancelled);
  query = ValidQuery();
  query.deadline = std::chrono::steady_clock::now() - std::chrono::seconds(1);
  EXPECT_EQ(Localize(query, NoMap(), {}).status().code(), StatusCode::kDeadlineExceeded);
}

TEST(LocalizerTest, BlankPhotoKeepsTheSensorPoseAndSaysWhy) {
  LocalizeQuery query = ValidQuery();
  StatusOr<LocalizeResult> result = Localize(query, NoMap(), {});
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_EQ(result->status, LocalizeStatus::kSensorOnly);
  EXPECT_TRUE(result->world_from_cam.isApprox(query.sensor.world_from_cam));
  EXPECT_NE(result->message.find("too few"), std::string::npos) << result->message;
  ASSERT_GE(result->timings_ms.size(), 3u);
  EXPECT_EQ(result->timings_ms[1].first, "lines");
}

// A synthetic photo of a grid of vertical and horizontal bars seen with pitch and roll errors:
// the vertical stage must correct pitch and roll, and a full-pose request must say that the
// translation is not there yet.
TEST(LocalizerTest, CorrectsPitchAndRollFromAPhoto) {
  LocalizeQuery query = ValidQuery();
  const Eigen::Matrix3d truth = WorldFromCamFromHeadingPitchRoll({130.0, 0.0, 0.0});
  query.sensor.world_from_cam = WorldFromCamFromHeadingPitchRoll({130.0, 2.0, -3.0});
  query.mode = EstimateMode::kPose;
  // Level camera: vertical 3D lines are vertical image lines.
  query.image.setTo(cv::Scalar(40, 40, 40));
  for (int x = 40; x < 640; x += 60) {
    cv::rectangle(query.image, cv::Rect(x, 30, 12, 420), cv::Scalar(220, 220, 220), cv::FILLED);
  }
  StatusOr<LocalizeResult> result = Localize(query, NoMap(), {});
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_EQ(result->status, LocalizeStatus::kOrientationOnly) << result->message;
  const Eigen::Vector3d up = result->world_from_cam.transpose() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d true_up = truth.transpose() * Eigen::Vector3d::UnitZ();
  EXPECT_LT(RadToDeg(std::acos(std::min(1.0, up.dot(true_up)))), 0.2);
  EXPECT_NE(result->message.find("translation is not implemented"), std::string::npos)
      << result->message;
  EXPECT_GT(result->counters.at("verticalInliers"), 10);
}

}  // namespace
}  // namespace citypose
