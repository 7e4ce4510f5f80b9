#include "core/vision/cnn_segmenter.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace citypose {
namespace {

// The net's outputs are the label ids of DESIGN.md §4: other, façade, sky, roof, vegetation,
// ground, window.
constexpr int kCnnOutputs = kNumSegLabelIds;

}  // namespace

struct CnnSegmenter::Impl {
  std::vector<uchar> model_bytes;  // read once; each pooled net is parsed from these
  std::mutex mutex;
  // Idle nets per orientation (0 landscape, 1 portrait): one net serves one input size only
  // (DESIGN.md §8: OpenCV 4.6 reuses its buffers), so the two never mix.
  std::array<std::vector<std::unique_ptr<cv::dnn::Net>>, 2> idle;

  std::unique_ptr<cv::dnn::Net> Take(int orientation) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      auto& pool = idle[orientation];
      if (!pool.empty()) {
        std::unique_ptr<cv::dnn::Net> net = std::move(pool.back());
        pool.pop_back();
        return net;
      }
    }
    auto net = std::make_unique<cv::dnn::Net>(cv::dnn::readNetFromONNX(model_bytes));
    net->setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    net->setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
    return net;
  }
  void Give(int orientation, std::unique_ptr<cv::dnn::Net> net) {
    std::lock_guard<std::mutex> lock(mutex);
    idle[orientation].push_back(std::move(net));
  }
};

CnnSegmenter::~CnnSegmenter() = default;

bool CnnSegmenterOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (model_path.empty()) return fail("cnn model_path is empty");
  if (input_size.width < 32 || input_size.height < 32 || input_size.width % 16 != 0 ||
      input_size.height % 16 != 0 || input_size.width > 2048 || input_size.height > 2048) {
    return fail("cnn input_size must be multiples of 16 in [32, 2048]");
  }
  if (!std::isfinite(mean) || !(stddev > 0.0) || !std::isfinite(stddev)) {
    return fail("cnn mean must be finite and stddev positive");
  }
  return true;
}

StatusOr<std::unique_ptr<CnnSegmenter>> CnnSegmenter::Create(const CnnSegmenterOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError(error);
  std::error_code exists_error;
  if (!std::filesystem::exists(options.model_path, exists_error)) {
    return NotFoundError("CNN segmenter model " + options.model_path + " does not exist");
  }
  std::unique_ptr<CnnSegmenter> segmenter(new CnnSegmenter());
  segmenter->options_ = options;
  segmenter->impl_ = std::make_unique<Impl>();
  std::ifstream in(options.model_path, std::ios::binary);
  segmenter->impl_->model_bytes.assign(std::istreambuf_iterator<char>(in), {});
  if (!in.good() && !in.eof()) {
    return DataLossError("cannot read CNN segmenter model " + options.model_path);
  }
  // A trial pass in each orientation proves the file is a net of the expected shape, so a
  // foreign or damaged model fails at start-up, not on the first request.
  for (const cv::Size size :
       {options.input_size, cv::Size(options.input_size.height, options.input_size.width)}) {
    StatusOr<SegmentationResult> trial =
        segmenter->Segment(cv::Mat(size, CV_8UC3, cv::Scalar(128, 128, 128)));
    if (!trial.ok()) {
      return DataLossError("CNN segmenter model " + options.model_path +
                           " does not run: " + trial.status().message());
    }
  }
  return segmenter;
}

StatusOr<SegmentationResult> CnnSegmenter::Segment(const cv::Mat& bgr) const {
  if (bgr.empty()) return InvalidArgumentError("image is empty");
  if (bgr.depth() != CV_8U || (bgr.channels() != 1 && bgr.channels() != 3 && bgr.channels() != 4)) {
    return InvalidArgumentError("image must be 8-bit grey, BGR or BGRA");
  }
  const int orientation = bgr.rows > bgr.cols ? 1 : 0;
  const cv::Size size = orientation == 0
                            ? options_.input_size
                            : cv::Size(options_.input_size.height, options_.input_size.width);
  std::unique_ptr<cv::dnn::Net> net;
  try {
    cv::Mat colour = bgr;
    if (bgr.channels() == 1) cv::cvtColor(bgr, colour, cv::COLOR_GRAY2BGR);
    if (bgr.channels() == 4) cv::cvtColor(bgr, colour, cv::COLOR_BGRA2BGR);
    // The trainer resizes with INTER_AREA (blobFromImage would use bilinear) and normalises
    // (x / 255 - mean) / std = (x - 255 mean) / (255 std).
    cv::Mat small;
    cv::resize(colour, small, size, 0, 0, cv::INTER_AREA);
    const double mean = 255.0 * options_.mean;
    const cv::Mat blob = cv::dnn::blobFromImage(small, 1.0 / (255.0 * options_.stddev), cv::Size(),
                                                cv::Scalar(mean, mean, mean), /*swapRB=*/true,
                                                /*crop=*/false);
    const int h = size.height, w = size.width;
    std::array<cv::Mat, kCnnOutputs> maps;  // softmax of the logits, per label id
    for (cv::Mat& m : maps) m.create(h, w, CV_32F);
    net = impl_->Take(orientation);
    net->setInput(blob);
    {
      // `scores` is the net's own output buffer: read it before the net goes back to the pool.
      const cv::Mat scores = net->forward();
      if (scores.dims != 4 || scores.size[0] != 1 || scores.size[1] != kCnnOutputs ||
          scores.size[2] != size.height || scores.size[3] != size.width) {
        return InternalError("CNN segmenter output is not 1 x 7 x H x W at the input's size");
      }
      const float* data = scores.ptr<float>();
      const size_t plane = static_cast<size_t>(h) * w;
      for (int y = 0; y < h; ++y) {
        std::array<float*, kCnnOutputs> out;
        for (int c = 0; c < kCnnOutputs; ++c) out[c] = maps[c].ptr<float>(y);
        for (int x = 0; x < w; ++x) {
          const size_t i = static_cast<size_t>(y) * w + x;
          float max_logit = data[i];
          for (int c = 1; c < kCnnOutputs; ++c) {
            max_logit = std::max(max_logit, data[c * plane + i]);
          }
          std::array<float, kCnnOutputs> e;
          float sum = 0.0f;
          for (int c = 0; c < kCnnOutputs; ++c) {
            e[c] = std::exp(data[c * plane + i] - max_logit);
            sum += e[c];
          }
          const float inv = 1.0f / sum;
          for (int c = 0; c < kCnnOutputs; ++c) out[c][x] = e[c] * inv;
        }
      }
    }
    impl_->Give(orientation, std::move(net));
    SegmentationResult result;
    result.input_size = bgr.size();
    result.working_size = size;
    const int window = static_cast<int>(SegClass::kWindow);
    for (int c = 0; c < kNumSegClasses; ++c) result.probabilities[c] = maps[c];
    // A window is façade surface: p(façade) counts it, window_probability says how much.
    result.probabilities[static_cast<int>(SegClass::kFacade)] += maps[window];
    result.window_probability = maps[window];
    result.labels = ArgmaxLabels(result.probabilities, result.window_probability);
    return result;
  } catch (const std::exception& e) {  // cv::Exception, or std::bad_alloc on a huge photo
    // A net that threw may hold a half-run state: it is dropped, not returned to the pool.
    return InternalError(std::string("CNN segmentation failed: ") + e.what());
  }
}

}  // namespace citypose
