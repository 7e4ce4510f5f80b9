#include "core/estimate/segmenter_probability.h"

#include <algorithm>
#include <cctype>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <utility>

#include "core/vision/cnn_segmenter.h"

namespace citypose {

bool SegmenterProbabilityOptions::IsValid(std::string* error) const {
  if (!(occluder_share >= 0.0 && occluder_share <= 1.0) ||
      !(window_share > 0.0 && window_share <= 1.0) || !(min_facade >= 0.0 && min_facade < 1.0)) {
    if (error != nullptr) {
      *error = "occluder_share in [0, 1], window_share in (0, 1], min_facade in [0, 1)";
    }
    return false;
  }
  return true;
}

StatusOr<FacadeProbabilityMap> FacadeProbabilityFromSegmentation(
    const SegmentationResult& segmentation, const cv::Size& size,
    const SegmenterProbabilityOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError(error);
  const cv::Size working = segmentation.probabilities[0].size();
  for (const cv::Mat& p : segmentation.probabilities) {
    if (p.empty() || p.type() != CV_32FC1 || p.size() != working) {
      return InvalidArgumentError("segmentation probabilities must be CV_32FC1 maps of one size");
    }
  }
  const cv::Mat& window = segmentation.window_probability;
  if (!window.empty() && (window.type() != CV_32FC1 || window.size() != working)) {
    return InvalidArgumentError("the window probability must be CV_32FC1, as the class maps");
  }
  // Combined at the segmenter's resolution and upsampled once: bilinear upsampling is linear, so
  // this equals combining the upsampled maps (to float rounding), without a full-resolution
  // plane per class and per temporary.
  const cv::Mat& facade = segmentation.probability(SegClass::kFacade);
  const cv::Mat combined =
      facade + segmentation.probability(SegClass::kRoof) +
      options.occluder_share * (segmentation.probability(SegClass::kVegetation) +
                                segmentation.probability(SegClass::kOther));
  FacadeProbabilityMap out;
  cv::resize(combined, out.facade, size, 0, 0, cv::INTER_LINEAR);
  cv::min(out.facade, 1.0, out.facade);
  if (!window.empty()) {
    // window > share * façade, as the sign of one upsampled difference.
    const cv::Mat excess = window - options.window_share * facade;
    cv::Mat excess_up;
    cv::resize(excess, excess_up, size, 0, 0, cv::INTER_LINEAR);
    const cv::Mat facade_up = segmentation.ProbabilityAt(SegClass::kFacade, size);
    out.window_mask = (excess_up > 0.0) & (facade_up > options.min_facade);
  }
  return out;
}

FacadeProbabilityProvider MakeSegmenterProbabilityProvider(
    std::shared_ptr<const Segmenter> segmenter, const SegmenterProbabilityOptions& options) {
  return [segmenter = std::move(segmenter),
          options](const cv::Mat& photo) -> StatusOr<FacadeProbabilityMap> {
    if (segmenter == nullptr) return InternalError("no segmenter configured");
    StatusOr<SegmentationResult> segmentation = segmenter->Segment(photo);
    if (!segmentation.ok()) return segmentation.status();
    return FacadeProbabilityFromSegmentation(*segmentation, photo.size(), options);
  };
}

StatusOr<std::shared_ptr<const Segmenter>> CreatePatchClassifierForTranslation(
    const std::string& model_path) {
  PatchClassifierOptions options;
  options.model_path = model_path;
  options.edge_refinement_factor = 4;
  options.sky_colour_power = 1.0;
  StatusOr<std::unique_ptr<PatchClassifierSegmenter>> segmenter =
      PatchClassifierSegmenter::Create(options);
  if (!segmenter.ok()) return segmenter.status();
  return std::shared_ptr<const Segmenter>(std::move(segmenter).value());
}

StatusOr<std::shared_ptr<const Segmenter>> CreateSegmenterForTranslation(
    const std::string& model_path) {
  std::string lower = model_path;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (lower.ends_with(".onnx")) {
    CnnSegmenterOptions options;
    options.model_path = model_path;
    StatusOr<std::unique_ptr<CnnSegmenter>> segmenter = CnnSegmenter::Create(options);
    if (!segmenter.ok()) return segmenter.status();
    return std::shared_ptr<const Segmenter>(std::move(segmenter).value());
  }
  return CreatePatchClassifierForTranslation(model_path);
}

TranslationConfidenceCalibration PatchClassifierConfidenceCalibration() {
  TranslationConfidenceCalibration c;
  // citypose-fit-confidence on 350 renders of maps no evaluation uses (models/README.md), with
  // the maps served at 4x (CreatePatchClassifierForTranslation) and the yaw stage's
  // alternative headings searched. At 0.5 there: 306 localized, 70.9 / 83.4 / 88.6 % of the
  // answers within 1 / 2 / 4 m, 1.1 % worse than the sensor. The gate is the lowest with at
  // most 1 % of the answers worse than the sensor by more than 1 m, on 400 validation scenes
  // (Lower East Side and Heidelberg, 200 each, pooled): at 0.5, 67.0 / 76.0 / 81.2 % within
  // 1 / 2 / 4 m, 1.0 % worse by more than 1 m (2.2 % by any amount); at 0.6, 64.5 / 72.5 /
  // 78.0 % and 0.5 %. The fit before (2x maps, one heading) gave 62.2 / 71.5 / 77.0 % at its
  // gate of 0.6 on the same scenes.
  c.weights = {-1.716, 1.153, 0.109, -0.127, -1.051, 0.039, 0.438};
  c.min_confidence = 0.5;
  return c;
}

TranslationConfidenceCalibration CnnSegmenterConfidenceCalibration() {
  TranslationConfidenceCalibration c;
  // citypose-fit-confidence on the patch classifier's 350 fitting renders (models/README.md),
  // the CNN served at 256x192 with the residual tilt step: 302 most likely positions within
  // 2 m; at 0.5 there 308 localized, 74.9 / 84.9 / 89.7 % of the answers within 1 / 2 / 4 m,
  // 0.9 % worse than the sensor (the patch classifier on the same renders: 306, 70.9 / 83.4 /
  // 88.6 %, 1.1 %). The gate is picked by the patch classifier's rule (the lowest with at most
  // 1 % of the answers worse than the sensor by more than 1 m) on the 400 validation scenes, from
  // the fit tool's gate table: at 0.4, 71.5 / 79.8 / 85.2 % within 1 / 2 / 4 m, 1.0 % (2.2 % by
  // any amount); at 0.5, 70.8 / 78.2 / 84.2 % and 0.5 %; at 0.3, 2.2 %.
  c.weights = {-1.513, 1.467, 0.240, -0.471, -0.890, -0.366, 0.388};
  c.min_confidence = 0.4;
  return c;
}

PositionUncertaintyCalibration CnnSegmenterUncertaintyCalibration() {
  // The same fit: of the 302 most likely positions within 2 m, 66.2 / 87.4 / 93.7 % inside
  // their 1 / 2 / 3-sigma ellipses.
  PositionUncertaintyCalibration c;
  c.temperature = 2054.0;
  c.floor_m = 0.30;
  return c;
}

PositionUncertaintyCalibration PatchClassifierUncertaintyCalibration() {
  // citypose-fit-confidence on the same 350 renders: of the 296 most likely positions within
  // 2 m, 62.8 / 86.5 / 94.6 % inside their 1 / 2 / 3-sigma ellipses (a Gaussian: 39.3 / 86.5
  // / 98.9 %; the errors have heavier tails than a Gaussian). The temperature says eq. 10's
  // curvature overstates the information by three and a half decades.
  PositionUncertaintyCalibration c;
  c.temperature = 2738.0;
  c.floor_m = 0.30;
  return c;
}

void UseSegmenter(std::shared_ptr<const Segmenter> segmenter, LocalizerOptions* options,
                  const SegmenterProbabilityOptions& probability_options) {
  if (segmenter != nullptr && segmenter->name() == "patch") {
    options->translation.confidence = PatchClassifierConfidenceCalibration();
    options->translation.uncertainty = PatchClassifierUncertaintyCalibration();
    // Its wall feet are noisy (PoseScorerOptions::below_horizon_weight). 0.3 against 1.0 on
    // 100 Manhattan renders: 15/23/34 % within 1/2/4 m instead of 9/20/32 %; 60 Lower East
    // Side renders: 17/25/35 % instead of 8/18/28 %. Re-measured with today's model and search
    // (citypose-eval-translation, true rotation, most likely position within 1 / 2 / 4 m, 100
    // Lower East Side / 100 Heidelberg validation renders; 73 / 84 / 85 and 75 / 79 / 83 % at
    // 0.3): 0.15 gave 77 / 85 / 88 and 71 / 77 / 81 %, 0.5 gave 71 / 82 / 85 and 74 / 78 / 83 %.
    // On the second validation sets (`--seed 80`, `--seed 79`) 0.15 gave 71 / 78 / 81 and
    // 79 / 84 / 89 % against 69 / 77 / 80 and 79 / 83 / 88 %, but Localize()'s answers fell
    // (within 1 m 57 -> 53 and 60 -> 58 %, confidence not refitted): no consistent gain. Where the
    // truth loses (the tool's split table, median nats above / below the horizon over the misses):
    // the Lower East Side sets 0 / -719 and 0 / -524, Heidelberg -687 / -200 and -152 / -464.
    // With the 4x maps and the alternative headings (the 4 validation sets pooled, true
    // rotation / Localize() within 1 / 2 / 4 m, confidence not refitted; 76.5 / 82.8 / 86.8 and
    // 67.0 / 76.0 / 81.3 % at 0.3): 0.15 gave 78.0 / 84.3 / 87.8 and 65.8 / 74.3 / 79.0 %, 0.5
    // gave 76.5 / 83.0 / 86.3 and 65.0 / 75.8 / 81.8 %.
    options->translation.scorer.below_horizon_weight = 0.3;
    // Nor does it fix the residual pitch and roll (the refinement's row shift and slope of the
    // model intervals follow its boundaries, not the walls): off, 100 Lower East Side validation
    // renders gave rotation < 1 deg 94 instead of 88 % and position < 1 m 30 instead of 26 %;
    // 100 Heidelberg 69 / 29 instead of 61 / 20 %. The label oracle keeps it. Re-measured with
    // the model of 6cc74d3 (citypose-eval-translation, Localize() within 1 / 2 / 4 m, the 4
    // validation sets pooled: 62.3 / 71.5 / 77.0 % off): a 0.3 deg step gave 57.3 / 66.3 /
    // 74.0 %, a 0.15 deg step within 1 deg 58.5 / 68.3 / 73.8 %; again with the 4x maps and the
    // alternative headings (67.0 / 76.0 / 81.3 % off): 61.0 / 71.3 / 78.8 and 62.5 / 73.0 /
    // 79.5 %.
    options->translation.refine_tilt_step_deg = 0.0;
  }
  if (segmenter != nullptr && segmenter->name() == "cnn") {
    options->translation.confidence = CnnSegmenterConfidenceCalibration();
    options->translation.uncertainty = CnnSegmenterUncertaintyCalibration();
    // It keeps the residual pitch and roll step (0.3 deg), unlike the patch classifier: on the
    // 4 validation sets pooled (citypose-eval-translation --segmenter models/cnn_segmenter.onnx;
    // true rotation, most likely position / Localize() answers within 1 / 2 / 4 m), on
    // 75.2 / 85.0 / 90.2 and 70.5 / 79.0 / 84.8 %, off 77.2 / 87.8 / 90.5 and 67.2 / 77.2 /
    // 83.2 % (the answers, both, at the confidence fitted with the step off; refitted with it:
    // 71.5 / 79.8 / 85.2 % in the fit tool's gate table above, 71.8 / 80.8 / 86.5 % in
    // citypose-eval's own run). Its wall feet are not the patch classifier's either: with the
    // step off, a below-horizon weight of 0.5 gave 76.0 / 87.2 / 91.0 % at the true rotation
    // against 77.2 / 87.8 / 90.5 % at the default 1.0, so it keeps the default.
  }
  options->facade_probability =
      MakeSegmenterProbabilityProvider(std::move(segmenter), probability_options);
}

}  // namespace citypose
