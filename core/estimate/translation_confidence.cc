#include "core/estimate/translation_confidence.h"

#include <algorithm>
#include <cmath>

namespace citypose {

std::array<double, kTranslationConfidenceTerms> TranslationConfidenceTerms(
    const TranslationConfidenceFeatures& f) {
  // A non-finite input (an empty photo's NaN margin) counts as no evidence.
  const auto finite = [](double v) { return std::isfinite(v) ? v : 0.0; };
  const double accuracy =
      std::isfinite(f.sensor_accuracy_m) && f.sensor_accuracy_m > 0.0 ? f.sensor_accuracy_m : 10.0;
  return {1.0,
          std::log1p(std::max(finite(f.margin_per_column), 0.0)),
          finite(f.edge_agreement),
          finite(f.deficit_per_column) / 10.0,
          finite(f.offset_from_sensor_m) / accuracy,
          std::abs(finite(f.yaw_correction_deg)),
          std::log1p(std::max(finite(f.gain_over_sensor_per_column), 0.0))};
}

const std::array<const char*, kTranslationConfidenceTerms>& TranslationConfidenceTermNames() {
  static const std::array<const char*, kTranslationConfidenceTerms> names = {
      "bias",      "log1p(margin)", "edge agreement", "deficit/10", "offset/accuracy",
      "|yaw| deg", "log1p(gain)"};
  return names;
}

bool TranslationConfidenceCalibration::Localizes(
    const TranslationConfidenceFeatures& features) const {
  return features.margin_per_column >= min_margin_per_column &&
         Confidence(features) >= min_confidence;
}

double TranslationConfidenceCalibration::Confidence(
    const TranslationConfidenceFeatures& features) const {
  const std::array<double, kTranslationConfidenceTerms> x = TranslationConfidenceTerms(features);
  double z = 0.0;
  for (int i = 0; i < kTranslationConfidenceTerms; ++i) z += weights[i] * x[i];
  return 1.0 / (1.0 + std::exp(-std::clamp(z, -50.0, 50.0)));
}

bool TranslationConfidenceCalibration::IsValid(std::string* error) const {
  for (double w : weights) {
    if (!std::isfinite(w)) {
      if (error != nullptr) *error = "confidence weights must be finite";
      return false;
    }
  }
  if (!(min_margin_per_column >= 0.0 && std::isfinite(min_margin_per_column))) {
    if (error != nullptr) *error = "min_margin_per_column must be finite and >= 0";
    return false;
  }
  if (!(min_confidence >= 0.0 && min_confidence <= 1.0)) {
    if (error != nullptr) *error = "min_confidence in [0, 1]";
    return false;
  }
  return true;
}

}  // namespace citypose
