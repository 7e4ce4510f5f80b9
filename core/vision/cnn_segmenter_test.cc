#include "core/vision/cnn_segmenter.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <thread>
#include <vector>

#include "core/vision/segmentation_data.h"

namespace citypose {
namespace {

std::string CommittedModel() {
  return std::string(CITYPOSE_SOURCE_DIR) + "/" + kDefaultCnnModelRelativePath;
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("citypose_cnn_test_" + std::to_string(::getpid()) + "_" + name))
      .string();
}

std::unique_ptr<CnnSegmenter> LoadCommitted() {
  CnnSegmenterOptions options;
  options.model_path = CommittedModel();
  auto segmenter = CnnSegmenter::Create(options);
  EXPECT_TRUE(segmenter.ok()) << segmenter.status().ToString();
  return segmenter.ok() ? std::move(segmenter).value() : nullptr;
}

// Blue sky over a wall with dark windows over grey ground.
cv::Mat StreetLike(cv::Size size) {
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

TEST(CnnSegmenterTest, CommittedModelLoadsAndPredictsBothOrientations) {
  auto segmenter = LoadCommitted();
  ASSERT_NE(segmenter, nullptr);
  EXPECT_EQ(segmenter->name(), "cnn");
  for (cv::Size size : {cv::Size(1024, 768), cv::Size(300, 700), cv::Size(64, 48)}) {
    const cv::Mat photo = StreetLike(size);
    StatusOr<SegmentationResult> result = segmenter->Segment(photo);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    EXPECT_EQ(result->input_size, size);
    EXPECT_EQ(result->working_size,
              size.width >= size.height ? cv::Size(256, 192) : cv::Size(192, 256));
    cv::Mat sum = cv::Mat::zeros(result->working_size, CV_32F);
    for (const cv::Mat& p : result->probabilities) {
      ASSERT_EQ(p.size(), result->working_size);
      ASSERT_EQ(p.type(), CV_32F);
      sum += p;
    }
    double lo = 0.0, hi = 0.0;
    cv::minMaxLoc(sum, &lo, &hi);
    EXPECT_NEAR(lo, 1.0, 1e-4);
    EXPECT_NEAR(hi, 1.0, 1e-4);
    const cv::Mat excess = result->window_probability - result->probability(SegClass::kFacade);
    cv::minMaxLoc(excess, &lo, &hi);
    EXPECT_LE(hi, 1e-5) << "p(window) must be part of p(facade)";
    const cv::Mat labels = result->LabelsAt(size);
    ASSERT_EQ(labels.size(), size);
    const cv::Mat sky = result->ProbabilityAt(SegClass::kSky, size);
    EXPECT_GT(cv::mean(sky.rowRange(0, size.height / 8))[0],
              cv::mean(sky.rowRange(size.height * 7 / 8, size.height))[0]);
  }
}

// The pool hands each concurrent call its own net: results equal the serial ones exactly.
TEST(CnnSegmenterTest, ConcurrentCallsMatchSerial) {
  auto segmenter = LoadCommitted();
  ASSERT_NE(segmenter, nullptr);
  const cv::Mat landscape = StreetLike({640, 480}), portrait = StreetLike({480, 640});
  StatusOr<SegmentationResult> serial_l = segmenter->Segment(landscape);
  StatusOr<SegmentationResult> serial_p = segmenter->Segment(portrait);
  ASSERT_TRUE(serial_l.ok() && serial_p.ok());
  std::vector<StatusOr<SegmentationResult>> results(6, InternalError("not run"));
  std::vector<std::thread> threads;
  for (size_t i = 0; i < results.size(); ++i) {
    threads.emplace_back(
        [&, i] { results[i] = segmenter->Segment(i % 2 == 0 ? landscape : portrait); });
  }
  for (auto& t : threads) t.join();
  for (size_t i = 0; i < results.size(); ++i) {
    ASSERT_TRUE(results[i].ok()) << results[i].status().ToString();
    const SegmentationResult& serial = i % 2 == 0 ? *serial_l : *serial_p;
    EXPECT_EQ(cv::norm(results[i]->probabilities[1], serial.probabilities[1], cv::NORM_INF), 0.0);
  }
}

TEST(CnnSegmenterTest, RejectsBadImages) {
  auto segmenter = LoadCommitted();
  ASSERT_NE(segmenter, nullptr);
  EXPECT_EQ(segmenter->Segment(cv::Mat()).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(segmenter->Segment(cv::Mat(10, 10, CV_32FC3)).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(segmenter->Segment(cv::Mat(10, 10, CV_8UC2)).status().code(),
            StatusCode::kInvalidArgument);
  // Tiny, grey and BGRA inputs work: the net always sees its own size.
  EXPECT_TRUE(segmenter->Segment(cv::Mat(3, 5, CV_8UC1, cv::Scalar(128))).ok());
  EXPECT_TRUE(segmenter->Segment(cv::Mat(40, 30, CV_8UC4, cv::Scalar(1, 2, 3, 4))).ok());
}

TEST(CnnSegmenterTest, MissingOrBadModelsAreClearErrorsAtStartUp) {
  CnnSegmenterOptions options;
  options.model_path = "/nonexistent/cnn_segmenter.onnx";
  auto missing = CnnSegmenter::Create(options);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("/nonexistent/cnn_segmenter.onnx"), std::string::npos);

  options.model_path = CommittedModel();
  options.input_size = {200, 144};  // not a multiple of 16
  EXPECT_EQ(CnnSegmenter::Create(options).status().code(), StatusCode::kInvalidArgument);
  options.input_size = {192, 144};
  options.stddev = 0.0;
  EXPECT_EQ(CnnSegmenter::Create(options).status().code(), StatusCode::kInvalidArgument);

  // Not a net, and a net cut short: both DataLoss, naming the file.
  std::ifstream in(CommittedModel(), std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  ASSERT_GT(bytes.size(), 1000u);
  const std::string text = TempPath("text.onnx"), cut = TempPath("cut.onnx");
  std::ofstream(text) << "not an onnx model\n";
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  for (const std::string& path : {text, cut}) {
    CnnSegmenterOptions bad;
    bad.model_path = path;
    auto created = CnnSegmenter::Create(bad);
    ASSERT_FALSE(created.ok()) << path;
    EXPECT_EQ(created.status().code(), StatusCode::kDataLoss) << created.status().ToString();
    EXPECT_NE(created.status().message().find(path), std::string::npos);
    std::filesystem::remove(path);
  }
}

// Measured with the committed model on val photos 1-5 (pooled; these five are harder than
// the split: 0.822 / 0.817 on all 400), minus a margin for other OpenCV builds and JPEG decoders.
constexpr double kFacadeFloor = 0.60;  // measured 0.658
constexpr double kSkyFloor = 0.58;     // measured 0.643

TEST(CnnSegmenterTest, FacadeIoUOnRealLabelledPhotos) {
  const std::string dir = std::string(CITYPOSE_SHARED_DATA_DIR) + "/segmentation/labelmefacade";
  if (!std::filesystem::exists(dir + "/val.txt")) {
    GTEST_SKIP() << "LabelMeFacade not found at " << dir << " (../shared is absent)";
  }
  auto segmenter = LoadCommitted();
  ASSERT_NE(segmenter, nullptr);
  auto stems = ReadSegmentationSplit(dir, "val.txt");
  ASSERT_TRUE(stems.ok()) << stems.status().ToString();
  SegmentationConfusion confusion;
  for (int i = 0; i < 5; ++i) {
    auto photo = ReadLabelMeFacadePhoto(dir, (*stems)[i]);
    ASSERT_TRUE(photo.ok()) << photo.status().ToString();
    auto result = segmenter->Segment(photo->bgr);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    confusion.Add(photo->labels, result->LabelsAt(photo->bgr.size()));
  }
  const double facade = confusion.MergedIoU(static_cast<int>(SegClass::kFacade));
  const double sky = confusion.MergedIoU(static_cast<int>(SegClass::kSky));
  RecordProperty("facade_iou", std::to_string(facade));
  RecordProperty("sky_iou", std::to_string(sky));
  EXPECT_GT(facade, kFacadeFloor) << "sky IoU " << sky;
  EXPECT_GT(sky, kSkyFloor) << "facade IoU " << facade;
}

}  // namespace
}  // namespace citypose
