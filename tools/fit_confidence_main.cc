// citypose-fit-confidence: fits the translation confidence (core/estimate/translation_confidence.h)
// to citypose-eval runs, or measures given weights on them.
//
//   citypose-fit-confidence --csv RUN1/eval.csv RUN2/eval.csv [--within-m 2] [--l2 0.01]
//   citypose-fit-confidence --csv VAL/eval.csv --weights=-1.2,0.97,1.2,-0.65,-0.8,-0.53,0.32
//       [--uncertainty=3652,0.275] [--min-confidence 0.6] [--worse-margin-m 1]
//
// Each scene row gives the answer's quantities (the estimator's counters) and the error of its
// most likely position, also when it was unsure; the label is "within --within-m of the truth".
// Fit on scenes of maps the evaluations do not use; pick min_confidence on validation scenes
// (the table shows, per gate, what the answers would have been). Prints the weights as the C++
// initialiser of TranslationConfidenceCalibration::weights.
//
// Then the error ellipse (core/estimate/position_uncertainty.h): the temperature and floor that
// make the errors of the most likely positions within 2 m likeliest under their ellipses, and
// how often the ellipses hold those errors, also for the answers a gate (--min-confidence) lets
// through. --uncertainty=T,F measures given values instead.

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <iterator>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "core/base/command_line.h"
#include "core/estimate/position_uncertainty.h"
#include "core/estimate/translation_confidence.h"
#include "tools/eval/csv_table.h"
#include "tools/eval/eval_metrics.h"
#include "tools/eval/logistic_regression.h"

namespace citypose {
namespace {

struct Sample {
  TranslationConfidenceFeatures features;
  double most_likely_m = 0.0;  // the most likely position's error
  double sensor_m = 0.0;       // the sensor position's error
  // For the error ellipse (position_uncertainty.h), when the run wrote them: the most likely
  // position's error vector (east, north) and eq. 10's curvature there.
  bool has_ellipse_inputs = false;
  Eigen::Vector2d most_likely_error = Eigen::Vector2d::Zero();
  Eigen::Matrix2d curvature = Eigen::Matrix2d::Zero();
};

// The row's fields at `columns` as finite numbers into out[0..]; false when one is empty or not
// a finite number (a scene without that stage).
bool FiniteNumbers(const std::vector<std::string>& row, const std::vector<size_t>& columns,
                   double* out) {
  for (size_t k = 0; k < columns.size(); ++k) {
    const std::string& field = row[columns[k]];
    char* end = nullptr;
    out[k] = std::strtod(field.c_str(), &end);
    if (field.empty() || end == nullptr || *end != '\0' || !std::isfinite(out[k])) return false;
  }
  return true;
}

// The rows of one eval.csv that ran the translation stage.
StatusOr<std::vector<Sample>> ReadSamples(const std::string& path) {
  StatusOr<eval::CsvTable> table = eval::ReadCsvFile(path);
  if (!table.ok()) return table.status();
  const char* needed[] = {"most_likely_position_error_m",
                          "sensor_position_error_m",
                          "marginPerColumn",
                          "deficitPerColumn",
                          "edgeAgreement",
                          "offsetFromSensorM",
                          "yawCorrectionDeg",
                          "gainOverSensorPerColumn",
                          "sensorAccuracyM"};
  std::vector<size_t> col;
  for (const char* name : needed) {
    const std::optional<size_t> c = table->Column(name);
    if (!c.has_value()) {
      return InvalidArgumentError(path + " has no column " + name +
                                  " (written by citypose-eval --facade labels|patch)");
    }
    col.push_back(*c);
  }
  // Older runs have no ellipse columns; the confidence fit does not need them.
  std::vector<size_t> ellipse_col;
  for (const char* name : {"most_likely_error_east_m", "most_likely_error_north_m", "curvatureEE",
                           "curvatureEN", "curvatureNN"}) {
    if (const std::optional<size_t> c = table->Column(name)) ellipse_col.push_back(*c);
  }
  std::vector<Sample> samples;
  for (const std::vector<std::string>& row : table->rows) {
    double v[std::size(needed)];
    if (!FiniteNumbers(row, col, v) || v[0] < 0.0) continue;  // no translation stage here
    Sample s;
    s.most_likely_m = v[0];
    s.sensor_m = v[1];
    s.features.margin_per_column = v[2];
    s.features.deficit_per_column = v[3];
    s.features.edge_agreement = v[4];
    s.features.offset_from_sensor_m = v[5];
    s.features.yaw_correction_deg = v[6];
    s.features.gain_over_sensor_per_column = v[7];
    s.features.sensor_accuracy_m = v[8];
    double e[5];
    if (ellipse_col.size() == 5 && FiniteNumbers(row, ellipse_col, e)) {
      s.has_ellipse_inputs = true;
      s.most_likely_error = {e[0], e[1]};
      s.curvature << e[2], e[3], e[3], e[4];
    }
    samples.push_back(s);
  }
  return samples;
}

// The log loss of the best constant probability (the share of right answers): what a fit must
// beat to have learnt anything.
double ConstantLogLoss(int right, size_t count) {
  const double p = static_cast<double>(right) / static_cast<double>(count);
  return p <= 0.0 || p >= 1.0 ? 0.0 : -(p * std::log(p) + (1.0 - p) * std::log(1.0 - p));
}

// Per gate: what the answers would have been (the most likely position when confident, the
// sensor's otherwise), and a reliability table of the confidence. "Worse than the sensor" is
// counted twice: by any amount, and by more than `worse_margin_m`. The second is what a user
// loses: a 0.3 m sensor fix answered at 0.7 m counts in the any-amount column, and a GPS fix is
// rarely that good (the scenes' sensors claim 10 m). The ridge correction
// (RidgeCorrectionOptions, position_uncertainty.h) is not replayed: an unsure answer it would
// correct across one façade counts here as the sensor position, as before it existed.
void PrintGateTable(const std::vector<Sample>& samples, const TranslationConfidenceCalibration& c,
                    double within_m, double worse_margin_m) {
  const double n = static_cast<double>(samples.size());
  std::printf(
      "\n| min_confidence | localized | answer < 1 m | < 2 m | < 4 m | worse than the sensor "
      "| by > %g m |\n|---|---|---|---|---|---|---|\n",
      worse_margin_m);
  for (double gate : {0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9}) {
    int localized = 0, worse = 0, much_worse = 0, below[3] = {0, 0, 0};
    TranslationConfidenceCalibration gated = c;
    gated.min_confidence = gate;
    for (const Sample& s : samples) {
      const bool take = gated.Localizes(s.features);  // the service's rule, margin floor too
      const double e = take ? s.most_likely_m : s.sensor_m;
      localized += take;
      worse += take && s.most_likely_m > s.sensor_m;
      much_worse += take && s.most_likely_m > s.sensor_m + worse_margin_m;
      below[0] += e < 1.0;
      below[1] += e < 2.0;
      below[2] += e < 4.0;
    }
    std::printf("| %.1f | %d | %.1f %% | %.1f %% | %.1f %% | %.1f %% | %.1f %% |\n", gate,
                localized, 100.0 * below[0] / n, 100.0 * below[1] / n, 100.0 * below[2] / n,
                100.0 * worse / n, 100.0 * much_worse / n);
  }
  std::printf("\n| confidence | scenes | most likely within %.1f m |\n|---|---|---|\n", within_m);
  for (int bin = 0; bin < 5; ++bin) {
    const double lo = 0.2 * bin;
    const double hi = bin == 4 ? 1.0001 : lo + 0.2;
    int count = 0, good = 0;
    for (const Sample& s : samples) {
      const double p = c.Confidence(s.features);
      if (p < lo || p >= hi) continue;
      ++count;
      good += s.most_likely_m < within_m;
    }
    std::printf("| [%.1f, %.1f) | %d | %s |\n", lo, std::min(hi, 1.0), count,
                count == 0 ? "-" : (std::to_string(100 * good / count) + " %").c_str());
  }
}

// The ellipse describes the error of a right answer (the confidence says whether it is one):
// "right" for its fit is within 2 m, whatever --within-m the confidence is fitted with.
constexpr double kEllipseWithinM = 2.0;

// Mean Gaussian log-likelihood of the right answers' errors under their ellipses, up to a
// constant: what the uncertainty calibration maximises.
double EllipseLogLikelihood(const std::vector<const Sample*>& right,
                            const PositionUncertaintyCalibration& c) {
  double sum = 0.0;
  for (const Sample* s : right) {
    const Eigen::Matrix2d cov = PositionCovariance(s->curvature, s->features.sensor_accuracy_m, c);
    sum += -0.5 * (std::log(cov.determinant()) + MahalanobisSquared(s->most_likely_error, cov));
  }
  return right.empty() ? 0.0 : sum / static_cast<double>(right.size());
}

// Coverage of the ellipses: of the right answers, and of the answers the gate lets through.
void PrintEllipseTable(const std::vector<Sample>& samples,
                       const TranslationConfidenceCalibration& confidence,
                       const PositionUncertaintyCalibration& c) {
  std::vector<double> right, gated;
  for (const Sample& s : samples) {
    if (!s.has_ellipse_inputs) continue;
    const Eigen::Matrix2d cov = PositionCovariance(s.curvature, s.features.sensor_accuracy_m, c);
    const double d2 = MahalanobisSquared(s.most_likely_error, cov);
    if (s.most_likely_m < kEllipseWithinM) right.push_back(d2);
    if (confidence.Localizes(s.features)) gated.push_back(d2);
  }
  const std::array<double, 3> gauss = eval::GaussianEllipseShares();
  std::printf(
      "\n| error ellipses | scenes | within 1 sigma | 2 sigma | 3 sigma |\n"
      "|---|---|---|---|---|\n");
  const auto row = [](const char* what, const eval::EllipseCoverage& e) {
    std::printf("| %s | %zu | %.1f %% | %.1f %% | %.1f %% |\n", what, e.count, 100.0 * e.share[0],
                100.0 * e.share[1], 100.0 * e.share[2]);
  };
  row("most likely within 2 m", eval::ComputeEllipseCoverage(right));
  row("localized at min_confidence", eval::ComputeEllipseCoverage(gated));
  std::printf("| a right ellipse | | %.1f %% | %.1f %% | %.1f %% |\n", 100.0 * gauss[0],
              100.0 * gauss[1], 100.0 * gauss[2]);
}

int Run(int argc, char** argv) {
  namespace po = boost::program_options;
  std::vector<std::string> csv_paths;
  double within_m = 2.0;
  eval::LogisticFitOptions fit_options;
  std::string weights_text;
  std::string uncertainty_text;
  double min_confidence = TranslationConfidenceCalibration().min_confidence;
  double worse_margin_m = 1.0;
  po::options_description desc("citypose-fit-confidence options");
  desc.add_options()("help,h", "this help")(
      "csv", po::value(&csv_paths)->multitoken()->required(),
      "eval.csv files of citypose-eval runs (--facade labels or patch)")(
      "within-m", po::value(&within_m)->default_value(2.0),
      "a most likely position this close to the truth counts as right")(
      "l2", po::value(&fit_options.l2)->default_value(0.01), "ridge penalty of the fit")(
      "weights", po::value(&weights_text),
      "comma-separated weights to measure instead of fitting (as printed by a fit)")(
      "uncertainty", po::value(&uncertainty_text),
      "TEMPERATURE,FLOOR_M of the error ellipse to measure instead of fitting")(
      "min-confidence", po::value(&min_confidence)->default_value(min_confidence),
      "the gate whose answers the ellipse table checks")(
      "worse-margin-m", po::value(&worse_margin_m)->default_value(worse_margin_m),
      "the gate table's last column counts answers worse than the sensor by more than this");
  po::variables_map vm;
  if (std::optional<int> exit =
          ParseCommandLine("citypose-fit-confidence", argc, argv, desc, &vm)) {
    return *exit;
  }
  if (!(within_m > 0.0)) {
    std::cerr << "citypose-fit-confidence: --within-m must be > 0\n";
    return 2;
  }
  if (!(worse_margin_m >= 0.0)) {
    std::cerr << "citypose-fit-confidence: --worse-margin-m must be >= 0\n";
    return 2;
  }
  if (!(min_confidence >= 0.0 && min_confidence <= 1.0)) {
    std::cerr << "citypose-fit-confidence: --min-confidence must be in [0, 1]\n";
    return 2;
  }
  PositionUncertaintyCalibration uncertainty;
  if (!uncertainty_text.empty()) {
    double t = 0.0, f = -1.0;
    char rest = 0;
    std::string error;
    if (std::sscanf(uncertainty_text.c_str(), "%lf,%lf%c", &t, &f, &rest) != 2 ||
        !(uncertainty.temperature = t, uncertainty.floor_m = f, uncertainty.IsValid(&error))) {
      std::cerr << "citypose-fit-confidence: --uncertainty needs TEMPERATURE,FLOOR_M (> 0, >= 0)\n";
      return 2;
    }
  }
  std::vector<Sample> samples;
  for (const std::string& path : csv_paths) {
    StatusOr<std::vector<Sample>> s = ReadSamples(path);
    if (!s.ok()) {
      std::cerr << "citypose-fit-confidence: " << s.status().ToString() << "\n";
      return 1;
    }
    std::printf("%s: %zu scenes with a translation answer\n", path.c_str(), s->size());
    samples.insert(samples.end(), s->begin(), s->end());
  }
  if (samples.size() < 20) {
    std::cerr << "citypose-fit-confidence: " << samples.size()
              << " scenes are too few (at least 20)\n";
    return 1;
  }
  int right = 0;
  for (const Sample& s : samples) right += s.most_likely_m < within_m;
  std::printf("%zu scenes, most likely position within %.1f m in %d\n", samples.size(), within_m,
              right);

  TranslationConfidenceCalibration calibration;
  const auto& names = TranslationConfidenceTermNames();
  if (!weights_text.empty()) {
    std::stringstream in(weights_text);
    std::string item;
    int k = 0;
    while (std::getline(in, item, ',')) {
      if (k == kTranslationConfidenceTerms) break;
      calibration.weights[k++] = std::strtod(item.c_str(), nullptr);
    }
    std::string error;
    if (k != kTranslationConfidenceTerms || !calibration.IsValid(&error)) {
      std::cerr << "citypose-fit-confidence: --weights needs " << kTranslationConfidenceTerms
                << " finite numbers (" << names[0] << ", " << names[1] << ", ...)\n";
      return 2;
    }
  } else {
    Eigen::MatrixXd x(static_cast<Eigen::Index>(samples.size()), kTranslationConfidenceTerms);
    std::vector<int> y;
    for (size_t i = 0; i < samples.size(); ++i) {
      const auto terms = TranslationConfidenceTerms(samples[i].features);
      for (int k = 0; k < kTranslationConfidenceTerms; ++k) x(i, k) = terms[k];
      y.push_back(samples[i].most_likely_m < within_m ? 1 : 0);
    }
    StatusOr<eval::LogisticFit> fit = eval::FitLogisticRegression(x, y, fit_options);
    if (!fit.ok()) {
      std::cerr << "citypose-fit-confidence: " << fit.status().ToString() << "\n";
      return 1;
    }
    std::printf("\nfit: log loss %.4f nats per scene (a constant: %.4f), %d Newton steps\n",
                fit->mean_log_loss, ConstantLogLoss(right, samples.size()), fit->iterations);
    for (int k = 0; k < kTranslationConfidenceTerms; ++k) {
      calibration.weights[k] = fit->weights[k];
      std::printf("  %-16s %+.3f\n", names[k], fit->weights[k]);
    }
  }
  std::printf("\nweights = {");
  for (int k = 0; k < kTranslationConfidenceTerms; ++k) {
    std::printf("%s%.3f", k == 0 ? "" : ", ", calibration.weights[k]);
  }
  std::printf("}\n--weights=");
  for (int k = 0; k < kTranslationConfidenceTerms; ++k) {
    std::printf("%s%.3f", k == 0 ? "" : ",", calibration.weights[k]);
  }
  std::printf("\n");
  PrintGateTable(samples, calibration, within_m, worse_margin_m);

  // The error ellipse (position_uncertainty.h): temperature and floor by maximum likelihood of
  // the right answers' errors, on a grid (two parameters, a smooth objective).
  std::vector<const Sample*> right_answers;
  for (const Sample& s : samples) {
    if (s.has_ellipse_inputs && s.most_likely_m < kEllipseWithinM) right_answers.push_back(&s);
  }
  if (right_answers.size() < 10) {
    std::printf(
        "\nerror ellipse: %zu right answers with curvature columns, too few to fit or "
        "measure (runs before the ellipse existed have none)\n",
        right_answers.size());
    return 0;
  }
  if (uncertainty_text.empty()) {
    double best = -std::numeric_limits<double>::infinity();
    for (int i = 0; i <= 80; ++i) {
      for (int j = 0; j <= 40; ++j) {
        PositionUncertaintyCalibration c;
        c.temperature = std::pow(10.0, -1.0 + 0.0625 * i);  // 0.1 .. 1e4
        c.floor_m = 0.025 * j;                              // 0 .. 1 m
        const double ll = EllipseLogLikelihood(right_answers, c);
        if (ll > best) {
          best = ll;
          uncertainty = c;
        }
      }
    }
    std::printf("\nerror ellipse fit on the %zu right answers: temperature %.4g, floor %.3f m\n",
                right_answers.size(), uncertainty.temperature, uncertainty.floor_m);
    if (uncertainty.temperature <= 0.1 || uncertainty.temperature >= 1e4 ||
        uncertainty.floor_m <= 0.0 || uncertainty.floor_m >= 1.0) {
      std::printf(
          "note: the fit is on the edge of the searched grid (temperature 0.1 .. 1e4, "
          "floor 0 .. 1 m); the optimum may lie beyond it\n");
    }
  }
  std::printf("--uncertainty=%.4g,%.3f\n", uncertainty.temperature, uncertainty.floor_m);
  TranslationConfidenceCalibration gated = calibration;
  gated.min_confidence = min_confidence;
  PrintEllipseTable(samples, gated, uncertainty);
  return 0;
}

}  // namespace
}  // namespace citypose

int main(int argc, char** argv) { return citypose::Run(argc, argv); }
