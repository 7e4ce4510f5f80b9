#pragma once

// The translation stage's p(model covers this pixel) from a Segmenter (core/vision/segmenter.h):
// the adapter between the classifier and eq. 10, so the server and the CLI configure
// LocalizerOptions::facade_probability with one call.
//
// p = p(façade) + occluder_share * (p(vegetation) + p(other)): trees, people and cars hide
// façades and sky alike and the 2.5D map knows none of them (see FacadeProbabilityMap). Roofs
// count as façade (the model's top edge is the roof line). The window mask is where windows
// carry most of the façade mass, the segmenter's own labelling rule.

#include <memory>
#include <string>

#include "core/base/status.h"
#include "core/estimate/localizer.h"
#include "core/estimate/position_uncertainty.h"
#include "core/estimate/translation.h"
#include "core/vision/patch_classifier_segmenter.h"
#include "core/vision/segmenter.h"

namespace citypose {

struct SegmenterProbabilityOptions {
  // 0.5 makes a sure occluder neutral in eq. 10 (log p = log(1 - p)): it neither claims nor
  // denies a wall. Measured with the shipped patch classifier at the true rotation (100 Lower
  // East Side / 100 Heidelberg validation renders, citypose-eval-translation): most likely
  // position within 1 m 73 / 75 % at 0.5, 63 / 52 % at 0.3, 62 / 59 % at 0.7.
  double occluder_share = 0.5;
  // Window where p(window) > window_share * p(façade) and p(façade) > min_facade.
  double window_share = 0.5;
  double min_facade = 0.3;

  bool IsValid(std::string* error) const;
};

// The map at `size` (the photo's) from a segmentation of that photo. Every class map and the
// window map (when present) must be CV_32FC1 of one size, as every Segmenter returns them
// (SegmentationResult::working_size); anything else is InvalidArgument.
StatusOr<FacadeProbabilityMap> FacadeProbabilityFromSegmentation(
    const SegmentationResult& segmentation, const cv::Size& size,
    const SegmenterProbabilityOptions& options = {});

// A provider that runs `segmenter` on the photo. The segmenter is shared (thread-safe by its
// contract), so one provider serves every worker.
FacadeProbabilityProvider MakeSegmenterProbabilityProvider(
    std::shared_ptr<const Segmenter> segmenter, const SegmenterProbabilityOptions& options = {});

// The patch classifier loaded as the translation stage runs it (PatchClassifierSegmenter::Create's
// errors for a missing or damaged model): its probability maps served
// at 4x the grid (edge_refinement_factor) rather than its default 2x, sharper where eq. 10 is
// decided (the skyline, the walls' edges and feet). Measured with citypose-eval-translation at
// the true rotation, the 4 validation sets of 100 renders pooled: most likely position within
// 1 / 2 / 4 m 76.5 / 82.8 / 86.8 % against 73.8 / 81.5 / 86.8 % (6x and 8x: 77.5 / 83.3 / 87.5
// and 78.3 / 83.5 / 87.3 %, for 16 and 40 ms a photo; a guided-filter radius of half or twice
// the factor and eps 0.003 or 0.03 were no better). It costs Segment() about 5 ms a 1024x768
// photo, and LabelMeFacade's IoUs are the same either way (façade 0.790 / sky 0.811 against
// 0.791 / 0.814), so a plain segmentation (citypose-segment) keeps the default. Its sky colour
// step keeps the full power of 1, which the renders prefer (PatchClassifierOptions).
// The calibrations below (and UseSegmenter) were fitted on these maps.
StatusOr<std::shared_ptr<const Segmenter>> CreatePatchClassifierForTranslation(
    const std::string& model_path);

// The segmenter a model file is for, loaded for the translation stage: an ONNX file (".onnx")
// is the CNN segmenter (core/vision/cnn_segmenter.h), anything else the patch classifier as
// above. Lets every tool take one --segmenter MODEL flag for either backend.
StatusOr<std::shared_ptr<const Segmenter>> CreateSegmenterForTranslation(
    const std::string& model_path);

// The translation confidence calibration of the shipped patch classifier
// (models/patch_segmenter.yml.gz), fitted with `citypose-fit-confidence` on
// rendered scenes of maps no evaluation uses (models/README.md has the command and the fit).
// Refit when the model is retrained.
TranslationConfidenceCalibration PatchClassifierConfidenceCalibration();
// Its error-ellipse calibration (position_uncertainty.h), from the same fit and the same rule.
PositionUncertaintyCalibration PatchClassifierUncertaintyCalibration();

// The same two for the shipped CNN segmenter (models/cnn_segmenter.onnx), fitted the same way.
TranslationConfidenceCalibration CnnSegmenterConfidenceCalibration();
PositionUncertaintyCalibration CnnSegmenterUncertaintyCalibration();

// Configures `options` to run `segmenter` for the translation stage: the provider above, and
// what is known of that kind of segmenter ("patch": the confidence and ellipse calibrations above,
// a below-horizon weight of 0.3 for its noisy wall feet and no residual tilt step; "cnn": its own
// calibrations; others keep the options as they are).
// The server, citypose-eval and the benchmarks all call this, so they answer alike.
void UseSegmenter(std::shared_ptr<const Segmenter> segmenter, LocalizerOptions* options,
                  const SegmenterProbabilityOptions& probability_options = {});

}  // namespace citypose
