#include "core/estimate/translation_from_two_corners.h"

#include <cmath>

namespace citypose {

Eigen::Vector2d ColumnBearing(double heading_rad, double u, double fx, double cx) {
  const double s = (u - cx) / fx;
  const Eigen::Vector2d forward(std::sin(heading_rad), std::cos(heading_rad));
  const Eigen::Vector2d right(std::cos(heading_rad), -std::sin(heading_rad));
  return forward + s * right;
}

std::optional<TwoCornerSolution> TranslationFromTwoCorners(const Eigen::Vector2d& bearing1,
                                                           const Eigen::Vector2d& corner1,
                                                           const Eigen::Vector2d& bearing2,
                                                           const Eigen::Vector2d& corner2,
                                                           double min_sin_angle,
                                                           double min_depth_m) {
  if (!bearing1.allFinite() || !bearing2.allFinite() || !corner1.allFinite() ||
      !corner2.allFinite()) {
    return std::nullopt;
  }
  const double n1 = bearing1.norm();
  const double n2 = bearing2.norm();
  if (!(n1 > 0.0 && n2 > 0.0)) return std::nullopt;
  // Eq. 9: rows [d_y, -d_x] t = d_y c_x - d_x c_y. Its determinant is cross(d1, d2), so the
  // singular case is exactly "parallel bearings".
  const double a11 = bearing1.y(), a12 = -bearing1.x();
  const double a21 = bearing2.y(), a22 = -bearing2.x();
  const double det = a11 * a22 - a12 * a21;
  if (!(std::abs(det) >= min_sin_angle * n1 * n2)) return std::nullopt;
  if ((corner1 - corner2).squaredNorm() < 1e-12) return std::nullopt;
  const double b1 = bearing1.y() * corner1.x() - bearing1.x() * corner1.y();
  const double b2 = bearing2.y() * corner2.x() - bearing2.x() * corner2.y();
  TwoCornerSolution s;
  s.position = Eigen::Vector2d((b1 * a22 - a12 * b2) / det, (a11 * b2 - a21 * b1) / det);
  s.depth1 = (corner1 - s.position).dot(bearing1) / (n1 * n1);
  s.depth2 = (corner2 - s.position).dot(bearing2) / (n2 * n2);
  if (!(s.depth1 > min_depth_m && s.depth2 > min_depth_m)) return std::nullopt;
  return s;
}

}  // namespace citypose
