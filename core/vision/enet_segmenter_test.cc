#include "core/vision/enet_segmenter.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/core.hpp>
#include <string>

#include "core/vision/segmentation_data.h"

namespace citypose {
namespace {

std::string EnetModel() {
  return std::string(CITYPOSE_SHARED_DATA_DIR) + "/models/enet-cityscapes/enet-model.net";
}

TEST(EnetSegmenterTest, MissingModelIsNotFound) {
  EnetOptions options;
  options.model_path = "/nonexistent/enet-model.net";
  auto segmenter = EnetSegmenter::Create(options);
  ASSERT_FALSE(segmenter.ok());
  EXPECT_EQ(segmenter.status().code(), StatusCode::kNotFound);
  options.input_size = {1000, 500};  // not multiples of 8: MaxUnpool would fail
  EXPECT_EQ(EnetSegmenter::Create(options).status().code(), StatusCode::kInvalidArgument);
}

// One forward pass (about a second on one core): the peer backend runs and folds Cityscapes
// classes into ours. Not a quality test: bench/seg_eval.cc measures it.
TEST(EnetSegmenterTest, SegmentsARealPhoto) {
  const std::string dir = std::string(CITYPOSE_SHARED_DATA_DIR) + "/segmentation/labelmefacade";
  if (!std::filesystem::exists(EnetModel()) || !std::filesystem::exists(dir + "/val.txt")) {
    GTEST_SKIP() << "ENet model or LabelMeFacade absent under " << CITYPOSE_SHARED_DATA_DIR;
  }
  EnetOptions options;
  options.model_path = EnetModel();
  options.input_size = {512, 256};
  auto segmenter = EnetSegmenter::Create(options);
  ASSERT_TRUE(segmenter.ok()) << segmenter.status().ToString();
  auto stems = ReadSegmentationSplit(dir, "val.txt");
  ASSERT_TRUE(stems.ok());
  auto photo = ReadLabelMeFacadePhoto(dir, (*stems)[0]);
  ASSERT_TRUE(photo.ok());
  auto result = (*segmenter)->Segment(photo->bgr);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_EQ(result->working_size, cv::Size(512, 256));
  cv::Mat sum = cv::Mat::zeros(result->working_size, CV_32F);
  for (const cv::Mat& p : result->probabilities) sum += p;
  double lo = 0.0, hi = 0.0;
  cv::minMaxLoc(sum, &lo, &hi);
  EXPECT_NEAR(lo, 1.0, 1e-4);
  EXPECT_NEAR(hi, 1.0, 1e-4);
  EXPECT_EQ(result->LabelsAt(photo->bgr.size()).size(), photo->bgr.size());
}

}  // namespace
}  // namespace citypose
