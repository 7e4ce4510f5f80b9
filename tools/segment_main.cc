// citypose-segment PHOTO --out LABELS.png [--backend patch|cnn|enet] [--model FILE]
//                  [--overlay OUT.jpg]
// writes the class-id image of DESIGN.md §4 (uint8: 0 other, 1 façade, 2 sky, 3 roof,
// 4 vegetation, 5 ground, 6 window) at the photo's size, so any labelled photo can be scored.

#include <boost/program_options.hpp>
#include <chrono>
#include <iostream>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "core/base/allocator.h"
#include "core/base/command_line.h"
#include "core/vision/cnn_segmenter.h"
#include "core/vision/enet_segmenter.h"
#include "core/vision/patch_classifier_segmenter.h"

namespace po = boost::program_options;

int main(int argc, char** argv) {
  citypose::KeepLargeBuffersInHeap();
  using namespace citypose;
  std::string photo_path, out, backend, model, overlay;
  po::options_description desc("citypose-segment PHOTO --out LABELS.png");
  desc.add_options()("help,h", "this help")("photo", po::value(&photo_path)->required(),
                                            "photo (JPEG/PNG)")("out", po::value(&out)->required(),
                                                                "class-id PNG to write")(
      "backend", po::value(&backend)->default_value("patch"), "patch | cnn | enet")(
      "model", po::value(&model),
      "model file (default: the repository's models/patch_segmenter.yml.gz or "
      "models/cnn_segmenter.onnx, or the shared ENet)")("overlay", po::value(&overlay),
                                                        "also write a colour overlay (JPEG/PNG)");
  po::positional_options_description positional;
  positional.add("photo", 1);
  po::variables_map vm;
  if (auto exit_code =
          citypose::ParseCommandLine("citypose-segment", argc, argv, desc, desc, positional, &vm)) {
    return *exit_code;
  }
  // --model, or the backend's shipped model.
  auto model_or = [&model](const std::string& shipped) {
    return model.empty() ? std::string(CITYPOSE_SOURCE_DIR) + "/" + shipped : model;
  };
  StatusOr<std::unique_ptr<Segmenter>> created = InternalError("no backend");
  if (backend == "patch") {
    PatchClassifierOptions options;
    options.model_path = model_or(kDefaultPatchModelRelativePath);
    created = AsSegmenter(PatchClassifierSegmenter::Create(options));
  } else if (backend == "cnn") {
    CnnSegmenterOptions options;
    options.model_path = model_or(kDefaultCnnModelRelativePath);
    created = AsSegmenter(CnnSegmenter::Create(options));
  } else if (backend == "enet") {
    EnetOptions options;
    options.model_path = model_or("../shared/data/models/enet-cityscapes/enet-model.net");
    created = AsSegmenter(EnetSegmenter::Create(options));
  } else {
    std::cerr << "citypose-segment: --backend must be patch, cnn or enet\n";
    return 2;
  }
  if (!created.ok()) {
    std::cerr << "citypose-segment: " << created.status().ToString() << "\n";
    return 1;
  }
  std::unique_ptr<Segmenter> segmenter = std::move(created).value();
  cv::Mat photo;
  try {
    photo = cv::imread(photo_path, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    std::cerr << "citypose-segment: cannot read " << photo_path << ": " << e.what() << "\n";
    return 1;
  }
  if (photo.empty()) {
    std::cerr << "citypose-segment: cannot read " << photo_path << "\n";
    return 1;
  }
  const auto start = std::chrono::steady_clock::now();
  StatusOr<SegmentationResult> result = segmenter->Segment(photo);
  if (!result.ok()) {
    std::cerr << "citypose-segment: " << result.status().ToString() << "\n";
    return 1;
  }
  const cv::Mat labels = result->LabelsAt(photo.size());
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  try {
    if (!cv::imwrite(out, labels)) {
      std::cerr << "citypose-segment: cannot write " << out << "\n";
      return 1;
    }
    if (!overlay.empty() && !cv::imwrite(overlay, DrawSegmentationOverlay(photo, labels))) {
      std::cerr << "citypose-segment: cannot write " << overlay << "\n";
      return 1;
    }
  } catch (const cv::Exception& e) {
    std::cerr << "citypose-segment: cannot write output: " << e.what() << "\n";
    return 1;
  }
  std::cout << segmenter->name() << " " << photo.cols << "x" << photo.rows << " working "
            << result->working_size.width << "x" << result->working_size.height << " in " << ms
            << " ms -> " << out << "\n";
  return 0;
}
