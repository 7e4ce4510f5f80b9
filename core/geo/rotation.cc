#include "core/geo/rotation.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace citypose {
namespace {

// Columns: camera x, y, z at zero heading/pitch/roll expressed in ENU: east, down, north.
Eigen::Matrix3d CamAxesAtZero() {
  Eigen::Matrix3d b;
  b << 1, 0, 0,  //
      0, 0, 1,   //
      0, -1, 0;
  return b;
}

}  // namespace

double DegToRad(double deg) { return deg * std::numbers::pi / 180.0; }
double RadToDeg(double rad) { return rad * 180.0 / std::numbers::pi; }

Eigen::Matrix3d RotationZ(double t) {
  Eigen::Matrix3d r;
  r << std::cos(t), -std::sin(t), 0, std::sin(t), std::cos(t), 0, 0, 0, 1;
  return r;
}

Eigen::Matrix3d RotationX(double t) {
  Eigen::Matrix3d r;
  r << 1, 0, 0, 0, std::cos(t), -std::sin(t), 0, std::sin(t), std::cos(t);
  return r;
}

Eigen::Matrix3d WorldFromCamFromHeadingPitchRoll(const HeadingPitchRoll& hpr) {
  return RotationZ(-DegToRad(hpr.heading_deg)) * CamAxesAtZero() *
         RotationX(DegToRad(hpr.pitch_deg)) * RotationZ(DegToRad(hpr.roll_deg));
}

HeadingPitchRoll HeadingPitchRollFromWorldFromCam(const Eigen::Matrix3d& world_from_cam) {
  // Optical axis in ENU: (cos p sin h, cos p cos h, sin p).
  const Eigen::Vector3d axis = world_from_cam.col(2);
  HeadingPitchRoll hpr;
  const double horizontal = std::hypot(axis.x(), axis.y());
  hpr.pitch_deg = RadToDeg(std::atan2(axis.z(), horizontal));
  double heading_rad = 0.0;
  if (horizontal > 1e-12) heading_rad = std::atan2(axis.x(), axis.y());
  // Rz(roll) = Rx(p)^T B^T Rz(h) R.
  const Eigen::Matrix3d roll_matrix = RotationX(DegToRad(hpr.pitch_deg)).transpose() *
                                      CamAxesAtZero().transpose() * RotationZ(heading_rad) *
                                      world_from_cam;
  hpr.heading_deg = WrapDeg360(RadToDeg(heading_rad));
  hpr.roll_deg = WrapDeg180(RadToDeg(std::atan2(roll_matrix(1, 0), roll_matrix(0, 0))));
  return hpr;
}

bool PitchRollFromDownInCam(const Eigen::Vector3d& down_in_cam, double* pitch_deg,
                            double* roll_deg) {
  const double norm = down_in_cam.norm();
  if (!std::isfinite(norm) || norm < 1e-12) return false;
  const Eigen::Vector3d d = down_in_cam / norm;
  *pitch_deg = RadToDeg(std::asin(std::clamp(-d.z(), -1.0, 1.0)));
  *roll_deg = WrapDeg180(RadToDeg(std::atan2(d.x(), d.y())));
  return true;
}

QuaternionWxyz QuaternionFromRotation(const Eigen::Matrix3d& rotation) {
  Eigen::Quaterniond q(rotation);
  q.normalize();
  if (q.w() < 0) q.coeffs() *= -1.0;  // canonical sign: w >= 0
  return {q.w(), q.x(), q.y(), q.z()};
}

bool RotationFromQuaternion(const QuaternionWxyz& q, Eigen::Matrix3d* rotation) {
  const double norm = std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
  if (!std::isfinite(norm) || norm < 1e-12) return false;
  const Eigen::Quaterniond eq(q.w / norm, q.x / norm, q.y / norm, q.z / norm);  // (w, x, y, z)
  *rotation = eq.toRotationMatrix();
  return true;
}

double AngleBetweenDirectionsDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return RadToDeg(std::acos(std::clamp(a.dot(b), -1.0, 1.0)));
}

double RotationAngleBetweenDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  const Eigen::Matrix3d relative = a.transpose() * b;
  const double c = std::clamp((relative.trace() - 1.0) / 2.0, -1.0, 1.0);
  // acos loses precision near 0; use atan2 of the skew part's norm for small angles.
  const Eigen::Vector3d skew(relative(2, 1) - relative(1, 2), relative(0, 2) - relative(2, 0),
                             relative(1, 0) - relative(0, 1));
  return RadToDeg(std::atan2(skew.norm() / 2.0, c));
}

double WrapDeg360(double deg) {
  double w = std::fmod(deg, 360.0);
  if (w < 0) w += 360.0;
  if (w >= 360.0) w -= 360.0;
  return w;
}

double WrapDeg180(double deg) {
  double w = WrapDeg360(deg);
  if (w > 180.0) w -= 360.0;
  return w;
}

}  // namespace citypose
