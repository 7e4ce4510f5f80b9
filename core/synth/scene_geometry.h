#pragma once

// Precomputed geometry of a SceneModel for rendering and camera placement: walls with outward
// normals, consistently oriented rings, and a uniform grid over walls so "is this point inside or
// near a building" and "which walls are within r" cost a few cells, not the whole city.

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "core/base/status.h"
#include "core/synth/scene_model.h"

namespace citypose {

struct SceneWall {
  Eigen::Vector2d a = Eigen::Vector2d::Zero();           // start, ENU metres
  Eigen::Vector2d b = Eigen::Vector2d::Zero();           // end
  Eigen::Vector2d direction = Eigen::Vector2d::UnitX();  // unit, a -> b
  Eigen::Vector2d normal = Eigen::Vector2d::UnitY();     // unit, outward (away from material)
  double length_m = 0.0;
  double z0 = 0.0;  // bottom
  double z1 = 0.0;  // top
  // Distance of `a` along the building's ring perimeter: façade texture coordinates continue
  // round corners instead of restarting at every wall.
  double perimeter_offset_m = 0.0;
  uint32_t building = 0;
};

class SceneGeometry {
 public:
  // Builds the walls of every building; skips degenerate rings (< 3 distinct points or zero
  // area) and non-positive extrusions. Fails only when nothing renderable is left.
  static StatusOr<SceneGeometry> Build(SceneModel model, double grid_cell_m = 25.0);

  const SceneModel& model() const { return model_; }
  const std::vector<SceneWall>& walls() const { return walls_; }
  // Rings of building i, outer counter-clockwise and holes clockwise (seen from above).
  const std::vector<std::vector<Eigen::Vector2d>>& rings(uint32_t building) const {
    return model_.buildings[building].rings;
  }
  Eigen::Vector2d min_corner() const { return min_; }
  Eigen::Vector2d max_corner() const { return max_; }

  // Indices of walls whose segment may lie within radius_m of p (a superset, no duplicates).
  std::vector<uint32_t> WallsNear(const Eigen::Vector2d& p, double radius_m) const;
  // Exact distance from p to the nearest wall segment, or max_m when none is closer.
  double DistanceToNearestWall(const Eigen::Vector2d& p, double max_m) const;
  // True when p lies inside the footprint (outer ring minus holes) of any building whose
  // extrusion spans height z (a raised part does not contain points below it).
  bool InsideBuilding(const Eigen::Vector2d& p, double z) const;

 private:
  void Index();
  int CellX(double x) const;
  int CellY(double y) const;

  SceneModel model_;
  std::vector<SceneWall> walls_;
  Eigen::Vector2d min_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d max_ = Eigen::Vector2d::Zero();
  double cell_m_ = 25.0;
  int cells_x_ = 0;
  int cells_y_ = 0;
  std::vector<std::vector<uint32_t>> cells_;  // wall indices per cell
};

// Point in polygon (even-odd over all rings), ENU metres.
bool PointInRings(const std::vector<std::vector<Eigen::Vector2d>>& rings, const Eigen::Vector2d& p);

}  // namespace citypose
