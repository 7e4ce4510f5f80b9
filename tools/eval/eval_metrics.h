#pragma once

// The accuracy figures of the paper (Arth et al., CVPR 2015, Table/§4) computed the way DESIGN.md
// §4 defines the errors, plus per-stage timing summaries. Pure arithmetic on already computed
// poses and errors, so it is tested on hand-made cases without images or maps.

#include <Eigen/Core>
#include <array>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/geo/local_frame.h"

namespace citypose::eval {

// Angle of R_est^T R_true (axis-angle magnitude), degrees. Both rotations are world_from_cam in
// the ENU frames at their own positions; for poses metres apart the two frames differ by about
// 1e-7 degree a metre, far below anything reported, so no frame transport is applied.
double RotationErrorDeg(const Eigen::Matrix3d& world_from_cam_est,
                        const Eigen::Matrix3d& world_from_cam_true);

// The rotation error split the way it matters for the translation: the angle between the two
// rotations' camera-frame up directions (pitch and roll together), and the signed difference of
// their optical axes' headings in the ground plane (degrees, in (-180, 180]; clockwise from
// north, estimate minus truth).
double VerticalErrorDeg(const Eigen::Matrix3d& world_from_cam_est,
                        const Eigen::Matrix3d& world_from_cam_true);
double HeadingErrorDeg(const Eigen::Matrix3d& world_from_cam_est,
                       const Eigen::Matrix3d& world_from_cam_true);

// Horizontal (geodesic, WGS84) distance in metres; heights are ignored as in the paper, whose
// camera height is fixed at 1.6 m.
double PositionErrorM(const LatLon& est, const LatLon& truth);
// The same error as a vector, estimate minus truth, (east, north) metres in the ENU frame at the
// truth: what an error ellipse is checked against.
Eigen::Vector2d PositionErrorEnu(const LatLon& est, const LatLon& truth);

// How well error ellipses cover the errors they describe: the share of squared Mahalanobis
// distances (MahalanobisSquared) inside the 1 / 2 / 3-sigma ellipse, which for right ellipses
// is 39.3 / 86.5 / 98.9 % (chi-square, 2 degrees of freedom: 1 - exp(-k^2 / 2)).
struct EllipseCoverage {
  size_t count = 0;
  std::array<double, 3> share{};
  double median_mahalanobis_sq = 0.0;  // 1.386 for right ellipses
};
EllipseCoverage ComputeEllipseCoverage(const std::vector<double>& mahalanobis_sq);
// The shares a right ellipse gives: 1 - exp(-k^2 / 2), k = 1, 2, 3.
std::array<double, 3> GaussianEllipseShares();

// The paper's thresholds: orientation < 1/2/3 degrees, position < 1/2/4 metres.
struct TableThresholds {
  std::array<double, 3> rotation_deg = {1.0, 2.0, 3.0};
  std::array<double, 3> position_m = {1.0, 2.0, 4.0};

  // Positive, finite and increasing.
  bool IsValid(std::string* error) const;
};

// Errors of one pose source (sensor or estimate) over many scenes.
struct ErrorList {
  std::vector<double> rotation_deg;
  std::vector<double> position_m;  // same length, same scene order
};

// One row of the table.
struct AccuracyRow {
  size_t count = 0;
  std::array<double, 3> rotation_share{};  // fraction (0..1) with error strictly below threshold
  std::array<double, 3> position_share{};
  double rotation_median_deg = 0.0;
  double position_median_m = 0.0;
  double rotation_mean_deg = 0.0;
  double position_mean_m = 0.0;
};

// Shares, medians and means; an empty list gives count 0 and zeros.
AccuracyRow ComputeAccuracyRow(const ErrorList& errors, const TableThresholds& thresholds);

// How often the estimate is worse than the sensor it started from (the paper's concern: a
// localiser must not make a good sensor pose worse). An error counts as worse when it exceeds
// the sensor's by more than `tolerance` (so an estimate that returns the sensor pose unchanged is
// not worse through rounding).
struct WorseThanSensor {
  size_t count = 0;
  double rotation_share = 0.0;  // rotation error worse
  double position_share = 0.0;  // position error worse
  double either_share = 0.0;    // one of them worse
};
WorseThanSensor ComputeWorseThanSensor(const ErrorList& sensor, const ErrorList& estimate,
                                       double rotation_tolerance_deg = 1e-6,
                                       double position_tolerance_m = 1e-6);

// Median (mean of the two middle values for an even count); 0 for an empty list.
double Median(std::vector<double> values);
// Percentile p in [0, 100] with linear interpolation between closest ranks (p = 50 is the
// median); 0 for an empty list.
double Percentile(std::vector<double> values, double p);

// Per-stage wall times collected over many LocalizeResult::timings_ms.
class TimingCollector {
 public:
  // Appends one result's timings. Stages keep the order in which they were first seen (the
  // pipeline's order), so the printed table reads top to bottom like the pipeline.
  void Add(const std::vector<std::pair<std::string, double>>& timings_ms);

  struct StageSummary {
    std::string stage;
    size_t count = 0;
    double median_ms = 0.0;
    double p95_ms = 0.0;
    double mean_ms = 0.0;
  };
  std::vector<StageSummary> Summaries() const;
  const std::vector<std::string>& stages() const { return stages_; }

 private:
  std::vector<std::string> stages_;
  std::vector<std::vector<double>> values_;  // parallel to stages_
};

// The paper's own figures on its 32 images (DESIGN.md §1); it gives no medians.
AccuracyRow PaperRow();

// The table, side by side: one column per row given (e.g. sensor, estimate, paper). Rows whose
// `has_medians` is false print "-" for medians and means.
struct NamedRow {
  std::string name;
  AccuracyRow row;
  bool has_medians = true;
};
std::string FormatAccuracyTable(const std::vector<NamedRow>& rows,
                                const TableThresholds& thresholds);
std::string FormatTimingTable(const std::vector<TimingCollector::StageSummary>& stages);

}  // namespace citypose::eval
