#include "core/estimate/facade_ray_cast.h"

#include <optional>

namespace citypose {

FacadeRayCast MakeFacadeRayCast(const LocalMap& map, const Eigen::Vector3d& cam_in_world,
                                const FacadeRayCastOptions& options) {
  return
      [&map, cam_in_world, options](const Eigen::Vector3d& ray) -> std::optional<Eigen::Vector2d> {
        const double horizontal = ray.head<2>().norm();
        if (!(horizontal > 1e-9) || !ray.allFinite()) return std::nullopt;
        const Eigen::Vector2d direction = ray.head<2>() / horizontal;  // unit: t is metres
        const double slope = ray.z() / horizontal;                     // rise per metre
        const Eigen::Vector2d origin = cam_in_world.head<2>();
        std::optional<Eigen::Vector2d> first_front;
        std::optional<Eigen::Vector2d> consistent;
        map.index.ForEachHit(origin, direction, options.max_distance_m, [&](const RayHit& hit) {
          if (!hit.front_facing || hit.facade >= map.facades.size()) return true;
          const Facade& f = map.facades[hit.facade];
          if (!first_front.has_value()) first_front = f.normal;
          const double z = cam_in_world.z() + slope * hit.distance_m;
          const double top =
              f.height_m * (1.0 + options.height_slack_relative) + options.height_slack_m;
          if (z <= top && z >= f.min_height_m - options.height_slack_m) {
            consistent = f.normal;
            return false;
          }
          return true;  // the ray passes over (or under) this wall
        });
        return consistent.has_value() ? consistent : first_front;
      };
}

}  // namespace citypose
