#pragma once

// Labelled photos for training and scoring segmenters: the LabelMeFacade layout (images/<stem>.jpg,
// labels/<stem>.png colour labels, split lists of stems) and a confusion matrix over the label ids
// of DESIGN.md §4. Shared by citypose-train-seg, citypose-eval-seg and the tests so all three
// map the dataset's classes to ours the same way.

#include <array>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/vision/segmenter.h"

namespace citypose {

// Stems listed in DIR/split (e.g. "train.txt"), in file order. NotFound when the list is missing,
// InvalidArgument when it is empty.
StatusOr<std::vector<std::string>> ReadSegmentationSplit(const std::string& dir,
                                                         const std::string& split);

struct LabelledPhoto {
  cv::Mat bgr;     // CV_8UC3
  cv::Mat labels;  // CV_8U ids of DESIGN.md §4, same size
};

// Reads DIR/images/<stem>.jpg and DIR/labels/<stem>.png. The colour mapping is the dataset
// README's: building and door -> façade, window -> window (a part of the façade), sky, vegetation,
// road and pavement -> ground, car and various -> other. A colour outside the palette is
// DataLoss (the README says none occur, so one means a damaged or foreign file).
StatusOr<LabelledPhoto> ReadLabelMeFacadePhoto(const std::string& dir, const std::string& stem);

// Reads a rendered scene (DESIGN.md §4): DIR/<stem>.jpg (or .png) and DIR/<stem>_label.png, whose
// uint8 values are already our ids. NotFound for a missing file; DataLoss for an undecodable
// one, a size mismatch or an id above 6.
StatusOr<LabelledPhoto> ReadScenePhoto(const std::string& dir, const std::string& stem);

// Stems of DIR's scenes that have a label image (<stem>.json beside <stem>_label.png), sorted.
// NotFound when DIR is missing; InvalidArgument when it holds no labelled scene.
StatusOr<std::vector<std::string>> ListLabelledScenes(const std::string& dir);

// One training or scoring photo: where it is and in which layout.
struct LabelledPhotoRef {
  enum class Layout { kLabelMeFacade, kScene };
  Layout layout = Layout::kLabelMeFacade;
  std::string dir;
  std::string stem;
};

StatusOr<LabelledPhoto> ReadLabelledPhoto(const LabelledPhotoRef& ref);

// Pixel counts truth x prediction over label ids 0..6.
class SegmentationConfusion {
 public:
  // Both CV_8U of the same size; ids above 6 are ignored.
  void Add(const cv::Mat& truth, const cv::Mat& predicted);
  void Merge(const SegmentationConfusion& other);

  // IoU of one label id; NaN when the class is absent from both truth and prediction.
  double IoU(int id) const;
  // IoU of façade counting windows as façade (ids 1 and 6 against the rest): what eq. 10 sees.
  double FacadeVsRestIoU() const;
  // Per-class IoU after merging windows into façade (the paper's five classes plus other).
  double MergedIoU(int id) const;
  double PixelAccuracy() const;        // over ids 0..6
  double MergedPixelAccuracy() const;  // windows merged into façade
  int64_t total() const;
  int64_t count(int truth, int predicted) const { return counts_[truth][predicted]; }

 private:
  std::array<std::array<int64_t, kNumSegLabelIds>, kNumSegLabelIds> counts_{};
};

}  // namespace citypose
