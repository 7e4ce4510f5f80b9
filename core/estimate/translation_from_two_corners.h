#pragma once

// Minimal problem: the camera's ground-plane position from two vertical building edges seen in
// two image columns, with the rotation known. Arth et al., CVPR 2015, §3.2, eq. 9.
//
// With the heading psi known, image column u of the upright image is a vertical plane through
// the camera whose ground direction is d(u) = forward + s * right, s = (u - cx) / fx,
// forward = (sin psi, cos psi), right = (cos psi, -sin psi) (DESIGN.md §2, ENU). A map corner c
// (a vertical edge) seen in column u lies on that plane: c = t + lambda * d with depth
// lambda > 0. Eliminating lambda (2D cross product with d) gives one linear equation in the
// camera position t:
//
//   d_y t_x - d_x t_y = d_y c_x - d_x c_y
//
// and two (column, corner) pairs give the 2x2 linear system of eq. 9, solved in closed form.
//
// Preconditions: the rotation is right (pitch/roll via the upright view, heading to well under
// the columns' angular separation); the camera height is irrelevant (vertical edges project to
// whole columns whatever the height); the two columns are distinct bearings. Rejected
// (nullopt): bearings closer than min_sin_angle (the system is singular: both corners on one
// plane through the camera, depth unobservable), coincident corners, non-finite input, and
// solutions with a corner behind the camera (depth <= min_depth_m), which includes the
// left-right order violation (the corner of the left column lying right of the other's plane).

#include <Eigen/Core>
#include <optional>

namespace citypose {

struct TwoCornerSolution {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  // camera centre, ENU metres
  double depth1 = 0.0;  // lambda_1: corner1 = position + depth1 * bearing1
  double depth2 = 0.0;
};

// Ground direction of upright column u (not normalised: the component along forward is 1, so
// depth is the distance along the optical axis).
Eigen::Vector2d ColumnBearing(double heading_rad, double u, double fx, double cx);

std::optional<TwoCornerSolution> TranslationFromTwoCorners(const Eigen::Vector2d& bearing1,
                                                           const Eigen::Vector2d& corner1,
                                                           const Eigen::Vector2d& bearing2,
                                                           const Eigen::Vector2d& corner2,
                                                           double min_sin_angle = 1e-3,
                                                           double min_depth_m = 0.5);

}  // namespace citypose
