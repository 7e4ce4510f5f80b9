#include "core/estimate/position_uncertainty.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace citypose {

bool PositionUncertaintyCalibration::IsValid(std::string* error) const {
  if (!(temperature > 0.0 && std::isfinite(temperature))) {
    if (error != nullptr) *error = "uncertainty temperature must be > 0 and finite";
    return false;
  }
  if (!(floor_m >= 0.0 && std::isfinite(floor_m))) {
    if (error != nullptr) *error = "uncertainty floor_m must be >= 0 and finite";
    return false;
  }
  return true;
}

bool RidgeCorrectionOptions::IsValid(std::string* error) const {
  if (!(min_confidence >= 0.0 && min_confidence <= 1.0)) {
    if (error != nullptr) *error = "ridge min_confidence must be in [0, 1]";
    return false;
  }
  if (!(min_anisotropy >= 1.0 && std::isfinite(min_anisotropy))) {
    if (error != nullptr) *error = "ridge min_anisotropy must be >= 1 and finite";
    return false;
  }
  if (!(min_information_ratio >= 0.0 && std::isfinite(min_information_ratio))) {
    if (error != nullptr) *error = "ridge min_information_ratio must be >= 0 and finite";
    return false;
  }
  return true;
}

Eigen::Matrix2d CurvatureFromStencil(const LikelihoodStencil& samples, double h) {
  if (!(h > 0.0 && std::isfinite(h)) || !std::isfinite(samples[1][1])) {
    return Eigen::Matrix2d::Zero();
  }
  double f[3][3];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      f[i][j] = std::isfinite(samples[i][j])           ? samples[i][j]
                : std::isfinite(samples[2 - i][2 - j]) ? samples[2 - i][2 - j]
                                                       : std::numeric_limits<double>::quiet_NaN();
    }
  }
  const auto finite_or_zero = [](double v) { return std::isfinite(v) ? v : 0.0; };
  const double h2 = h * h;
  const double hxx = finite_or_zero((f[2][1] - 2.0 * f[1][1] + f[0][1]) / h2);
  const double hyy = finite_or_zero((f[1][2] - 2.0 * f[1][1] + f[1][0]) / h2);
  const double hxy = finite_or_zero((f[2][2] - f[2][0] - f[0][2] + f[0][0]) / (4.0 * h2));
  Eigen::Matrix2d c;
  c << -hxx, -hxy, -hxy, -hyy;
  return c;
}

Eigen::Matrix2d PositionCovariance(const Eigen::Matrix2d& curvature, double sensor_accuracy_m,
                                   const PositionUncertaintyCalibration& calibration) {
  const double sensor =
      std::isfinite(sensor_accuracy_m) && sensor_accuracy_m > 0.0 ? sensor_accuracy_m : 10.0;
  Eigen::Matrix2d info = Eigen::Matrix2d::Identity() / (sensor * sensor);
  if (curvature.allFinite()) {
    const Eigen::Matrix2d sym = 0.5 * (curvature + curvature.transpose());
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(sym);
    const Eigen::Vector2d lambda = eig.eigenvalues().cwiseMax(0.0) / calibration.temperature;
    info += eig.eigenvectors() * lambda.asDiagonal() * eig.eigenvectors().transpose();
  }
  const double floor2 = calibration.floor_m * calibration.floor_m;
  return info.inverse() + floor2 * Eigen::Matrix2d::Identity();
}

ErrorEllipse EllipseFromCovariance(const Eigen::Matrix2d& covariance) {
  ErrorEllipse e;
  if (!covariance.allFinite()) return e;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(0.5 * (covariance + covariance.transpose()));
  const Eigen::Vector2d lambda = eig.eigenvalues().cwiseMax(0.0);  // ascending
  e.semi_major_m = std::sqrt(lambda(1));
  e.semi_minor_m = std::sqrt(lambda(0));
  const Eigen::Vector2d axis = eig.eigenvectors().col(1);  // (east, north)
  // atan2 is in [-180, 180]; fmod of [0, 540] by 180 is in [0, 180).
  e.major_axis_heading_deg =
      std::fmod(std::atan2(axis.x(), axis.y()) * 180.0 / std::numbers::pi + 360.0, 180.0);
  return e;
}

RidgeCorrection CorrectAcrossRidge(const Eigen::Vector2d& sensor_position,
                                   const Eigen::Vector2d& most_likely,
                                   const Eigen::Matrix2d& curvature, double confidence,
                                   double sensor_accuracy_m,
                                   const PositionUncertaintyCalibration& calibration,
                                   const RidgeCorrectionOptions& options) {
  RidgeCorrection out;
  out.position = sensor_position;
  if (!options.enabled || !(confidence >= options.min_confidence) || !sensor_position.allFinite() ||
      !most_likely.allFinite() || !curvature.allFinite() ||
      !(sensor_accuracy_m > 0.0 && std::isfinite(sensor_accuracy_m)) ||
      !calibration.IsValid(nullptr)) {
    return out;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(0.5 * (curvature + curvature.transpose()));
  const double strong = eig.eigenvalues()(1);  // ascending
  const double weak = std::max(eig.eigenvalues()(0), 0.0);
  const double fix_information = 1.0 / (sensor_accuracy_m * sensor_accuracy_m);
  const double across_information = strong / calibration.temperature;
  if (!(strong > 0.0) || strong < options.min_anisotropy * weak ||
      across_information < options.min_information_ratio * fix_information) {
    return out;
  }
  out.applies = true;
  out.across = eig.eigenvectors().col(1).normalized();
  const Eigen::Vector2d along(-out.across.y(), out.across.x());
  out.position = sensor_position + out.across.dot(most_likely - sensor_position) * out.across;
  const double floor2 = calibration.floor_m * calibration.floor_m;
  out.covariance = (1.0 / across_information + floor2) * out.across * out.across.transpose() +
                   (sensor_accuracy_m * sensor_accuracy_m + floor2) * along * along.transpose();
  return out;
}

double MahalanobisSquared(const Eigen::Vector2d& error, const Eigen::Matrix2d& covariance) {
  const double det = covariance.determinant();
  if (!(det > 0.0) || !error.allFinite()) return std::numeric_limits<double>::infinity();
  return error.dot(covariance.inverse() * error);
}

}  // namespace citypose
