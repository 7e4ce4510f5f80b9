#include "core/estimate/translation_confidence.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/estimate/segmenter_probability.h"

namespace citypose {
namespace {

TranslationConfidenceFeatures ClearAnswer() {
  TranslationConfidenceFeatures f;
  f.margin_per_column = 50.0;
  f.deficit_per_column = 5.0;
  f.edge_agreement = 0.4;
  f.offset_from_sensor_m = 5.0;
  f.sensor_accuracy_m = 10.0;
  f.yaw_correction_deg = 0.2;
  f.gain_over_sensor_per_column = 20.0;
  return f;
}

TEST(TranslationConfidenceTerms, AreTheDocumentedTransforms) {
  const auto x = TranslationConfidenceTerms(ClearAnswer());
  EXPECT_DOUBLE_EQ(x[0], 1.0);
  EXPECT_DOUBLE_EQ(x[1], std::log1p(50.0));
  EXPECT_DOUBLE_EQ(x[2], 0.4);
  EXPECT_DOUBLE_EQ(x[3], 0.5);
  EXPECT_DOUBLE_EQ(x[4], 0.5);
  EXPECT_DOUBLE_EQ(x[5], 0.2);
  EXPECT_DOUBLE_EQ(x[6], std::log1p(20.0));
  TranslationConfidenceFeatures f = ClearAnswer();
  f.yaw_correction_deg = -0.2;
  EXPECT_DOUBLE_EQ(TranslationConfidenceTerms(f)[5], 0.2);  // a turn either way
}

TEST(TranslationConfidenceTerms, BadInputsCountAsNoEvidence) {
  TranslationConfidenceFeatures f;
  f.margin_per_column = -3.0;  // the winner below its runner-up cannot happen; no evidence
  f.deficit_per_column = std::numeric_limits<double>::quiet_NaN();
  f.sensor_accuracy_m = 0.0;
  f.offset_from_sensor_m = 20.0;
  const auto x = TranslationConfidenceTerms(f);
  EXPECT_EQ(x[1], 0.0);
  EXPECT_EQ(x[3], 0.0);
  EXPECT_DOUBLE_EQ(x[4], 2.0);  // an unusable accuracy falls back to 10 m
  for (double v : x) EXPECT_TRUE(std::isfinite(v));
}

TEST(TranslationConfidenceCalibration, IsALogisticOfTheWeightedTerms) {
  TranslationConfidenceCalibration c;
  c.weights = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
  EXPECT_DOUBLE_EQ(c.Confidence(ClearAnswer()), 0.5);
  c.weights = {0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0};
  EXPECT_NEAR(c.Confidence(ClearAnswer()), 1.0 / (1.0 + std::exp(0.5)), 1e-12);
}

TEST(TranslationConfidenceCalibration, ShippedWeightsReactTheRightWay) {
  const TranslationConfidenceCalibration oracle;
  const TranslationConfidenceCalibration patch = PatchClassifierConfidenceCalibration();
  for (const TranslationConfidenceCalibration* calibration : {&oracle, &patch}) {
    const TranslationConfidenceCalibration& c = *calibration;
    std::string error;
    ASSERT_TRUE(c.IsValid(&error)) << error;
    const TranslationConfidenceFeatures clear = ClearAnswer();
    EXPECT_GE(c.Confidence(clear), c.min_confidence);
    EXPECT_TRUE(c.Localizes(clear));
    TranslationConfidenceFeatures f = clear;
    f.margin_per_column = 0.0;  // another place explains the photo as well
    EXPECT_FALSE(c.Localizes(f));
    EXPECT_LT(c.Confidence(f), c.Confidence(clear));
    f.margin_per_column = 2.0 * c.min_margin_per_column;
    EXPECT_LT(c.Confidence(f), c.Confidence(clear));
    f = clear;
    f.sensor_accuracy_m = 2.0;  // the same jump from a fix that claims 2 m
    EXPECT_LT(c.Confidence(f), c.Confidence(clear));
    f = clear;
    f.yaw_correction_deg = 2.5;
    if (&c == &patch) {
      // The refinement's own turn: the patch classifier's refit (alternative headings searched,
      // the turn measured from the heading hypothesis it started at) found it nearly
      // uninformative (+0.039 logit per degree), so the bar is that it stays so.
      EXPECT_LT(std::abs(c.weights[5]), 0.05);
    } else {
      EXPECT_LT(c.Confidence(f), c.Confidence(clear));
    }
    f = clear;
    f.edge_agreement = 0.0;
    EXPECT_LT(c.Confidence(f), c.Confidence(clear));
  }
}

// The margin floor holds whatever the other terms say: a sure model still does not localize
// an answer that another place explains as well.
TEST(TranslationConfidenceCalibration, MarginFloorVetoesASureAnswer) {
  TranslationConfidenceCalibration c;
  c.weights = {10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};  // confidence ~1 for every answer
  c.min_margin_per_column = 0.05;
  TranslationConfidenceFeatures f = ClearAnswer();
  f.margin_per_column = 0.049;
  EXPECT_GT(c.Confidence(f), 0.99);
  EXPECT_FALSE(c.Localizes(f));
  f.margin_per_column = 0.05;
  EXPECT_TRUE(c.Localizes(f));
  f.margin_per_column = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(c.Localizes(f));
}

TEST(TranslationConfidenceCalibration, IsValidRejectsNonFiniteWeightsAndBadGates) {
  TranslationConfidenceCalibration c;
  std::string error;
  EXPECT_TRUE(c.IsValid(&error));
  c.weights[2] = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(c.IsValid(&error));
  EXPECT_NE(error.find("finite"), std::string::npos);
  c = TranslationConfidenceCalibration{};
  c.min_confidence = 1.5;
  EXPECT_FALSE(c.IsValid(&error));
  EXPECT_NE(error.find("min_confidence"), std::string::npos);
  c = TranslationConfidenceCalibration{};
  c.min_margin_per_column = -1.0;
  EXPECT_FALSE(c.IsValid(&error));
  EXPECT_NE(error.find("min_margin_per_column"), std::string::npos);
}

}  // namespace
}  // namespace citypose
