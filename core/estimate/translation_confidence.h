#pragma once

// How sure the translation stage is of its most likely position: a logistic model of "within
// 2 m of the truth" on a few quantities of the answer, fitted by log loss on rendered scenes of
// maps no evaluation uses (`citypose-fit-confidence`, tools/fit_confidence_main.cc, on the
// eval.csv of `citypose-eval` runs). Being a probability, the confidence means the same for
// every p(façade) source once each source has its own weights; the gate (min_confidence) is the
// price of a wrong jump against a kept sensor position.
//
// Why these quantities (area under the ROC of "within 2 m" alone, 350 fitting scenes, shipped
// classifier, measured before the grid starts of TranslationOptions):
//  - margin: the likelihood margin per column to the best hypothesis 3 m or more away; another
//    place explaining the photo as well is the main way to be wrong (0.82);
//  - edge agreement: share of the photo's building edges a model edge meets at the winner (0.77);
//  - deficit: what of the photo the winner leaves unexplained (alone 0.43, useful with the rest:
//    a large margin over hypotheses that all fail is no evidence);
//  - offset from the sensor, in units of the fix's reported accuracy (0.40: a far jump is less
//    likely right, more so for a phone that claims a good fix);
//  - |yaw correction|: the refinement turning the camera by degrees means the rotation it was
//    given was wrong, or it is fitting the wrong place (0.28);
//  - gain over the sensor position per column (0.63).

#include <array>
#include <string>

namespace citypose {

// What the confidence is computed from; all per image column where a likelihood.
struct TranslationConfidenceFeatures {
  double margin_per_column = 0.0;
  double deficit_per_column = 0.0;
  double edge_agreement = 0.0;
  double offset_from_sensor_m = 0.0;
  double sensor_accuracy_m = 10.0;  // the fix's reported 1-sigma horizontal accuracy
  double yaw_correction_deg = 0.0;
  double gain_over_sensor_per_column = 0.0;
};

inline constexpr int kTranslationConfidenceTerms = 7;

struct TranslationConfidenceCalibration {
  // Confidence = S(weights . x), S the logistic, x = TranslationConfidenceTerms(features).
  // Default: the label-image oracle's weights (tests and evaluations without a classifier),
  // fitted like the patch classifier's (models/README.md) on the same 350 renders.
  std::array<double, kTranslationConfidenceTerms> weights = {-1.149, 1.353,  0.182, -0.947,
                                                             -0.769, -0.542, 0.452};
  // The confidence a position must reach to replace the sensor's (below it the stage says it
  // is unsure and the caller keeps the sensor position): the price of a wrong jump, picked per
  // source on 400 validation scenes (Lower East Side and Heidelberg, 200 each) as the lowest
  // gate with at most 1 % of the answers worse than the sensor by more than 1 m (label oracle,
  // 0.6: 78.8 / 84.5 / 88.0 % within 1 / 2 / 4 m, 0.8 % worse by more than 1 m, 1.2 % by any
  // amount; the patch classifier's is 0.5, segmenter_probability.cc). Refitted on the same
  // renders after the translation stage took the alternative headings (LocalizerOptions), which
  // Localize() with label images searches too: {-1.369, 1.337, 0.180, -0.706, -0.855, -0.429,
  // 0.509}, and at 0.6 the 400 validation answers were 80.8 / 86.5 / 89.5 % against 80.8 /
  // 86.2 / 89.5 % with these weights (0.2 % worse by more than 1 m either way): not changed.
  double min_confidence = 0.6;
  // And the winner must beat the best pose runner_up_separation_m away by this much per column:
  // when another place explains the photo as well, no weight on the other terms makes the
  // answer safe, but the additive model can still add up past the gate (350 fitting renders
  // and 200 validation renders, patch classifier with the previous, smaller forests: the one
  // answer over the gate below 0.05 was wrong).
  double min_margin_per_column = 0.05;

  double Confidence(const TranslationConfidenceFeatures& features) const;
  // Confident enough to replace the sensor position: both conditions above.
  bool Localizes(const TranslationConfidenceFeatures& features) const;
  bool IsValid(std::string* error) const;
};

// x = [1, log(1 + max(margin, 0)), agreement, deficit / 10, offset / accuracy, |yaw| (deg),
// log(1 + max(gain, 0))]; logarithms because margins and gains span four decades (0.1-1000
// nats per column) and what matters is their order of magnitude.
std::array<double, kTranslationConfidenceTerms> TranslationConfidenceTerms(
    const TranslationConfidenceFeatures& features);

// The terms' names, in order, for the fitting tool's output.
const std::array<const char*, kTranslationConfidenceTerms>& TranslationConfidenceTermNames();

}  // namespace citypose
