#include "proto/localize_codec.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>

#include "core/geo/rotation.h"

namespace citypose::wire {
namespace {

using json = nlohmann::json;

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string Example(const std::string& name) {
  return ReadFile(std::string(CITYPOSE_SOURCE_DIR) + "/proto/examples/" + name);
}

json BaseRequest() { return json::parse(Example("localize_request.json")); }

TEST(LocalizeCodecTest, ParsesTheHeadingPitchRollExample) {
  auto parsed = ParseLocalizeRequest(Example("localize_request.json"), {});
  ASSERT_TRUE(parsed.ok()) << parsed.error().message;
  EXPECT_FALSE(parsed->image.empty());
  EXPECT_EQ(parsed->image.substr(1, 3), "PNG");
  EXPECT_DOUBLE_EQ(*parsed->intrinsics.fx, 7.0);
  EXPECT_DOUBLE_EQ(*parsed->intrinsics.cy, 2.5);
  EXPECT_DOUBLE_EQ(parsed->sensor.position.lat, 47.0);
  EXPECT_DOUBLE_EQ(parsed->sensor.position.lon, 8.0);
  EXPECT_DOUBLE_EQ(parsed->sensor.height_above_ground_m, 1.6);
  EXPECT_DOUBLE_EQ(*parsed->sensor.horizontal_accuracy_m, 10.0);
  EXPECT_DOUBLE_EQ(*parsed->sensor.heading_accuracy_deg, 15.0);
  EXPECT_TRUE(parsed->sensor.world_from_cam.isApprox(
      WorldFromCamFromHeadingPitchRoll({130.0, 5.0, -1.0}), 1e-12));
  EXPECT_EQ(parsed->deadline_ms, 3000);
  EXPECT_TRUE(parsed->return_diagnostics);
  EXPECT_EQ(parsed->mode, EstimateMode::kPose);
}

TEST(LocalizeCodecTest, ParsesTheQuaternionExample) {
  auto parsed = ParseLocalizeRequest(Example("localize_request_quaternion.json"), {});
  ASSERT_TRUE(parsed.ok()) << parsed.error().message;
  EXPECT_DOUBLE_EQ(*parsed->intrinsics.horizontal_fov_deg, 63.0);
  EXPECT_EQ(parsed->mode, EstimateMode::kOrientation);
  EXPECT_FALSE(parsed->deadline_ms.has_value());
  EXPECT_DOUBLE_EQ(parsed->sensor.height_above_ground_m, kDefaultCameraHeightM);
  // The example's quaternion is heading 90, pitch 0, roll 0: looking east.
  EXPECT_TRUE(parsed->sensor.world_from_cam.isApprox(
      WorldFromCamFromHeadingPitchRoll({90.0, 0.0, 0.0}), 1e-6));
}

TEST(LocalizeCodecTest, QuaternionFieldsAreReadByNameNotPosition) {
  // heading 90 (looking east): the same rotation whatever order the fields come in.
  const Eigen::Matrix3d r = WorldFromCamFromHeadingPitchRoll({90.0, 0.0, 0.0});
  const QuaternionWxyz q = QuaternionFromRotation(r);
  json request = BaseRequest();
  request["sensor"]["orientation"] = {
      {"quaternion", {{"z", q.z}, {"y", q.y}, {"x", q.x}, {"w", q.w}}}};
  auto parsed = ParseLocalizeRequest(request.dump(), {});
  ASSERT_TRUE(parsed.ok()) << parsed.error().message;
  EXPECT_TRUE(parsed->sensor.world_from_cam.isApprox(r, 1e-12));
  // The optical axis points east.
  EXPECT_NEAR(parsed->sensor.world_from_cam.col(2).x(), 1.0, 1e-12);
}

TEST(LocalizeCodecTest, AcceptsSnakeCaseNumericStringsAndNull) {
  json request = BaseRequest();
  request["sensor"].erase("heightAboveGroundM");
  request["sensor"]["height_above_ground_m"] = "2.5";
  request["sensor"]["headingAccuracyDeg"] = nullptr;
  request["options"] = {{"deadline_ms", "1500"}, {"return_diagnostics", false}};
  auto parsed = ParseLocalizeRequest(request.dump(), {});
  ASSERT_TRUE(parsed.ok()) << parsed.error().message;
  EXPECT_DOUBLE_EQ(parsed->sensor.height_above_ground_m, 2.5);
  EXPECT_FALSE(parsed->sensor.heading_accuracy_deg.has_value());
  EXPECT_EQ(parsed->deadline_ms, 1500);
  EXPECT_FALSE(parsed->return_diagnostics);
}

struct ErrorCase {
  std::string name;
  std::function<void(json&)> mutate;
  std::string field;
  std::string reason;
};

class LocalizeCodecErrorTest : public ::testing::TestWithParam<ErrorCase> {};

TEST_P(LocalizeCodecErrorTest, NamesTheFieldAndTheReason) {
  json request = BaseRequest();
  GetParam().mutate(request);
  auto parsed = ParseLocalizeRequest(request.dump(), {});
  ASSERT_FALSE(parsed.ok());
  const ApiError& error = parsed.error();
  EXPECT_EQ(error.http_code, 400);
  EXPECT_EQ(error.status, "INVALID_ARGUMENT");
  ASSERT_EQ(error.details.size(), 1u) << error.message;
  EXPECT_EQ(error.details[0].field, GetParam().field) << error.message;
  EXPECT_EQ(error.details[0].reason, GetParam().reason) << error.message;
  EXPECT_THAT(error.message, ::testing::HasSubstr(GetParam().field));
}

INSTANTIATE_TEST_SUITE_P(
    Fields, LocalizeCodecErrorTest,
    ::testing::Values(
        ErrorCase{"LatitudeOutOfRange", [](json& r) { r["sensor"]["latitude"] = 91; },
                  "sensor.latitude", "FIELD_OUT_OF_RANGE"},
        ErrorCase{"LongitudeOutOfRange", [](json& r) { r["sensor"]["longitude"] = -180.5; },
                  "sensor.longitude", "FIELD_OUT_OF_RANGE"},
        ErrorCase{"LatitudeMissing", [](json& r) { r["sensor"].erase("latitude"); },
                  "sensor.latitude", "REQUIRED_FIELD_MISSING"},
        ErrorCase{"LatitudeNaNString", [](json& r) { r["sensor"]["latitude"] = "NaN"; },
                  "sensor.latitude", "NON_FINITE_NUMBER"},
        ErrorCase{"LongitudeInfinity", [](json& r) { r["sensor"]["longitude"] = "-Infinity"; },
                  "sensor.longitude", "NON_FINITE_NUMBER"},
        ErrorCase{"LatitudeWrongType", [](json& r) { r["sensor"]["latitude"] = true; },
                  "sensor.latitude", "INVALID_TYPE"},
        ErrorCase{"LatitudeGarbageString", [](json& r) { r["sensor"]["latitude"] = "40.7x"; },
                  "sensor.latitude", "INVALID_TYPE"},
        ErrorCase{"HeightNegative", [](json& r) { r["sensor"]["heightAboveGroundM"] = -1; },
                  "sensor.heightAboveGroundM", "FIELD_OUT_OF_RANGE"},
        ErrorCase{"PitchOutOfRange", [](json& r) { r["sensor"]["orientation"]["pitchDeg"] = 95; },
                  "sensor.orientation.pitchDeg", "FIELD_OUT_OF_RANGE"},
        ErrorCase{"HeadingMissing", [](json& r) { r["sensor"]["orientation"].erase("headingDeg"); },
                  "sensor.orientation.headingDeg", "REQUIRED_FIELD_MISSING"},
        ErrorCase{"OrientationMissing", [](json& r) { r["sensor"].erase("orientation"); },
                  "sensor.orientation", "REQUIRED_FIELD_MISSING"},
        ErrorCase{
            "AnglesAndQuaternion",
            [](json& r) {
              r["sensor"]["orientation"]["quaternion"] = {{"w", 1}, {"x", 0}, {"y", 0}, {"z", 0}};
            },
            "sensor.orientation", "CONFLICTING_FIELDS"},
        ErrorCase{"QuaternionNotUnit",
                  [](json& r) {
                    r["sensor"]["orientation"] = {
                        {"quaternion", {{"w", 2}, {"x", 0}, {"y", 0}, {"z", 0}}}};
                  },
                  "sensor.orientation.quaternion", "FIELD_OUT_OF_RANGE"},
        ErrorCase{"QuaternionZero",
                  [](json& r) {
                    r["sensor"]["orientation"] = {{"quaternion", json::object()}};
                  },
                  "sensor.orientation.quaternion", "FIELD_OUT_OF_RANGE"},
        ErrorCase{"QuaternionUnknownField",
                  [](json& r) {
                    r["sensor"]["orientation"] = {{"quaternion", {{"w", 1}, {"i", 0}}}};
                  },
                  "sensor.orientation.quaternion.i", "UNKNOWN_FIELD"},
        ErrorCase{"HeadingAccuracyOutOfRange",
                  [](json& r) { r["sensor"]["headingAccuracyDeg"] = 181; },
                  "sensor.headingAccuracyDeg", "FIELD_OUT_OF_RANGE"},
        ErrorCase{"SensorMissing", [](json& r) { r.erase("sensor"); }, "sensor",
                  "REQUIRED_FIELD_MISSING"},
        ErrorCase{"SensorNotObject", [](json& r) { r["sensor"] = json::array(); }, "sensor",
                  "INVALID_TYPE"},
        ErrorCase{"IntrinsicsMissing", [](json& r) { r.erase("intrinsics"); }, "intrinsics",
                  "REQUIRED_FIELD_MISSING"},
        ErrorCase{"FocalLengthZero", [](json& r) { r["intrinsics"]["fx"] = 0; }, "intrinsics.fx",
                  "FIELD_OUT_OF_RANGE"},
        ErrorCase{"FovAndFocal", [](json& r) { r["intrinsics"]["horizontalFovDeg"] = 60; },
                  "intrinsics", "CONFLICTING_FIELDS"},
        ErrorCase{"FovOutOfRange",
                  [](json& r) {
                    r["intrinsics"] = {{"horizontalFovDeg", 180}};
                  },
                  "intrinsics.horizontalFovDeg", "FIELD_OUT_OF_RANGE"},
        ErrorCase{"OnlyPrincipalPoint",
                  [](json& r) {
                    r["intrinsics"] = {{"cx", 3}, {"cy", 2}};
                  },
                  "intrinsics.fx", "REQUIRED_FIELD_MISSING"},
        ErrorCase{"UnknownTopLevelField", [](json& r) { r["imagee"] = "x"; }, "imagee",
                  "UNKNOWN_FIELD"},
        ErrorCase{"UnknownOptionsField", [](json& r) { r["options"]["returnDiagnostic"] = true; },
                  "options.returnDiagnostic", "UNKNOWN_FIELD"},
        ErrorCase{"UnknownEnumValue", [](json& r) { r["options"]["estimate"] = "POSITION"; },
                  "options.estimate", "UNKNOWN_ENUM_VALUE"},
        ErrorCase{"UnknownEnumNumber", [](json& r) { r["options"]["estimate"] = 7; },
                  "options.estimate", "UNKNOWN_ENUM_VALUE"},
        ErrorCase{"DeadlineZero", [](json& r) { r["options"]["deadlineMs"] = 0; },
                  "options.deadlineMs", "FIELD_OUT_OF_RANGE"},
        ErrorCase{"DeadlineTooLong", [](json& r) { r["options"]["deadlineMs"] = 600000; },
                  "options.deadlineMs", "FIELD_OUT_OF_RANGE"},
        ErrorCase{"DeadlineFraction", [](json& r) { r["options"]["deadlineMs"] = 10.5; },
                  "options.deadlineMs", "INVALID_TYPE"},
        ErrorCase{"DiagnosticsNotBool", [](json& r) { r["options"]["returnDiagnostics"] = "yes"; },
                  "options.returnDiagnostics", "INVALID_TYPE"},
        ErrorCase{"ImageMissing", [](json& r) { r.erase("image"); }, "image",
                  "REQUIRED_FIELD_MISSING"},
        ErrorCase{"ImageNotBase64", [](json& r) { r["image"] = "not base64!"; }, "image",
                  "INVALID_BASE64"},
        ErrorCase{"ImageNotString", [](json& r) { r["image"] = 5; }, "image", "INVALID_TYPE"},
        ErrorCase{"SameFieldTwice", [](json& r) { r["sensor"]["horizontal_accuracy_m"] = 3; },
                  "sensor.horizontalAccuracyM", "CONFLICTING_FIELDS"}),
    [](const ::testing::TestParamInfo<ErrorCase>& case_info) { return case_info.param.name; });

TEST(LocalizeCodecTest, RejectsInvalidJsonOverflowAndDeepNesting) {
  auto not_json = ParseLocalizeRequest("{\"sensor\": ", {});
  ASSERT_FALSE(not_json.ok());
  EXPECT_EQ(not_json.error().details.at(0).reason, "INVALID_JSON");

  // JSON has no NaN literal, and a number that overflows a double is refused by the parser.
  for (const char* bad : {"1e999", "NaN", "-Infinity"}) {
    std::string text = BaseRequest().dump();
    const std::string needle = "\"latitude\":47.0";
    ASSERT_NE(text.find(needle), std::string::npos);
    text.replace(text.find(needle), needle.size(), std::string("\"latitude\":") + bad);
    auto overflow = ParseLocalizeRequest(text, {});
    ASSERT_FALSE(overflow.ok()) << bad;
    EXPECT_EQ(overflow.error().details.at(0).reason, "INVALID_JSON") << bad;
  }

  std::string deep(10000, '[');
  auto nested = ParseLocalizeRequest(deep + std::string(10000, ']'), {});
  ASSERT_FALSE(nested.ok());
  EXPECT_EQ(nested.error().details.at(0).reason, "INVALID_JSON");

  auto array = ParseLocalizeRequest("[]", {});
  ASSERT_FALSE(array.ok());
  EXPECT_EQ(array.error().details.at(0).reason, "INVALID_TYPE");
}

TEST(LocalizeCodecTest, MultipartRequestPartMustNotCarryTheImage) {
  RequestParseOptions options;
  options.image = ImageField::kForbidden;
  auto part = ParseLocalizeRequest(Example("localize_request_multipart_part.json"), options);
  ASSERT_TRUE(part.ok()) << part.error().message;
  EXPECT_TRUE(part->image.empty());
  auto with_image = ParseLocalizeRequest(Example("localize_request.json"), options);
  ASSERT_FALSE(with_image.ok());
  EXPECT_EQ(with_image.error().details.at(0).field, "image");
}

TEST(LocalizeCodecTest, ScenePrefixGoesIntoFieldPaths) {
  json request = BaseRequest();
  request["sensor"]["latitude"] = -100;
  RequestParseOptions options;
  options.image = ImageField::kOptional;
  auto parsed = ParseLocalizeRequestValue(request, options, "request");
  ASSERT_FALSE(parsed.ok());
  EXPECT_EQ(parsed.error().details.at(0).field, "request.sensor.latitude");
}

TEST(LocalizeCodecTest, ResolvesIntrinsicsAgainstTheImageSize) {
  IntrinsicsSpec fov;
  fov.horizontal_fov_deg = 90.0;
  auto camera = ResolveIntrinsics(fov, 640, 480);
  ASSERT_TRUE(camera.ok());
  EXPECT_NEAR(camera->fx, 320.0, 1e-9);
  EXPECT_DOUBLE_EQ(camera->cx, 319.5);
  EXPECT_DOUBLE_EQ(camera->cy, 239.5);

  IntrinsicsSpec focal;
  focal.fx = 500.0;
  camera = ResolveIntrinsics(focal, 640, 480);
  ASSERT_TRUE(camera.ok());
  EXPECT_DOUBLE_EQ(camera->fy, 500.0);
  EXPECT_DOUBLE_EQ(camera->cx, 319.5);

  focal.cx = 700.0;  // intrinsics of a bigger image
  camera = ResolveIntrinsics(focal, 640, 480);
  ASSERT_FALSE(camera.ok());
  EXPECT_EQ(camera.error().details.at(0).field, "intrinsics.cx");
  EXPECT_EQ(camera.error().details.at(0).reason, "FIELD_OUT_OF_RANGE");
}

TEST(LocalizeCodecTest, WritesTheResponseShape) {
  SensorPose sensor;
  sensor.position = {47.0, 8.0};
  sensor.world_from_cam = WorldFromCamFromHeadingPitchRoll({130.0, 5.0, -1.0});
  LocalizeResult result;
  result.status = LocalizeStatus::kOrientationOnly;
  result.position = sensor.position;
  result.world_from_cam = WorldFromCamFromHeadingPitchRoll({127.0, 5.0, -1.0});
  result.log_likelihood = -std::numeric_limits<double>::infinity();
  result.confidence = 0.5;
  result.message = "rotation from 12 vertical segments";
  result.position_covariance = 36.0 * Eigen::Matrix2d::Identity();  // the fix's 6 m
  result.position_covariance(1, 1) = 4.0;
  result.timings_ms = {{"lines", 25.0}, {"verticalVp", 1.5}};
  result.counters = {{"lineSegments", 400}, {"verticalInliers", 12}};
  ResponseExtras extras;
  extras.diagnostics = true;
  extras.request_id = "abc";
  extras.image_width = 640;
  extras.image_height = 480;
  extras.extra_timings_ms = {{"total", 30.0}};
  const json body = json::parse(WriteLocalizeResponse(result, sensor, extras));
  EXPECT_NEAR(body["pose"]["orientation"]["headingDeg"].get<double>(), 127.0, 1e-6);
  EXPECT_NEAR(body["pose"]["orientation"]["pitchDeg"].get<double>(), 5.0, 1e-6);
  EXPECT_NEAR(body["pose"]["orientation"]["rollDeg"].get<double>(), -1.0, 1e-6);
  EXPECT_TRUE(body["pose"]["orientation"]["quaternion"].contains("w"));
  EXPECT_NEAR(body["sensorPose"]["orientation"]["headingDeg"].get<double>(), 130.0, 1e-6);
  EXPECT_DOUBLE_EQ(body["sensorPose"]["latitude"].get<double>(), 47.0);
  EXPECT_DOUBLE_EQ(body["correction"]["horizontalM"].get<double>(), 0.0);
  EXPECT_NEAR(body["correction"]["rotationDeg"].get<double>(), 3.0, 1e-5);
  EXPECT_EQ(body["quality"]["status"], "ORIENTATION_ONLY");
  EXPECT_EQ(body["quality"]["positionCorrection"], "NOT_CORRECTED");
  EXPECT_FALSE(body["quality"].contains("logLikelihood"));  // -inf is not JSON
  EXPECT_EQ(body["quality"]["message"], "rotation from 12 vertical segments");
  EXPECT_DOUBLE_EQ(body["quality"]["horizontalAccuracyM"].get<double>(), 6.0);
  EXPECT_DOUBLE_EQ(body["quality"]["errorEllipse"]["semiMajorM"].get<double>(), 6.0);
  EXPECT_DOUBLE_EQ(body["quality"]["errorEllipse"]["semiMinorM"].get<double>(), 2.0);
  EXPECT_DOUBLE_EQ(body["quality"]["errorEllipse"]["majorAxisHeadingDeg"].get<double>(), 90.0);
  // A major axis a hair west of north rounds to 0, not to 180 (the range is [0, 180)).
  const double a = 179.999 * std::numbers::pi / 180.0;
  const Eigen::Vector2d axis(std::sin(a), std::cos(a));
  result.position_covariance = 9.0 * axis * axis.transpose() + Eigen::Matrix2d::Identity();
  json rounded = json::parse(WriteLocalizeResponse(result, sensor, extras));
  EXPECT_DOUBLE_EQ(rounded["quality"]["errorEllipse"]["majorAxisHeadingDeg"].get<double>(), 0.0);
  // A LOCALIZED answer says how much of the position the photo corrected.
  result.status = LocalizeStatus::kLocalized;
  result.position_correction = PositionCorrection::kAcrossFacade;
  rounded = json::parse(WriteLocalizeResponse(result, sensor, extras));
  EXPECT_EQ(rounded["quality"]["status"], "LOCALIZED");
  EXPECT_EQ(rounded["quality"]["positionCorrection"], "ACROSS_FACADE");
  result.position_correction = PositionCorrection::kFull;
  rounded = json::parse(WriteLocalizeResponse(result, sensor, extras));
  EXPECT_EQ(rounded["quality"]["positionCorrection"], "FULL");
  // A covariance that is not finite claims nothing.
  result.position_covariance(0, 1) = std::nan("");
  rounded = json::parse(WriteLocalizeResponse(result, sensor, extras));
  EXPECT_FALSE(rounded["quality"].contains("horizontalAccuracyM"));
  EXPECT_FALSE(rounded["quality"].contains("errorEllipse"));
  EXPECT_EQ(body["diagnostics"]["timingsMs"]["lines"], 25.0);
  EXPECT_EQ(body["diagnostics"]["timingsMs"]["total"], 30.0);
  EXPECT_EQ(body["diagnostics"]["lineSegments"], 400);
  EXPECT_EQ(body["diagnostics"]["hypotheses"], 0);
  EXPECT_EQ(body["diagnostics"]["counters"]["verticalInliers"], 12);
  EXPECT_EQ(body["diagnostics"]["requestId"], "abc");
  EXPECT_EQ(body["diagnostics"]["imageWidth"], 640);

  extras.diagnostics = false;
  EXPECT_FALSE(json::parse(WriteLocalizeResponse(result, sensor, extras)).contains("diagnostics"));
}

TEST(LocalizeCodecTest, WritesTheErrorShape) {
  const json body = json::parse(WriteErrorJson(ApiError::InvalidArgument(
      "sensor.latitude", "FIELD_OUT_OF_RANGE", "sensor.latitude must be in [-90, 90]")));
  EXPECT_EQ(body, json::parse(Example("error.json")));
  const ApiError deadline = ApiErrorFromStatus(DeadlineExceededError("too slow"));
  EXPECT_EQ(deadline.http_code, 504);
  EXPECT_EQ(deadline.status, "DEADLINE_EXCEEDED");
  EXPECT_EQ(ApiErrorFromStatus(FailedPreconditionError("no map")).http_code, 400);
  EXPECT_EQ(ApiErrorFromStatus(InternalError("bug")).http_code, 500);
  // The server and citypose-localize give the estimator's refusals the same reasons.
  EXPECT_EQ(EstimatorReasonFor(FailedPreconditionError("no map")), "NO_MAP_COVERAGE");
  EXPECT_EQ(EstimatorReasonFor(DeadlineExceededError("late")), "DEADLINE_EXCEEDED");
  EXPECT_EQ(EstimatorReasonFor(CancelledError("gone")), "CLIENT_CLOSED_REQUEST");
  EXPECT_EQ(EstimatorReasonFor(InvalidArgumentError("bad")), "INVALID_QUERY");
  EXPECT_EQ(EstimatorReasonFor(InternalError("bug")), "");
}

TEST(LocalizeCodecTest, Base64RoundTripsBothAlphabetsAndOptionalPadding) {
  std::string bytes;
  for (int i = 0; i < 256; ++i) bytes.push_back(static_cast<char>(i));
  for (size_t n = 0; n < 8; ++n) {
    const std::string in = bytes.substr(250 - n);
    const std::string encoded = EncodeBase64(in);
    std::string out;
    ASSERT_TRUE(DecodeBase64(encoded, &out));
    EXPECT_EQ(out, in);
    std::string unpadded = encoded;
    while (!unpadded.empty() && unpadded.back() == '=') unpadded.pop_back();
    ASSERT_TRUE(DecodeBase64(unpadded, &out));
    EXPECT_EQ(out, in);
  }
  std::string url_safe = EncodeBase64(bytes);
  for (char& c : url_safe) c = c == '+' ? '-' : c == '/' ? '_' : c;
  std::string out;
  ASSERT_TRUE(DecodeBase64(url_safe, &out));
  EXPECT_EQ(out, bytes);
  EXPECT_FALSE(DecodeBase64("abcde", &out));
  EXPECT_FALSE(DecodeBase64("ab=c", &out));
  EXPECT_FALSE(DecodeBase64("ab\ncd", &out));
  EXPECT_FALSE(DecodeBase64("a===", &out));
}

}  // namespace
}  // namespace citypose::wire
