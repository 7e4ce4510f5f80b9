#include "core/map/footprint.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

namespace citypose {
namespace {

// Rings are written in metres about a Lower East Side origin and converted with the same
// equirectangular scale the implementation uses, so expected areas are exact to ~1e-6.
constexpr double kLat0 = 40.72;
constexpr double kLon0 = -73.99;
constexpr double kMetresPerDegree = 6378137.0 * std::numbers::pi / 180.0;

LatLon At(double east_m, double north_m) {
  return {kLat0 + north_m / kMetresPerDegree,
          kLon0 + east_m / (kMetresPerDegree * std::cos(kLat0 * std::numbers::pi / 180.0))};
}

Ring RingOf(std::initializer_list<std::pair<double, double>> xy) {
  Ring ring;
  for (const auto& [x, y] : xy) ring.push_back(At(x, y));
  return ring;
}

TEST(NormalizeRingTest, DropsClosingVertexAndDuplicates) {
  Ring ring = RingOf({{0, 0}, {10, 0}, {10, 0}, {10, 10}, {0, 10}, {0, 10}, {0, 0}});
  const RingCheck check = NormalizeRing(&ring, RingRole::kOuter);
  ASSERT_TRUE(check.ok()) << check.detail;
  EXPECT_EQ(ring.size(), 4u);
  EXPECT_NEAR(SignedRingAreaM2(ring), 100.0, 0.01);
}

TEST(NormalizeRingTest, OrientsOuterCounterClockwiseAndHolesClockwise) {
  Ring outer = RingOf({{0, 0}, {0, 10}, {10, 10}, {10, 0}});  // clockwise as given
  ASSERT_LT(SignedRingAreaM2(outer), 0.0);
  ASSERT_TRUE(NormalizeRing(&outer, RingRole::kOuter).ok());
  EXPECT_NEAR(SignedRingAreaM2(outer), 100.0, 0.01);

  Ring hole = RingOf({{2, 2}, {4, 2}, {4, 4}, {2, 4}});  // counter-clockwise as given
  ASSERT_TRUE(NormalizeRing(&hole, RingRole::kInner).ok());
  EXPECT_NEAR(SignedRingAreaM2(hole), -4.0, 0.01);

  Ring ccw = RingOf({{0, 0}, {10, 0}, {10, 10}});
  const Ring before = ccw;
  ASSERT_TRUE(NormalizeRing(&ccw, RingRole::kOuter).ok());
  EXPECT_EQ(ccw.front().lat, before.front().lat);  // already right: untouched
  EXPECT_EQ(ccw.back().lon, before.back().lon);
}

TEST(NormalizeRingTest, RejectsTooFewVertices) {
  Ring two = RingOf({{0, 0}, {10, 0}, {0, 0}});
  EXPECT_EQ(NormalizeRing(&two, RingRole::kOuter).problem, RingProblem::kTooFewVertices);
  Ring one = RingOf({{5, 5}, {5, 5}});
  EXPECT_EQ(NormalizeRing(&one, RingRole::kOuter).problem, RingProblem::kTooFewVertices);
  Ring empty;
  EXPECT_EQ(NormalizeRing(&empty, RingRole::kOuter).problem, RingProblem::kTooFewVertices);
}

TEST(NormalizeRingTest, RejectsZeroArea) {
  Ring collinear = RingOf({{0, 0}, {5, 0}, {10, 0}});
  EXPECT_EQ(NormalizeRing(&collinear, RingRole::kOuter).problem, RingProblem::kZeroArea);
  Ring tiny = RingOf({{0, 0}, {0.5, 0}, {0, 0.5}});  // 0.125 m^2
  const RingCheck check = NormalizeRing(&tiny, RingRole::kOuter);
  EXPECT_EQ(check.problem, RingProblem::kZeroArea);
  EXPECT_NE(check.detail.find("m^2"), std::string::npos);
  Ring tiny_ok = RingOf({{0, 0}, {0.5, 0}, {0, 0.5}});
  EXPECT_TRUE(NormalizeRing(&tiny_ok, RingRole::kOuter, 0.1).ok()) << "threshold is honoured";
}

TEST(NormalizeRingTest, RejectsSelfIntersections) {
  // A symmetric bowtie has zero signed area; it must still say "self-intersection".
  Ring bowtie = RingOf({{0, 0}, {10, 10}, {10, 0}, {0, 10}});
  const RingCheck check = NormalizeRing(&bowtie, RingRole::kOuter);
  EXPECT_EQ(check.problem, RingProblem::kSelfIntersection);
  EXPECT_NE(check.detail.find("edges"), std::string::npos);

  // Figure eight through one shared vertex (touching, not crossing).
  Ring eight = RingOf({{0, 0}, {5, 5}, {10, 0}, {10, 10}, {5, 5}, {0, 10}});
  EXPECT_EQ(NormalizeRing(&eight, RingRole::kOuter).problem, RingProblem::kSelfIntersection);

  // A spike: the boundary runs out to (15, 5) and straight back.
  Ring spike = RingOf({{0, 0}, {10, 0}, {10, 5}, {15, 5}, {12, 5}, {10, 6}, {10, 10}, {0, 10}});
  EXPECT_EQ(NormalizeRing(&spike, RingRole::kOuter).problem, RingProblem::kSelfIntersection);

  // Folding back onto the previous edge at the closing vertex.
  Ring fold = RingOf({{0, 0}, {10, 0}, {10, 10}, {0, 10}, {0, 12}});
  EXPECT_EQ(NormalizeRing(&fold, RingRole::kOuter).problem, RingProblem::kSelfIntersection);
}

TEST(NormalizeRingTest, AcceptsConcaveSimpleRings) {
  Ring u = RingOf({{0, 0}, {30, 0}, {30, 20}, {20, 20}, {20, 5}, {10, 5}, {10, 20}, {0, 20}});
  ASSERT_TRUE(NormalizeRing(&u, RingRole::kOuter).ok());
  EXPECT_NEAR(SignedRingAreaM2(u), 600.0 - 150.0, 0.05);
  EXPECT_FALSE(FindSelfIntersection(u).has_value());
}

TEST(NormalizeRingTest, RejectsInvalidCoordinates) {
  Ring nan = RingOf({{0, 0}, {10, 0}, {10, 10}});
  nan[1].lat = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(NormalizeRing(&nan, RingRole::kOuter).problem, RingProblem::kNonFiniteCoordinate);
  Ring out_of_range = {{91.0, 0.0}, {0.0, 1.0}, {1.0, 1.0}};
  EXPECT_EQ(NormalizeRing(&out_of_range, RingRole::kOuter).problem,
            RingProblem::kNonFiniteCoordinate);
}

TEST(NormalizeRingTest, LargeRingsAreCheap) {
  // 1999 vertices on a 200 m circle: simple, so the sweep must test every candidate pair.
  Ring circle;
  for (int i = 0; i < 1999; ++i) {
    const double a = 2.0 * std::numbers::pi * i / 1999.0;
    circle.push_back(At(200.0 * std::cos(a), 200.0 * std::sin(a)));
  }
  const auto start = std::chrono::steady_clock::now();
  const RingCheck check = NormalizeRing(&circle, RingRole::kOuter);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  EXPECT_TRUE(check.ok()) << check.detail;
  EXPECT_LT(ms, 50.0);
}

TEST(PolygonTest, ContainsRespectsHoles) {
  const std::vector<Ring> rings = {RingOf({{0, 0}, {10, 0}, {10, 10}, {0, 10}}),
                                   RingOf({{3, 3}, {3, 7}, {7, 7}, {7, 3}})};
  EXPECT_TRUE(PolygonContains(rings, At(1, 1)));
  EXPECT_FALSE(PolygonContains(rings, At(5, 5)));
  EXPECT_FALSE(PolygonContains(rings, At(11, 5)));
}

TEST(PolygonTest, RepresentativePointIsInsideConcaveShapesAndOutsideHoles) {
  // U shape: the centroid (15, ~11) lies in the notch, outside the polygon.
  const std::vector<Ring> u = {
      RingOf({{0, 0}, {30, 0}, {30, 20}, {20, 20}, {20, 5}, {10, 5}, {10, 20}, {0, 20}})};
  const std::optional<LatLon> p = RepresentativePoint(u);
  ASSERT_TRUE(p.has_value());
  EXPECT_TRUE(PolygonContains(u, *p));

  // Square with a big hole through the middle row.
  const std::vector<Ring> donut = {RingOf({{0, 0}, {10, 0}, {10, 10}, {0, 10}}),
                                   RingOf({{2, 2}, {2, 8}, {8, 8}, {8, 2}})};
  const std::optional<LatLon> q = RepresentativePoint(donut);
  ASSERT_TRUE(q.has_value());
  EXPECT_TRUE(PolygonContains(donut, *q));

  EXPECT_FALSE(RepresentativePoint({}).has_value());
}

}  // namespace
}  // namespace citypose
