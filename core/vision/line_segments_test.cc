#include "core/vision/line_segments.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace citypose {
namespace {

// A step edge between columns 99 and 100 lies at x = 99.5 with pixel centres at integers.
cv::Mat VerticalStep() {
  cv::Mat image(240, 320, CV_8UC1, cv::Scalar(20));
  image(cv::Rect(100, 0, 220, 240)).setTo(220);
  return image;
}

const LineSegment* Longest(const std::vector<LineSegment>& segments) {
  const LineSegment* best = nullptr;
  for (const LineSegment& s : segments) {
    if (best == nullptr || s.Length() > best->Length()) best = &s;
  }
  return best;
}

TEST(LineSegmentsTest, LsdEndpointsAreInCentreAtIntegerPixels) {
  for (double scale : {1.0, 0.5}) {
    LineSegmentOptions options;
    options.detector = LineDetector::kLsd;
    options.min_working_side_px = 0;  // the scale as given, no upsampling
    options.working_scale = scale;
    StatusOr<std::vector<LineSegment>> segments = DetectLineSegments(VerticalStep(), options);
    ASSERT_TRUE(segments.ok()) << segments.status().ToString();
    const LineSegment* s = Longest(*segments);
    ASSERT_NE(s, nullptr);
    EXPECT_NEAR(s->a.x(), 99.5, 0.15) << "scale " << scale;
    EXPECT_NEAR(s->b.x(), 99.5, 0.15) << "scale " << scale;
    EXPECT_GT(s->Length(), 200.0);
  }
}

TEST(LineSegmentsTest, FastLineDetectorFindsTheEdge) {
  LineSegmentOptions options;
  options.detector = LineDetector::kFastLineDetector;
  cv::Mat bgr;
  cv::cvtColor(VerticalStep(), bgr, cv::COLOR_GRAY2BGR);
  StatusOr<std::vector<LineSegment>> segments = DetectLineSegments(bgr, options);
  ASSERT_TRUE(segments.ok()) << segments.status().ToString();
  const LineSegment* s = Longest(*segments);
  ASSERT_NE(s, nullptr);
  // Canny edges sit on a pixel next to the step: within a pixel of it.
  EXPECT_NEAR(s->a.x(), 99.5, 0.6);
  EXPECT_GT(s->Length(), 200.0);
}

TEST(LineSegmentsTest, SmallPhotosAreUpsampledForTheDetectorAndMappedBack) {
  for (int min_side : {0, 1024}) {
    LineSegmentOptions options;
    options.detector = LineDetector::kFastLineDetector;
    options.min_working_side_px = min_side;
    StatusOr<std::vector<LineSegment>> segments = DetectLineSegments(VerticalStep(), options);
    ASSERT_TRUE(segments.ok()) << segments.status().ToString();
    const LineSegment* s = Longest(*segments);
    ASSERT_NE(s, nullptr);
    // In the input's pixels whatever the working size (320 px wide, upsampled 3.2x or not).
    EXPECT_NEAR(s->a.x(), 99.5, 0.6) << "min side " << min_side;
    EXPECT_NEAR(s->b.x(), 99.5, 0.6) << "min side " << min_side;
    EXPECT_GT(s->Length(), 200.0);
    EXPECT_LT(s->Length(), 241.0);
  }
  LineSegmentOptions bad;
  bad.min_working_side_px = bad.max_working_side_px + 1;
  std::string error;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("min_working_side_px"), std::string::npos);
}

TEST(LineSegmentsTest, MinLengthFilters) {
  LineSegmentOptions options;
  options.min_length_px = 1000.0;
  StatusOr<std::vector<LineSegment>> segments = DetectLineSegments(VerticalStep(), options);
  ASSERT_TRUE(segments.ok());
  EXPECT_TRUE(segments->empty());
}

TEST(LineSegmentsTest, RejectsBadInput) {
  LineSegmentOptions options;
  EXPECT_EQ(DetectLineSegments(cv::Mat(), options).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(DetectLineSegments(cv::Mat(10, 10, CV_32FC1), options).status().code(),
            StatusCode::kInvalidArgument);
  options.working_scale = 0.0;
  std::string error;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_EQ(DetectLineSegments(VerticalStep(), options).status().code(),
            StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace citypose
