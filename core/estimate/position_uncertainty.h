#pragma once

// How far the translation stage's answer may be from the truth, as a 2D Gaussian in the ground
// plane (ENU metres): the Laplace approximation of eq. 10 round the winner, tempered, combined
// with the fix, plus a floor.
//
//   information  = max(0, -H) / temperature + I / sensor_accuracy^2
//   covariance   = information^-1 + floor^2 I
//
// H is the Hessian of the log-likelihood in (east, north) at the winner (central differences,
// TranslationOptions::uncertainty_step_m), with negative curvatures (a saddle, a ridge) clipped
// to "no information". It is taken at the winner's yaw and tilt, not over them: where the
// position trades against the yaw it overstates the information, which the one fitted
// temperature absorbs only on average. Why each term:
//  - temperature: eq. 10 sums log p over pixels as if they were independent; neighbouring
//    pixels share one classifier decision, so the raw curvature claims far more information
//    than the photo holds. One factor per p(façade) source, fitted on rendered scenes
//    (citypose-fit-confidence), makes the ellipses cover what they say.
//  - the fix: a direction the photo does not constrain (along a single long wall) is as
//    uncertain as the phone's own position, not infinitely so.
//  - floor: what the likelihood cannot resolve at all (map and render geometry, the upright
//    warp, the column spacing).
//
// The ellipse is local: it describes the error of a right answer. Whether the answer is the
// right place at all is the confidence's job (translation_confidence.h).

#include <Eigen/Core>
#include <string>

namespace citypose {

struct PositionUncertaintyCalibration {
  // Default: the label-image oracle's (tests and evaluations without a classifier); the patch
  // classifier's is in segmenter_probability.cc. Both fitted by `citypose-fit-confidence` (the
  // maximum-likelihood pair for the errors of the most likely positions within 2 m), on the
  // 350 renders the confidence is fitted on (models/README.md). Oracle: of 307 such answers,
  // 74.6 / 89.3 / 94.5 % inside their 1 / 2 / 3-sigma ellipses (a Gaussian: 39.3 / 86.5 /
  // 98.9 %: the errors are heavier-tailed than a Gaussian).
  double temperature = 1000.0;
  double floor_m = 0.25;

  bool IsValid(std::string* error) const;
};

// Central-difference samples of the log-likelihood round the winner, step h metres:
// f[dx + 1][dy + 1] = L(winner + h * (dx, dy)), dx, dy in {-1, 0, 1}.
using LikelihoodStencil = double[3][3];

// -H from the stencil (nats per m^2, symmetric). A missing sample (NaN or infinite: a position
// inside a building) is replaced by its mirror through the centre, which at a maximum (zero
// gradient) leaves the second differences of a quadratic unchanged; when a sample and its
// mirror are both missing, or the centre is, the directions they measure get no information
// (zero), never NaN.
Eigen::Matrix2d CurvatureFromStencil(const LikelihoodStencil& f, double h);

// The covariance above (m^2, ENU). `curvature` is -H; `sensor_accuracy_m` > 0.
Eigen::Matrix2d PositionCovariance(const Eigen::Matrix2d& curvature, double sensor_accuracy_m,
                                   const PositionUncertaintyCalibration& calibration);

// The 1-sigma error ellipse of a covariance.
struct ErrorEllipse {
  double semi_major_m = 0.0;
  double semi_minor_m = 0.0;
  // Direction of the major axis, clockwise from north, in [0, 180).
  double major_axis_heading_deg = 0.0;
};
ErrorEllipse EllipseFromCovariance(const Eigen::Matrix2d& covariance);

// Where the translation stage is unsure of the place, eq. 10 may still pin one direction: with
// one façade filling the view the distance to it is determined and the position along it is
// not (a ridge of the likelihood; the runner-up a few metres along the wall scores as well, so
// the confidence stays low). The photo then still corrects the sensor position across the
// ridge: the sensor position moves to the most likely one along -H's best-determined direction
// only and keeps its own coordinate along the other. Chosen on the 350 fitting renders (patch
// classifier, citypose-eval): of their answers that had kept the sensor position, 14 are
// corrected, none worse than the sensor, within 1 / 2 / 4 m 70.6 / 83.1 / 88.3 -> 70.9 / 84.0 /
// 89.1 %; the 400 validation renders and the evaluation sets are in README.md.
struct RidgeCorrectionOptions {
  bool enabled = true;
  // Below this confidence (translation_confidence.h) the most likely position is too often a
  // wrong place altogether, and moving across its ridge moves away from the truth: replayed on
  // the 350 fitting renders' eval.csv, at 0.1 one answer came out worse than the sensor by
  // more than 1 m (three with min_anisotropy 5), at 0.2 none.
  double min_confidence = 0.2;
  // -H's larger eigenvalue over its smaller: a ridge, not a peak (a peak that is unsure is a
  // wrong place as often as a right one, and correcting it fully is the gate's decision). 5
  // corrected 19 fitting renders for the same shares within 1 / 2 / 4 m as 10's 14.
  double min_anisotropy = 10.0;
  // And the larger, tempered (PositionUncertaintyCalibration::temperature), over the fix's
  // information 1 / accuracy^2: the photo must pin that direction far better than the fix
  // (10: to a third of the fix's sigma or better).
  double min_information_ratio = 10.0;

  bool IsValid(std::string* error) const;
};

struct RidgeCorrection {
  bool applies = false;
  // ENU; the sensor position when !applies.
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
  // Unit direction (east, north) the position was corrected along: across the ridge.
  Eigen::Vector2d across = Eigen::Vector2d::Zero();
  // Only when applies (m^2, ENU): across, the photo's tempered information alone (the
  // coordinate is the most likely position's); along, the fix's sigma (the coordinate is the
  // sensor's); each plus the floor.
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();
};

// The correction above from the sensor position, the most likely position, -H there
// (`curvature`, nats per m^2), the answer's confidence and the fix's accuracy. applies = false
// (the sensor position) when the options say no (off, confidence under min_confidence, -H not
// a ridge), or an input is not finite. What needs the map (the corrected position outside the
// buildings, every stencil sample outside them) is the caller's to check.
RidgeCorrection CorrectAcrossRidge(const Eigen::Vector2d& sensor_position,
                                   const Eigen::Vector2d& most_likely,
                                   const Eigen::Matrix2d& curvature, double confidence,
                                   double sensor_accuracy_m,
                                   const PositionUncertaintyCalibration& calibration,
                                   const RidgeCorrectionOptions& options);

// e^T covariance^-1 e: chi-square with 2 degrees of freedom when the ellipse is right
// (within the 1 / 2 / 3-sigma ellipse: 39.3 / 86.5 / 98.9 % of the errors).
double MahalanobisSquared(const Eigen::Vector2d& error, const Eigen::Matrix2d& covariance);

}  // namespace citypose
