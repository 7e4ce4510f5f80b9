#include "core/map/facade_index.h"

#include <algorithm>
#include <cmath>
#include <utility>

namespace citypose {
namespace {

// Keeps every façade strictly inside the grid, so rays need no special case at its border.
constexpr double kGridMargin = 1.0;
// Automatic cell edge = this times sqrt(box area / façades), i.e. about one façade per cell
// area; measured best on the Lower East Side neighbourhoods (bench/map_bench.cc).
constexpr double kAutoCellFactor = 1.0;
constexpr double kInfinity = std::numeric_limits<double>::infinity();

}  // namespace

bool FacadeIndexOptions::IsValid(std::string* why) const {
  auto fail = [&](const char* message) {
    if (why != nullptr) *why = message;
    return false;
  };
  if (!std::isfinite(cell_size_m) || cell_size_m < 0.0) {
    return fail("cell_size_m must be finite and >= 0 (0 = automatic)");
  }
  if (!std::isfinite(min_cell_size_m) || min_cell_size_m <= 0.0) {
    return fail("min_cell_size_m must be finite and > 0");
  }
  if (!std::isfinite(max_cell_size_m) || max_cell_size_m < min_cell_size_m) {
    return fail("max_cell_size_m must be finite and >= min_cell_size_m");
  }
  if (max_cells < 1) return fail("max_cells must be >= 1");
  return true;
}

StatusOr<FacadeIndex> FacadeIndex::Build(std::span<const Facade> facades,
                                         const FacadeIndexOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return InvalidArgumentError("FacadeIndexOptions: " + why);
  if (facades.size() >= kNoFacade) return InvalidArgumentError("too many façades for one index");
  FacadeIndex index;
  if (facades.empty()) return index;

  double min_x = std::numeric_limits<double>::infinity(), min_y = min_x;
  double max_x = -min_x, max_y = -min_x;
  index.segments_.reserve(facades.size());
  for (size_t i = 0; i < facades.size(); ++i) {
    const Facade& f = facades[i];
    if (!f.a.allFinite() || !f.b.allFinite() || !std::isfinite(f.height_m) ||
        !std::isfinite(f.min_height_m)) {
      return InvalidArgumentError("façade " + std::to_string(i) + " is not finite");
    }
    index.segments_.push_back({f.a, f.b, f.height_m, f.min_height_m, f.building});
    min_x = std::min({min_x, f.a.x(), f.b.x()});
    max_x = std::max({max_x, f.a.x(), f.b.x()});
    min_y = std::min({min_y, f.a.y(), f.b.y()});
    max_y = std::max({max_y, f.a.y(), f.b.y()});
    index.max_height_ = std::max(index.max_height_, f.height_m);
  }
  min_x -= kGridMargin;
  min_y -= kGridMargin;
  max_x += kGridMargin;
  max_y += kGridMargin;
  const double w = max_x - min_x;
  const double h = max_y - min_y;

  double cell = options.cell_size_m;
  if (cell == 0.0) {
    cell = kAutoCellFactor * std::sqrt(w * h / static_cast<double>(facades.size()));
    cell = std::clamp(cell, options.min_cell_size_m, options.max_cell_size_m);
  }
  auto cells_for = [&](double c) {
    return static_cast<double>(std::ceil(w / c)) * static_cast<double>(std::ceil(h / c));
  };
  while (cells_for(cell) > static_cast<double>(options.max_cells)) cell *= 1.25;
  index.cell_ = cell;
  index.inv_cell_ = 1.0 / cell;
  index.x0_ = min_x;
  index.y0_ = min_y;
  index.nx_ = std::max(1, static_cast<int>(std::ceil(w / cell)));
  index.ny_ = std::max(1, static_cast<int>(std::ceil(h / cell)));
  const size_t num_cells = static_cast<size_t>(index.nx_) * static_cast<size_t>(index.ny_);

  // Conservative rasterisation: a façade goes into every cell whose box, grown by kCellPadding,
  // its segment touches (bounding-box overlap, then the segment's line separating the box).
  auto for_each_cell = [&](const Segment& s, auto&& emit) {
    const double pad = kCellPadding;
    const auto col = [&](double x) {
      return std::clamp(static_cast<int>(std::floor((x - index.x0_) * index.inv_cell_)), 0,
                        index.nx_ - 1);
    };
    const auto row = [&](double y) {
      return std::clamp(static_cast<int>(std::floor((y - index.y0_) * index.inv_cell_)), 0,
                        index.ny_ - 1);
    };
    const int ix0 = col(std::min(s.a.x(), s.b.x()) - pad);
    const int ix1 = col(std::max(s.a.x(), s.b.x()) + pad);
    const int iy0 = row(std::min(s.a.y(), s.b.y()) - pad);
    const int iy1 = row(std::max(s.a.y(), s.b.y()) + pad);
    if (ix0 == ix1 && iy0 == iy1) {  // most façades are shorter than a cell
      emit(static_cast<size_t>(iy0) * static_cast<size_t>(index.nx_) + static_cast<size_t>(ix0));
      return;
    }
    const double ex = s.b.x() - s.a.x();
    const double ey = s.b.y() - s.a.y();
    for (int iy = iy0; iy <= iy1; ++iy) {
      const double cy0 = index.y0_ + iy * cell - pad;
      const double cy1 = index.y0_ + (iy + 1) * cell + pad;
      for (int ix = ix0; ix <= ix1; ++ix) {
        const double cx0 = index.x0_ + ix * cell - pad;
        const double cx1 = index.x0_ + (ix + 1) * cell + pad;
        int positive = 0;
        int negative = 0;
        for (const double cx : {cx0, cx1}) {
          for (const double cy : {cy0, cy1}) {
            const double side = ex * (cy - s.a.y()) - ey * (cx - s.a.x());
            positive += side > 0.0;
            negative += side < 0.0;
          }
        }
        if (positive == 4 || negative == 4) continue;
        emit(static_cast<size_t>(iy) * static_cast<size_t>(index.nx_) + static_cast<size_t>(ix));
      }
    }
  };

  // One rasterisation pass into (cell, id) pairs, then a counting sort into the CSR arrays
  // (stable: each cell lists its façades in id order).
  std::vector<std::pair<uint32_t, uint32_t>> pairs;
  pairs.reserve(index.segments_.size() * 3);
  index.cell_max_height_.assign(num_cells, 0.0);
  for (uint32_t id = 0; id < index.segments_.size(); ++id) {
    const Segment& s = index.segments_[id];
    for_each_cell(s, [&](size_t c) {
      pairs.emplace_back(static_cast<uint32_t>(c), id);
      index.cell_max_height_[c] = std::max(index.cell_max_height_[c], s.height_m);
    });
  }
  index.cell_begin_.assign(num_cells + 1, 0);
  for (const auto& [c, id] : pairs) ++index.cell_begin_[c + 1];
  for (size_t c = 0; c < num_cells; ++c) index.cell_begin_[c + 1] += index.cell_begin_[c];
  index.items_.resize(pairs.size());
  std::vector<uint32_t> fill(index.cell_begin_.begin(), index.cell_begin_.end() - 1);
  for (const auto& [c, id] : pairs) index.items_[fill[c]++] = id;
  return index;
}

bool FacadeIndex::RayLimit(const Eigen::Vector2d& origin, const Eigen::Vector2d& direction,
                           double max_distance_m, double* t_max) {
  if (!origin.allFinite() || !direction.allFinite()) return false;
  const double norm = direction.norm();
  if (!(norm > 0.0) || std::isnan(max_distance_m) || max_distance_m < 0.0) return false;
  *t_max = max_distance_m / norm;  // +inf stays +inf
  return true;
}

RayHit FacadeIndex::MakeHit(const Eigen::Vector2d& origin, const Eigen::Vector2d& direction,
                            uint32_t id, double t, bool front) const {
  RayHit hit;
  hit.facade = id;
  hit.t = t;
  hit.distance_m = t * direction.norm();
  hit.point = origin + t * direction;
  hit.front_facing = front;
  return hit;
}

std::optional<RayHit> FacadeIndex::FirstHit(const Eigen::Vector2d& origin,
                                            const Eigen::Vector2d& direction,
                                            double max_distance_m) const {
  double t_max = 0.0;
  if (!RayLimit(origin, direction, max_distance_m, &t_max)) return std::nullopt;
  uint32_t best_id = kNoFacade;
  double best_t = 0.0;
  bool best_front = false;
  VisitCells(origin, direction, t_max, [&](uint32_t cell, double, double t_exit, bool) {
    for (uint32_t k = cell_begin_[cell]; k < cell_begin_[cell + 1]; ++k) {
      const uint32_t id = items_[k];
      const Segment& s = segments_[id];
      double t = 0.0;
      bool front = false;
      if (!IntersectRaySegment(origin, direction, s.a, s.b, &t, &front)) continue;
      // Hits past this cell's interval wait: a later cell may hold a closer one.
      if (t < 0.0 || t > t_exit) continue;
      if (best_id == kNoFacade || Before(t, front, id, best_t, best_front, best_id)) {
        best_id = id;
        best_t = t;
        best_front = front;
      }
    }
    return best_id == kNoFacade;
  });
  if (best_id == kNoFacade) return std::nullopt;
  return MakeHit(origin, direction, best_id, best_t, best_front);
}

bool FacadeIndex::Visible(const Eigen::Vector2d& from, const Eigen::Vector2d& to,
                          double tolerance_m) const {
  const Eigen::Vector2d d = to - from;
  const double length = d.norm();
  if (!(length > tolerance_m)) return true;  // nothing left to block (or NaN: no claim)
  return !FirstHit(from, d, length - tolerance_m).has_value();
}

std::optional<RayHit> FacadeIndex::FirstHitBruteForce(const Eigen::Vector2d& origin,
                                                      const Eigen::Vector2d& direction,
                                                      double max_distance_m) const {
  double t_max = 0.0;
  if (!RayLimit(origin, direction, max_distance_m, &t_max)) return std::nullopt;
  uint32_t best_id = kNoFacade;
  double best_t = 0.0;
  bool best_front = false;
  for (uint32_t id = 0; id < segments_.size(); ++id) {
    double t = 0.0;
    bool front = false;
    if (!IntersectRaySegment(origin, direction, segments_[id].a, segments_[id].b, &t, &front)) {
      continue;
    }
    if (t < 0.0 || t > t_max) continue;
    if (best_id == kNoFacade || Before(t, front, id, best_t, best_front, best_id)) {
      best_id = id;
      best_t = t;
      best_front = front;
    }
  }
  if (best_id == kNoFacade) return std::nullopt;
  return MakeHit(origin, direction, best_id, best_t, best_front);
}

ColumnCast FacadeIndex::CastColumn(const Eigen::Vector2d& origin, const Eigen::Vector2d& direction,
                                   double camera_height_m, double max_distance_m) const {
  ColumnCast out;
  double t_max = 0.0;
  if (!RayLimit(origin, direction, max_distance_m, &t_max) || !std::isfinite(camera_height_m)) {
    return out;
  }
  const double c = camera_height_m;
  // Upper bound of (h - c) / t over t in [t_lo, t_max] for walls no taller than h_max: at the
  // near end when h_max >= c, at the far end otherwise (the tangent then rises towards 0).
  const auto bound = [&](double h_max, double t_lo) {
    const double dh = h_max - c;
    if (dh >= 0.0) return t_lo > 0.0 ? dh / t_lo : std::numeric_limits<double>::infinity();
    return dh / t_max;  // t_max may be inf: bound 0 (-0.0 compares equal, fine)
  };
  uint32_t near_id = kNoFacade;
  double near_t = 0.0;
  bool near_front = false;
  VisitCells(origin, direction, t_max,
             [&](uint32_t cell, double t_enter, double t_exit, bool last) {
               if (near_id != kNoFacade) {
                 if (bound(max_height_, t_enter) <= out.top_tan)
                   return false;  // nothing further can rise
                 if (bound(cell_max_height_[cell], t_enter) <= out.top_tan) return true;
               }
               const bool had_nearest = near_id != kNoFacade;
               for (uint32_t k = cell_begin_[cell]; k < cell_begin_[cell + 1]; ++k) {
                 const uint32_t id = items_[k];
                 const Segment& s = segments_[id];
                 double t = 0.0;
                 bool front = false;
                 if (!IntersectRaySegment(origin, direction, s.a, s.b, &t, &front)) continue;
                 // Each crossing is owned by exactly one cell: [t_enter, t_exit), closed in the
                 // last.
                 if (t < t_enter || t > t_exit || (t == t_exit && !last)) continue;
                 ++out.num_hits;
                 if (!had_nearest &&
                     (near_id == kNoFacade || Before(t, front, id, near_t, near_front, near_id))) {
                   near_id = id;
                   near_t = t;
                   near_front = front;
                 }
                 const double tan = (s.height_m - c) / t;
                 if (tan > out.top_tan) {
                   out.top_tan = tan;
                   out.top_t = t;
                   out.top_facade = id;
                 }
               }
               return true;
             });
  if (near_id != kNoFacade) {
    out.nearest = MakeHit(origin, direction, near_id, near_t, near_front);
    out.foot_tan = (segments_[near_id].min_height_m - c) / near_t;
  }
  return out;
}

void FacadeIndex::CastColumns(const Eigen::Vector2d& origin, const Eigen::Vector2d& forward,
                              const Eigen::Vector2d& right, std::span<const double> slopes,
                              double camera_height_m, double max_distance_m,
                              std::vector<ColumnCast>* out) const {
  out->assign(slopes.size(), ColumnCast{});
  const size_t n = slopes.size();
  const double det = forward.x() * right.y() - forward.y() * right.x();  // cross(f, r)
  if (n == 0 || !origin.allFinite() || !forward.allFinite() || !right.allFinite() ||
      !(std::abs(det) > 0.0) || !std::isfinite(camera_height_m) || std::isnan(max_distance_m) ||
      max_distance_m < 0.0) {
    return;
  }
  for (size_t k = 0; k < n; ++k) {
    if (!std::isfinite(slopes[k]) || (k > 0 && slopes[k] < slopes[k - 1])) return;
  }
  const double c = camera_height_m;
  // Per column: direction and ray-parameter limit; the nearest so far as (id, t, front).
  std::vector<Eigen::Vector2d> dirs(n);
  std::vector<double> t_max(n);
  struct Near {
    uint32_t id = kNoFacade;
    double t = 0.0;
    bool front = false;
  };
  std::vector<Near> near(n);
  for (size_t k = 0; k < n; ++k) {
    dirs[k] = forward + slopes[k] * right;
    const double norm = dirs[k].norm();
    t_max[k] = norm > 0.0 ? max_distance_m / norm : -1.0;
  }
  // A point p (relative to origin) is on column ray s when p = t (f + s r): in the (f, r)
  // basis its depth is z = cross(p, r) / det and its slope w / z with w = cross(f, p) / det.
  const auto depth = [&](const Eigen::Vector2d& p) {
    return (p.x() * right.y() - p.y() * right.x()) / det;
  };
  const auto lateral = [&](const Eigen::Vector2d& p) {
    return (forward.x() * p.y() - forward.y() * p.x()) / det;
  };
  // Columns whose slope lies in [lo, hi], widened by one column each side (a façade in front
  // and wholly beside the view is dropped instead, below): the span only selects candidates,
  // IntersectRaySegment decides. The scorer's slopes are evenly spaced (pixel columns), so an
  // interpolated guess walked to the exact bound replaces the binary searches (they were a
  // third of the scorer's stages); the check keeps it exact for any ascending slopes, and
  // uneven ones fall back to the binary search.
  const double slope_step = n > 1 ? (slopes[n - 1] - slopes[0]) / static_cast<double>(n - 1) : 0.0;
  // 0 when the spacing is 0 or so small (subnormal) that its inverse overflows: no guessing.
  const double inv_step =
      slope_step > 0.0 && std::isfinite(1.0 / slope_step) ? 1.0 / slope_step : 0.0;
  // The first index whose slope is not `before(slope, x)`: std::partition_point's answer.
  const auto bound_index = [&](double x, auto before) {
    const auto before_k = [&](size_t k) { return before(slopes[k], x); };
    const double guess = (x - slopes[0]) * inv_step;
    if (inv_step > 0.0 && std::isfinite(guess)) {
      size_t k = static_cast<size_t>(std::ceil(std::clamp(guess, 0.0, static_cast<double>(n))));
      constexpr int kMaxWalk = 4;
      for (int walk = 0; walk < kMaxWalk && k > 0 && !before_k(k - 1); ++walk) --k;
      for (int walk = 0; walk < kMaxWalk && k < n && before_k(k); ++walk) ++k;
      if ((k == 0 || before_k(k - 1)) && (k == n || !before_k(k))) return k;
    }
    return static_cast<size_t>(
        std::partition_point(slopes.begin(), slopes.end(),
                             [&](double slope) { return before(slope, x); }) -
        slopes.begin());
  };
  const auto first_at_least = [&](double lo) {
    const size_t k = bound_index(lo, [](double slope, double x) { return slope < x; });
    return k > 0 ? k - 1 : 0;
  };
  const auto last_at_most = [&](double hi) {
    const size_t k = bound_index(hi, [](double slope, double x) { return slope <= x; });
    return std::min(k, n - 1);  // == index of the last <= hi, plus one
  };
  const double max_t_any = *std::max_element(t_max.begin(), t_max.end());
  // Pass 1: the façades in front of the camera with the columns they may cross, and a lower
  // bound z_lo on the depth (= t) of any of their hits (slack far above the rounding).
  struct Candidate {
    double z_lo;
    uint32_t id;
    uint32_t k0;
    uint32_t k1;
  };
  std::vector<Candidate> candidates;
  double z_hi = 0.0;  // the deepest z_lo (for the depth buckets of pass 2)
  for (uint32_t id = 0; id < segments_.size(); ++id) {
    const Segment& s = segments_[id];
    const Eigen::Vector2d pa = s.a - origin;
    const Eigen::Vector2d pb = s.b - origin;
    const double za = depth(pa);
    const double zb = depth(pb);
    const double scale = 1e-9 * (std::abs(za) + std::abs(zb) + 1.0);
    const double z_min = std::min(za, zb);
    const double z_max = std::max(za, zb);
    if (z_max < -scale) continue;     // behind the camera: hits need depth t >= 0
    if (z_min > max_t_any) continue;  // beyond every column's range
    size_t k0 = 0;
    size_t k1 = n - 1;
    if (z_min > scale) {
      const double sa = lateral(pa) / za;
      const double sb = lateral(pb) / zb;
      const double lo = std::min(sa, sb);
      const double hi = std::max(sa, sb);
      // Wholly beside the view, past the outer columns by more than the rounding: no column
      // can cross it (39 % of the façades the scorer passes, each sorted below otherwise).
      const double slack = 1e-9 * (1.0 + std::abs(lo) + std::abs(hi));
      if (hi < slopes[0] - slack || lo > slopes[n - 1] + slack) continue;
      k0 = first_at_least(lo);
      k1 = last_at_most(hi);
    } else if (z_max > scale) {
      // Crosses the camera's lateral line: the part in front spans from the front endpoint's
      // slope to +-infinity, on the side where the segment passes the camera.
      const Eigen::Vector2d& front = za > zb ? pa : pb;
      const double s_front = lateral(front) / std::max(za, zb);
      const double w0 = lateral(pa + (pb - pa) * (za / (za - zb)));
      const double w_scale = 1e-9 * (pa.norm() + pb.norm() + 1.0);
      if (w0 > w_scale) {
        k0 = first_at_least(s_front);
      } else if (w0 < -w_scale) {
        k1 = last_at_most(s_front);
      }  // else: passes (nearly) through the camera: every column
    }    // else: lies (nearly) on the lateral line: every column
    candidates.push_back({z_min - scale, id, static_cast<uint32_t>(k0), static_cast<uint32_t>(k1)});
    z_hi = std::max(z_hi, z_min - scale);
  }
  // Pass 2, near to far. A column whose nearest hit is closer than every façade still to come
  // and whose top no remaining façade can raise is closed for good (skipped by `next_open`);
  // a single façade is skipped on a column by the same test with its own height. Once every
  // column is closed the façades left cannot change anything, so the candidates are ordered
  // lazily: dealt into depth buckets (a counting sort, linear), each bucket sorted only when
  // reached. With the pre-screen's sparse columns most buckets are never sorted: a full sort
  // had been 40 % of this function (Heidelberg, the scenes with the slowest scoring).
  const size_t num_candidates = candidates.size();
  const size_t num_buckets = std::clamp<size_t>(num_candidates / 4, 1, 1024);
  // Bucket of a depth bound: monotone in z_lo (non-positive ones share the first bucket), so
  // buckets in order, each sorted, visit the candidates in increasing z_lo.
  const double inv_width = z_hi > 0.0 ? static_cast<double>(num_buckets) / z_hi : 0.0;
  const auto bucket_of = [&](double z_lo) {
    if (!(z_lo > 0.0)) return size_t{0};
    // Clamped before the cast: z_lo <= z_hi bounds it, but rounding must not overflow.
    return static_cast<size_t>(std::min(static_cast<double>(num_buckets - 1), z_lo * inv_width));
  };
  std::vector<uint32_t> bucket_begin(num_buckets + 1, 0);
  // Tallest façade from each bucket on: bounds what the candidates still to come can raise a
  // top to (a candidate's own bucket included, so it bounds the ones after it in the bucket).
  std::vector<double> remaining_max_height(num_buckets + 1, -kInfinity);
  for (const Candidate& cand : candidates) {
    const size_t b = bucket_of(cand.z_lo);
    ++bucket_begin[b + 1];
    remaining_max_height[b] = std::max(remaining_max_height[b], segments_[cand.id].height_m);
  }
  for (size_t b = num_buckets; b-- > 0;) {
    remaining_max_height[b] = std::max(remaining_max_height[b], remaining_max_height[b + 1]);
  }
  for (size_t b = 0; b < num_buckets; ++b) bucket_begin[b + 1] += bucket_begin[b];
  std::vector<Candidate> ordered(num_candidates);
  {
    std::vector<uint32_t> fill(bucket_begin.begin(), bucket_begin.end() - 1);
    for (const Candidate& cand : candidates) ordered[fill[bucket_of(cand.z_lo)]++] = cand;
  }
  std::vector<uint32_t> next_open(n + 1);
  for (size_t k = 0; k <= n; ++k) next_open[k] = static_cast<uint32_t>(k);
  const auto find_open = [&](uint32_t k) {
    uint32_t root = k;
    while (next_open[root] != root) root = next_open[root];
    while (next_open[k] != root) {
      const uint32_t next = next_open[k];
      next_open[k] = root;
      k = next;
    }
    return root;
  };
  // Upper bound of (h - c) / t over hits with t >= z_lo on column k.
  const auto bound = [&](double h, double z_lo, size_t k) {
    const double dh = h - c;
    if (dh >= 0.0) return dh / z_lo;
    return dh / t_max[k];
  };
  // Hot per-column state kept compact (ColumnCast is large); copied out at the end.
  std::vector<double> top(n, -kInfinity);
  for (size_t b = 0; b < num_buckets && find_open(0) < n; ++b) {
    const auto first = ordered.begin() + bucket_begin[b];
    const auto last = ordered.begin() + bucket_begin[b + 1];
    std::sort(first, last, [](const Candidate& p, const Candidate& q) { return p.z_lo < q.z_lo; });
    const double max_height_to_come = remaining_max_height[b];
    for (auto it = first; it != last; ++it) {
      const Candidate& cand = *it;
      const Segment& s = segments_[cand.id];
      const bool can_skip = cand.z_lo > 0.0;
      for (uint32_t k = find_open(cand.k0); k <= cand.k1 && k < n; k = find_open(k + 1)) {
        const Near& nk = near[k];
        if (can_skip && nk.id != kNoFacade && nk.t < cand.z_lo) {
          if (bound(max_height_to_come, cand.z_lo, k) <= top[k]) {
            next_open[k] = k + 1;  // closed: nothing further can change this column
            continue;
          }
          if (bound(s.height_m, cand.z_lo, k) <= top[k]) continue;
        }
        double t = 0.0;
        bool front_facing = false;
        if (!IntersectRaySegment(origin, dirs[k], s.a, s.b, &t, &front_facing)) continue;
        if (t < 0.0 || t > t_max[k]) continue;
        ColumnCast& col = (*out)[k];
        ++col.num_hits;
        if (nk.id == kNoFacade || Before(t, front_facing, cand.id, nk.t, nk.front, nk.id)) {
          near[k] = {cand.id, t, front_facing};
        }
        const double tan = (s.height_m - c) / t;
        if (tan > top[k]) {
          top[k] = tan;
          col.top_t = t;
          col.top_facade = cand.id;
        }
      }
    }
  }
  for (size_t k = 0; k < n; ++k) (*out)[k].top_tan = top[k];
  for (size_t k = 0; k < n; ++k) {
    if (near[k].id == kNoFacade) continue;
    ColumnCast& col = (*out)[k];
    col.nearest = MakeHit(origin, dirs[k], near[k].id, near[k].t, near[k].front);
    col.foot_tan = (segments_[near[k].id].min_height_m - c) / near[k].t;
  }
}

std::optional<uint32_t> FacadeIndex::BuildingContaining(const Eigen::Vector2d& point) const {
  if (nx_ == 0 || !point.allFinite()) return std::nullopt;
  const double gx = (point.x() - x0_) * inv_cell_;
  const double gy = (point.y() - y0_) * inv_cell_;
  if (gx < 0.0 || gy < 0.0 || gx >= nx_ || gy >= ny_) return std::nullopt;  // margin: outside
  const int ix0 = static_cast<int>(gx);
  const int iy = static_cast<int>(gy);
  // Crossing parity per building along the +x half-line; each crossing is counted in the one
  // cell that contains its x (the segment is stored there, padding covers the rounding).
  std::vector<std::pair<uint32_t, bool>> parity;
  for (int ix = ix0; ix < nx_; ++ix) {
    const uint32_t cell = static_cast<uint32_t>(iy * nx_ + ix);
    for (uint32_t k = cell_begin_[cell]; k < cell_begin_[cell + 1]; ++k) {
      const Segment& s = segments_[items_[k]];
      if ((s.a.y() > point.y()) == (s.b.y() > point.y())) continue;
      const double x = s.a.x() + (point.y() - s.a.y()) * (s.b.x() - s.a.x()) / (s.b.y() - s.a.y());
      if (!(x > point.x())) continue;
      const int owner = std::clamp(static_cast<int>(std::floor((x - x0_) * inv_cell_)), 0, nx_ - 1);
      if (owner != ix) continue;
      auto it = std::find_if(parity.begin(), parity.end(),
                             [&](const auto& p) { return p.first == s.building; });
      if (it == parity.end()) {
        parity.emplace_back(s.building, true);
      } else {
        it->second = !it->second;
      }
    }
  }
  std::optional<uint32_t> inside;
  for (const auto& [building, odd] : parity) {
    if (odd && (!inside || building < *inside)) inside = building;
  }
  return inside;
}

size_t FacadeIndex::ByteSize() const {
  return segments_.capacity() * sizeof(Segment) + cell_begin_.capacity() * sizeof(uint32_t) +
         items_.capacity() * sizeof(uint32_t) + cell_max_height_.capacity() * sizeof(double);
}

}  // namespace citypose
