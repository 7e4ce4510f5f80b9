#include "core/map/local_map.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

namespace citypose {
namespace {

using Eigen::Vector2d;

const LocalEnuFrame& Frame() {
  static const LocalEnuFrame* frame = new LocalEnuFrame(40.7203, -73.9890);
  return *frame;
}

Ring RingFromEnu(const std::vector<Vector2d>& points) {
  Ring ring;
  for (const Vector2d& p : points) {
    const Wgs84Point w = Frame().Wgs84FromEnu(Eigen::Vector3d(p.x(), p.y(), 0.0));
    ring.push_back({w.lat, w.lon});
  }
  return ring;
}

std::vector<Vector2d> Box(double x0, double y0, double x1, double y1) {
  return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};  // counter-clockwise
}

Building MakeBuilding(uint32_t index, std::vector<std::vector<Vector2d>> rings, double height,
                      double min_height = 0.0) {
  Building b;
  b.index = index;
  b.source_id = 100 + index;
  b.origin = BuildingOrigin::kSynthetic;
  for (const auto& ring : rings) b.rings.push_back(RingFromEnu(ring));
  b.height_m = height;
  b.min_height_m = min_height;
  return b;
}

LocalMap BuildOrDie(const std::vector<Building>& buildings, LocalMapOptions options = {}) {
  std::vector<const Building*> pointers;
  for (const Building& b : buildings) pointers.push_back(&b);
  StatusOr<LocalMap> map = BuildLocalMap(Frame(), pointers, options);
  EXPECT_TRUE(map.ok()) << map.status().ToString();
  return std::move(map).value();
}

Vector2d Centroid(const std::vector<Vector2d>& ring) {
  Vector2d c = Vector2d::Zero();
  for (const Vector2d& p : ring) c += p;
  return c / static_cast<double>(ring.size());
}

TEST(LocalMap, OuterRingNormalsPointOutOfTheBuilding) {
  const LocalMap map = BuildOrDie({MakeBuilding(7, {Box(10, 20, 30, 35)}, 18.0, 2.0)});
  ASSERT_EQ(map.buildings.size(), 1u);
  ASSERT_EQ(map.facades.size(), 4u);
  const LocalBuilding& b = map.buildings[0];
  EXPECT_EQ(b.index, 7u);
  EXPECT_EQ(b.source_id, 107);
  EXPECT_NEAR(b.distance_m, std::hypot(10.0, 20.0), 1e-6);
  const Vector2d center = Centroid(b.rings[0]);
  for (const Facade& f : map.facades) {
    EXPECT_NEAR(f.normal.norm(), 1.0, 1e-12);
    EXPECT_GT(f.normal.dot(0.5 * (f.a + f.b) - center), 0.0);
    EXPECT_NEAR(f.normal.dot(f.b - f.a), 0.0, 1e-9);
    EXPECT_NEAR(f.length_m, (f.b - f.a).norm(), 1e-12);
    EXPECT_EQ(f.height_m, 18.0);
    EXPECT_EQ(f.min_height_m, 2.0);
    EXPECT_EQ(f.building, 0u);
    EXPECT_EQ(f.ring, 0u);
  }
  // The south wall (10,20)->(30,20) faces south.
  EXPECT_NEAR((map.facades[0].a - Vector2d(10, 20)).norm(), 0.0, 1e-6);
  EXPECT_NEAR((map.facades[0].normal - Vector2d(0, -1)).norm(), 0.0, 1e-6);
  // ENU positions agree with GeographicLib.
  const Eigen::Vector3d exact = Frame().EnuFromWgs84(RingFromEnu({{10, 20}})[0]);
  EXPECT_NEAR((map.facades[0].a - exact.head<2>()).norm(), 0.0, 1e-6);
  // All four corners are convex, +90 degrees, with façades in and out linked.
  ASSERT_EQ(map.corners.size(), 4u);
  for (uint32_t i = 0; i < 4; ++i) {
    const Corner& c = map.corners[i];
    EXPECT_TRUE(c.convex);
    EXPECT_TRUE(c.IsSilhouetteCandidate());
    EXPECT_NEAR(c.turn_rad, std::numbers::pi / 2, 1e-6);
    EXPECT_EQ(c.facade_out, i);
    EXPECT_EQ(c.facade_in, (i + 3) % 4);
    EXPECT_NEAR((map.facades[c.facade_in].b - c.position).norm(), 0.0, 1e-12);
    EXPECT_NEAR((map.facades[c.facade_out].a - c.position).norm(), 0.0, 1e-12);
    EXPECT_EQ(c.height_m, 18.0);
  }
  // The index is built over the façades.
  const std::optional<RayHit> hit = map.index.FirstHit({0, 27}, {1, 0}, 100.0);
  ASSERT_TRUE(hit.has_value());
  EXPECT_NEAR(hit->distance_m, 10.0, 1e-6);
  EXPECT_TRUE(hit->front_facing);
}

TEST(LocalMap, HoleNormalsPointIntoTheCourtyardAndItsCornersAreNotSilhouettes) {
  std::vector<Vector2d> hole = Box(10, 10, 20, 20);
  std::reverse(hole.begin(), hole.end());  // clockwise, as building.h says holes are
  const LocalMap map = BuildOrDie({MakeBuilding(0, {Box(0, 0, 30, 30), hole}, 12.0)});
  ASSERT_EQ(map.buildings[0].rings.size(), 2u);
  ASSERT_EQ(map.facades.size(), 8u);
  EXPECT_EQ(map.stats.fixed_orientation, 0u);
  const Vector2d courtyard(15, 15);
  for (const Facade& f : map.facades) {
    if (f.ring != 1) continue;
    EXPECT_LT(f.normal.dot(0.5 * (f.a + f.b) - courtyard), 0.0);  // towards the centre
  }
  for (const Corner& c : map.corners) {
    const bool in_hole = map.facades[c.facade_out].ring == 1;
    EXPECT_EQ(c.convex, !in_hole);
  }
  // From the courtyard a wall is seen from its front; the map says the point is outside.
  const std::optional<RayHit> hit = map.index.FirstHit(courtyard, {1, 0}, 100.0);
  ASSERT_TRUE(hit.has_value());
  EXPECT_TRUE(hit->front_facing);
  EXPECT_NEAR(hit->distance_m, 5.0, 1e-6);
  EXPECT_EQ(map.index.BuildingContaining(courtyard), std::nullopt);
  EXPECT_EQ(map.index.BuildingContaining({5, 5}), std::optional<uint32_t>(0));
  EXPECT_NEAR(DistanceToFootprint(courtyard, map.buildings[0].rings), 5.0, 1e-6);
}

TEST(LocalMap, WrongWindingsAreFixed) {
  std::vector<Vector2d> outer = Box(0, 0, 30, 30);
  std::reverse(outer.begin(), outer.end());                // clockwise outer: wrong
  const std::vector<Vector2d> hole = Box(10, 10, 20, 20);  // counter-clockwise hole: wrong
  const LocalMap map = BuildOrDie({MakeBuilding(0, {outer, hole}, 12.0)});
  EXPECT_EQ(map.stats.fixed_orientation, 2u);
  EXPECT_GT(SignedArea2(map.buildings[0].rings[0]), 0.0);
  EXPECT_LT(SignedArea2(map.buildings[0].rings[1]), 0.0);
  for (const Facade& f : map.facades) {
    const Vector2d mid = 0.5 * (f.a + f.b);
    const double outward = f.normal.dot(mid - Vector2d(15, 15));
    EXPECT_EQ(outward > 0.0, f.ring == 0);
  }
}

TEST(LocalMap, LShapeHasOneConcaveCorner) {
  const LocalMap map =
      BuildOrDie({MakeBuilding(0, {{{0, 0}, {20, 0}, {20, 10}, {10, 10}, {10, 20}, {0, 20}}}, 9)});
  ASSERT_EQ(map.corners.size(), 6u);
  int concave = 0;
  for (const Corner& c : map.corners) {
    if (!c.convex) {
      ++concave;
      EXPECT_NEAR((c.position - Vector2d(10, 10)).norm(), 0.0, 1e-6);
      EXPECT_NEAR(c.turn_rad, -std::numbers::pi / 2, 1e-6);
    }
  }
  EXPECT_EQ(concave, 1);
}

TEST(LocalMap, TinyEdgesAndStraightVerticesAreMerged) {
  // A square whose (20, 0) corner is chamfered by a 0.1 m edge and whose north wall has an
  // intermediate vertex.
  const LocalMap map = BuildOrDie(
      {MakeBuilding(0, {{{0, 0}, {19.95, 0}, {20, 0.05}, {20, 20}, {10, 20}, {0, 20}}}, 9)});
  ASSERT_EQ(map.facades.size(), 4u);
  EXPECT_EQ(map.stats.removed_vertices, 2u);
  for (const Facade& f : map.facades) EXPECT_GT(f.length_m, 19.9);
  // The merged corner is the midpoint of the tiny edge.
  bool found = false;
  for (const Corner& c : map.corners) {
    if ((c.position - Vector2d(19.975, 0.025)).norm() < 1e-6) found = true;
  }
  EXPECT_TRUE(found);
  // With merging off every vertex stays.
  LocalMapOptions keep;
  keep.min_edge_length_m = 0.0;
  keep.collinear_tolerance_deg = 0.0;
  const LocalMap raw = BuildOrDie(
      {MakeBuilding(0, {{{0, 0}, {19.95, 0}, {20, 0.05}, {20, 20}, {10, 20}, {0, 20}}}, 9)}, keep);
  EXPECT_EQ(raw.facades.size(), 6u);
}

TEST(LocalMap, DegenerateFootprintsAreSkipped) {
  const LocalMap map = BuildOrDie({MakeBuilding(0, {{{0, 0}, {0.1, 0}, {0.1, 0.1}}}, 9),
                                   MakeBuilding(1, {Box(5, 5, 10, 10)}, 9)});
  EXPECT_EQ(map.stats.skipped_degenerate, 1u);
  ASSERT_EQ(map.buildings.size(), 1u);
  EXPECT_EQ(map.buildings[0].index, 1u);
}

TEST(LocalMap, OutlinesWithPartsAreSkipped) {
  Building outline = MakeBuilding(0, {Box(0, 0, 20, 20)}, 30);
  outline.has_parts = true;
  Building part = MakeBuilding(1, {Box(0, 0, 10, 20)}, 30);
  part.is_part = true;
  const LocalMap map = BuildOrDie({outline, part});
  ASSERT_EQ(map.buildings.size(), 1u);
  EXPECT_EQ(map.buildings[0].index, 1u);
  EXPECT_TRUE(map.buildings[0].is_part);
  EXPECT_EQ(map.stats.skipped_outlines_with_parts, 1u);
  LocalMapOptions keep;
  keep.skip_outlines_with_parts = false;
  EXPECT_EQ(BuildOrDie({outline, part}, keep).buildings.size(), 2u);
}

TEST(LocalMap, RadiusKeepsFootprintsThatReachIntoTheDisc) {
  LocalMapOptions options;
  options.radius_m = 150.0;
  const LocalMap map = BuildOrDie(
      {
          MakeBuilding(0, {Box(140, -5, 200, 5)}, 9),     // reaches in to 140 m: kept
          MakeBuilding(1, {Box(160, -5, 200, 5)}, 9),     // starts at 160 m: dropped
          MakeBuilding(2, {Box(-10, -10, 10, 10)}, 9),    // contains the origin: distance 0
          MakeBuilding(3, {Box(106, 106, 120, 120)}, 9),  // corner at 149.9 m
          MakeBuilding(4, {Box(107, 107, 120, 120)}, 9),  // corner at 151.3 m
      },
      options);
  std::vector<uint32_t> kept;
  for (const LocalBuilding& b : map.buildings) kept.push_back(b.index);
  EXPECT_EQ(kept, (std::vector<uint32_t>{0, 2, 3}));
  EXPECT_EQ(map.stats.skipped_outside_radius, 2u);
  EXPECT_EQ(map.buildings[1].distance_m, 0.0);
}

TEST(LocalMap, CornersWhereRowHousesMeetAreShared) {
  // Two row houses sharing the wall x = 10; the block's outer corners are silhouettes, the two
  // corners on the shared wall's ends are not (each house has them, convex in its own outline).
  const LocalMap map = BuildOrDie(
      {MakeBuilding(0, {Box(0, 0, 10, 15)}, 12), MakeBuilding(1, {Box(10, 0, 20, 15)}, 15)});
  int shared = 0;
  for (const Corner& c : map.corners) {
    const bool on_party_wall = std::abs(c.position.x() - 10.0) < 1e-6;
    EXPECT_EQ(c.shared, on_party_wall) << c.position.transpose();
    EXPECT_EQ(c.IsSilhouetteCandidate(), !on_party_wall);
    shared += c.shared;
  }
  EXPECT_EQ(shared, 4);
}

TEST(LocalMap, RejectsBadInput) {
  LocalMapOptions options;
  options.min_edge_length_m = -1;
  EXPECT_EQ(BuildLocalMap(Frame(), {}, options).status().code(), StatusCode::kInvalidArgument);
  options = {};
  options.radius_m = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(BuildLocalMap(Frame(), {}, options).status().code(), StatusCode::kInvalidArgument);
  Building bad = MakeBuilding(0, {Box(0, 0, 10, 10)}, 9);
  bad.rings[0][1].lat = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(BuildLocalMap(Frame(), {&bad}).status().code(), StatusCode::kInvalidArgument);
  // Null pointers and an empty list are fine.
  StatusOr<LocalMap> empty = BuildLocalMap(Frame(), {nullptr});
  ASSERT_TRUE(empty.ok());
  EXPECT_TRUE(empty->buildings.empty());
  EXPECT_FALSE(empty->index.FirstHit({0, 0}, {1, 0}, 10).has_value());
}

}  // namespace
}  // namespace citypose
