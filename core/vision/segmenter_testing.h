#pragma once

// Test support shared by the segmenter backends' tests (header only, not in the library's API):
// a synthetic street-like photo and a floor check of a segmenter's IoUs on the first
// LabelMeFacade val photos.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/vision/segmentation_data.h"
#include "core/vision/segmenter.h"

namespace citypose {

// Blue sky over a reddish wall with dark windows over grey ground.
inline cv::Mat StreetLikePhoto(cv::Size size) {
  cv::Mat image(size, CV_8UC3);
  const int sky_end = size.height / 4, wall_end = size.height * 3 / 4;
  image.rowRange(0, sky_end).setTo(cv::Scalar(225, 180, 140));
  image.rowRange(sky_end, wall_end).setTo(cv::Scalar(70, 90, 150));
  for (int y = sky_end + 10; y < wall_end - 30; y += 60) {
    for (int x = 20; x < size.width - 40; x += 70) {
      cv::rectangle(image, cv::Rect(x, y, 35, 40), cv::Scalar(40, 40, 40), cv::FILLED);
    }
  }
  image.rowRange(wall_end, size.height).setTo(cv::Scalar(110, 110, 110));
  return image;
}

// What every Segmenter promises of a result for an input of `size`: class maps CV_32F at the
// working size summing to 1, p(window) part of p(façade), labels at any size; and, on
// StreetLikePhoto, more sky in the top rows than in the bottom ones.
inline void ExpectWellFormedStreetSegmentation(const SegmentationResult& result, cv::Size size) {
  EXPECT_EQ(result.input_size, size);
  cv::Mat sum = cv::Mat::zeros(result.working_size, CV_32F);
  for (const cv::Mat& p : result.probabilities) {
    ASSERT_EQ(p.size(), result.working_size);
    ASSERT_EQ(p.type(), CV_32F);
    sum += p;
  }
  double lo = 0.0, hi = 0.0;
  cv::minMaxLoc(sum, &lo, &hi);
  EXPECT_NEAR(lo, 1.0, 1e-4);
  EXPECT_NEAR(hi, 1.0, 1e-4);
  const cv::Mat excess = result.window_probability - result.probability(SegClass::kFacade);
  cv::minMaxLoc(excess, &lo, &hi);
  EXPECT_LE(hi, 1e-5) << "p(window) must be part of p(facade)";
  const cv::Mat labels = result.LabelsAt(size);
  ASSERT_EQ(labels.size(), size);
  cv::minMaxLoc(labels, &lo, &hi);
  EXPECT_LE(hi, 6.0);
  const cv::Mat sky = result.ProbabilityAt(SegClass::kSky, size);
  EXPECT_GT(cv::mean(sky.rowRange(0, size.height / 8))[0],
            cv::mean(sky.rowRange(size.height * 7 / 8, size.height))[0]);
}

// A per-process path in the temporary directory for a test's own files (damaged models, ...).
inline std::string SegmenterTestTempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("citypose_seg_test_" + std::to_string(::getpid()) + "_" + name))
      .string();
}

// The shared LabelMeFacade folder (skip the test when it is absent).
inline std::string LabelMeFacadeTestDir() {
  return std::string(CITYPOSE_SHARED_DATA_DIR) + "/segmentation/labelmefacade";
}

// Expects `segmenter`'s pooled façade and sky IoUs (windows merged into façade) on the first
// `count` val photos, each labelled at its own size, above the floors; records both as test
// properties. The caller skips when LabelMeFacadeTestDir() is absent.
inline void ExpectIoUOnFirstValPhotos(const Segmenter& segmenter, int count, double facade_floor,
                                      double sky_floor) {
  const std::string dir = LabelMeFacadeTestDir();
  StatusOr<std::vector<std::string>> stems = ReadSegmentationSplit(dir, "val.txt");
  ASSERT_TRUE(stems.ok()) << stems.status().ToString();
  ASSERT_GE(static_cast<int>(stems->size()), count);
  SegmentationConfusion confusion;
  for (int i = 0; i < count; ++i) {
    SCOPED_TRACE((*stems)[i]);
    StatusOr<LabelledPhoto> photo = ReadLabelMeFacadePhoto(dir, (*stems)[i]);
    ASSERT_TRUE(photo.ok()) << photo.status().ToString();
    StatusOr<SegmentationResult> result = segmenter.Segment(photo->bgr);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    confusion.Add(photo->labels, result->LabelsAt(photo->bgr.size()));
  }
  const double facade = confusion.MergedIoU(static_cast<int>(SegClass::kFacade));
  const double sky = confusion.MergedIoU(static_cast<int>(SegClass::kSky));
  ::testing::Test::RecordProperty("facade_iou", std::to_string(facade));
  ::testing::Test::RecordProperty("sky_iou", std::to_string(sky));
  EXPECT_GT(facade, facade_floor) << segmenter.name() << ", sky IoU " << sky;
  EXPECT_GT(sky, sky_floor) << segmenter.name() << ", facade IoU " << facade;
}

}  // namespace citypose
