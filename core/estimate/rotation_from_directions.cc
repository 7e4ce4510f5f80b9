#include "core/estimate/rotation_from_directions.h"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>

namespace citypose {

std::optional<Eigen::Matrix3d> RotationFromDirections(const std::vector<DirectionPair>& pairs) {
  Eigen::Matrix3d b = Eigen::Matrix3d::Zero();
  double total = 0.0;
  for (const DirectionPair& p : pairs) {
    if (!(p.weight > 0.0) || !std::isfinite(p.weight) || !p.in_world.allFinite() ||
        !p.in_cam.allFinite()) {
      return std::nullopt;
    }
    const double nw = p.in_world.norm();
    const double nc = p.in_cam.norm();
    if (!(nw > 1e-12) || !(nc > 1e-12)) return std::nullopt;
    b += p.weight * (p.in_world / nw) * (p.in_cam / nc).transpose();
    total += p.weight;
  }
  if (!(total > 0.0)) return std::nullopt;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(b, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d s = svd.singularValues();
  // Two independent directions give two non-zero singular values; parallel directions leave
  // the second one at rounding level and the rotation about them undetermined.
  if (!(s(1) > 1e-9 * s(0))) return std::nullopt;
  const Eigen::Matrix3d u = svd.matrixU();
  const Eigen::Matrix3d v = svd.matrixV();
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (u.determinant() * v.determinant()) < 0.0 ? -1.0 : 1.0;
  const Eigen::Matrix3d r = u * d * v.transpose();
  if (!r.allFinite()) return std::nullopt;
  return r;
}

}  // namespace citypose
