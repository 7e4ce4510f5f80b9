#pragma once

// Minimal problem: the rotation that best maps directions measured in the camera frame onto
// known world directions (Wahba's problem, G. Wahba, SIAM Review 7(3), 1965; solved in closed
// form by the SVD, F. L. Markley, J. Astronautical Sci. 36(3), 1988):
//
//   world_from_cam = argmin_R  sum_k w_k || D_k - R v_k ||^2,   R in SO(3)
//   B = sum_k w_k D_k v_k^T = U S V^T   =>   R = U diag(1, 1, det(U) det(V)) V^T
//
// Used by the orientation stage (Arth et al., CVPR 2015, §3.1) to combine its vanishing
// directions: the vertical (eqs. 1-3, world D = up) and each group of parallel façade lines
// (eqs. 4-8, world D = n_f x z), each estimated on its own from its lines, into one orthonormal
// frame. Each direction then counts by its weight, not by how many lines it has, and a
// direction that is not orthogonal to the others (lens distortion, a building not square to its
// neighbours) shares its disagreement with them instead of absorbing it all in the yaw.
//
// Preconditions: at least two directions that are not parallel (in both frames), unit vectors,
// signs consistent (v_k and D_k point the same way); weights > 0 and finite.

#include <Eigen/Core>
#include <optional>
#include <vector>

namespace citypose {

struct DirectionPair {
  Eigen::Vector3d in_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d in_cam = Eigen::Vector3d::Zero();
  double weight = 1.0;
};

// world_from_cam, or nullopt when the pairs do not determine a rotation (fewer than two
// non-parallel directions, a non-finite input, a weight <= 0).
std::optional<Eigen::Matrix3d> RotationFromDirections(const std::vector<DirectionPair>& pairs);

}  // namespace citypose
