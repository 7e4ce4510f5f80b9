#pragma once

// The peer backend: ENet (Paszke et al. 2016) trained on Cityscapes, run zero-shot through
// OpenCV's dnn module, with Cityscapes classes folded into ours. It is there to measure the
// default segmenter against (bench/seg_eval.cc), not for production: about 1 s a photo on one
// core, and weak off Cityscapes' dash-cam views. Its model lives in ../shared and is never needed
// by the default build or tests.

#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>

#include "core/base/status.h"
#include "core/vision/segmenter.h"

namespace citypose {

struct EnetOptions {
  std::string model_path;  // Torch7 enet-model.net
  // Network input (W x H); multiples of 8 (MaxUnpool needs them). 1024x512 is ENet's training
  // size and the only one the shared README checked.
  cv::Size input_size = {1024, 512};

  bool IsValid(std::string* error) const;
};

class EnetSegmenter final : public Segmenter {
 public:
  // NotFound when the model is missing; DataLoss when OpenCV cannot read it.
  static StatusOr<std::unique_ptr<EnetSegmenter>> Create(const EnetOptions& options);
  ~EnetSegmenter() override;

  StatusOr<SegmentationResult> Segment(const cv::Mat& bgr) const override;
  std::string name() const override { return "enet"; }

 private:
  EnetSegmenter() = default;

  // Holds the cv::dnn::Net (kept out of this header: dnn.hpp is heavy). Net::forward mutates
  // the net, so calls take turns on a mutex. One net serves one input size only (DESIGN.md §8:
  // reusing a net at another size gives wrong labels in OpenCV 4.6), which is why the input
  // size is fixed per instance.
  struct Impl;
  EnetOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace citypose
