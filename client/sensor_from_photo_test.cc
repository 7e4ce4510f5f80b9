#include "client/sensor_from_photo.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <sstream>

#include "core/estimate/vertical_vanishing_point.h"
#include "core/geo/rotation.h"
#include "core/vision/line_segments.h"
#include "proto/localize_codec.h"

namespace citypose::client {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using ::testing::HasSubstr;

const fs::path kPhotos = fs::path(CITYPOSE_SHARED_DATA_DIR) / "photos";

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

PhotoMetadata PhoneMetadata() {
  PhotoMetadata m;
  m.has_exif = true;
  m.latitude_deg = 40.7203;
  m.longitude_deg = -73.989;
  m.heading_deg = 130.0;
  m.heading_source = "Mapillary MAPCompassHeading.TrueHeading";
  m.heading_accuracy_deg = 15.0;
  m.horizontal_accuracy_m = 8.0;
  m.focal_length_35mm = 28.0;
  m.down_in_device = Eigen::Vector3d(0.0, -0.97, 0.2);  // portrait, looking slightly up
  return m;
}

// The request the server would read, parsed by the server's own codec.
wire::LocalizeRequestData Parse(const json& request) {
  auto parsed = wire::ParseLocalizeRequestValue(request, {.image = wire::ImageField::kForbidden});
  EXPECT_TRUE(parsed.ok()) << parsed.error().message;
  return parsed.ok() ? *parsed : wire::LocalizeRequestData{};
}

TEST(DownInCamFromDevice, UprightPortraitAndBothLandscapesGiveImageDown) {
  // Core Motion axes: x right, y up the screen in portrait, z out of the screen.
  for (const Eigen::Vector3d& device : {Eigen::Vector3d(0, -1, 0),    // portrait
                                        Eigen::Vector3d(1, 0, 0),     // top of the phone right
                                        Eigen::Vector3d(-1, 0, 0),    // top of the phone left
                                        Eigen::Vector3d(0, 1, 0)}) {  // upside down
    const std::optional<Eigen::Vector3d> cam = DownInCamFromDevice(device);
    ASSERT_TRUE(cam);
    EXPECT_TRUE(cam->isApprox(Eigen::Vector3d(0, 1, 0), 1e-12)) << cam->transpose();
  }
  // Tilted up: gravity has a part out of the screen (towards the user), behind the camera.
  const std::optional<Eigen::Vector3d> up = DownInCamFromDevice({0.0, -0.8, 0.6});
  ASSERT_TRUE(up);
  double pitch = 0, roll = 0;
  ASSERT_TRUE(PitchRollFromDownInCam(*up, &pitch, &roll));
  EXPECT_NEAR(pitch, 36.87, 0.01);
  EXPECT_NEAR(roll, 0.0, 1e-9);
  // Flat on its back, looking at the ground: no side was down.
  EXPECT_FALSE(DownInCamFromDevice({0.05, 0.05, -1.0}));
  EXPECT_FALSE(DownInCamFromDevice({std::nan(""), 1, 0}));
}

TEST(DownInCamFromDevice, RecoversPitchAndRollOfAPortraitPhoneAnyHeading) {
  // device_from_cam of the back camera held in portrait: x = x, y = -y, z = -z.
  const Eigen::Matrix3d device_from_cam = Eigen::Vector3d(1, -1, -1).asDiagonal();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> heading(0, 360), pitch(-60, 60), roll(-40, 40);
  for (int i = 0; i < 500; ++i) {
    const HeadingPitchRoll truth{heading(rng), pitch(rng), roll(rng)};
    const Eigen::Vector3d down_in_cam =
        WorldFromCamFromHeadingPitchRoll(truth).transpose() * Eigen::Vector3d(0, 0, -1);
    const std::optional<Eigen::Vector3d> back = DownInCamFromDevice(device_from_cam * down_in_cam);
    ASSERT_TRUE(back);
    double p = 0, r = 0;
    ASSERT_TRUE(PitchRollFromDownInCam(*back, &p, &r));
    EXPECT_NEAR(p, truth.pitch_deg, 1e-9);
    EXPECT_NEAR(r, truth.roll_deg, 1e-9);
  }
}

TEST(FocalPixelsFrom35mm, UsesTheLongSide) {
  EXPECT_NEAR(FocalPixelsFrom35mm(35, 3264, 2448), 3173.33, 0.01);
  EXPECT_NEAR(FocalPixelsFrom35mm(35, 768, 1024), 995.56, 0.01);
}

TEST(BuildLocalizeRequest, TakesEverythingFromThePhotoAndTheServerAcceptsIt) {
  StatusOr<PhotoRequest> r = BuildLocalizeRequest(PhoneMetadata(), 1008, 756, nullptr, {});
  ASSERT_TRUE(r.ok()) << r.status().message();
  const wire::LocalizeRequestData data = Parse(r->request);
  EXPECT_DOUBLE_EQ(data.sensor.position.lat, 40.7203);
  EXPECT_DOUBLE_EQ(data.sensor.position.lon, -73.989);
  const HeadingPitchRoll hpr = HeadingPitchRollFromWorldFromCam(data.sensor.world_from_cam);
  EXPECT_NEAR(hpr.heading_deg, 130.0, 1e-9);
  EXPECT_NEAR(hpr.pitch_deg, 11.65, 0.01);  // asin(0.2 / |(0, -0.97, 0.2)|)
  EXPECT_NEAR(hpr.roll_deg, 0.0, 1e-9);
  EXPECT_EQ(data.sensor.horizontal_accuracy_m, 8.0);
  EXPECT_EQ(data.sensor.heading_accuracy_deg, 15.0);
  EXPECT_EQ(data.mode, EstimateMode::kPose);
  auto camera = wire::ResolveIntrinsics(data.intrinsics, 1008, 756);
  ASSERT_TRUE(camera.ok());
  EXPECT_NEAR(camera->fx, 28.0 / 36.0 * 1008, 1e-9);
  EXPECT_NEAR(camera->cx, 503.5, 1e-9);
  EXPECT_FALSE(r->request.contains("image"));
  EXPECT_THAT(::testing::PrintToString(r->provenance), HasSubstr("sensor.latitude: EXIF"));
}

TEST(BuildLocalizeRequest, FlagsBeatTheRequestFileWhichBeatsThePhoto) {
  // A scene file (DESIGN.md §4) with a quaternion orientation and snake_case names.
  const Eigen::Matrix3d file_rotation = WorldFromCamFromHeadingPitchRoll({200.0, 3.0, -1.0});
  const QuaternionWxyz q = QuaternionFromRotation(file_rotation);
  const json scene = {
      {"request",
       {{"image", "ignored"},
        {"intrinsics", {{"horizontalFovDeg", 60.0}}},
        {"sensor",
         {{"latitude", 47.0},
          {"longitude", 8.0},
          {"horizontal_accuracy_m", 12.0},
          {"orientation", {{"quaternion", {{"w", q.w}, {"x", q.x}, {"y", q.y}, {"z", q.z}}}}}}}}},
      {"truth", json::object()}};
  // The file's values replace the photo's.
  StatusOr<PhotoRequest> from_file = BuildLocalizeRequest(PhoneMetadata(), 1024, 768, &scene, {});
  ASSERT_TRUE(from_file.ok()) << from_file.status().message();
  wire::LocalizeRequestData data = Parse(from_file->request);
  EXPECT_DOUBLE_EQ(data.sensor.position.lat, 47.0);
  EXPECT_EQ(data.sensor.horizontal_accuracy_m, 12.0);
  EXPECT_LT(RotationAngleBetweenDeg(data.sensor.world_from_cam, file_rotation), 1e-6);
  EXPECT_EQ(data.intrinsics.horizontal_fov_deg, 60.0);

  // Flags replace both; one angle given turns the quaternion into angles and keeps the rest.
  RequestOverrides flags;
  flags.latitude_deg = 47.001;
  flags.heading_deg = 210.0;
  flags.horizontal_accuracy_m = 3.0;
  flags.fx = 900.0;
  flags.estimate = "ORIENTATION";
  flags.deadline_ms = 1500;
  flags.return_diagnostics = true;
  StatusOr<PhotoRequest> with_flags =
      BuildLocalizeRequest(PhoneMetadata(), 1024, 768, &scene, flags);
  ASSERT_TRUE(with_flags.ok()) << with_flags.status().message();
  data = Parse(with_flags->request);
  EXPECT_DOUBLE_EQ(data.sensor.position.lat, 47.001);
  EXPECT_DOUBLE_EQ(data.sensor.position.lon, 8.0);
  const HeadingPitchRoll hpr = HeadingPitchRollFromWorldFromCam(data.sensor.world_from_cam);
  EXPECT_NEAR(hpr.heading_deg, 210.0, 1e-9);
  EXPECT_NEAR(hpr.pitch_deg, 3.0, 1e-9);
  EXPECT_NEAR(hpr.roll_deg, -1.0, 1e-9);
  EXPECT_EQ(data.sensor.horizontal_accuracy_m, 3.0);
  EXPECT_FALSE(with_flags->request["sensor"].contains("horizontal_accuracy_m"));
  EXPECT_EQ(data.intrinsics.fx, 900.0);
  EXPECT_FALSE(data.intrinsics.horizontal_fov_deg);
  EXPECT_EQ(data.mode, EstimateMode::kOrientation);
  EXPECT_EQ(data.deadline_ms, 1500);
  EXPECT_TRUE(data.return_diagnostics);
}

TEST(BuildLocalizeRequest, ThePhotosAccuraciesOnlyGoWithThePhotosOwnValues) {
  RequestOverrides where;
  where.latitude_deg = 47.0;
  where.longitude_deg = 8.0;
  StatusOr<PhotoRequest> r = BuildLocalizeRequest(PhoneMetadata(), 1024, 768, nullptr, where);
  ASSERT_TRUE(r.ok()) << r.status().message();
  wire::LocalizeRequestData data = Parse(r->request);
  EXPECT_FALSE(data.sensor.horizontal_accuracy_m);    // the photo's 8 m was for its own fix
  EXPECT_EQ(data.sensor.heading_accuracy_deg, 15.0);  // the heading is still the photo's

  RequestOverrides heading;
  heading.heading_deg = 10.0;
  r = BuildLocalizeRequest(PhoneMetadata(), 1024, 768, nullptr, heading);
  ASSERT_TRUE(r.ok()) << r.status().message();
  data = Parse(r->request);
  EXPECT_EQ(data.sensor.horizontal_accuracy_m, 8.0);
  EXPECT_FALSE(data.sensor.heading_accuracy_deg);
}

TEST(UseIntrinsics, TheServerResolvesTheResizedCameraExactly) {
  StatusOr<PhotoRequest> r = BuildLocalizeRequest(PhoneMetadata(), 4032, 3024, nullptr, {});
  ASSERT_TRUE(r.ok()) << r.status().message();
  const PinholeCamera small = r->camera.Scaled(1024.0 / 4032.0);
  UseIntrinsics(small, &*r);
  const wire::LocalizeRequestData data = Parse(r->request);
  auto camera = wire::ResolveIntrinsics(data.intrinsics, small.width, small.height);
  ASSERT_TRUE(camera.ok()) << camera.error().message;
  EXPECT_EQ(small.width, 1024);
  EXPECT_EQ(small.height, 768);
  EXPECT_DOUBLE_EQ(camera->fx, small.fx);
  EXPECT_DOUBLE_EQ(camera->cx, small.cx);
  EXPECT_DOUBLE_EQ(camera->cy, small.cy);
  EXPECT_NEAR(camera->fx, 28.0 / 36.0 * 1024.0, 1e-9);  // the 35 mm rule at the new size
  EXPECT_EQ(r->camera.width, 1024);
}

TEST(BuildLocalizeRequest, SaysWhatIsMissingAndHowToGiveIt) {
  PhotoMetadata none;
  StatusOr<PhotoRequest> r = BuildLocalizeRequest(none, 640, 480, nullptr, {});
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("--lat and --lon"));

  RequestOverrides where;
  where.latitude_deg = 40.7;
  where.longitude_deg = -73.99;
  r = BuildLocalizeRequest(none, 640, 480, nullptr, where);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("--heading"));

  where.heading_deg = 90;
  r = BuildLocalizeRequest(none, 640, 480, nullptr, where);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("--fx"));

  // Everything given, pitch and roll default to level with a note.
  where.horizontal_fov_deg = 65;
  r = BuildLocalizeRequest(none, 640, 480, nullptr, where);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_THAT(::testing::PrintToString(r->provenance), HasSubstr("no accelerometer reading"));

  // What the server's codec refuses is refused here with its message.
  where.latitude_deg = 91.0;
  r = BuildLocalizeRequest(none, 640, 480, nullptr, where);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("sensor.latitude"));
  where.latitude_deg = 40.7;
  where.horizontal_fov_deg = 200;
  r = BuildLocalizeRequest(none, 640, 480, nullptr, where);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("intrinsics"));
  const json not_an_object = json::array();
  EXPECT_FALSE(BuildLocalizeRequest(none, 640, 480, &not_an_object, where).ok());
}

// The vertical vanishing point of a photo's lines, searched from a level prior at `heading` (so
// no accelerometer reading can steer it): the camera's pitch and roll by its own pixels.
std::optional<VerticalEstimate> VerticalFromLines(cv::Mat photo, PinholeCamera camera,
                                                  double heading_deg) {
  // Lines at about 1024 px, like the server's orientation stage.
  const double scale = 1024.0 / std::max(photo.cols, photo.rows);
  if (scale < 1.0) {
    cv::resize(photo, photo, {}, scale, scale, cv::INTER_AREA);
    camera = camera.Scaled(scale);
  }
  StatusOr<std::vector<LineSegment>> segments = DetectLineSegments(photo, {});
  if (!segments.ok()) return std::nullopt;
  VerticalOptions wide;
  wide.drop_below_horizon = false;
  wide.candidate_angle_deg = 30.0;
  wide.max_correction_deg = 35.0;
  StatusOr<VerticalEstimate> vertical = EstimateVerticalVanishingPoint(
      *segments, camera, WorldFromCamFromHeadingPitchRoll({heading_deg, 0.0, 0.0}), wide);
  if (!vertical.ok() || !vertical->found) return std::nullopt;
  return *vertical;
}

// The Mapillary app's accelerometer on the real photos of ../shared/data/photos against the
// photos' own vertical lines: the vertical vanishing point, searched from a level prior (so the
// accelerometer cannot steer it), must agree with the gravity the request carries. This pins
// the device-axes convention for pitch: the Berlin photos look 12-24 degrees up, so a wrong sign
// or axis is 25-50 degrees off there. Measured: Berlin 1.3-2.7 degrees apart; Lund (pitch 0.5-4,
// roll about 1.7 by the accelerometer and about 0 by the lines: the phone's own bias) 1.4-6.7,
// median 2.9.
TEST(BuildLocalizeRequest, RealPhotosGravityAgreesWithTheirVerticalLines) {
  if (!fs::exists(kPhotos / "lund" / "05.jpg")) {
    GTEST_SKIP() << "no " << kPhotos << " (the shared data is not beside the checkout)";
  }
  std::vector<double> errors;
  int compared = 0;
  for (const char* name : {"berlin/01.jpg", "berlin/02.jpg", "berlin/03.jpg", "lund/02.jpg",
                           "lund/05.jpg", "lund/08.jpg", "lund/12.jpg", "lund/16.jpg",
                           "lund/20.jpg", "lund/22.jpg", "lund/26.jpg", "lund/29.jpg"}) {
    SCOPED_TRACE(name);
    const std::string bytes = ReadFile(kPhotos / name);
    const PhotoMetadata metadata = ReadPhotoMetadata(bytes);
    cv::Mat photo = cv::imread((kPhotos / name).string(), cv::IMREAD_COLOR);
    ASSERT_FALSE(photo.empty());
    StatusOr<PhotoRequest> r = BuildLocalizeRequest(metadata, photo.cols, photo.rows, nullptr, {});
    ASSERT_TRUE(r.ok()) << r.status().message();
    const wire::LocalizeRequestData data = Parse(r->request);
    const HeadingPitchRoll sensor = HeadingPitchRollFromWorldFromCam(data.sensor.world_from_cam);
    const std::optional<VerticalEstimate> vertical =
        VerticalFromLines(photo, r->camera, sensor.heading_deg);
    if (!vertical) continue;
    ++compared;
    const Eigen::Vector3d up_from_gravity =
        data.sensor.world_from_cam.transpose() * Eigen::Vector3d::UnitZ();
    const double error = AngleBetweenDirectionsDeg(vertical->up_in_cam, up_from_gravity);
    const HeadingPitchRoll lines = HeadingPitchRollFromWorldFromCam(vertical->world_from_cam);
    std::printf(
        "%-14s accelerometer pitch %6.2f roll %6.2f, lines pitch %6.2f roll %6.2f: %5.2f deg "
        "apart (%d inliers)\n",
        name, sensor.pitch_deg, sensor.roll_deg, lines.pitch_deg, lines.roll_deg, error,
        vertical->inliers);
    errors.push_back(error);
    EXPECT_LT(error, std::string(name).starts_with("berlin") ? 3.5 : 8.0);
  }
  ASSERT_GE(compared, 9) << "too few photos gave a vertical vanishing point";
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() / 2], 3.5);
}

// The roll sign on real pixels: a Mapillary photo turned as if the phone had been rolled 12
// degrees, right side down (the scene turns counter-clockwise in the image), and the
// accelerometer reading that roll gives (in the app's landscape hold the image's right is the
// phone's top, +y, so the top dips: gravity turns from +x towards +y). The lines and the request
// must both say about +12; a wrong roll sign in the device mapping says -12.
TEST(BuildLocalizeRequest, RealPhotoRolledByTwelveDegreesRollsTheRequestTheSameWay) {
  if (!fs::exists(kPhotos / "lund" / "16.jpg")) {
    GTEST_SKIP() << "no " << kPhotos << " (the shared data is not beside the checkout)";
  }
  constexpr double kRollDeg = 12.0;
  for (const char* name : {"lund/16.jpg", "berlin/02.jpg"}) {
    SCOPED_TRACE(name);
    PhotoMetadata metadata = ReadPhotoMetadata(ReadFile(kPhotos / name));
    ASSERT_TRUE(metadata.down_in_device);
    cv::Mat photo = cv::imread((kPhotos / name).string(), cv::IMREAD_COLOR);
    ASSERT_FALSE(photo.empty());
    if (photo.cols > 1024) cv::resize(photo, photo, {1024, 768}, 0, 0, cv::INTER_AREA);
    // Magnified 1.3 x so the turned photo has no empty corners (their edges would be lines).
    constexpr double kZoom = 1.3;
    const cv::Mat turn = cv::getRotationMatrix2D(
        cv::Point2f((photo.cols - 1) / 2.0f, (photo.rows - 1) / 2.0f), kRollDeg, kZoom);
    cv::Mat rolled;
    cv::warpAffine(photo, rolled, turn, photo.size(), cv::INTER_LINEAR);
    const Eigen::Vector3d g = *metadata.down_in_device;
    const double r = kRollDeg * M_PI / 180.0;
    metadata.down_in_device = Eigen::Vector3d(g.x() * std::cos(r) - g.y() * std::sin(r),
                                              g.x() * std::sin(r) + g.y() * std::cos(r), g.z());
    RequestOverrides zoomed;
    zoomed.fx = kZoom * FocalPixelsFrom35mm(*metadata.focal_length_35mm, photo.cols, photo.rows);
    StatusOr<PhotoRequest> request =
        BuildLocalizeRequest(metadata, rolled.cols, rolled.rows, nullptr, zoomed);
    ASSERT_TRUE(request.ok()) << request.status().message();
    const HeadingPitchRoll sent =
        HeadingPitchRollFromWorldFromCam(Parse(request->request).sensor.world_from_cam);
    const std::optional<VerticalEstimate> vertical =
        VerticalFromLines(rolled, request->camera, sent.heading_deg);
    ASSERT_TRUE(vertical);
    const HeadingPitchRoll lines = HeadingPitchRollFromWorldFromCam(vertical->world_from_cam);
    std::printf("%-14s rolled %.0f deg: request roll %6.2f, lines roll %6.2f\n", name, kRollDeg,
                sent.roll_deg, lines.roll_deg);
    EXPECT_GT(sent.roll_deg, 9.0);
    EXPECT_GT(lines.roll_deg, 9.0);
    EXPECT_NEAR(sent.roll_deg, lines.roll_deg, 3.0);
  }
}

}  // namespace
}  // namespace citypose::client
