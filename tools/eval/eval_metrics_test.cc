// citypose-eval's arithmetic and scene reading on hand-made cases: known rotation and position
// errors, table shares and medians on short lists, and scene files that are broken in each way
// the loader must report (and not abort on).

#include "tools/eval/eval_metrics.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "core/geo/rotation.h"
#include "core/synth/scene_geometry.h"
#include "tools/eval/eval_plots.h"
#include "tools/eval/scene_loader.h"

namespace citypose::eval {
namespace {

namespace fs = std::filesystem;

Eigen::Matrix3d Hpr(double h, double p, double r) {
  return WorldFromCamFromHeadingPitchRoll({h, p, r});
}

TEST(RotationError, IdenticalIsZero) {
  EXPECT_NEAR(RotationErrorDeg(Hpr(130, 5, -1), Hpr(130, 5, -1)), 0.0, 1e-6);
}

TEST(RotationError, HeadingOnlyAtZeroPitch) {
  EXPECT_NEAR(RotationErrorDeg(Hpr(130, 0, 0), Hpr(142.5, 0, 0)), 12.5, 1e-9);
  // Across north: 355 -> 5 is 10 degrees, not 350.
  EXPECT_NEAR(RotationErrorDeg(Hpr(355, 0, 0), Hpr(5, 0, 0)), 10.0, 1e-9);
}

TEST(RotationError, KnownAxisAngleAtAnyPose) {
  const Eigen::Matrix3d truth = Hpr(77, 11, 2);
  // A 7-degree turn about an arbitrary camera-frame axis: the error is 7 whatever the axis.
  const Eigen::Matrix3d delta =
      Eigen::AngleAxisd(DegToRad(7.0), Eigen::Vector3d(0.3, -0.5, 0.8).normalized())
          .toRotationMatrix();
  EXPECT_NEAR(RotationErrorDeg(truth * delta, truth), 7.0, 1e-9);
  EXPECT_NEAR(RotationErrorDeg(truth, truth * delta), 7.0, 1e-9);
  // Pitch and roll differences alone.
  EXPECT_NEAR(RotationErrorDeg(Hpr(10, 3, 0), Hpr(10, 0, 0)), 3.0, 1e-9);
  EXPECT_NEAR(RotationErrorDeg(Hpr(10, 0, 4), Hpr(10, 0, 0)), 4.0, 1e-9);
}

TEST(PositionError, KnownEastAndNorthOffsets) {
  const LocalEnuFrame frame(40.7203, -73.9890);
  const LatLon truth = frame.origin();
  const Wgs84Point east = frame.Wgs84FromEnu({3.0, 0.0, 0.0});
  const Wgs84Point north_east = frame.Wgs84FromEnu({6.0, 8.0, 0.0});
  EXPECT_NEAR(PositionErrorM({east.lat, east.lon}, truth), 3.0, 1e-3);
  EXPECT_NEAR(PositionErrorM({north_east.lat, north_east.lon}, truth), 10.0, 1e-3);
  EXPECT_NEAR(PositionErrorM(truth, truth), 0.0, 1e-9);
}

TEST(Statistics, MedianAndPercentile) {
  EXPECT_DOUBLE_EQ(Median({}), 0.0);
  EXPECT_DOUBLE_EQ(Median({5.0}), 5.0);
  EXPECT_DOUBLE_EQ(Median({3.0, 1.0, 2.0}), 2.0);
  EXPECT_DOUBLE_EQ(Median({4.0, 1.0, 3.0, 2.0}), 2.5);
  std::vector<double> v;
  for (int i = 1; i <= 20; ++i) v.push_back(i);
  EXPECT_NEAR(Percentile(v, 95.0), 19.05, 1e-12);
  EXPECT_DOUBLE_EQ(Percentile(v, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(Percentile(v, 100.0), 20.0);
}

TEST(RotationErrorSplit, SeparatesHeadingFromTilt) {
  const Eigen::Matrix3d truth = WorldFromCamFromHeadingPitchRoll({350.0, 5.0, -1.0});
  const Eigen::Matrix3d turned = WorldFromCamFromHeadingPitchRoll({2.0, 5.0, -1.0});
  EXPECT_NEAR(HeadingErrorDeg(turned, truth), 12.0, 1e-9);  // across north
  EXPECT_NEAR(HeadingErrorDeg(truth, turned), -12.0, 1e-9);
  EXPECT_NEAR(VerticalErrorDeg(turned, truth), 0.0, 1e-9);
  const Eigen::Matrix3d tilted = WorldFromCamFromHeadingPitchRoll({350.0, 6.5, -1.0});
  EXPECT_NEAR(VerticalErrorDeg(tilted, truth), 1.5, 1e-9);
  EXPECT_NEAR(HeadingErrorDeg(tilted, truth), 0.0, 1e-9);
}

TEST(AccuracyRow, SharesAreStrictlyBelowThresholds) {
  ErrorList e;
  e.rotation_deg = {0.5, 1.0, 1.5, 2.5, 3.5};  // 1.0 is not < 1
  e.position_m = {0.2, 0.9, 2.0, 3.9, 12.0};   // 2.0 is not < 2
  const AccuracyRow row = ComputeAccuracyRow(e, TableThresholds{});
  EXPECT_EQ(row.count, 5u);
  EXPECT_DOUBLE_EQ(row.rotation_share[0], 0.2);
  EXPECT_DOUBLE_EQ(row.rotation_share[1], 0.6);
  EXPECT_DOUBLE_EQ(row.rotation_share[2], 0.8);
  EXPECT_DOUBLE_EQ(row.position_share[0], 0.4);
  EXPECT_DOUBLE_EQ(row.position_share[1], 0.4);
  EXPECT_DOUBLE_EQ(row.position_share[2], 0.8);
  EXPECT_DOUBLE_EQ(row.rotation_median_deg, 1.5);
  EXPECT_DOUBLE_EQ(row.position_median_m, 2.0);
  EXPECT_DOUBLE_EQ(row.position_mean_m, 19.0 / 5.0);
}

TEST(AccuracyRow, EmptyListIsZeros) {
  const AccuracyRow row = ComputeAccuracyRow({}, TableThresholds{});
  EXPECT_EQ(row.count, 0u);
  EXPECT_DOUBLE_EQ(row.rotation_share[2], 0.0);
  EXPECT_DOUBLE_EQ(row.position_median_m, 0.0);
}

TEST(Thresholds, Validation) {
  std::string why;
  EXPECT_TRUE(TableThresholds{}.IsValid(&why));
  TableThresholds bad;
  bad.position_m = {1.0, 4.0, 2.0};
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_NE(why.find("position"), std::string::npos);
}

TEST(WorseThanSensor, CountsOnlyRealDegradation) {
  ErrorList sensor, est;
  sensor.rotation_deg = {10.0, 2.0, 5.0, 1.0};
  sensor.position_m = {8.0, 3.0, 1.0, 4.0};
  // Scene 0 better in both, scene 1 unchanged (the sensor pose returned), scene 2 rotation
  // better but position worse, scene 3 rotation worse.
  est.rotation_deg = {0.5, 2.0, 1.0, 1.5};
  est.position_m = {0.7, 3.0, 2.5, 4.0};
  const WorseThanSensor w = ComputeWorseThanSensor(sensor, est);
  EXPECT_EQ(w.count, 4u);
  EXPECT_DOUBLE_EQ(w.rotation_share, 0.25);
  EXPECT_DOUBLE_EQ(w.position_share, 0.25);
  EXPECT_DOUBLE_EQ(w.either_share, 0.5);
}

TEST(Timing, StagesKeepPipelineOrder) {
  TimingCollector t;
  t.Add({{"lines", 10.0}, {"vertical", 2.0}});
  t.Add({{"lines", 30.0}, {"vertical", 4.0}, {"yaw", 8.0}});
  t.Add({{"lines", 20.0}});
  const auto s = t.Summaries();
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(s[0].stage, "lines");
  EXPECT_EQ(s[0].count, 3u);
  EXPECT_DOUBLE_EQ(s[0].median_ms, 20.0);
  EXPECT_DOUBLE_EQ(s[0].p95_ms, 29.0);
  EXPECT_EQ(s[1].stage, "vertical");
  EXPECT_DOUBLE_EQ(s[1].median_ms, 3.0);
  EXPECT_EQ(s[2].stage, "yaw");
  EXPECT_EQ(s[2].count, 1u);
}

TEST(Table, PrintsPaperFiguresSideBySide) {
  ErrorList e;
  e.rotation_deg = {0.5, 2.5};
  e.position_m = {0.5, 5.0};
  const std::string table = FormatAccuracyTable(
      {{"sensor", ComputeAccuracyRow(e, {}), true}, {"paper", PaperRow(), false}}, {});
  EXPECT_NE(table.find("rotation < 1 deg"), std::string::npos) << table;
  EXPECT_NE(table.find("position < 4 m"), std::string::npos) << table;
  EXPECT_NE(table.find("84.4 %"), std::string::npos) << table;
  EXPECT_NE(table.find("87.5 %"), std::string::npos) << table;
  EXPECT_NE(table.find("50.0 %"), std::string::npos) << table;
}

// Scene files in a fresh directory.
class SceneLoaderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("citypose_eval_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  void Write(const std::string& file, const std::string& text) {
    std::ofstream(dir_ / file) << text;
  }
  void WriteImage(const std::string& file) {
    ASSERT_TRUE(
        cv::imwrite((dir_ / file).string(), cv::Mat(48, 64, CV_8UC3, cv::Scalar(90, 120, 150))));
  }
  static std::string Json(const std::string& truth) {
    return R"({"map": "demo-city.osm",
      "request": {"intrinsics": {"horizontalFovDeg": 60},
                  "sensor": {"latitude": 40.72, "longitude": -73.99,
                             "orientation": {"headingDeg": 100, "pitchDeg": 5, "rollDeg": 0}}},
      "truth": )" +
           truth + "}";
  }
  static constexpr const char* kTruth =
      R"({"latitude": 40.72001, "longitude": -73.99, "heightAboveGroundM": 1.6,
          "orientation": {"headingDeg": 110, "pitchDeg": 5, "rollDeg": 0}})";

  fs::path dir_;
};

TEST_F(SceneLoaderTest, ReadsAGoodScene) {
  WriteImage("a.png");
  WriteImage("a_label.png");
  Write("a.json", Json(kTruth));
  StatusOr<EvalScene> s = LoadScene(dir_.string(), "a");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->map_name, "demo-city.osm");
  EXPECT_EQ(s->image.cols, 64);
  EXPECT_EQ(s->camera.width, 64);
  EXPECT_NEAR(s->camera.cx, 31.5, 1e-12);
  EXPECT_FALSE(s->label_path.empty());
  EXPECT_NEAR(RotationErrorDeg(s->sensor.world_from_cam, s->truth.world_from_cam), 10.0, 1e-9);
  EXPECT_NEAR(PositionErrorM(s->sensor.position, s->truth.position), 1.11, 0.01);
}

TEST_F(SceneLoaderTest, ReportsEachBrokenSceneAndListsAll) {
  WriteImage("good.jpg");
  Write("good.json", Json(kTruth));
  Write("no_image.json", Json(kTruth));
  WriteImage("broken.jpg");
  Write("broken.json", "{\"request\": {");
  WriteImage("no_truth.jpg");
  Write("no_truth.json", R"({"request": {"intrinsics": {"horizontalFovDeg": 60},
      "sensor": {"latitude": 40.72, "longitude": -73.99,
                 "orientation": {"headingDeg": 100, "pitchDeg": 5, "rollDeg": 0}}}})");
  WriteImage("no_heading.jpg");
  Write(
      "no_heading.json",
      Json(
          R"({"latitude": 40.72, "longitude": -73.99, "orientation": {"pitchDeg": 1, "rollDeg": 0}})"));
  WriteImage("bad_request.jpg");
  Write("bad_request.json", R"({"request": {"intrinsics": {"horizontalFovDeg": 60},
      "sensor": {"latitude": 140.0, "longitude": -73.99,
                 "orientation": {"headingDeg": 100, "pitchDeg": 5, "rollDeg": 0}}},
      "truth": )" + std::string(kTruth) +
                                "}");
  Write("bad_photo.jpg", "not a jpeg at all");
  Write("bad_photo.json", Json(kTruth));

  StatusOr<std::vector<std::string>> names = ListScenes(dir_.string());
  ASSERT_TRUE(names.ok());
  EXPECT_EQ(*names, (std::vector<std::string>{"bad_photo", "bad_request", "broken", "good",
                                              "no_heading", "no_image", "no_truth"}));
  EXPECT_TRUE(LoadScene(dir_.string(), "good").ok());

  auto error_of = [&](const std::string& name) {
    StatusOr<EvalScene> s = LoadScene(dir_.string(), name);
    EXPECT_FALSE(s.ok()) << name;
    return s.ok() ? std::string() : s.status().ToString();
  };
  EXPECT_NE(error_of("no_image").find("no photo"), std::string::npos);
  EXPECT_NE(error_of("broken").find("not valid JSON"), std::string::npos);
  EXPECT_NE(error_of("no_truth").find("truth is missing"), std::string::npos);
  EXPECT_NE(error_of("no_heading").find("truth.orientation.headingDeg"), std::string::npos);
  EXPECT_NE(error_of("bad_request").find("latitude"), std::string::npos);
  EXPECT_NE(error_of("bad_photo").find("bad_photo.jpg"), std::string::npos);
  EXPECT_NE(error_of("does_not_exist").find("NOT_FOUND"), std::string::npos);
}

TEST_F(SceneLoaderTest, MissingDirectoryIsNotFound) {
  StatusOr<std::vector<std::string>> names = ListScenes((dir_ / "nope").string());
  ASSERT_FALSE(names.ok());
  EXPECT_EQ(names.status().code(), StatusCode::kNotFound);
}

TEST(Plots, RankedErrorPlotAndTriptychDraw) {
  ErrorList sensor, est;
  for (int i = 0; i < 10; ++i) {
    sensor.rotation_deg.push_back(3.0 * i);
    sensor.position_m.push_back(1.5 * i);
    est.rotation_deg.push_back(0.2 * i);
    est.position_m.push_back(i == 9 ? 500.0 : 0.3 * i);  // one wild miss is clipped, not fatal
  }
  const cv::Mat plot = DrawRankedErrorPlot(sensor, est);
  EXPECT_EQ(plot.type(), CV_8UC3);
  EXPECT_GT(plot.cols, 600);

  // One 10 m box building 20 m north of the camera, which looks north.
  SceneModel model;
  ExtrudedBuilding box;
  box.rings = {{Eigen::Vector2d(-5, 20), Eigen::Vector2d(5, 20), Eigen::Vector2d(5, 30),
                Eigen::Vector2d(-5, 30)}};
  box.height_m = 12.0;
  model.buildings.push_back(box);
  StatusOr<SceneGeometry> geometry = SceneGeometry::Build(std::move(model));
  ASSERT_TRUE(geometry.ok());
  TriptychInput in;
  in.photo = cv::Mat(240, 320, CV_8UC3, cv::Scalar(128, 128, 128));
  in.camera = PinholeCamera::FromHorizontalFov(320, 240, 60.0);
  in.geometry = &*geometry;
  in.truth.world_from_cam = Hpr(0, 5, 0);
  in.truth.cam_in_world = {0, 0, 1.6};
  in.sensor.world_from_cam = Hpr(12, 5, 0);
  in.sensor.cam_in_world = {6, -3, 1.6};
  in.estimate = in.truth;
  in.title = "box";
  StatusOr<cv::Mat> t = DrawTriptych(in);
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  EXPECT_GT(t->cols, 2 * 320);
  in.geometry = nullptr;
  EXPECT_FALSE(DrawTriptych(in).ok());
}

}  // namespace
}  // namespace citypose::eval
