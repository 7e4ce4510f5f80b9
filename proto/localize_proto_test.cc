// Proves the codec and the .proto agree: every canonical example and everything the codec
// writes parses with protobuf's own JSON parser (unknown fields rejected), and the values
// survive the trip.

#include <google/protobuf/util/json_util.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "citypose/v1/localize.pb.h"
#include "core/estimate/position_uncertainty.h"
#include "core/geo/rotation.h"
#include "proto/localize_codec.h"

namespace citypose::wire {
namespace {

namespace fs = std::filesystem;

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

template <typename Message>
::testing::AssertionResult ParsesAs(const std::string& json, Message* message) {
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  const auto status = google::protobuf::util::JsonStringToMessage(json, message, options);
  if (status.ok()) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << status.ToString() << "\n" << json;
}

TEST(LocalizeProtoTest, EveryExampleParsesWithProtobuf) {
  const fs::path dir = fs::path(CITYPOSE_SOURCE_DIR) / "proto" / "examples";
  int count = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".json") continue;
    const std::string name = entry.path().filename().string();
    const std::string text = ReadFile(entry.path());
    SCOPED_TRACE(name);
    if (name.starts_with("localize_request")) {
      v1::LocalizeRequest request;
      EXPECT_TRUE(ParsesAs(text, &request));
      EXPECT_NE(request.sensor().latitude(), 0.0);
    } else if (name.starts_with("localize_response")) {
      v1::LocalizeResponse response;
      EXPECT_TRUE(ParsesAs(text, &response));
      EXPECT_EQ(response.quality().status(), v1::Quality::LOCALIZED);
      EXPECT_EQ(response.quality().position_correction(), v1::Quality::FULL);
    } else if (name.starts_with("error")) {
      v1::ErrorResponse error;
      EXPECT_TRUE(ParsesAs(text, &error));
      EXPECT_EQ(error.error().code(), 400);
      EXPECT_FALSE(error.error().details().empty());
    } else {
      ADD_FAILURE() << "example with no known message type: " << name;
    }
    ++count;
  }
  EXPECT_GE(count, 6);
}

TEST(LocalizeProtoTest, ExampleRequestsMeanTheSameToProtobufAndTheCodec) {
  const fs::path dir = fs::path(CITYPOSE_SOURCE_DIR) / "proto" / "examples";
  const std::string text = ReadFile(dir / "localize_request.json");
  v1::LocalizeRequest request;
  ASSERT_TRUE(ParsesAs(text, &request));
  auto parsed = ParseLocalizeRequest(text, {});
  ASSERT_TRUE(parsed.ok()) << parsed.error().message;
  EXPECT_EQ(request.image(), parsed->image);  // the same base64 decoding
  EXPECT_EQ(request.sensor().latitude(), parsed->sensor.position.lat);
  EXPECT_EQ(request.intrinsics().fx(), *parsed->intrinsics.fx);
  EXPECT_EQ(request.options().deadline_ms(), *parsed->deadline_ms);
  EXPECT_EQ(request.options().estimate(), v1::Options::POSE);
  const Eigen::Matrix3d r = WorldFromCamFromHeadingPitchRoll(
      {request.sensor().orientation().heading_deg(), request.sensor().orientation().pitch_deg(),
       request.sensor().orientation().roll_deg()});
  EXPECT_TRUE(r.isApprox(parsed->sensor.world_from_cam, 1e-12));
}

TEST(LocalizeProtoTest, WhatTheCodecWritesParsesWithProtobuf) {
  SensorPose sensor;
  sensor.position = {47.0, 8.0};
  sensor.world_from_cam = WorldFromCamFromHeadingPitchRoll({130.0, 5.0, -1.0});
  LocalizeResult result;
  result.status = LocalizeStatus::kLocalized;
  result.position = {47.00005, 8.00006};
  result.world_from_cam = WorldFromCamFromHeadingPitchRoll({127.8, 4.1, -0.6});
  result.log_likelihood = -1234.5;
  result.confidence = 0.82;
  result.message = "localized";
  result.position_correction = PositionCorrection::kAcrossFacade;
  result.position_covariance << 2.0, 0.6, 0.6, 0.5;
  result.timings_ms = {{"lines", 25.3}, {"scoring", 12.9}};
  result.counters = {{"lineSegments", 412}, {"hypotheses", 96}, {"verticalInliers", 14}};
  ResponseExtras extras;
  extras.diagnostics = true;
  extras.request_id = "r1";
  extras.image_width = 1024;
  extras.image_height = 768;
  extras.extra_timings_ms = {{"total", 80.2}};
  v1::LocalizeResponse response;
  ASSERT_TRUE(ParsesAs(WriteLocalizeResponse(result, sensor, extras), &response));
  EXPECT_EQ(response.quality().status(), v1::Quality::LOCALIZED);
  EXPECT_EQ(response.quality().position_correction(), v1::Quality::ACROSS_FACADE);
  EXPECT_DOUBLE_EQ(response.pose().latitude(), 47.00005);
  EXPECT_NEAR(response.pose().orientation().heading_deg(), 127.8, 1e-6);
  EXPECT_NEAR(response.sensor_pose().orientation().heading_deg(), 130.0, 1e-6);
  EXPECT_GT(response.correction().horizontal_m(), 5.0);
  EXPECT_EQ(response.diagnostics().line_segments(), 412);
  EXPECT_EQ(response.diagnostics().timings_ms().at("total"), 80.2);
  EXPECT_EQ(response.diagnostics().request_id(), "r1");
  const ErrorEllipse ellipse = EllipseFromCovariance(result.position_covariance);
  EXPECT_NEAR(response.quality().horizontal_accuracy_m(), ellipse.semi_major_m, 1e-3);
  EXPECT_NEAR(response.quality().error_ellipse().semi_major_m(), ellipse.semi_major_m, 1e-3);
  EXPECT_NEAR(response.quality().error_ellipse().semi_minor_m(), ellipse.semi_minor_m, 1e-3);
  EXPECT_NEAR(response.quality().error_ellipse().major_axis_heading_deg(),
              ellipse.major_axis_heading_deg, 1e-2);
  // The quaternion is world_from_cam, read back by name.
  const auto& q = response.pose().orientation().quaternion();
  Eigen::Matrix3d r;
  ASSERT_TRUE(RotationFromQuaternion({q.w(), q.x(), q.y(), q.z()}, &r));
  EXPECT_LT(RotationAngleBetweenDeg(r, result.world_from_cam), 1e-6);

  v1::ErrorResponse error;
  ASSERT_TRUE(ParsesAs(WriteErrorJson(ApiErrorFromStatus(DeadlineExceededError("late"))), &error));
  EXPECT_EQ(error.error().status(), v1::Error::DEADLINE_EXCEEDED);
  EXPECT_EQ(error.error().code(), 504);
}

}  // namespace
}  // namespace citypose::wire
