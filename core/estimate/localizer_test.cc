#include "core/estimate/localizer.h"

#include <gtest/gtest.h>

#include <atomic>
#include <opencv2/core.hpp>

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
  EXPECT_EQ(Localize(ValidQuery(), NoMap(), options).status().code(),
            StatusCode::kInvalidArgument);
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

}  // namespace
}  // namespace citypose
