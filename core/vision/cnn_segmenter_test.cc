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
#include "core/vision/segmenter_testing.h"

namespace citypose {
namespace {

std::string CommittedModel() {
  return std::string(CITYPOSE_SOURCE_DIR) + "/" + kDefaultCnnModelRelativePath;
}

std::unique_ptr<CnnSegmenter> LoadCommitted() {
  CnnSegmenterOptions options;
  options.model_path = CommittedModel();
  auto segmenter = CnnSegmenter::Create(options);
  EXPECT_TRUE(segmenter.ok()) << segmenter.status().ToString();
  return segmenter.ok() ? std::move(segmenter).value() : nullptr;
}

TEST(CnnSegmenterTest, CommittedModelLoadsAndPredictsBothOrientations) {
  auto segmenter = LoadCommitted();
  ASSERT_NE(segmenter, nullptr);
  EXPECT_EQ(segmenter->name(), "cnn");
  for (cv::Size size : {cv::Size(1024, 768), cv::Size(300, 700), cv::Size(64, 48)}) {
    const cv::Mat photo = StreetLikePhoto(size);
    StatusOr<SegmentationResult> result = segmenter->Segment(photo);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    EXPECT_EQ(result->working_size,
              size.width >= size.height ? cv::Size(256, 192) : cv::Size(192, 256));
    SCOPED_TRACE(std::to_string(size.width) + "x" + std::to_string(size.height));
    ASSERT_NO_FATAL_FAILURE(ExpectWellFormedStreetSegmentation(*result, size));
  }
}

// The pool hands each concurrent call its own net: results equal the serial ones exactly.
TEST(CnnSegmenterTest, ConcurrentCallsMatchSerial) {
  auto segmenter = LoadCommitted();
  ASSERT_NE(segmenter, nullptr);
  const cv::Mat landscape = StreetLikePhoto({640, 480}), portrait = StreetLikePhoto({480, 640});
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
  const std::string text = SegmenterTestTempPath("text.onnx"), cut = SegmenterTestTempPath("cut.onnx");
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
  if (!std::filesystem::exists(LabelMeFacadeTestDir() + "/val.txt")) {
    GTEST_SKIP() << "LabelMeFacade not found at " << LabelMeFacadeTestDir()
                 << " (../shared is absent)";
  }
  auto segmenter = LoadCommitted();
  ASSERT_NE(segmenter, nullptr);
  ExpectIoUOnFirstValPhotos(*segmenter, 5, kFacadeFloor, kSkyFloor);
}

}  // namespace
}  // namespace citypose
