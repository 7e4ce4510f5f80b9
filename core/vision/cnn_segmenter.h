#pragma once

// A small convolutional segmenter: a U-Net (Ronneberger et al., MICCAI 2015) over the seven
// label ids of DESIGN.md §4, trained by tools/train_cnn_seg.py on the data citypose-train-seg
// uses (LabelMeFacade train and rendered scenes) and run through OpenCV's dnn module from an
// ONNX file, so the service needs no Python. models/README.md says how the shipped file was made
// and how it measures against the patch classifier.
//
// The net sees the photo resized to a fixed landscape size (portrait photos: that size
// transposed); its output is the class maps at that size, which is the working resolution.

#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>

#include "core/base/status.h"
#include "core/vision/segmenter.h"

namespace citypose {

struct CnnSegmenterOptions {
  std::string model_path;  // ONNX, input 1 x 3 x H x W (RGB), output 1 x 7 x H x W logits
  // The net's input for landscape photos (portrait ones get it transposed); sides multiples of
  // 16 for its four poolings. Keep it within the scales the model was trained at (the trainer's
  // crops come from the image at 0.9-1.5 times --width x --height: 192x144 for the shipped
  // file). 256x192 is what the shipped file measured best at for the answers (with the tilt
  // step off; 320x240 was no better and took 61.5 against 37.6 ms of segmentation in the same
  // citypose-eval-translation runs; inside Localize(), one thread, 22.9 ms at the median;
  // models/README.md).
  cv::Size input_size = {256, 192};
  // Input normalisation of the trainer (train_cnn_seg.py MEAN, STD): (x / 255 - mean) / std.
  double mean = 0.45;
  double stddev = 0.25;

  bool IsValid(std::string* error) const;
};

// Thread-safe as the Segmenter contract asks: cv::dnn::Net::forward mutates the net, so each
// concurrent call takes a net of its own from a pool (grown on demand, one per caller at most
// at a time), and no call waits for another's forward pass. Create leaves one net per
// orientation in the pool; a call that finds none idle parses the model for a new one first.
class CnnSegmenter final : public Segmenter {
 public:
  // NotFound when the model is missing; DataLoss when OpenCV cannot read it or a trial forward
  // pass does not give 7 maps of the input's size (a foreign or damaged file).
  static StatusOr<std::unique_ptr<CnnSegmenter>> Create(const CnnSegmenterOptions& options);
  ~CnnSegmenter() override;

  StatusOr<SegmentationResult> Segment(const cv::Mat& bgr) const override;
  std::string name() const override { return "cnn"; }

 private:
  CnnSegmenter() = default;

  struct Impl;  // the model bytes and the pool of nets (dnn.hpp stays out of this header)
  CnnSegmenterOptions options_;
  std::unique_ptr<Impl> impl_;
};

// The shipped model, relative to the repository root (models/README.md).
inline constexpr const char* kDefaultCnnModelRelativePath = "models/cnn_segmenter.onnx";

}  // namespace citypose
