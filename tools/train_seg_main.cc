// citypose-train-seg --data DIR --out MODEL [--scenes SCENES ...] [--seed S]: grows the
// patch-classifier segmenter's forest on the LabelMeFacade train split (DIR/train.txt only:
// val.txt is for scoring), plus any rendered scene directories (citypose-synth output, exact
// labels), and writes the model file citypose loads at start-up (models/patch_segmenter.yml.gz
// in the repository). Deterministic for a given seed, data and OpenCV build.

#include <unistd.h>

#include <boost/program_options.hpp>
#include <cstdio>
#include <iostream>
#include <opencv2/core/utility.hpp>
#include <string>
#include <vector>

#include "core/base/allocator.h"
#include "core/base/command_line.h"
#include "core/vision/patch_classifier_segmenter.h"
#include "core/vision/segmentation_data.h"

namespace po = boost::program_options;

int main(int argc, char** argv) {
  citypose::KeepLargeBuffersInHeap();
  using namespace citypose;
  std::string data_dir, out;
  PatchTrainingOptions options;
  int limit = 0;
  int scene_limit = 0;
  std::vector<std::string> scene_dirs;
  po::options_description desc("citypose-train-seg: train the patch segmenter on LabelMeFacade");
  desc.add_options()("help,h", "this help")(
      "data", po::value(&data_dir)->required(),
      "LabelMeFacade directory (train.txt, images/, labels/)")("out", po::value(&out)->required(),
                                                               "model file to write (.yml.gz)")(
      "seed", po::value(&options.seed)->default_value(options.seed), "random seed")(
      "trees", po::value(&options.num_trees)->default_value(options.num_trees), "forest size")(
      "depth", po::value(&options.max_depth)->default_value(options.max_depth), "max tree depth")(
      "min-samples", po::value(&options.min_sample_count)->default_value(options.min_sample_count),
      "min samples per split node")(
      "context-stages", po::value(&options.context_stages)->default_value(options.context_stages),
      "auto-context stages after the first forest (0: first forest only)")(
      "context-folds", po::value(&options.context_folds)->default_value(options.context_folds),
      "folds for the context stages' out-of-fold votes")(
      "cells", po::value(&options.cells_per_photo)->default_value(options.cells_per_photo),
      "random cells per photo (and again per mirrored photo)")(
      "window-cells",
      po::value(&options.extra_window_cells_per_photo)
          ->default_value(options.extra_window_cells_per_photo),
      "window cells per photo added to the random ones (0: none)")(
      "boundary-cells",
      po::value(&options.extra_boundary_cells_per_render)
          ->default_value(options.extra_boundary_cells_per_render),
      "façade / sky-or-ground boundary cells per rendered scene added to the random ones")(
      "crop", po::value(&options.crop_fraction)->default_value(options.crop_fraction),
      "also train on the centred crop of this fraction of each LabelMeFacade photo (0: off)")(
      "stride", po::value(&options.features.stride)->default_value(options.features.stride),
      "cell size in working pixels")("working-side",
                                     po::value(&options.features.working_long_side)
                                         ->default_value(options.features.working_long_side),
                                     "working resolution (longer side, pixels)")(
      "limit", po::value(&limit)->default_value(0), "use only the first N train photos (0 = all)")(
      "scenes", po::value(&scene_dirs)->composing(),
      "also train on the labelled scenes of this citypose-synth directory (repeatable); use maps "
      "and seeds the evaluations do not")(
      "scene-limit", po::value(&scene_limit)->default_value(0),
      "use only the first N scenes of each directory (0 = all)");
  po::variables_map vm;
  if (auto exit_code = citypose::ParseCommandLine("citypose-train-seg", argc, argv, desc, &vm)) {
    return *exit_code;
  }
  std::string error;
  if (!options.IsValid(&error)) {
    std::cerr << "citypose-train-seg: " << error << "\n";
    return 2;
  }
  // One thread: results do not depend on the thread count, and the machine is shared.
  cv::setNumThreads(1);
  StatusOr<std::vector<std::string>> stems = ReadSegmentationSplit(data_dir, "train.txt");
  if (!stems.ok()) {
    std::cerr << "citypose-train-seg: " << stems.status().ToString() << "\n";
    return 1;
  }
  if (limit > 0 && static_cast<size_t>(limit) < stems->size()) stems->resize(limit);
  std::vector<LabelledPhotoRef> photos;
  for (const std::string& stem : *stems) {
    photos.push_back({LabelledPhotoRef::Layout::kLabelMeFacade, data_dir, stem});
  }
  for (const std::string& dir : scene_dirs) {
    StatusOr<std::vector<std::string>> scenes = ListLabelledScenes(dir);
    if (!scenes.ok()) {
      std::cerr << "citypose-train-seg: " << scenes.status().ToString() << "\n";
      return 1;
    }
    if (scene_limit > 0 && static_cast<size_t>(scene_limit) < scenes->size()) {
      scenes->resize(scene_limit);
    }
    for (const std::string& stem : *scenes) {
      photos.push_back({LabelledPhotoRef::Layout::kScene, dir, stem});
    }
    std::cerr << "plus " << scenes->size() << " rendered scenes of " << dir << "\n";
  }
  const bool tty = isatty(STDERR_FILENO) != 0;
  int last = -1;
  std::string last_phase;
  auto progress = [&](const char* phase, double fraction) {
    const int percent = static_cast<int>(fraction * 100.0);
    if (phase == last_phase && (percent / 10 == last / 10) && !(tty && percent != last)) return;
    if (tty) {
      std::fprintf(stderr, "\r%-22s %3d%%%s", phase, percent, percent == 100 ? "\n" : "");
    } else {
      std::fprintf(stderr, "%s %d%%\n", phase, percent);
    }
    last = percent;
    last_phase = phase;
  };
  std::cerr << "training on " << stems->size() << " photos of " << data_dir << "/train.txt\n";
  StatusOr<PatchTrainingReport> report = TrainPatchClassifier(photos, options, out, progress);
  if (!report.ok()) {
    std::cerr << "citypose-train-seg: " << report.status().ToString() << "\n";
    return 1;
  }
  std::printf("photos            %d\n", report->photos);
  std::printf("cells             %d\n", report->samples);
  const std::string stages = report->context_stages > 0
                                 ? std::to_string(report->context_stages) + " (" +
                                       std::to_string(report->context_folds) + " folds)"
                                 : "none";
  std::printf("context stages    %s\n", stages.c_str());
  std::printf("temperature       %.2f\n", report->temperature);
  std::printf("vote floor        %.3f\n", report->vote_floor);
  std::printf("smoothing sigma   %.1f cells\n", report->smoothing_sigma_cells);
  std::printf("held-out NLL      %.4f raw -> %.4f calibrated\n", report->calibration_nll_before,
              report->calibration_nll_after);
  std::printf("seconds           %.1f\n", report->seconds);
  std::printf("model             %s\n", out.c_str());
  return 0;
}
