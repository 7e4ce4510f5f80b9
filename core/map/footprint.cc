#include "core/map/footprint.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>

namespace citypose {
namespace {

// WGS84 equatorial radius: metres per degree along a meridian, to the precision needed here.
constexpr double kMetresPerDegree = 6378137.0 * std::numbers::pi / 180.0;

struct Xy {
  double x;
  double y;
};

Xy operator-(const Xy& a, const Xy& b) { return {a.x - b.x, a.y - b.y}; }
double Cross(const Xy& a, const Xy& b) { return a.x * b.y - a.y * b.x; }
double Dot(const Xy& a, const Xy& b) { return a.x * b.x + a.y * b.y; }
int Sign(double v) { return (v > 0.0) - (v < 0.0); }

std::vector<Xy> Project(const Ring& ring) {
  std::vector<Xy> xy;
  xy.reserve(ring.size());
  if (ring.empty()) return xy;
  const LatLon& o = ring.front();
  const double x_scale = kMetresPerDegree * std::cos(o.lat * std::numbers::pi / 180.0);
  for (const LatLon& p : ring) {
    xy.push_back({(p.lon - o.lon) * x_scale, (p.lat - o.lat) * kMetresPerDegree});
  }
  return xy;
}

double SignedArea(const std::vector<Xy>& p) {
  double twice = 0.0;
  for (size_t i = 0, n = p.size(); i < n; ++i) twice += Cross(p[i], p[(i + 1) % n]);
  return 0.5 * twice;
}

// Sum of |fan triangle areas| from vertex 0: zero exactly when all vertices are collinear, and
// (unlike the signed area) large for a bowtie whose lobes cancel.
double FanAbsArea(const std::vector<Xy>& p) {
  double twice = 0.0;
  for (size_t i = 1; i + 1 < p.size(); ++i) twice += std::abs(Cross(p[i] - p[0], p[i + 1] - p[0]));
  return 0.5 * twice;
}

// q on segment [a, b], given that a, b, q are collinear.
bool OnSegment(const Xy& a, const Xy& b, const Xy& q) {
  return std::min(a.x, b.x) <= q.x && q.x <= std::max(a.x, b.x) && std::min(a.y, b.y) <= q.y &&
         q.y <= std::max(a.y, b.y);
}

// Closed segments [a, b] and [c, d] share at least one point.
bool SegmentsTouch(const Xy& a, const Xy& b, const Xy& c, const Xy& d) {
  const int o1 = Sign(Cross(b - a, c - a));
  const int o2 = Sign(Cross(b - a, d - a));
  const int o3 = Sign(Cross(d - c, a - c));
  const int o4 = Sign(Cross(d - c, b - c));
  if (o1 != o2 && o3 != o4) return true;
  return (o1 == 0 && OnSegment(a, b, c)) || (o2 == 0 && OnSegment(a, b, d)) ||
         (o3 == 0 && OnSegment(c, d, a)) || (o4 == 0 && OnSegment(c, d, b));
}

std::optional<EdgePair> FindSelfIntersectionXy(const std::vector<Xy>& p) {
  const size_t n = p.size();
  if (n < 3) return std::nullopt;
  auto edge_min_x = [&](size_t e) { return std::min(p[e].x, p[(e + 1) % n].x); };
  auto edge_max_x = [&](size_t e) { return std::max(p[e].x, p[(e + 1) % n].x); };
  std::vector<size_t> order(n);
  for (size_t i = 0; i < n; ++i) order[i] = i;
  std::sort(order.begin(), order.end(),
            [&](size_t a, size_t b) { return edge_min_x(a) < edge_min_x(b); });
  for (size_t oi = 0; oi < n; ++oi) {
    const size_t e1 = order[oi];
    const double max_x = edge_max_x(e1);
    const Xy& a = p[e1];
    const Xy& b = p[(e1 + 1) % n];
    const double min_y = std::min(a.y, b.y);
    const double max_y = std::max(a.y, b.y);
    for (size_t oj = oi + 1; oj < n && edge_min_x(order[oj]) <= max_x; ++oj) {
      const size_t e2 = order[oj];
      const Xy& c = p[e2];
      const Xy& d = p[(e2 + 1) % n];
      if (std::max(c.y, d.y) < min_y || std::min(c.y, d.y) > max_y) continue;
      const size_t lo = std::min(e1, e2);
      const size_t hi = std::max(e1, e2);
      const bool hi_follows_lo = hi == lo + 1;
      const bool lo_follows_hi = lo == 0 && hi == n - 1;
      if (hi_follows_lo || lo_follows_hi) {
        // Adjacent edges share one vertex; they only meet elsewhere when they fold back
        // onto each other (a spike), i.e. both leave the shared vertex in the same direction.
        // For a triangle every pair is adjacent both ways; a simple triangle never folds.
        const size_t shared = hi_follows_lo ? hi : lo;
        const Xy& v = p[shared];
        const Xy& before = p[(shared + n - 1) % n];
        const Xy& after = p[(shared + 1) % n];
        if (Cross(before - v, after - v) == 0.0 && Dot(before - v, after - v) > 0.0) {
          return EdgePair{lo, hi};
        }
        continue;
      }
      if (SegmentsTouch(a, b, c, d)) return EdgePair{lo, hi};
    }
  }
  return std::nullopt;
}

std::string FormatArea(double m2) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.3g m^2", m2);
  return buf;
}

}  // namespace

std::string_view RingProblemName(RingProblem problem) {
  switch (problem) {
    case RingProblem::kOk:
      return "ok";
    case RingProblem::kNonFiniteCoordinate:
      return "invalid coordinate";
    case RingProblem::kTooFewVertices:
      return "fewer than 3 distinct vertices";
    case RingProblem::kZeroArea:
      return "zero area";
    case RingProblem::kSelfIntersection:
      return "self-intersection";
  }
  return "unknown";
}

double SignedRingAreaM2(const Ring& ring) { return SignedArea(Project(ring)); }

std::optional<EdgePair> FindSelfIntersection(const Ring& ring) {
  return FindSelfIntersectionXy(Project(ring));
}

RingCheck NormalizeRing(Ring* ring, RingRole role, double min_area_m2) {
  for (const LatLon& p : *ring) {
    if (!IsValidLatLon(p.lat, p.lon)) {
      return {RingProblem::kNonFiniteCoordinate, "vertex outside WGS84 range or not finite"};
    }
  }
  auto same = [](const LatLon& a, const LatLon& b) { return a.lat == b.lat && a.lon == b.lon; };
  ring->erase(std::unique(ring->begin(), ring->end(), same), ring->end());
  while (ring->size() > 1 && same(ring->front(), ring->back())) ring->pop_back();
  if (ring->size() < 3) {
    return {RingProblem::kTooFewVertices,
            std::to_string(ring->size()) + " distinct vertices, need 3"};
  }
  const std::vector<Xy> xy = Project(*ring);
  const double fan_area = FanAbsArea(xy);
  if (fan_area < min_area_m2) {
    return {RingProblem::kZeroArea, "degenerate ring, area " + FormatArea(fan_area)};
  }
  if (const std::optional<EdgePair> hit = FindSelfIntersectionXy(xy)) {
    return {RingProblem::kSelfIntersection, "edges " + std::to_string(hit->first) + " and " +
                                                std::to_string(hit->second) + " cross or touch"};
  }
  const double area = SignedArea(xy);
  if (std::abs(area) < min_area_m2) {
    return {RingProblem::kZeroArea, "area " + FormatArea(std::abs(area))};
  }
  const bool ccw = area > 0.0;
  if (ccw != (role == RingRole::kOuter)) std::reverse(ring->begin(), ring->end());
  return {};
}

bool PolygonContains(const std::vector<Ring>& rings, const LatLon& p) {
  bool inside = false;
  for (const Ring& ring : rings) {
    for (size_t i = 0, n = ring.size(), j = n - 1; i < n; j = i++) {
      const LatLon& a = ring[i];
      const LatLon& b = ring[j];
      if ((a.lat > p.lat) != (b.lat > p.lat)) {
        const double lon_at = a.lon + (p.lat - a.lat) * (b.lon - a.lon) / (b.lat - a.lat);
        if (p.lon < lon_at) inside = !inside;
      }
    }
  }
  return inside;
}

std::optional<LatLon> RepresentativePoint(const std::vector<Ring>& rings) {
  if (rings.empty() || rings.front().empty()) return std::nullopt;
  double min_lat = rings.front().front().lat;
  double max_lat = min_lat;
  for (const LatLon& p : rings.front()) {
    min_lat = std::min(min_lat, p.lat);
    max_lat = std::max(max_lat, p.lat);
  }
  const double lat = 0.5 * (min_lat + max_lat);
  std::vector<double> crossings;
  for (const Ring& ring : rings) {
    for (size_t i = 0, n = ring.size(), j = n - 1; i < n; j = i++) {
      const LatLon& a = ring[i];
      const LatLon& b = ring[j];
      // Half-open rule: a vertex exactly on the line counts once, so crossings pair up.
      if ((a.lat > lat) != (b.lat > lat)) {
        crossings.push_back(a.lon + (lat - a.lat) * (b.lon - a.lon) / (b.lat - a.lat));
      }
    }
  }
  std::sort(crossings.begin(), crossings.end());
  double best_width = -1.0;
  LatLon best = rings.front().front();
  for (size_t i = 0; i + 1 < crossings.size(); i += 2) {
    const double width = crossings[i + 1] - crossings[i];
    if (width > best_width) {
      best_width = width;
      best = {lat, 0.5 * (crossings[i] + crossings[i + 1])};
    }
  }
  return best;
}

}  // namespace citypose
