#include "core/estimate/localizer.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <utility>
#include <vector>

#include "core/estimate/orientation.h"
#include "core/geo/rotation.h"
#include "core/map/city_map.h"
#include "core/map/in_memory_tile_source.h"
#include "core/map/tile_test_util.h"

namespace citypose {
namespace {

constexpr double kLat = 40.7203;
constexpr double kLon = -73.9890;

// A building from an ENU footprint (counter-clockwise) about (kLat, kLon).
Building MakeBuilding(uint32_t index, const std::vector<Eigen::Vector2d>& footprint,
                      double height_m) {
  return testing::MakeEnuBuilding(LocalEnuFrame(kLat, kLon), index, footprint, height_m);
}

// A block 20-40 m north of (kLat, kLon) and a smaller building to the north-east.
std::vector<Building> Street() {
  return {MakeBuilding(0, {{-40.0, 20.0}, {40.0, 20.0}, {40.0, 40.0}, {-40.0, 40.0}}, 20.0),
          MakeBuilding(1, {{14.0, 4.0}, {24.0, 4.0}, {24.0, 14.0}, {14.0, 14.0}}, 12.0)};
}

const CityMap& TestMap() {
  static const CityMap* map = [] {
    StatusOr<std::shared_ptr<InMemoryTileSource>> source = InMemoryTileSource::Create(Street());
    EXPECT_TRUE(source.ok()) << source.status().ToString();
    StatusOr<CityMap> city = CityMap::Create(*source);
    EXPECT_TRUE(city.ok()) << city.status().ToString();
    return new CityMap(std::move(city).value());
  }();
  return *map;
}

LocalizeQuery ValidQuery() {
  LocalizeQuery query;
  query.image = cv::Mat(480, 640, CV_8UC3, cv::Scalar(90, 90, 90));
  query.camera = PinholeCamera::FromHorizontalFov(640, 480, 60.0);
  query.sensor.position = {kLat, kLon};
  query.sensor.world_from_cam = WorldFromCamFromHeadingPitchRoll({130.0, 5.0, -1.0});
  query.mode = EstimateMode::kOrientation;
  return query;
}

TEST(LocalizerTest, ValidQueryPasses) { EXPECT_TRUE(ValidateLocalizeQuery(ValidQuery()).ok()); }

TEST(LocalizerTest, RejectsEmptyImage) {
  LocalizeQuery query = ValidQuery();
  query.image = cv::Mat();
  EXPECT_EQ(Localize(query, TestMap(), {}).status().code(), StatusCode::kInvalidArgument);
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
  // The accuracies scale the confidence and the error ellipse: NaN or negative is refused.
  for (double bad : {std::nan(""), -1.0, std::numeric_limits<double>::infinity()}) {
    query = ValidQuery();
    query.sensor.horizontal_accuracy_m = bad;
    EXPECT_EQ(ValidateLocalizeQuery(query).code(), StatusCode::kInvalidArgument) << bad;
    query = ValidQuery();
    query.sensor.heading_accuracy_deg = bad;
    EXPECT_EQ(ValidateLocalizeQuery(query).code(), StatusCode::kInvalidArgument) << bad;
  }
  query = ValidQuery();
  query.sensor.horizontal_accuracy_m = 0.0;  // the fix claims nothing: min_horizontal_accuracy_m
  EXPECT_TRUE(ValidateLocalizeQuery(query).ok());
}

TEST(LocalizerTest, RejectsInvalidOptions) {
  LocalizerOptions options;
  options.map_radius_m = -1.0;
  EXPECT_EQ(Localize(ValidQuery(), TestMap(), options).status().code(),
            StatusCode::kInvalidArgument);
}

TEST(LocalizerTest, HonoursCancellationAndDeadline) {
  LocalizeQuery query = ValidQuery();
  std::atomic<bool> cancelled{true};
  query.cancelled = &cancelled;
  EXPECT_EQ(Localize(query, TestMap(), {}).status().code(), StatusCode::kCancelled);
  query = ValidQuery();
  query.deadline = std::chrono::steady_clock::now() - std::chrono::seconds(1);
  EXPECT_EQ(Localize(query, TestMap(), {}).status().code(), StatusCode::kDeadlineExceeded);
}

TEST(LocalizerTest, BlankPhotoKeepsTheSensorPoseAndSaysWhy) {
  LocalizeQuery query = ValidQuery();
  StatusOr<LocalizeResult> result = Localize(query, TestMap(), {});
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_EQ(result->status, LocalizeStatus::kSensorOnly);
  EXPECT_TRUE(result->world_from_cam.isApprox(query.sensor.world_from_cam));
  EXPECT_NE(result->message.find("too few"), std::string::npos) << result->message;
  ASSERT_GE(result->timings_ms.size(), 4u);
  EXPECT_EQ(result->timings_ms[0].first, "validate");
  EXPECT_EQ(result->timings_ms[1].first, "map");
  EXPECT_EQ(result->timings_ms[2].first, "lines");
  // The position is the sensor's, as uncertain as the fix: the default 10 m without a reported
  // accuracy, the reported one otherwise, never below min_horizontal_accuracy_m.
  EXPECT_TRUE(result->position_covariance.isApprox(100.0 * Eigen::Matrix2d::Identity()));
  LocalizerOptions options;
  for (const auto& [reported, expected] : {std::pair{6.0, 6.0}, std::pair{0.5, 3.0}}) {
    query.sensor.horizontal_accuracy_m = reported;
    result = Localize(query, TestMap(), options);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    EXPECT_TRUE(
        result->position_covariance.isApprox(expected * expected * Eigen::Matrix2d::Identity()))
        << reported << " m reported:\n"
        << result->position_covariance;
  }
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
  StatusOr<LocalizeResult> result = Localize(query, TestMap(), {});
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_EQ(result->status, LocalizeStatus::kOrientationOnly) << result->message;
  const Eigen::Vector3d up = result->world_from_cam.transpose() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d true_up = truth.transpose() * Eigen::Vector3d::UnitZ();
  EXPECT_LT(RadToDeg(std::acos(std::min(1.0, up.dot(true_up)))), 0.2);
  // No façade classifier in the default options: the translation stage keeps the sensor position.
  EXPECT_NE(result->message.find("the sensor position is kept"), std::string::npos)
      << result->message;
  EXPECT_GT(result->counters.at("verticalInliers"), 10);
}

TEST(LocalizerTest, NoCoverageIsAFailedPrecondition) {
  LocalizeQuery query = ValidQuery();
  query.sensor.position = {kLat + 0.05, kLon};  // 5.5 km north
  StatusOr<LocalizeResult> result = Localize(query, TestMap(), {});
  EXPECT_EQ(result.status().code(), StatusCode::kFailedPrecondition);
}

// Draws the visible edges of the street's buildings (window grid, storey bands, wall edges)
// as seen from `pose`: a synthetic photo whose lines LSD finds.
cv::Mat DrawStreet(const CameraPose& pose, const PinholeCamera& camera) {
  cv::Mat image(camera.height, camera.width, CV_8UC3, cv::Scalar(70, 70, 70));
  auto draw = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& q) {
    const Eigen::Vector3d a = pose.CamFromWorld(p);
    const Eigen::Vector3d b = pose.CamFromWorld(q);
    if (a.z() < 1.0 || b.z() < 1.0) return;
    const Eigen::Vector2d u = *camera.Project(a);
    const Eigen::Vector2d v = *camera.Project(b);
    // cv::line takes pixel centres at integers with shift bits for sub-pixel precision.
    constexpr int kShift = 4;
    auto pt = [](const Eigen::Vector2d& x) {
      return cv::Point(static_cast<int>(std::lround(x.x() * (1 << kShift))),
                       static_cast<int>(std::lround(x.y() * (1 << kShift))));
    };
    cv::line(image, pt(u), pt(v), cv::Scalar(230, 230, 230), 3, cv::LINE_AA, kShift);
  };
  // South wall of the block (y = 20), west wall of the small building (x = 14).
  for (double x = -38.0; x <= 38.0; x += 4.0) draw({x, 20.0, 0.5}, {x, 20.0, 19.5});
  for (double z = 3.0; z < 20.0; z += 3.0) draw({-39.0, 20.0, z}, {39.0, 20.0, z});
  for (double y = 4.5; y <= 13.5; y += 3.0) draw({14.0, y, 0.5}, {14.0, y, 11.5});
  for (double z = 2.0; z < 12.0; z += 2.5) draw({14.0, 4.2, z}, {14.0, 13.8, z});
  return image;
}

TEST(LocalizerTest, CorrectsTheHeadingFromTheMapsFacades) {
  PinholeCamera camera = PinholeCamera::FromHorizontalFov(1024, 768, 65.0);
  CameraPose truth;
  truth.world_from_cam = WorldFromCamFromHeadingPitchRoll({28.0, 9.0, 1.0});
  truth.cam_in_world = {0.0, 0.0, kDefaultCameraHeightM};
  LocalizeQuery query = ValidQuery();
  query.camera = camera;
  query.image = DrawStreet(truth, camera);
  for (double heading_error : {-25.0, 0.0, 18.0}) {
    query.sensor.world_from_cam =
        WorldFromCamFromHeadingPitchRoll({28.0 + heading_error, 11.5, -1.5});
    StatusOr<LocalizeResult> result = Localize(query, TestMap(), {});
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    EXPECT_EQ(result->status, LocalizeStatus::kOrientationOnly) << result->message;
    EXPECT_GT(result->counters.at("yawInliers"), 5) << result->message;
    EXPECT_LT(RotationAngleBetweenDeg(result->world_from_cam, truth.world_from_cam), 0.4)
        << "heading error " << heading_error << ": " << result->message;
  }
}

TEST(LocalizerTest, LargePhotosAreResampledWithTheirIntrinsics) {
  // The drawn street at 2048x1536: resampled to 1024 long side before any stage, it must give
  // the rotation the 1024x768 photo gives, and say it was resampled.
  CameraPose truth;
  truth.world_from_cam = WorldFromCamFromHeadingPitchRoll({28.0, 9.0, 1.0});
  truth.cam_in_world = {0.0, 0.0, kDefaultCameraHeightM};
  LocalizeQuery query = ValidQuery();
  query.sensor.world_from_cam = WorldFromCamFromHeadingPitchRoll({40.0, 11.5, -1.5});
  query.camera = PinholeCamera::FromHorizontalFov(1024, 768, 65.0);
  query.image = DrawStreet(truth, query.camera);
  StatusOr<LocalizeResult> small = Localize(query, TestMap(), {});
  ASSERT_TRUE(small.ok()) << small.status().ToString();
  EXPECT_EQ(small->counters.count("resampledFromLongSide"), 0u);

  query.camera = PinholeCamera::FromHorizontalFov(2048, 1536, 65.0);
  query.image = DrawStreet(truth, query.camera);
  StatusOr<LocalizeResult> large = Localize(query, TestMap(), {});
  ASSERT_TRUE(large.ok()) << large.status().ToString();
  EXPECT_EQ(large->counters.at("resampledFromLongSide"), 2048);
  bool timed = false;
  for (const auto& [stage, ms] : large->timings_ms) timed |= stage == "resample";
  EXPECT_TRUE(timed);
  EXPECT_EQ(large->status, LocalizeStatus::kOrientationOnly) << large->message;
  EXPECT_LT(RotationAngleBetweenDeg(large->world_from_cam, truth.world_from_cam), 0.5)
      << large->message;
  EXPECT_LT(RotationAngleBetweenDeg(large->world_from_cam, small->world_from_cam), 0.5);

  LocalizerOptions bad;
  bad.max_image_long_side = 10;
  EXPECT_EQ(Localize(query, TestMap(), bad).status().code(), StatusCode::kInvalidArgument);
}

// Offsets are clockwise headings from the returned rotation's: a peak turned counter-clockwise
// (RotationZ(+phi)) about the vertical is -phi; peaks under the share of the highest score, and
// everything when the yaw stage found nothing, are left out.
TEST(LocalizerTest, AlternativeHeadingOffsetsFollowThePeaksAndTheShare) {
  OrientationEstimate orientation;
  orientation.yaw.found = true;
  orientation.yaw.world_from_cam_v = WorldFromCamFromHeadingPitchRoll({350.0, 5.0, -2.0});
  for (const auto& [correction_deg, score] :
       std::vector<std::pair<double, double>>{{4.0, 10.0}, {-20.0, 6.0}, {30.0, 4.0}}) {
    YawPeak peak;
    peak.correction_rad = DegToRad(correction_deg);
    peak.score = score;
    orientation.yaw.peaks.push_back(peak);
  }
  // The returned rotation: the first peak, as if the joint refinement had kept it.
  const Eigen::Matrix3d returned = RotationZ(DegToRad(4.0)) * orientation.yaw.world_from_cam_v;
  std::vector<double> offsets = AlternativeHeadingOffsets(orientation, returned, 0.5);
  ASSERT_EQ(offsets.size(), 2u);
  EXPECT_NEAR(RadToDeg(offsets[0]), 0.0, 1e-9);
  EXPECT_NEAR(RadToDeg(offsets[1]), 24.0, 1e-9);  // 20 degrees clockwise of the sensor's yaw
  offsets = AlternativeHeadingOffsets(orientation, returned, 0.0);
  ASSERT_EQ(offsets.size(), 3u);
  EXPECT_NEAR(RadToDeg(offsets[2]), -26.0, 1e-9);
  EXPECT_TRUE(AlternativeHeadingOffsets(orientation, returned, 1.5).empty());
  orientation.yaw.found = false;
  EXPECT_TRUE(AlternativeHeadingOffsets(orientation, returned, 0.0).empty());
}

TEST(LocalizerOptionsTest, AlternativeHeadingShareMustBeANonNegativeNumber) {
  LocalizerOptions options;
  std::string error;
  EXPECT_TRUE(options.IsValid(&error)) << error;
  options.alternative_heading_min_score_share = 2.0;  // above 1: off, still valid
  EXPECT_TRUE(options.IsValid(&error)) << error;
  for (double bad : {-0.1, std::nan("")}) {
    options.alternative_heading_min_score_share = bad;
    EXPECT_FALSE(options.IsValid(&error));
    EXPECT_NE(error.find("alternative_heading_min_score_share"), std::string::npos) << error;
  }
}

}  // namespace
}  // namespace citypose
