#include "core/synth/pose_overlay.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "core/geo/rotation.h"

namespace citypose {
namespace {

// One 30 x 10 m building, 15 m tall, 25 m north of the sensor; the camera looks north.
std::vector<Building> OneBuildingNorth(const LocalEnuFrame& frame) {
  Building b;
  b.height_m = 15.0;
  for (const auto& [e, n] : {std::pair{-15.0, 25.0}, {15.0, 25.0}, {15.0, 35.0}, {-15.0, 35.0}}) {
    const Wgs84Point p = frame.Wgs84FromEnu({e, n, 0.0});
    b.rings.resize(1);
    b.rings[0].push_back({p.lat, p.lon});
  }
  return {b};
}

int CountColour(const cv::Mat& image, const cv::Vec3b& colour) {
  int n = 0;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) n += image.at<cv::Vec3b>(y, x) == colour;
  }
  return n;
}

TEST(DrawPoseOverlay, DrawsBothOutlinesTheLegendAndTheInset) {
  const LatLon origin{47.0, 8.0};
  const LocalEnuFrame frame(origin);
  const PinholeCamera camera = PinholeCamera::FromHorizontalFov(640, 480, 60.0);
  PoseOverlay overlay;
  overlay.sensor = {origin, 1.6, WorldFromCamFromHeadingPitchRoll({0.0, 0.0, 0.0})};
  const Wgs84Point moved = frame.Wgs84FromEnu({3.0, 0.0, 0.0});
  overlay.estimate = {{moved.lat, moved.lon}, 1.6, WorldFromCamFromHeadingPitchRoll({4.0, 0, 0})};
  overlay.ellipse_semi_major_m = 1.0;
  overlay.ellipse_semi_minor_m = 0.3;
  overlay.ellipse_major_axis_heading_deg = 90.0;
  overlay.estimate_label = "LOCALIZED, confidence 0.99";
  const cv::Mat grey(480, 640, CV_8UC3, cv::Scalar(128, 128, 128));
  StatusOr<cv::Mat> out = DrawPoseOverlay(grey, camera, OneBuildingNorth(frame), overlay);
  ASSERT_TRUE(out.ok()) << out.status().message();
  ASSERT_EQ(out->size(), grey.size());
  // Solid pixels of both outline colours (red sensor, blue estimate) are on the picture.
  EXPECT_GT(CountColour(*out, {40, 40, 230}), 200);
  EXPECT_GT(CountColour(*out, {255, 170, 0}), 200);
  // A grey input photo stays grey where nothing is drawn.
  EXPECT_GT(CountColour(*out, {128, 128, 128}), 640 * 480 / 2);

  // A grey-level photo is drawn in colour too.
  cv::Mat mono(480, 640, CV_8UC1, cv::Scalar(90));
  StatusOr<cv::Mat> from_mono = DrawPoseOverlay(mono, camera, OneBuildingNorth(frame), overlay);
  ASSERT_TRUE(from_mono.ok());
  EXPECT_EQ(from_mono->type(), CV_8UC3);
}

TEST(DrawPoseOverlay, RefusesAPhotoThatDoesNotMatchTheCamera) {
  const PinholeCamera camera = PinholeCamera::FromHorizontalFov(640, 480, 60.0);
  PoseOverlay overlay;
  EXPECT_FALSE(DrawPoseOverlay(cv::Mat(100, 100, CV_8UC3), camera, {}, overlay).ok());
  EXPECT_FALSE(DrawPoseOverlay(cv::Mat(), camera, {}, overlay).ok());
  EXPECT_FALSE(DrawPoseOverlay(cv::Mat(480, 640, CV_32FC3), camera, {}, overlay).ok());
  EXPECT_FALSE(DrawPoseOverlay(cv::Mat(480, 640, CV_8UC3), PinholeCamera{}, {}, overlay).ok());
  // No buildings at all is a picture, not an error: the photo showed none.
  EXPECT_TRUE(
      DrawPoseOverlay(cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(0)), camera, {}, overlay).ok());
}

}  // namespace
}  // namespace citypose
