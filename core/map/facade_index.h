#pragma once

// Exact 2D ray casts against a neighbourhood's façades (the paper's BSP tree, as a uniform grid).
//
// Why a grid: façades of a 150 m neighbourhood are a few thousand short segments spread evenly
// over the streets' edges, so a uniform grid with Amanatides-Woo traversal visits a handful of
// (mostly empty) cells per street crossing, is built in microseconds for every query, and has no
// worst-case depth. Exactness comes from two rules: a façade is stored in every cell its segment
// touches after the cell is grown by kCellPadding (so a hit on a cell border is in both cells,
// whatever the rounding), and a hit is only accepted while it lies within the ray interval of
// the cell being visited (so a later cell cannot hold a closer hit). facade_index_test checks
// FirstHit, ForEachHit, CastColumn(s) and BuildingContaining against brute force over every
// façade on thousands of random rays (along edges, through vertices, on cell borders).
//
// Conventions shared by every query (ENU metres, the ground plane z = 0):
// - A ray is origin + t * direction, t >= 0. The direction need not be unit: t is in units of
//   |direction| (RayHit::distance_m is always metres). CastColumn uses this on purpose (below).
// - A façade is hit when the ray crosses or touches its segment, endpoints included. Whether the
//   ray is on one side of a vertex is decided once per vertex (the sign of cross(d, v - o)), so
//   a ray through a vertex shared by two façades can never slip between them.
// - A ray collinear with a façade (running along the wall) does not hit that façade; it hits
//   the neighbouring façades at the shared vertices, so a ray grazing a building's side stops
//   at the corner it grazes.
// - Exact ties in t (a ray through a vertex) prefer the front-facing façade, then the lower id.
// - A ray from inside a building (or through one) hits the inside of its walls: those hits have
//   front_facing = false. A ray from a point on a wall hits it at t = 0. Use
//   BuildingContaining() to reject positions inside buildings.
// - Preconditions: origin and direction finite, direction non-zero. A violating ray (or a NaN
//   max_distance) hits nothing; max_distance may be +infinity.
//
// Thread-safety: immutable after Build(); every query is const and may run concurrently.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "core/base/status.h"

namespace citypose {

inline constexpr uint32_t kNoFacade = std::numeric_limits<uint32_t>::max();

// One wall of the 2.5D model: a footprint ring edge extruded from min_height_m to height_m.
struct Facade {
  Eigen::Vector2d a = Eigen::Vector2d::Zero();  // start, ENU metres
  Eigen::Vector2d b = Eigen::Vector2d::Zero();  // end; the building's material is left of a->b
  // Outward unit normal (dy, -dx) / length: away from the material, i.e. out of the building for
  // the (CCW) outer ring and into the courtyard for a (CW) hole. The camera sees a façade's
  // front when it looks against this normal.
  Eigen::Vector2d normal = Eigen::Vector2d::Zero();
  double length_m = 0.0;
  double height_m = 0.0;      // top of the wall above ground
  double min_height_m = 0.0;  // bottom of the wall above ground
  uint32_t building = 0;      // slot in LocalMap::buildings (not Building::index)
  uint32_t ring = 0;          // 0 outer ring, 1.. holes
};

struct RayHit {
  uint32_t facade = kNoFacade;  // index into the façade span the index was built from
  double t = 0.0;               // ray parameter: point = origin + t * direction
  double distance_m = 0.0;      // t * |direction|
  Eigen::Vector2d point = Eigen::Vector2d::Zero();
  bool front_facing = true;  // direction . normal < 0: the wall is seen from outside
};

// What one image column of an upright (rectified) camera sees of the extruded model.
//
// Why tangents in units of t: in an upright image at height c, a point at depth Z and height h
// projects to row cy - fy * (h - c) / Z. Cast the column's ray with direction = the ground
// direction of (x_n, 0, 1) in the camera's yaw frame (x_n = (u - cx) / fx, so the component along
// the optical axis is 1) and t is exactly Z: the column's model interval is rows
// [cy - fy * top_tan, cy - fy * foot_tan]. With a unit direction the tangents are tan(elevation).
struct ColumnCast {
  std::optional<RayHit> nearest;  // nearest façade (front- or back-facing); none: all sky/ground
  // (nearest wall's min_height - c) / t: the nearest wall's foot (ground for ordinary walls).
  double foot_tan = 0.0;
  // Max over every façade crossed up to the early stop of (height - c) / t: the highest roof
  // edge along the column's vertical plane. Back faces count, which makes roofs seen from
  // above right (the far roof edge is the top). -infinity when nothing is hit.
  double top_tan = -std::numeric_limits<double>::infinity();
  double top_t = 0.0;
  uint32_t top_facade = kNoFacade;
  int num_hits = 0;  // façade crossings examined (diagnostics)

  // Elevation angle of the top edge; meaningful for a unit direction only.
  double TopAngleRad() const { return std::atan(top_tan); }
};

struct FacadeIndexOptions {
  // Grid cell edge; 0 picks one from the façade density (~2 façades per occupied cell).
  double cell_size_m = 0.0;
  double min_cell_size_m = 1.0;
  double max_cell_size_m = 64.0;
  // The cell edge grows until the grid has at most this many cells (memory bound for huge maps).
  size_t max_cells = size_t{1} << 22;

  bool IsValid(std::string* why) const;
};

// The ray/segment test every query (and the brute-force reference) uses, so the index and the
// reference agree bit for bit. True when the line of the ray crosses or touches a-b, not
// collinear; *t may be negative (behind the origin), callers range-check it.
inline bool IntersectRaySegment(const Eigen::Vector2d& o, const Eigen::Vector2d& d,
                                const Eigen::Vector2d& a, const Eigen::Vector2d& b, double* t,
                                bool* front_facing) {
  const double sa = d.x() * (a.y() - o.y()) - d.y() * (a.x() - o.x());  // cross(d, a - o)
  const double sb = d.x() * (b.y() - o.y()) - d.y() * (b.x() - o.x());
  if ((sa > 0.0 && sb > 0.0) || (sa < 0.0 && sb < 0.0) || sa == sb) return false;
  // The crossing as a point of the segment (w in [0, 1] whatever the rounding, since sa and sb
  // have opposite signs), then its parameter along the ray. Unlike cross(a - o, e) / (sb - sa),
  // this cannot put a nearly collinear ray's hit far off the segment (where the grid would not
  // look for it): the hit is within max(|sa|, |sb|) / |d| of the segment, and where that is not
  // tiny the crossing is well conditioned; the worst mix is ~1e-6 m, under kCellPadding.
  const double w = sa / (sa - sb);
  const double px = a.x() + w * (b.x() - a.x()) - o.x();
  const double py = a.y() + w * (b.y() - a.y()) - o.y();
  *t = (px * d.x() + py * d.y()) / (d.x() * d.x() + d.y() * d.y());
  // d . n < 0 with n = (ey, -ex) / len  <=>  cross(d, b - a) < 0  <=>  sb < sa.
  *front_facing = sb < sa;
  return true;
}

class FacadeIndex {
 public:
  // Borders are grown by this much when façades are stored in cells; far above the rounding of
  // the traversal (~1e-12 m at city scale) and of nearly collinear crossings (~1e-6 m, see
  // IntersectRaySegment), far below any geometry that matters.
  static constexpr double kCellPadding = 1e-5;

  FacadeIndex() = default;  // empty: every ray misses

  // Façade ids in hits are positions in `facades`. The index copies what it needs.
  static StatusOr<FacadeIndex> Build(std::span<const Facade> facades,
                                     const FacadeIndexOptions& options = {});

  // The nearest façade along the ray within max_distance_m (metres), or none.
  std::optional<RayHit> FirstHit(const Eigen::Vector2d& origin, const Eigen::Vector2d& direction,
                                 double max_distance_m) const;

  // One column of the scorer (see ColumnCast): the nearest hit and the highest roof edge seen
  // from a camera camera_height_m above the ground at `origin`, up to max_distance_m metres.
  // Stops early once no façade further on can raise top_tan (it keeps per-cell height maxima).
  ColumnCast CastColumn(const Eigen::Vector2d& origin, const Eigen::Vector2d& direction,
                        double camera_height_m, double max_distance_m) const;

  // True when no façade lies on the segment from `from` to `to`, ignoring the last
  // tolerance_m metres (so the walls meeting at a target corner do not hide it). The
  // translation step's "is this corner visible from here" test.
  bool Visible(const Eigen::Vector2d& from, const Eigen::Vector2d& to,
               double tolerance_m = 0.01) const;

  // Every column of one upright camera at once, for scoring a pose hypothesis: column k's ray
  // has direction forward + slopes[k] * right (for an upright camera with heading psi, clockwise
  // from north: forward = (sin psi, cos psi), right = (cos psi, -sin psi), and
  // slopes[k] = (u_k - cx) / fx; t is then depth). `slopes` must be ascending and
  // finite, forward and right finite and not parallel. (*out)[k] equals
  // CastColumn(origin, forward + slopes[k] * right, ...) in nearest (façade, t) and in
  // foot_tan/top_tan, bit for bit; top_facade is one façade attaining top_tan and num_hits
  // counts the crossings tested. Why: instead of one grid traversal per column it projects each
  // façade once onto the column axis, visits façades near to far and tests only the columns
  // they span that are still open (exact IntersectRaySegment there); a column closes when its
  // nearest hit is found and no façade left can raise its top.
  void CastColumns(const Eigen::Vector2d& origin, const Eigen::Vector2d& forward,
                   const Eigen::Vector2d& right, std::span<const double> slopes,
                   double camera_height_m, double max_distance_m,
                   std::vector<ColumnCast>* out) const;

  // Every façade crossing within max_distance_m in increasing t (ties as FirstHit orders them);
  // `visit(const RayHit&)` returns false to stop (e.g. at the first façade taller than h).
  template <typename Visitor>
  void ForEachHit(const Eigen::Vector2d& origin, const Eigen::Vector2d& direction,
                  double max_distance_m, Visitor&& visit) const;

  // The building slot whose footprint (outer ring minus holes) contains `point`, by crossing
  // parity along +x; the lowest slot when parts overlap; none outside every building. Points
  // exactly on a wall may go either way.
  std::optional<uint32_t> BuildingContaining(const Eigen::Vector2d& point) const;

  // Calls visit(facade_id) for each façade whose segment comes within radius_m of `point`
  // (exact point-segment distance); an id may be visited more than once.
  template <typename Visitor>
  void ForEachFacadeNear(const Eigen::Vector2d& point, double radius_m, Visitor&& visit) const;

  // The reference FirstHit: every façade tested; for tests and benchmarks.
  std::optional<RayHit> FirstHitBruteForce(const Eigen::Vector2d& origin,
                                           const Eigen::Vector2d& direction,
                                           double max_distance_m) const;

  size_t num_facades() const { return segments_.size(); }
  double cell_size_m() const { return cell_; }
  int cells_x() const { return nx_; }
  int cells_y() const { return ny_; }
  size_t ByteSize() const;  // heap bytes

 private:
  struct Segment {
    Eigen::Vector2d a;
    Eigen::Vector2d b;
    double height_m;
    double min_height_m;
    uint32_t building;
  };

  // Ordering of hits: smaller t, then front-facing, then lower id.
  static bool Before(double t, bool front, uint32_t id, double t2, bool front2, uint32_t id2) {
    if (t != t2) return t < t2;
    if (front != front2) return front;
    return id < id2;
  }
  // Ray parameter limit for max_distance_m; false when the ray breaks the preconditions.
  static bool RayLimit(const Eigen::Vector2d& origin, const Eigen::Vector2d& direction,
                       double max_distance_m, double* t_max);
  RayHit MakeHit(const Eigen::Vector2d& origin, const Eigen::Vector2d& direction, uint32_t id,
                 double t, bool front) const;

  // Amanatides-Woo traversal of the cells the ray [0, t_max] crosses, in order:
  // visit(cell, t_enter, t_exit, last) -> continue?  Consecutive cells share t_exit == t_enter
  // exactly, which lets callers own each hit in exactly one cell ([t_enter, t_exit), closed
  // in the last cell).
  template <typename CellVisitor>
  void VisitCells(const Eigen::Vector2d& o, const Eigen::Vector2d& d, double t_max,
                  CellVisitor&& visit) const;

  std::vector<Segment> segments_;
  std::vector<uint32_t> cell_begin_;  // CSR: items of cell c are items_[cell_begin_[c] ...]
  std::vector<uint32_t> items_;
  std::vector<double> cell_max_height_;  // tallest façade stored in each cell (0 when empty)
  double max_height_ = 0.0;
  double x0_ = 0.0;
  double y0_ = 0.0;
  double cell_ = 1.0;
  double inv_cell_ = 1.0;
  int nx_ = 0;
  int ny_ = 0;
};

template <typename CellVisitor>
void FacadeIndex::VisitCells(const Eigen::Vector2d& o, const Eigen::Vector2d& d, double t_max,
                             CellVisitor&& visit) const {
  if (nx_ == 0) return;
  // Clip [0, t_max] to the grid's box (slab method).
  double t0 = 0.0;
  double t1 = t_max;
  const double lo[2] = {x0_, y0_};
  const double hi[2] = {x0_ + nx_ * cell_, y0_ + ny_ * cell_};
  for (int k = 0; k < 2; ++k) {
    if (d[k] == 0.0) {
      if (o[k] < lo[k] || o[k] > hi[k]) return;
      continue;
    }
    double ta = (lo[k] - o[k]) / d[k];
    double tb = (hi[k] - o[k]) / d[k];
    if (ta > tb) std::swap(ta, tb);
    if (ta > t0) t0 = ta;
    if (tb < t1) t1 = tb;
  }
  if (!(t0 <= t1)) return;
  const double px = o.x() + t0 * d.x();
  const double py = o.y() + t0 * d.y();
  int ix = static_cast<int>(std::floor((px - x0_) * inv_cell_));
  int iy = static_cast<int>(std::floor((py - y0_) * inv_cell_));
  ix = ix < 0 ? 0 : (ix >= nx_ ? nx_ - 1 : ix);
  iy = iy < 0 ? 0 : (iy >= ny_ ? ny_ - 1 : iy);
  constexpr double kInf = std::numeric_limits<double>::infinity();
  int step_x = 0, step_y = 0;
  double next_x = kInf, next_y = kInf, delta_x = kInf, delta_y = kInf;
  if (d.x() > 0.0) {
    step_x = 1;
    next_x = (x0_ + (ix + 1) * cell_ - o.x()) / d.x();
    delta_x = cell_ / d.x();
  } else if (d.x() < 0.0) {
    step_x = -1;
    next_x = (x0_ + ix * cell_ - o.x()) / d.x();
    delta_x = -cell_ / d.x();
  }
  if (d.y() > 0.0) {
    step_y = 1;
    next_y = (y0_ + (iy + 1) * cell_ - o.y()) / d.y();
    delta_y = cell_ / d.y();
  } else if (d.y() < 0.0) {
    step_y = -1;
    next_y = (y0_ + iy * cell_ - o.y()) / d.y();
    delta_y = -cell_ / d.y();
  }
  // The grid's margin keeps every façade strictly inside it, so no hit lies in [0, t0): the
  // first cell may start at 0 (which also keeps hits at t = 0 owned).
  double t_enter = 0.0;
  while (true) {
    double t_exit = next_x < next_y ? next_x : next_y;
    const bool last = t_exit >= t1;
    if (last) t_exit = t1;
    if (!visit(static_cast<uint32_t>(iy * nx_ + ix), t_enter, t_exit, last)) return;
    if (last) return;
    if (next_x < next_y) {
      ix += step_x;
      if (ix < 0 || ix >= nx_) return;
      t_enter = next_x;
      next_x += delta_x;
    } else {
      iy += step_y;
      if (iy < 0 || iy >= ny_) return;
      t_enter = next_y;
      next_y += delta_y;
    }
  }
}

template <typename Visitor>
void FacadeIndex::ForEachFacadeNear(const Eigen::Vector2d& point, double radius_m,
                                    Visitor&& visit) const {
  if (nx_ == 0 || !point.allFinite() || !(radius_m >= 0.0)) return;
  const auto clamp_cell = [](double g, int n) {
    if (!(g >= 0.0)) return 0;
    return g >= n ? n - 1 : static_cast<int>(g);
  };
  const int ix0 = clamp_cell((point.x() - radius_m - x0_) * inv_cell_, nx_);
  const int ix1 = clamp_cell((point.x() + radius_m - x0_) * inv_cell_, nx_);
  const int iy0 = clamp_cell((point.y() - radius_m - y0_) * inv_cell_, ny_);
  const int iy1 = clamp_cell((point.y() + radius_m - y0_) * inv_cell_, ny_);
  const double r2 = radius_m * radius_m;
  for (int iy = iy0; iy <= iy1; ++iy) {
    for (int ix = ix0; ix <= ix1; ++ix) {
      const uint32_t cell = static_cast<uint32_t>(iy * nx_ + ix);
      for (uint32_t k = cell_begin_[cell]; k < cell_begin_[cell + 1]; ++k) {
        const Segment& s = segments_[items_[k]];
        const Eigen::Vector2d e = s.b - s.a;
        const double len2 = e.squaredNorm();
        const double u = len2 > 0.0 ? std::clamp((point - s.a).dot(e) / len2, 0.0, 1.0) : 0.0;
        if ((s.a + u * e - point).squaredNorm() <= r2) visit(items_[k]);
      }
    }
  }
}

template <typename Visitor>
void FacadeIndex::ForEachHit(const Eigen::Vector2d& origin, const Eigen::Vector2d& direction,
                             double max_distance_m, Visitor&& visit) const {
  double t_max = 0.0;
  if (!RayLimit(origin, direction, max_distance_m, &t_max)) return;
  struct Pending {
    double t;
    bool front;
    uint32_t id;
  };
  std::vector<Pending> pending;
  VisitCells(origin, direction, t_max,
             [&](uint32_t cell, double t_enter, double t_exit, bool last) {
               pending.clear();
               for (uint32_t k = cell_begin_[cell]; k < cell_begin_[cell + 1]; ++k) {
                 const uint32_t id = items_[k];
                 const Segment& s = segments_[id];
                 double t = 0.0;
                 bool front = false;
                 if (!IntersectRaySegment(origin, direction, s.a, s.b, &t, &front)) continue;
                 if (t < t_enter || t > t_exit || (t == t_exit && !last)) continue;
                 pending.push_back({t, front, id});
               }
               std::sort(pending.begin(), pending.end(), [](const Pending& p, const Pending& q) {
                 return Before(p.t, p.front, p.id, q.t, q.front, q.id);
               });
               for (const Pending& p : pending) {
                 if (!visit(MakeHit(origin, direction, p.id, p.t, p.front))) return false;
               }
               return true;
             });
}

}  // namespace citypose
