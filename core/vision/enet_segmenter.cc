#include "core/vision/enet_segmenter.h"

#include <array>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

namespace citypose {
namespace {

constexpr int kEnetClasses = 20;

// Cityscapes (enet-classes.txt order) -> our ids: Building/Wall -> façade, Sky, Vegetation/
// Terrain -> vegetation, Road/Sidewalk -> ground, everything else (vehicles, people, poles,
// signs, fences, unlabeled) -> other. The shared README's zero-shot baseline uses this mapping.
constexpr std::array<SegClass, kEnetClasses> kEnetToOurs = {
    SegClass::kOther,       // 0 Unlabeled
    SegClass::kGround,      // 1 Road
    SegClass::kGround,      // 2 Sidewalk
    SegClass::kFacade,      // 3 Building
    SegClass::kFacade,      // 4 Wall
    SegClass::kOther,       // 5 Fence
    SegClass::kOther,       // 6 Pole
    SegClass::kOther,       // 7 TrafficLight
    SegClass::kOther,       // 8 TrafficSign
    SegClass::kVegetation,  // 9 Vegetation
    SegClass::kVegetation,  // 10 Terrain
    SegClass::kSky,         // 11 Sky
    SegClass::kOther,       // 12 Person
    SegClass::kOther,       // 13 Rider
    SegClass::kOther,       // 14 Car
    SegClass::kOther,       // 15 Truck
    SegClass::kOther,       // 16 Bus
    SegClass::kOther,       // 17 Train
    SegClass::kOther,       // 18 Motorcycle
    SegClass::kOther,       // 19 Bicycle
};

}  // namespace

struct EnetSegmenter::Impl {
  std::mutex mutex;
  cv::dnn::Net net;
};

EnetSegmenter::~EnetSegmenter() = default;

bool EnetOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (model_path.empty()) return fail("enet model_path is empty");
  if (input_size.width < 64 || input_size.height < 64 || input_size.width % 8 != 0 ||
      input_size.height % 8 != 0 || input_size.width > 4096 || input_size.height > 4096) {
    return fail("enet input_size must be multiples of 8 in [64, 4096]");
  }
  return true;
}

StatusOr<std::unique_ptr<EnetSegmenter>> EnetSegmenter::Create(const EnetOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError(error);
  if (!std::filesystem::exists(options.model_path)) {
    return NotFoundError("ENet model " + options.model_path + " does not exist");
  }
  std::unique_ptr<EnetSegmenter> segmenter(new EnetSegmenter());
  segmenter->options_ = options;
  segmenter->impl_ = std::make_unique<Impl>();
  try {
    segmenter->impl_->net = cv::dnn::readNetFromTorch(options.model_path);
  } catch (const cv::Exception& e) {
    return DataLossError("cannot read ENet model " + options.model_path + ": " + e.what());
  }
  if (segmenter->impl_->net.empty()) {
    return DataLossError("cannot read ENet model " + options.model_path);
  }
  segmenter->impl_->net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  segmenter->impl_->net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  return segmenter;
}

StatusOr<SegmentationResult> EnetSegmenter::Segment(const cv::Mat& bgr) const {
  if (bgr.empty()) return InvalidArgumentError("image is empty");
  if (bgr.depth() != CV_8U || (bgr.channels() != 1 && bgr.channels() != 3 && bgr.channels() != 4)) {
    return InvalidArgumentError("image must be 8-bit grey, BGR or BGRA");
  }
  try {
    cv::Mat colour = bgr;
    if (bgr.channels() == 1) cv::cvtColor(bgr, colour, cv::COLOR_GRAY2BGR);
    if (bgr.channels() == 4) cv::cvtColor(bgr, colour, cv::COLOR_BGRA2BGR);
    // The shared README's preprocessing: 1/255, no mean, RGB, resized (not cropped).
    const cv::Mat blob = cv::dnn::blobFromImage(colour, 1.0 / 255.0, options_.input_size,
                                                cv::Scalar(), /*swapRB=*/true, /*crop=*/false);
    cv::Mat scores;
    {
      std::lock_guard<std::mutex> lock(impl_->mutex);
      impl_->net.setInput(blob);
      scores = impl_->net.forward().clone();
    }
    if (scores.dims != 4 || scores.size[1] != kEnetClasses) {
      return InternalError("ENet output is not 1 x 20 x H x W");
    }
    const int h = scores.size[2], w = scores.size[3];
    SegmentationResult result;
    result.input_size = bgr.size();
    result.working_size = {w, h};
    for (cv::Mat& m : result.probabilities) m = cv::Mat::zeros(h, w, CV_32F);
    result.window_probability = cv::Mat::zeros(h, w, CV_32F);
    const float* data = scores.ptr<float>();
    const size_t plane = static_cast<size_t>(h) * w;
    // Softmax over the 20 logits, then each of our classes sums the Cityscapes ones it covers.
    for (size_t i = 0; i < plane; ++i) {
      float max_logit = data[i];
      for (int c = 1; c < kEnetClasses; ++c) max_logit = std::max(max_logit, data[c * plane + i]);
      std::array<float, kEnetClasses> e;
      float sum = 0.0f;
      for (int c = 0; c < kEnetClasses; ++c) {
        e[c] = std::exp(data[c * plane + i] - max_logit);
        sum += e[c];
      }
      const int y = static_cast<int>(i / w), x = static_cast<int>(i % w);
      for (int c = 0; c < kEnetClasses; ++c) {
        result.probabilities[static_cast<int>(kEnetToOurs[c])].at<float>(y, x) += e[c] / sum;
      }
    }
    result.labels = ArgmaxLabels(result.probabilities, result.window_probability);
    return result;
  } catch (const cv::Exception& e) {
    return InternalError(std::string("ENet segmentation failed: ") + e.what());
  }
}

}  // namespace citypose
