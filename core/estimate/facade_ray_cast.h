#pragma once

// The map side of the yaw stage: which façade a viewing ray from the camera meets, from a
// LocalMap's FacadeIndex (exact 2D ray casts, the paper's BSP tree), with the wall heights used
// so a segment seen above a low building is assigned to the tall one behind it.

#include <Eigen/Core>

#include "core/estimate/yaw_from_facades.h"
#include "core/map/local_map.h"

namespace citypose {

struct FacadeRayCastOptions {
  double max_distance_m = 150.0;
  // OSM heights are often estimates (levels x 3 m, or a default): a ray is taken to meet a wall
  // when its height there is below height * (1 + relative) + absolute.
  double height_slack_relative = 0.2;
  double height_slack_m = 2.0;
};

// `map` must outlive the returned function. The camera is at (cam_in_world.x, cam_in_world.y),
// cam_in_world.z above the ground, in map's frame. The first front-facing wall whose vertical
// extent (with slack) contains the ray at that distance; if the ray passes over every wall,
// the first front-facing wall (the map's height is the likelier error); nullopt when the ray
// meets no front face within max_distance_m.
FacadeRayCast MakeFacadeRayCast(const LocalMap& map, const Eigen::Vector3d& cam_in_world,
                                const FacadeRayCastOptions& options = {});

}  // namespace citypose
