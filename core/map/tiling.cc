#include "core/map/tiling.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

namespace citypose {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr double kRadToDeg = 180.0 / std::numbers::pi;

// No real building is this wide; a footprint spanning more is broken input, and refusing it
// keeps TilesTouchedBy's per-tile work bounded.
constexpr double kMaxBuildingExtentDeg = 0.2;

struct Point2 {
  double x = 0.0;
  double y = 0.0;
};

double TileSpaceX(double lon, double n) { return (lon + 180.0) / 360.0 * n; }

double TileSpaceY(double lat, double n) {
  const double phi = std::clamp(lat, -kMaxMercatorLat, kMaxMercatorLat) * kDegToRad;
  return (1.0 - std::asinh(std::tan(phi)) / std::numbers::pi) / 2.0 * n;
}

// Tiles whose closed square [i, i+1] meets the closed interval [lo, hi] of tile space, clamped
// to the zoom's valid indices. A bound exactly on an integer touches both neighbours.
void TileRange(double lo, double hi, double n, int64_t* first, int64_t* last) {
  const int64_t max_index = static_cast<int64_t>(n) - 1;
  *first = std::clamp(static_cast<int64_t>(std::ceil(lo)) - 1, int64_t{0}, max_index);
  *last = std::clamp(static_cast<int64_t>(std::floor(hi)), int64_t{0}, max_index);
}

// Liang-Barsky: does segment a-b meet the closed box [x0, x1] x [y0, y1]?
bool SegmentTouchesBox(const Point2& a, const Point2& b, double x0, double y0, double x1,
                       double y1) {
  double t0 = 0.0;
  double t1 = 1.0;
  // Keeps the parameter interval where p * t <= q.
  auto clip = [&](double p, double q) {
    if (p == 0.0) return q >= 0.0;
    const double r = q / p;
    if (p < 0.0) {
      if (r > t1) return false;
      t0 = std::max(t0, r);
    } else {
      if (r < t0) return false;
      t1 = std::min(t1, r);
    }
    return true;
  };
  const double dx = b.x - a.x;
  const double dy = b.y - a.y;
  return clip(-dx, a.x - x0) && clip(dx, x1 - a.x) && clip(-dy, a.y - y0) && clip(dy, y1 - a.y);
}

// Even-odd point in polygon over all rings (so holes are outside).
bool InsideRings(const std::vector<std::vector<Point2>>& rings, const Point2& p) {
  bool inside = false;
  for (const std::vector<Point2>& ring : rings) {
    const size_t n = ring.size();
    for (size_t i = 0, j = n - 1; i < n; j = i++) {
      const Point2& a = ring[i];
      const Point2& b = ring[j];
      if ((a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x) {
        inside = !inside;
      }
    }
  }
  return inside;
}

}  // namespace

std::vector<TileId> TilesTouchedBy(const std::vector<Ring>& rings, int z) {
  std::vector<TileId> result;
  if (z < 0 || z > kMaxTileZoom) return result;
  const double n = std::ldexp(1.0, z);

  std::vector<std::vector<Point2>> pts;
  pts.reserve(rings.size());
  double min_x = INFINITY, min_y = INFINITY, max_x = -INFINITY, max_y = -INFINITY;
  for (const Ring& ring : rings) {
    if (ring.empty()) continue;
    std::vector<Point2>& out = pts.emplace_back();
    out.reserve(ring.size());
    for (const LatLon& p : ring) {
      const Point2 q{TileSpaceX(p.lon, n), TileSpaceY(p.lat, n)};
      min_x = std::min(min_x, q.x);
      max_x = std::max(max_x, q.x);
      min_y = std::min(min_y, q.y);
      max_y = std::max(max_y, q.y);
      out.push_back(q);
    }
  }
  if (pts.empty() || !std::isfinite(min_x) || !std::isfinite(min_y) || !std::isfinite(max_x) ||
      !std::isfinite(max_y)) {
    return result;
  }

  int64_t x_first, x_last, y_first, y_last;
  TileRange(min_x, max_x, n, &x_first, &x_last);
  TileRange(min_y, max_y, n, &y_first, &y_last);
  const int64_t width = x_last - x_first + 1;
  const int64_t height = y_last - y_first + 1;
  // 0 = undecided, 1 = touched by an edge (or a vertex: its edges touch the tile too).
  std::vector<uint8_t> touched(static_cast<size_t>(width * height), 0);

  for (const std::vector<Point2>& ring : pts) {
    const size_t count = ring.size();
    for (size_t i = 0; i < count; ++i) {
      // A single-vertex ring degenerates to a point "edge" a-a, which the box test handles.
      const Point2& a = ring[i];
      const Point2& b = ring[(i + 1) % count];
      int64_t ex0, ex1, ey0, ey1;
      TileRange(std::min(a.x, b.x), std::max(a.x, b.x), n, &ex0, &ex1);
      TileRange(std::min(a.y, b.y), std::max(a.y, b.y), n, &ey0, &ey1);
      for (int64_t ty = ey0; ty <= ey1; ++ty) {
        for (int64_t tx = ex0; tx <= ex1; ++tx) {
          uint8_t& cell = touched[static_cast<size_t>((ty - y_first) * width + (tx - x_first))];
          if (cell) continue;
          const double x0 = static_cast<double>(tx);
          const double y0 = static_cast<double>(ty);
          if (SegmentTouchesBox(a, b, x0, y0, x0 + 1.0, y0 + 1.0)) cell = 1;
        }
      }
    }
  }

  for (int64_t ty = y_first; ty <= y_last; ++ty) {
    for (int64_t tx = x_first; tx <= x_last; ++tx) {
      const bool edge = touched[static_cast<size_t>((ty - y_first) * width + (tx - x_first))];
      // No edge meets this tile, so it lies wholly inside or wholly outside the polygon and its
      // centre decides (that is the "tile corner inside polygon" case, made robust to corners
      // that sit exactly on an edge).
      if (edge ||
          InsideRings(pts, {static_cast<double>(tx) + 0.5, static_cast<double>(ty) + 0.5})) {
        result.push_back(TileId{z, static_cast<uint32_t>(tx), static_cast<uint32_t>(ty)});
      }
    }
  }
  std::sort(result.begin(), result.end());
  return result;
}

std::vector<TileId> TilesWithinRadius(const LatLon& center, double radius_m, int z) {
  std::vector<TileId> result;
  if (z < 0 || z > kMaxTileZoom || !IsValidLatLon(center.lat, center.lon)) return result;
  const double radius = std::isnan(radius_m) || radius_m < 0.0 ? 0.0 : radius_m;
  const double tolerance = radius * 1e-6 + 0.01;
  const double reach = radius + tolerance;
  const double n = std::ldexp(1.0, z);
  const LatLon c{std::clamp(center.lat, -kMaxMercatorLat, kMaxMercatorLat), center.lon};

  // A conservative lat/lon box of the disc: the smallest meridional radius of curvature of
  // WGS84 (at the equator) gives the largest latitude span, and the parallel's radius at the
  // box's most poleward latitude (a <= N) gives the largest longitude span.
  constexpr double kMinMeridionalRadiusM = 6335439.0;
  constexpr double kEquatorialRadiusM = 6378137.0;
  const double dlat = reach / kMinMeridionalRadiusM * kRadToDeg * 1.001;
  const double lat_lo = std::max(c.lat - dlat, -kMaxMercatorLat);
  const double lat_hi = std::min(c.lat + dlat, kMaxMercatorLat);
  const double cos_pole = std::cos(std::max(std::abs(lat_lo), std::abs(lat_hi)) * kDegToRad);
  double dlon = 180.0;
  if (cos_pole > 1e-9) {
    dlon = std::min(180.0, reach / (kEquatorialRadiusM * cos_pole) * kRadToDeg * 1.001);
  }
  const double lon_lo = std::max(c.lon - dlon, -180.0);
  const double lon_hi = std::min(c.lon + dlon, 180.0);

  int64_t x_first, x_last, y_first, y_last;
  TileRange(TileSpaceX(lon_lo, n), TileSpaceX(lon_hi, n), n, &x_first, &x_last);
  // Mercator y grows southwards.
  TileRange(TileSpaceY(lat_hi, n), TileSpaceY(lat_lo, n), n, &y_first, &y_last);

  for (int64_t ty = y_first; ty <= y_last; ++ty) {
    for (int64_t tx = x_first; tx <= x_last; ++tx) {
      const TileId id{z, static_cast<uint32_t>(tx), static_cast<uint32_t>(ty)};
      const LatLon nw = TileNorthWest(id);
      const LatLon se = TileSouthEast(id);
      // Nearest point of the tile: clamp the centre into the tile's lat/lon box. Exact along
      // parallels; along meridians the true foot point is poleward by a second-order amount
      // (nanometres at neighbourhood radii), which the tolerance covers.
      const LatLon nearest{std::clamp(c.lat, se.lat, nw.lat), std::clamp(c.lon, nw.lon, se.lon)};
      const bool inside = nearest.lat == c.lat && nearest.lon == c.lon;
      if (inside || GeodesicDistanceM(c, nearest) <= reach) result.push_back(id);
    }
  }
  // The loop is row-major over (y, x); TileId order is (z, x, y).
  std::sort(result.begin(), result.end());
  return result;
}

Status ValidateMapBuildings(const std::vector<Building>& buildings) {
  if (buildings.size() > UINT32_MAX) {
    return InvalidArgumentError("a map holds at most 2^32-1 buildings");
  }
  std::vector<bool> seen(buildings.size(), false);
  for (size_t i = 0; i < buildings.size(); ++i) {
    const Building& b = buildings[i];
    const std::string name = "building #" + std::to_string(i) + " (index " +
                             std::to_string(b.index) + ", source id " +
                             std::to_string(b.source_id) + ")";
    if (b.index >= buildings.size()) {
      return InvalidArgumentError(name + ": index is not in 0.." +
                                  std::to_string(buildings.size() - 1) +
                                  " (indices must be dense)");
    }
    if (seen[b.index]) return InvalidArgumentError(name + ": index used twice");
    seen[b.index] = true;
    if (b.rings.empty()) return InvalidArgumentError(name + ": no footprint rings");
    for (size_t r = 0; r < b.rings.size(); ++r) {
      if (b.rings[r].size() < 3) {
        return InvalidArgumentError(name + ": ring " + std::to_string(r) + " has " +
                                    std::to_string(b.rings[r].size()) +
                                    " vertices (at least 3 needed)");
      }
      for (const LatLon& p : b.rings[r]) {
        if (!IsValidLatLon(p.lat, p.lon)) {
          return InvalidArgumentError(name + ": vertex (" + std::to_string(p.lat) + ", " +
                                      std::to_string(p.lon) + ") is not a valid WGS84 position");
        }
      }
    }
    const LatLonBox box = BoundsOf(b);
    if (box.max_lat - box.min_lat > kMaxBuildingExtentDeg ||
        box.max_lon - box.min_lon > kMaxBuildingExtentDeg) {
      return InvalidArgumentError(name + ": footprint spans more than " +
                                  std::to_string(kMaxBuildingExtentDeg) +
                                  " degrees (broken geometry or an antimeridian crossing)");
    }
    if (!std::isfinite(b.height_m) || !std::isfinite(b.min_height_m)) {
      return InvalidArgumentError(name + ": height is not finite");
    }
    if (static_cast<int>(b.height_source) >= kNumHeightSources) {
      return InvalidArgumentError(name + ": unknown height source");
    }
  }
  return Status::Ok();
}

std::map<TileId, std::vector<uint32_t>> AssignBuildingsToTiles(
    const std::vector<Building>& buildings, int z) {
  std::map<TileId, std::vector<uint32_t>> tiles;
  for (size_t i = 0; i < buildings.size(); ++i) {
    for (const TileId& id : TilesTouchedBy(buildings[i], z)) {
      tiles[id].push_back(static_cast<uint32_t>(i));
    }
  }
  for (auto& [id, positions] : tiles) {
    std::sort(positions.begin(), positions.end(),
              [&](uint32_t a, uint32_t b) { return buildings[a].index < buildings[b].index; });
  }
  return tiles;
}

}  // namespace citypose
