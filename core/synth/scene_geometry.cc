#include "core/synth/scene_geometry.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "core/geo/planar.h"

namespace citypose {
namespace {

double SignedArea(const std::vector<Eigen::Vector2d>& ring) {
  double area = 0.0;
  for (size_t i = 0; i < ring.size(); ++i) {
    const Eigen::Vector2d& p = ring[i];
    const Eigen::Vector2d& q = ring[(i + 1) % ring.size()];
    area += p.x() * q.y() - q.x() * p.y();
  }
  return 0.5 * area;
}

// Drops repeated consecutive vertices and a repeated closing vertex.
std::vector<Eigen::Vector2d> CleanRing(const std::vector<Eigen::Vector2d>& ring) {
  std::vector<Eigen::Vector2d> out;
  for (const Eigen::Vector2d& p : ring) {
    if (!p.allFinite()) continue;
    if (out.empty() || (p - out.back()).norm() > 1e-3) out.push_back(p);
  }
  while (out.size() > 1 && (out.front() - out.back()).norm() <= 1e-3) out.pop_back();
  return out;
}

}  // namespace

bool PointInRings(const std::vector<std::vector<Eigen::Vector2d>>& rings,
                  const Eigen::Vector2d& p) {
  bool inside = false;
  for (const auto& ring : rings) {
    const size_t n = ring.size();
    for (size_t i = 0, j = n - 1; i < n; j = i++) {
      const Eigen::Vector2d& a = ring[i];
      const Eigen::Vector2d& b = ring[j];
      if ((a.y() > p.y()) != (b.y() > p.y()) &&
          p.x() < (b.x() - a.x()) * (p.y() - a.y()) / (b.y() - a.y()) + a.x()) {
        inside = !inside;
      }
    }
  }
  return inside;
}

StatusOr<SceneGeometry> SceneGeometry::Build(SceneModel model, double grid_cell_m) {
  if (!(grid_cell_m > 0.5)) return InvalidArgumentError("grid cell must be > 0.5 m");
  SceneGeometry g;
  g.cell_m_ = grid_cell_m;
  std::vector<ExtrudedBuilding> kept;
  kept.reserve(model.buildings.size());
  for (ExtrudedBuilding& b : model.buildings) {
    if (!(b.height_m > b.min_height_m) || !std::isfinite(b.height_m) ||
        !std::isfinite(b.min_height_m) || b.rings.empty()) {
      continue;
    }
    std::vector<std::vector<Eigen::Vector2d>> rings;
    for (size_t r = 0; r < b.rings.size(); ++r) {
      std::vector<Eigen::Vector2d> ring = CleanRing(b.rings[r]);
      const double area = ring.size() >= 3 ? SignedArea(ring) : 0.0;
      if (std::abs(area) < 1e-2) {
        if (r == 0) break;  // no outer ring: drop the building
        continue;
      }
      // Outer counter-clockwise, holes clockwise: then the material is always on the left of
      // a -> b and the outward normal is the right-hand perpendicular for every ring.
      const bool want_ccw = r == 0;
      if ((area > 0) != want_ccw) std::reverse(ring.begin(), ring.end());
      rings.push_back(std::move(ring));
    }
    if (rings.empty()) continue;
    b.rings = std::move(rings);
    kept.push_back(std::move(b));
  }
  model.buildings = std::move(kept);
  if (model.buildings.empty()) return InvalidArgumentError("no renderable building");

  g.min_ = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  g.max_ = -g.min_;
  for (uint32_t bi = 0; bi < model.buildings.size(); ++bi) {
    const ExtrudedBuilding& b = model.buildings[bi];
    for (const auto& ring : b.rings) {
      double perimeter = 0.0;
      for (size_t i = 0; i < ring.size(); ++i) {
        SceneWall w;
        w.a = ring[i];
        w.b = ring[(i + 1) % ring.size()];
        const Eigen::Vector2d d = w.b - w.a;
        w.length_m = d.norm();
        if (w.length_m < 1e-3) continue;
        w.direction = d / w.length_m;
        w.normal = Eigen::Vector2d(w.direction.y(), -w.direction.x());
        w.z0 = b.min_height_m;
        w.z1 = b.height_m;
        w.perimeter_offset_m = perimeter;
        w.building = bi;
        perimeter += w.length_m;
        g.min_ = g.min_.cwiseMin(w.a);
        g.max_ = g.max_.cwiseMax(w.a);
        g.walls_.push_back(w);
      }
    }
  }
  g.model_ = std::move(model);
  g.Index();
  return g;
}

int SceneGeometry::CellX(double x) const {
  return std::clamp(static_cast<int>(std::floor((x - min_.x()) / cell_m_)), 0, cells_x_ - 1);
}
int SceneGeometry::CellY(double y) const {
  return std::clamp(static_cast<int>(std::floor((y - min_.y()) / cell_m_)), 0, cells_y_ - 1);
}

void SceneGeometry::Index() {
  cells_x_ = std::max(1, static_cast<int>(std::ceil((max_.x() - min_.x()) / cell_m_)) + 1);
  cells_y_ = std::max(1, static_cast<int>(std::ceil((max_.y() - min_.y()) / cell_m_)) + 1);
  cells_.assign(static_cast<size_t>(cells_x_) * cells_y_, {});
  for (uint32_t i = 0; i < walls_.size(); ++i) {
    const SceneWall& w = walls_[i];
    const int x0 = CellX(std::min(w.a.x(), w.b.x()));
    const int x1 = CellX(std::max(w.a.x(), w.b.x()));
    const int y0 = CellY(std::min(w.a.y(), w.b.y()));
    const int y1 = CellY(std::max(w.a.y(), w.b.y()));
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) cells_[static_cast<size_t>(y) * cells_x_ + x].push_back(i);
    }
  }
}

std::vector<uint32_t> SceneGeometry::WallsNear(const Eigen::Vector2d& p, double radius_m) const {
  std::vector<uint32_t> out;
  if (p.x() + radius_m < min_.x() || p.x() - radius_m > max_.x() || p.y() + radius_m < min_.y() ||
      p.y() - radius_m > max_.y()) {
    return out;
  }
  const int x0 = CellX(p.x() - radius_m);
  const int x1 = CellX(p.x() + radius_m);
  const int y0 = CellY(p.y() - radius_m);
  const int y1 = CellY(p.y() + radius_m);
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const auto& cell = cells_[static_cast<size_t>(y) * cells_x_ + x];
      out.insert(out.end(), cell.begin(), cell.end());
    }
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

double SceneGeometry::DistanceToNearestWall(const Eigen::Vector2d& p, double max_m) const {
  double best = max_m;
  for (uint32_t i : WallsNear(p, max_m)) {
    best = std::min(best, PointSegmentDistance(p, walls_[i].a, walls_[i].b));
  }
  return best;
}

bool SceneGeometry::InsideBuilding(const Eigen::Vector2d& p, double z) const {
  // A ray to +x from p crosses the footprint boundary an odd number of times when inside;
  // only buildings with a wall in p's row of cells can contain it.
  const int y = CellY(p.y());
  if (p.y() < min_.y() || p.y() > max_.y() || p.x() < min_.x() || p.x() > max_.x()) return false;
  std::vector<uint32_t> buildings;
  for (int x = CellX(p.x()); x < cells_x_; ++x) {
    for (uint32_t wi : cells_[static_cast<size_t>(y) * cells_x_ + x]) {
      buildings.push_back(walls_[wi].building);
    }
  }
  std::sort(buildings.begin(), buildings.end());
  buildings.erase(std::unique(buildings.begin(), buildings.end()), buildings.end());
  for (uint32_t bi : buildings) {
    const ExtrudedBuilding& b = model_.buildings[bi];
    if (z < b.min_height_m || z > b.height_m) continue;
    if (PointInRings(b.rings, p)) return true;
  }
  return false;
}

}  // namespace citypose
