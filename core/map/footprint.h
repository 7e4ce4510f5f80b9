#pragma once

// Footprint ring validation and normalisation, plus the small planar predicates the importers
// need (point in polygon, a point guaranteed inside a polygon). Geometry is evaluated in metres
// in an equirectangular projection about the ring's first vertex: for building-sized rings
// (< a few km) its distortion is far below the thresholds used here, and it needs no frame.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/map/building.h"

namespace citypose {

inline constexpr double kDefaultMinRingAreaM2 = 0.5;

enum class RingProblem : uint8_t {
  kOk = 0,
  kNonFiniteCoordinate,  // NaN/Inf or lat/lon outside WGS84 range
  kTooFewVertices,       // fewer than 3 distinct vertices after normalisation
  kZeroArea,             // |area| below the threshold (degenerate, collinear, slivers)
  kSelfIntersection,     // two edges cross or touch (bowtie, figure-eight, spike)
};
std::string_view RingProblemName(RingProblem problem);

enum class RingRole : uint8_t { kOuter, kInner };

struct RingCheck {
  RingProblem problem = RingProblem::kOk;
  std::string detail;  // human-readable specifics ("edges 2 and 5 cross", "area 0.01 m^2")
  bool ok() const { return problem == RingProblem::kOk; }
};

// Normalises *ring in place and validates it:
//  * drops a repeated closing vertex and consecutive duplicate vertices (exact equality: OSM
//    coordinates are fixed-point, so duplicates are bit-identical);
//  * requires >= 3 distinct vertices, finite in-range coordinates, no self-intersection and
//    |area| >= min_area_m2;
//  * orients outer rings counter-clockwise and holes clockwise (seen from above, x east,
//    y north), which is what Building::rings promises.
// Checks run in this order: coordinates, vertex count, degenerate (all-collinear) area,
// self-intersection, area; so a bowtie reports kSelfIntersection, not kZeroArea.
// On failure *ring is left normalised as far as it got and must not be used.
RingCheck NormalizeRing(Ring* ring, RingRole role, double min_area_m2 = kDefaultMinRingAreaM2);

// Signed area in m^2 (> 0 counter-clockwise). The ring must not repeat its closing vertex.
double SignedRingAreaM2(const Ring& ring);

// Indices (i < j) of two edges that cross or touch, edge i running from vertex i to i+1
// (mod n); adjacent edges count only when they fold back onto each other. nullopt when the
// ring is simple. O(n log n + k) with a sweep over edge x-extents, cheap for building rings.
struct EdgePair {
  size_t first = 0;
  size_t second = 0;
};
std::optional<EdgePair> FindSelfIntersection(const Ring& ring);

// Even-odd point-in-polygon over all rings (outer and holes). Points exactly on an edge may go
// either way.
bool PolygonContains(const std::vector<Ring>& rings, const LatLon& p);

// A point strictly inside the polygon (outer minus holes): the middle of the widest interior
// interval on the horizontal line through the middle of the outer ring's latitude range.
// Unlike the centroid it is inside L- and U-shaped footprints too. nullopt for empty input.
std::optional<LatLon> RepresentativePoint(const std::vector<Ring>& rings);

}  // namespace citypose
