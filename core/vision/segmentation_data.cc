#include "core/vision/segmentation_data.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace citypose {
namespace {

// LabelMeFacade palette (8-bit R:G:B from the dataset README) to our ids.
int LabelIdFromRgb(int r, int g, int b) {
  if (r == 128 && g == 0 && b == 0) return static_cast<int>(SegClass::kFacade);      // building
  if (r == 128 && g == 128 && b == 0) return static_cast<int>(SegClass::kFacade);    // door
  if (r == 0 && g == 0 && b == 128) return static_cast<int>(SegClass::kWindow);      // window
  if (r == 0 && g == 128 && b == 128) return static_cast<int>(SegClass::kSky);       // sky
  if (r == 0 && g == 128 && b == 0) return static_cast<int>(SegClass::kVegetation);  // vegetation
  if (r == 128 && g == 64 && b == 0) return static_cast<int>(SegClass::kGround);     // road
  if (r == 128 && g == 128 && b == 128) return static_cast<int>(SegClass::kGround);  // pavement
  if (r == 128 && g == 0 && b == 128) return static_cast<int>(SegClass::kOther);     // car
  if (r == 0 && g == 0 && b == 0) return static_cast<int>(SegClass::kOther);         // various
  return -1;
}

int MergedId(int id) { return id == static_cast<int>(SegClass::kWindow) ? 1 : id; }

}  // namespace

StatusOr<std::vector<std::string>> ReadSegmentationSplit(const std::string& dir,
                                                         const std::string& split) {
  const std::string path = dir + "/" + split;
  std::ifstream in(path);
  if (!in) return NotFoundError("cannot open split list " + path);
  std::vector<std::string> stems;
  std::string line;
  while (std::getline(in, line)) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (!line.empty()) stems.push_back(line);
  }
  if (stems.empty()) return InvalidArgumentError("split list " + path + " is empty");
  return stems;
}

StatusOr<LabelledPhoto> ReadLabelMeFacadePhoto(const std::string& dir, const std::string& stem) {
  const std::string image_path = dir + "/images/" + stem + ".jpg";
  const std::string label_path = dir + "/labels/" + stem + ".png";
  if (!std::filesystem::exists(image_path)) return NotFoundError("no photo " + image_path);
  if (!std::filesystem::exists(label_path)) return NotFoundError("no label image " + label_path);
  LabelledPhoto photo;
  cv::Mat colour;
  try {
    photo.bgr = cv::imread(image_path, cv::IMREAD_COLOR);
    // IMREAD_COLOR turns the 16-bit RGBA labels into exactly the 8-bit palette (dataset README).
    colour = cv::imread(label_path, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    return DataLossError("cannot decode " + stem + ": " + e.what());
  }
  if (photo.bgr.empty()) return DataLossError("cannot decode photo " + image_path);
  if (colour.empty()) return DataLossError("cannot decode label image " + label_path);
  if (colour.size() != photo.bgr.size()) {
    return DataLossError("label image " + label_path + " differs in size from its photo");
  }
  photo.labels.create(colour.size(), CV_8U);
  for (int y = 0; y < colour.rows; ++y) {
    const cv::Vec3b* in = colour.ptr<cv::Vec3b>(y);
    uint8_t* out = photo.labels.ptr<uint8_t>(y);
    for (int x = 0; x < colour.cols; ++x) {
      const int id = LabelIdFromRgb(in[x][2], in[x][1], in[x][0]);
      if (id < 0) {
        return DataLossError("label image " + label_path +
                             " has a colour outside the palette at (" + std::to_string(x) + ", " +
                             std::to_string(y) + ")");
      }
      out[x] = static_cast<uint8_t>(id);
    }
  }
  return photo;
}

StatusOr<LabelledPhoto> ReadScenePhoto(const std::string& dir, const std::string& stem) {
  std::string image_path = dir + "/" + stem + ".jpg";
  if (!std::filesystem::exists(image_path)) image_path = dir + "/" + stem + ".png";
  const std::string label_path = dir + "/" + stem + "_label.png";
  if (!std::filesystem::exists(image_path)) return NotFoundError("no photo " + dir + "/" + stem);
  if (!std::filesystem::exists(label_path)) return NotFoundError("no label image " + label_path);
  LabelledPhoto photo;
  try {
    photo.bgr = cv::imread(image_path, cv::IMREAD_COLOR);
    photo.labels = cv::imread(label_path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return DataLossError("cannot decode " + stem + ": " + e.what());
  }
  if (photo.bgr.empty()) return DataLossError("cannot decode photo " + image_path);
  if (photo.labels.empty() || photo.labels.type() != CV_8UC1) {
    return DataLossError("label image " + label_path + " is not an 8-bit single-channel PNG");
  }
  if (photo.labels.size() != photo.bgr.size()) {
    return DataLossError("label image " + label_path + " differs in size from its photo");
  }
  double max_id = 0.0;
  cv::minMaxLoc(photo.labels, nullptr, &max_id);
  if (max_id >= kNumSegLabelIds) {
    return DataLossError("label image " + label_path + " has id " +
                         std::to_string(static_cast<int>(max_id)) + " (ids are 0..6)");
  }
  return photo;
}

StatusOr<std::vector<std::string>> ListLabelledScenes(const std::string& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return NotFoundError("no scene directory " + dir);
  std::vector<std::string> stems;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    if (entry.path().extension() != ".json") continue;
    const std::string stem = entry.path().stem().string();
    if (std::filesystem::exists(std::filesystem::path(dir) / (stem + "_label.png"))) {
      stems.push_back(stem);
    }
  }
  if (ec) return NotFoundError("cannot list " + dir + ": " + ec.message());
  if (stems.empty())
    return InvalidArgumentError("no labelled scene (NAME.json + NAME_label.png) in " + dir);
  std::sort(stems.begin(), stems.end());
  return stems;
}

StatusOr<LabelledPhoto> ReadLabelledPhoto(const LabelledPhotoRef& ref) {
  return ref.layout == LabelledPhotoRef::Layout::kScene ? ReadScenePhoto(ref.dir, ref.stem)
                                                        : ReadLabelMeFacadePhoto(ref.dir, ref.stem);
}

void SegmentationConfusion::Add(const cv::Mat& truth, const cv::Mat& predicted) {
  CV_DbgAssert(truth.size() == predicted.size());
  for (int y = 0; y < truth.rows; ++y) {
    const uint8_t* t = truth.ptr<uint8_t>(y);
    const uint8_t* p = predicted.ptr<uint8_t>(y);
    for (int x = 0; x < truth.cols; ++x) {
      if (t[x] < kNumSegLabelIds && p[x] < kNumSegLabelIds) ++counts_[t[x]][p[x]];
    }
  }
}

void SegmentationConfusion::Merge(const SegmentationConfusion& other) {
  for (int t = 0; t < kNumSegLabelIds; ++t) {
    for (int p = 0; p < kNumSegLabelIds; ++p) counts_[t][p] += other.counts_[t][p];
  }
}

double SegmentationConfusion::IoU(int id) const {
  int64_t tp = counts_[id][id], fp = 0, fn = 0;
  for (int k = 0; k < kNumSegLabelIds; ++k) {
    if (k == id) continue;
    fn += counts_[id][k];
    fp += counts_[k][id];
  }
  const int64_t denominator = tp + fp + fn;
  return denominator == 0 ? std::numeric_limits<double>::quiet_NaN()
                          : static_cast<double>(tp) / static_cast<double>(denominator);
}

double SegmentationConfusion::MergedIoU(int id) const {
  int64_t tp = 0, fp = 0, fn = 0;
  for (int t = 0; t < kNumSegLabelIds; ++t) {
    for (int p = 0; p < kNumSegLabelIds; ++p) {
      const bool is_t = MergedId(t) == id, is_p = MergedId(p) == id;
      if (is_t && is_p) tp += counts_[t][p];
      if (is_t && !is_p) fn += counts_[t][p];
      if (!is_t && is_p) fp += counts_[t][p];
    }
  }
  const int64_t denominator = tp + fp + fn;
  return denominator == 0 ? std::numeric_limits<double>::quiet_NaN()
                          : static_cast<double>(tp) / static_cast<double>(denominator);
}

double SegmentationConfusion::FacadeVsRestIoU() const {
  return MergedIoU(static_cast<int>(SegClass::kFacade));
}

double SegmentationConfusion::PixelAccuracy() const {
  int64_t hit = 0;
  for (int k = 0; k < kNumSegLabelIds; ++k) hit += counts_[k][k];
  const int64_t n = total();
  return n == 0 ? 0.0 : static_cast<double>(hit) / static_cast<double>(n);
}

double SegmentationConfusion::MergedPixelAccuracy() const {
  int64_t hit = 0;
  for (int t = 0; t < kNumSegLabelIds; ++t) {
    for (int p = 0; p < kNumSegLabelIds; ++p) {
      if (MergedId(t) == MergedId(p)) hit += counts_[t][p];
    }
  }
  const int64_t n = total();
  return n == 0 ? 0.0 : static_cast<double>(hit) / static_cast<double>(n);
}

int64_t SegmentationConfusion::total() const {
  int64_t n = 0;
  for (const auto& row : counts_) {
    for (int64_t c : row) n += c;
  }
  return n;
}

}  // namespace citypose
