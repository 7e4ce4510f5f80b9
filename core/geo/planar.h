#pragma once

// Small plane-geometry helpers on ENU (east, north) metres, shared by the map, the estimator
// and the scene generator.

#include <Eigen/Core>

namespace citypose {

// Euclidean distance from p to the segment ab (to a when a == b).
double PointSegmentDistance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                            const Eigen::Vector2d& b);

}  // namespace citypose
