#include "core/map/facade_index.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

namespace citypose {
namespace {

using Eigen::Vector2d;
constexpr double kInf = std::numeric_limits<double>::infinity();

Facade MakeFacade(const Vector2d& a, const Vector2d& b, double height, uint32_t building = 0) {
  Facade f;
  f.a = a;
  f.b = b;
  f.length_m = (b - a).norm();
  f.normal = Vector2d((b - a).y(), -(b - a).x()) / f.length_m;
  f.height_m = height;
  f.building = building;
  return f;
}

// A counter-clockwise polygon's façades.
void AddPolygon(const std::vector<Vector2d>& ring, double height, uint32_t building,
                std::vector<Facade>* out) {
  for (size_t i = 0; i < ring.size(); ++i) {
    out->push_back(MakeFacade(ring[i], ring[(i + 1) % ring.size()], height, building));
  }
}

std::vector<Vector2d> Box(double x0, double y0, double x1, double y1) {
  return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
}

FacadeIndex BuildOrDie(const std::vector<Facade>& facades, FacadeIndexOptions options = {}) {
  StatusOr<FacadeIndex> index = FacadeIndex::Build(facades, options);
  EXPECT_TRUE(index.ok()) << index.status().ToString();
  return std::move(index).value();
}

bool Before(const RayHit& p, const RayHit& q) {
  if (p.t != q.t) return p.t < q.t;
  if (p.front_facing != q.front_facing) return p.front_facing;
  return p.facade < q.facade;
}

// Every crossing in [0, t_max], ordered as the index orders them.
std::vector<RayHit> AllHitsBruteForce(const std::vector<Facade>& facades, const Vector2d& o,
                                      const Vector2d& d, double max_distance) {
  std::vector<RayHit> hits;
  const double t_max = max_distance / d.norm();
  for (uint32_t id = 0; id < facades.size(); ++id) {
    RayHit hit;
    if (!IntersectRaySegment(o, d, facades[id].a, facades[id].b, &hit.t, &hit.front_facing)) {
      continue;
    }
    if (hit.t < 0.0 || hit.t > t_max) continue;
    hit.facade = id;
    hits.push_back(hit);
  }
  std::sort(hits.begin(), hits.end(), Before);
  return hits;
}

TEST(FacadeIndex, HitsTheFrontOfABoxAtTheRightDistance) {
  std::vector<Facade> facades;
  AddPolygon(Box(10, -5, 20, 5), 12.0, 0, &facades);
  const FacadeIndex index = BuildOrDie(facades);
  const std::optional<RayHit> hit = index.FirstHit({0, 0}, {1, 0}, kInf);
  ASSERT_TRUE(hit.has_value());
  EXPECT_EQ(hit->facade, 3u);  // (10,5) -> (10,-5): the west wall
  EXPECT_DOUBLE_EQ(hit->distance_m, 10.0);
  EXPECT_TRUE(hit->front_facing);
  EXPECT_LT(facades[hit->facade].normal.dot(Vector2d(1, 0)), 0.0);  // looking against n
  EXPECT_NEAR((hit->point - Vector2d(10, 0)).norm(), 0.0, 1e-12);
  // Non-unit directions: t is in units of |d|, distance_m stays metres.
  const std::optional<RayHit> scaled = index.FirstHit({0, 0}, {4, 0}, kInf);
  ASSERT_TRUE(scaled.has_value());
  EXPECT_DOUBLE_EQ(scaled->t, 2.5);
  EXPECT_DOUBLE_EQ(scaled->distance_m, 10.0);
  // max_distance is in metres and inclusive.
  EXPECT_FALSE(index.FirstHit({0, 0}, {4, 0}, 9.999).has_value());
  EXPECT_TRUE(index.FirstHit({0, 0}, {4, 0}, 10.0).has_value());
  // Away from the box: nothing.
  EXPECT_FALSE(index.FirstHit({0, 0}, {-1, 0}, kInf).has_value());
  EXPECT_FALSE(index.FirstHit({0, 0}, {0, 1}, kInf).has_value());
}

TEST(FacadeIndex, RayFromInsideHitsABackFace) {
  std::vector<Facade> facades;
  AddPolygon(Box(0, 0, 10, 10), 12.0, 0, &facades);
  const FacadeIndex index = BuildOrDie(facades);
  const std::optional<RayHit> hit = index.FirstHit({5, 5}, {1, 0}, kInf);
  ASSERT_TRUE(hit.has_value());
  EXPECT_EQ(hit->facade, 1u);  // east wall from inside
  EXPECT_FALSE(hit->front_facing);
  EXPECT_DOUBLE_EQ(hit->distance_m, 5.0);
  EXPECT_EQ(index.BuildingContaining({5, 5}), std::optional<uint32_t>(0));
  EXPECT_EQ(index.BuildingContaining({-1, 5}), std::nullopt);
  EXPECT_EQ(index.BuildingContaining({11, 5}), std::nullopt);
  EXPECT_EQ(index.BuildingContaining({500, 5}), std::nullopt);  // outside the grid
}

TEST(FacadeIndex, OriginOnAWallHitsItAtZero) {
  std::vector<Facade> facades;
  AddPolygon(Box(0, 0, 10, 10), 12.0, 0, &facades);
  const FacadeIndex index = BuildOrDie(facades);
  const std::optional<RayHit> hit = index.FirstHit({0, 5}, {-1, 0.2}, kInf);
  ASSERT_TRUE(hit.has_value());
  EXPECT_EQ(hit->facade, 3u);
  EXPECT_EQ(hit->t, 0.0);
}

TEST(FacadeIndex, RayAlongAWallHitsTheCornerItGrazes) {
  std::vector<Facade> facades;
  AddPolygon(Box(0, 0, 10, 10), 12.0, 0, &facades);
  const FacadeIndex index = BuildOrDie(facades);
  // Along the south wall (0,0)->(10,0) from the west: the collinear wall itself is not hit,
  // the west wall is, at the shared corner (0, 0).
  const std::optional<RayHit> hit = index.FirstHit({-5, 0}, {1, 0}, kInf);
  ASSERT_TRUE(hit.has_value());
  EXPECT_EQ(hit->facade, 3u);
  EXPECT_DOUBLE_EQ(hit->distance_m, 5.0);
  // A lone segment is never hit by a ray along it.
  const FacadeIndex lone = BuildOrDie({MakeFacade({0, 0}, {10, 0}, 5)});
  EXPECT_FALSE(lone.FirstHit({-5, 0}, {1, 0}, kInf).has_value());
}

TEST(FacadeIndex, RayThroughAVertexCannotSlipBetweenItsFacades) {
  // A diamond: rays aimed exactly at its vertices from many directions always hit.
  std::vector<Facade> facades;
  AddPolygon({{0.3, -7.1}, {9.7, 0.2}, {0.1, 7.3}, {-8.9, 0.05}}, 10.0, 0, &facades);
  const FacadeIndex index = BuildOrDie(facades);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> angle(0.0, 2.0 * std::numbers::pi);
  int hits = 0;
  for (int i = 0; i < 2000; ++i) {
    const Facade& f = facades[static_cast<size_t>(i) % facades.size()];
    const double a = angle(rng);
    const Vector2d origin = f.a + 40.0 * Vector2d(std::cos(a), std::sin(a));
    const std::optional<RayHit> hit = index.FirstHit(origin, f.a - origin, kInf);
    ASSERT_TRUE(hit.has_value()) << i;
    EXPECT_LE(hit->distance_m, (f.a - origin).norm() * (1 + 1e-12));
    ++hits;
  }
  EXPECT_EQ(hits, 2000);
}

TEST(FacadeIndex, ExactTieAtAVertexPrefersTheFrontFace) {
  // Two adjacent boxes share the wall x = 10 (one wall per box, opposite directions). A ray from
  // outside at (10, 0) hits both walls' ends; the front-facing one wins.
  std::vector<Facade> facades;
  facades.push_back(MakeFacade({10, 0}, {10, 10}, 5, 0));  // normal (10, 0)-> +x... material left
  facades.push_back(MakeFacade({10, 10}, {10, 0}, 5, 1));
  const FacadeIndex index = BuildOrDie(facades);
  const std::optional<RayHit> hit = index.FirstHit({10, -5}, {0, 1}, kInf);
  // Collinear with both: neither is hit.
  EXPECT_FALSE(hit.has_value());
  const std::optional<RayHit> across = index.FirstHit({0, 5}, {1, 0}, kInf);
  ASSERT_TRUE(across.has_value());
  EXPECT_TRUE(across->front_facing);
  EXPECT_EQ(across->facade, 1u);  // normal of (10,10)->(10,0) is (-1, 0): faces the ray
}

TEST(FacadeIndex, VisibleIgnoresTheWallsAtTheTargetCorner) {
  std::vector<Facade> facades;
  AddPolygon(Box(10, 10, 20, 20), 12.0, 0, &facades);
  AddPolygon(Box(30, -5, 32, 5), 12.0, 1, &facades);
  const FacadeIndex index = BuildOrDie(facades);
  EXPECT_TRUE(index.Visible({0, 0}, {10, 10}));   // the near corner itself
  EXPECT_FALSE(index.Visible({0, 0}, {20, 20}));  // the far corner, behind the box
  EXPECT_TRUE(index.Visible({0, 0}, {20, 10}));   // a side corner: its walls meet the ray there
  EXPECT_FALSE(index.Visible({0, 0}, {40, 0}));   // through the second box
  EXPECT_TRUE(index.Visible({0, 0}, {0, 0}));     // degenerate: nothing in between
}

TEST(FacadeIndex, InvalidRaysHitNothing) {
  std::vector<Facade> facades;
  AddPolygon(Box(0, 0, 10, 10), 12.0, 0, &facades);
  const FacadeIndex index = BuildOrDie(facades);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(index.FirstHit({-5, 5}, {0, 0}, kInf).has_value());
  EXPECT_FALSE(index.FirstHit({-5, 5}, {nan, 1}, kInf).has_value());
  EXPECT_FALSE(index.FirstHit({nan, 5}, {1, 0}, kInf).has_value());
  EXPECT_FALSE(index.FirstHit({-5, 5}, {1, 0}, nan).has_value());
  EXPECT_FALSE(index.FirstHit({-5, 5}, {1, 0}, -1.0).has_value());
  EXPECT_FALSE(index.CastColumn({-5, 5}, {0, 0}, 1.6, kInf).nearest.has_value());
  const FacadeIndex empty;
  EXPECT_FALSE(empty.FirstHit({0, 0}, {1, 0}, kInf).has_value());
  EXPECT_EQ(empty.BuildingContaining({0, 0}), std::nullopt);
  const FacadeIndex built_empty = BuildOrDie({});
  EXPECT_FALSE(built_empty.FirstHit({0, 0}, {1, 0}, kInf).has_value());
}

TEST(FacadeIndex, RejectsBadOptionsAndFacades) {
  FacadeIndexOptions options;
  options.cell_size_m = -1;
  std::string why;
  EXPECT_FALSE(options.IsValid(&why));
  EXPECT_FALSE(why.empty());
  EXPECT_EQ(FacadeIndex::Build({}, options).status().code(), StatusCode::kInvalidArgument);
  std::vector<Facade> bad = {MakeFacade({0, 0}, {1, 0}, 5)};
  bad[0].b.x() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(FacadeIndex::Build(bad).status().code(), StatusCode::kInvalidArgument);
}

// A random city: non-overlapping random convex-ish polygons and some stray segments, plus a
// grid-aligned block whose walls lie exactly on cell borders.
struct RandomCity {
  std::vector<Facade> facades;
  std::vector<std::vector<Vector2d>> polygons;  // building slot = position
};

RandomCity MakeRandomCity(uint32_t seed) {
  RandomCity city;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  uint32_t slot = 0;
  for (int bx = 0; bx < 12; ++bx) {
    for (int by = 0; by < 12; ++by) {
      const Vector2d center(-150.0 + bx * 25.0 + 5.0 * unit(rng),
                            -150.0 + by * 25.0 + 5 * unit(rng));
      const int n = 3 + static_cast<int>(unit(rng) * 9);
      std::vector<Vector2d> ring;
      for (int k = 0; k < n; ++k) {
        const double a = 2.0 * std::numbers::pi * (k + 0.3 * unit(rng)) / n;
        const double r = 4.0 + 6.0 * unit(rng);
        ring.push_back(center + r * Vector2d(std::cos(a), std::sin(a)));
      }
      AddPolygon(ring, 3.0 + 60.0 * unit(rng), slot++, &city.facades);
      city.polygons.push_back(ring);
    }
  }
  // Pin the grid's corner: the bounding box starts at (-201, -201), so with the 1 m margin the
  // grid starts at (-202, -202) and, for 1 m and 4 m cells, the walls below (and the ray origins
  // of MakeRays case 3) lie exactly on cell borders.
  city.facades.push_back(MakeFacade({-201, -201}, {-200.5, -201}, 3.0, slot++));
  city.polygons.push_back({});
  for (int k = 0; k < 4; ++k) {
    std::vector<Vector2d> ring = Box(162.0 + 8 * k, -150.0 + 8 * k, 166.0 + 8 * k, -142.0 + 8 * k);
    AddPolygon(ring, 20.0 + k, slot++, &city.facades);
    city.polygons.push_back(ring);
  }
  return city;
}

void ExpectSameHit(const std::optional<RayHit>& got, const std::optional<RayHit>& want, int ray) {
  ASSERT_EQ(got.has_value(), want.has_value()) << "ray " << ray;
  if (!got) return;
  EXPECT_EQ(got->facade, want->facade) << "ray " << ray;
  EXPECT_EQ(got->t, want->t) << "ray " << ray;
  EXPECT_EQ(got->front_facing, want->front_facing) << "ray " << ray;
}

// Rays of every kind: random, axis-aligned, aimed at vertices, along edges, from cell borders.
struct Ray {
  Vector2d origin;
  Vector2d direction;
  double max_distance;
};

std::vector<Ray> MakeRays(const RandomCity& city, uint32_t seed, int count) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::uniform_real_distribution<double> coord(-200.0, 200.0);
  std::vector<Ray> rays;
  for (int i = 0; i < count; ++i) {
    Ray ray;
    ray.origin = {coord(rng), coord(rng)};
    const double a = 2.0 * std::numbers::pi * unit(rng);
    ray.direction = (0.1 + 5.0 * unit(rng)) * Vector2d(std::cos(a), std::sin(a));
    ray.max_distance = unit(rng) < 0.3 ? kInf : 300.0 * unit(rng);
    switch (i % 6) {
      case 0:  // axis-aligned
        ray.direction = (i % 12 == 0) ? Vector2d(unit(rng) < 0.5 ? -1 : 1, 0)
                                      : Vector2d(0, unit(rng) < 0.5 ? -1 : 1);
        break;
      case 1: {  // at a vertex
        const Facade& f = city.facades[static_cast<size_t>(unit(rng) * city.facades.size())];
        ray.direction = f.a - ray.origin;
        break;
      }
      case 2: {  // along an edge, from before its start
        const Facade& f = city.facades[static_cast<size_t>(unit(rng) * city.facades.size())];
        ray.direction = f.b - f.a;
        ray.origin = f.a - (1.0 + 20.0 * unit(rng)) * ray.direction;
        break;
      }
      case 3:  // from a cell border (integer multiple of 4 minus the margin)
        ray.origin = {-202.0 + 4.0 * std::round((coord(rng) + 200.0) / 4.0),
                      -202.0 + 4.0 * std::round((coord(rng) + 200.0) / 4.0)};
        if (i % 12 == 3) ray.direction = Vector2d(0, 1);  // along a cell border
        break;
      default:
        break;
    }
    rays.push_back(ray);
  }
  return rays;
}

class FacadeIndexExactness : public ::testing::TestWithParam<double> {};

TEST_P(FacadeIndexExactness, FirstHitEqualsBruteForce) {
  const RandomCity city = MakeRandomCity(11);
  FacadeIndexOptions options;
  options.cell_size_m = GetParam();
  const FacadeIndex index = BuildOrDie(city.facades, options);
  const std::vector<Ray> rays = MakeRays(city, 5, 6000);
  int hits = 0;
  for (size_t i = 0; i < rays.size(); ++i) {
    const Ray& r = rays[i];
    const std::optional<RayHit> got = index.FirstHit(r.origin, r.direction, r.max_distance);
    ExpectSameHit(got, index.FirstHitBruteForce(r.origin, r.direction, r.max_distance),
                  static_cast<int>(i));
    hits += got.has_value();
  }
  EXPECT_GT(hits, 2000);  // the test is not vacuous
}

TEST_P(FacadeIndexExactness, ForEachHitEqualsBruteForce) {
  const RandomCity city = MakeRandomCity(12);
  FacadeIndexOptions options;
  options.cell_size_m = GetParam();
  const FacadeIndex index = BuildOrDie(city.facades, options);
  const std::vector<Ray> rays = MakeRays(city, 6, 2000);
  for (size_t i = 0; i < rays.size(); ++i) {
    const Ray& r = rays[i];
    std::vector<RayHit> got;
    index.ForEachHit(r.origin, r.direction, r.max_distance, [&](const RayHit& hit) {
      got.push_back(hit);
      return true;
    });
    const std::vector<RayHit> want =
        AllHitsBruteForce(city.facades, r.origin, r.direction, r.max_distance);
    ASSERT_EQ(got.size(), want.size()) << "ray " << i;
    for (size_t k = 0; k < got.size(); ++k) {
      EXPECT_EQ(got[k].facade, want[k].facade) << "ray " << i << " hit " << k;
      EXPECT_EQ(got[k].t, want[k].t);
    }
  }
}

TEST_P(FacadeIndexExactness, CastColumnEqualsBruteForce) {
  const RandomCity city = MakeRandomCity(13);
  FacadeIndexOptions options;
  options.cell_size_m = GetParam();
  const FacadeIndex index = BuildOrDie(city.facades, options);
  const std::vector<Ray> rays = MakeRays(city, 7, 4000);
  for (size_t i = 0; i < rays.size(); ++i) {
    const Ray& r = rays[i];
    // Cameras at street level and above the roofs (then the far roof edges are the top).
    const double camera_height = (i % 5 == 0) ? 80.0 : 1.6;
    const ColumnCast got = index.CastColumn(r.origin, r.direction, camera_height, r.max_distance);
    const std::vector<RayHit> all =
        AllHitsBruteForce(city.facades, r.origin, r.direction, r.max_distance);
    ASSERT_EQ(got.nearest.has_value(), !all.empty()) << "ray " << i;
    if (all.empty()) {
      EXPECT_EQ(got.top_tan, -kInf);
      continue;
    }
    EXPECT_EQ(got.nearest->facade, all[0].facade) << "ray " << i;
    EXPECT_EQ(got.nearest->t, all[0].t);
    EXPECT_EQ(got.foot_tan, (city.facades[all[0].facade].min_height_m - camera_height) / all[0].t);
    double top = -kInf;
    for (const RayHit& hit : all) {
      top = std::max(top, (city.facades[hit.facade].height_m - camera_height) / hit.t);
    }
    EXPECT_EQ(got.top_tan, top) << "ray " << i;
    EXPECT_LE(got.num_hits, static_cast<int>(all.size()));
  }
}

TEST_P(FacadeIndexExactness, BuildingContainingEqualsPointInPolygon) {
  const RandomCity city = MakeRandomCity(14);
  FacadeIndexOptions options;
  options.cell_size_m = GetParam();
  const FacadeIndex index = BuildOrDie(city.facades, options);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> coord(-160.0, 180.0);
  int inside = 0;
  for (int i = 0; i < 4000; ++i) {
    const Vector2d p(coord(rng), coord(rng));
    std::optional<uint32_t> want;
    for (uint32_t slot = 0; slot < city.polygons.size() && !want; ++slot) {
      const auto& ring = city.polygons[slot];
      bool odd = false;
      for (size_t k = 0; k < ring.size(); ++k) {
        const Vector2d& a = ring[k];
        const Vector2d& b = ring[(k + 1) % ring.size()];
        if ((a.y() > p.y()) != (b.y() > p.y()) &&
            p.x() < a.x() + (p.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y())) {
          odd = !odd;
        }
      }
      if (odd) want = slot;
    }
    EXPECT_EQ(index.BuildingContaining(p), want) << p.transpose();
    inside += want.has_value();
  }
  EXPECT_GT(inside, 200);
}

TEST_P(FacadeIndexExactness, CastColumnsEqualsCastColumn) {
  const RandomCity city = MakeRandomCity(15);
  FacadeIndexOptions options;
  options.cell_size_m = GetParam();
  const FacadeIndex index = BuildOrDie(city.facades, options);
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::uniform_real_distribution<double> coord(-170.0, 170.0);
  int compared = 0;
  for (int camera = 0; camera < 60; ++camera) {
    Vector2d origin(coord(rng), coord(rng));
    if (camera % 10 == 0) origin = city.facades[static_cast<size_t>(camera)].a;    // on a corner
    if (camera % 10 == 1) origin = 0.5 * (city.facades[5].a + city.facades[5].b);  // on a wall
    const double yaw = 2.0 * std::numbers::pi * unit(rng);
    Vector2d forward(std::cos(yaw), std::sin(yaw));
    Vector2d right(std::sin(yaw), -std::cos(yaw));
    if (camera % 4 == 3) right = -right;                       // mirrored basis
    if (camera % 6 == 5) right = 1.3 * right + 0.2 * forward;  // skewed, longer
    if (camera % 8 == 7) forward *= 2.5;                       // non-unit: t is not depth
    // 16 columns: the pre-screen's sparse columns, which close before most façades are reached.
    const int width = camera % 3 == 0 ? 1024 : (camera % 3 == 1 ? 97 : 16);
    const double fx = 200.0 + 800.0 * unit(rng);
    std::vector<double> slopes;
    for (int u = 0; u < width; ++u) slopes.push_back((u - (width - 1) / 2.0) / fx);
    // Uneven spacing (equal angles, not equal pixels) and repeated slopes: CastColumns guesses
    // column bounds from the mean spacing and must stay exact when the guess is far off.
    if (camera % 9 == 3) {  // 1024 columns: far from even
      for (int u = 0; u < width; ++u) slopes[u] = std::tan(1.2 * (u - (width - 1) / 2.0) / width);
    }
    if (camera % 9 == 6) {
      for (int u = 0; u < width; ++u) slopes[u] = slopes[u / 3 * 3];
    }
    const double max_distance = camera % 5 == 0 ? kInf : 40.0 + 200.0 * unit(rng);
    const double camera_height = camera % 7 == 0 ? 70.0 : 1.6;
    std::vector<ColumnCast> got;
    index.CastColumns(origin, forward, right, slopes, camera_height, max_distance, &got);
    ASSERT_EQ(got.size(), slopes.size());
    for (size_t k = 0; k < slopes.size(); ++k) {
      const ColumnCast want =
          index.CastColumn(origin, forward + slopes[k] * right, camera_height, max_distance);
      ASSERT_EQ(got[k].nearest.has_value(), want.nearest.has_value())
          << "camera " << camera << " column " << k;
      EXPECT_EQ(got[k].top_tan, want.top_tan) << "camera " << camera << " column " << k;
      if (!want.nearest) continue;
      EXPECT_EQ(got[k].nearest->facade, want.nearest->facade) << camera << " " << k;
      EXPECT_EQ(got[k].nearest->t, want.nearest->t);
      EXPECT_EQ(got[k].foot_tan, want.foot_tan);
      ++compared;
    }
  }
  EXPECT_GT(compared, 10000);
  // Unsorted slopes or a degenerate basis: nothing is claimed.
  std::vector<ColumnCast> out;
  index.CastColumns({0, 0}, {1, 0}, {0, -1}, std::vector<double>{0.1, -0.1}, 1.6, kInf, &out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_FALSE(out[0].nearest.has_value());
  index.CastColumns({0, 0}, {1, 0}, {2, 0}, std::vector<double>{0.0}, 1.6, kInf, &out);
  EXPECT_FALSE(out[0].nearest.has_value());
}

// Slope sets the column-span guess cannot use (one column, all equal, a spacing whose inverse
// overflows) must still give CastColumn's answer per column, and never read outside `slopes`.
TEST_P(FacadeIndexExactness, CastColumnsHandlesDegenerateSlopeSets) {
  const RandomCity city = MakeRandomCity(16);
  FacadeIndexOptions options;
  options.cell_size_m = GetParam();
  const FacadeIndex index = BuildOrDie(city.facades, options);
  const std::vector<std::vector<double>> slope_sets = {
      {0.0}, {0.3}, std::vector<double>(50, 0.1), {0.0, 1e-310}, {-1e-310, 0.0, 1e-310}};
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> coord(-150.0, 150.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int hits = 0;
  for (int camera = 0; camera < 40; ++camera) {
    const Vector2d origin(coord(rng), coord(rng));
    const double yaw = 2.0 * std::numbers::pi * unit(rng);
    const Vector2d forward(std::cos(yaw), std::sin(yaw));
    const Vector2d right(std::sin(yaw), -std::cos(yaw));
    for (const std::vector<double>& slopes : slope_sets) {
      std::vector<ColumnCast> got;
      index.CastColumns(origin, forward, right, slopes, 1.6, 300.0, &got);
      ASSERT_EQ(got.size(), slopes.size());
      for (size_t k = 0; k < slopes.size(); ++k) {
        const ColumnCast want = index.CastColumn(origin, forward + slopes[k] * right, 1.6, 300.0);
        ASSERT_EQ(got[k].nearest.has_value(), want.nearest.has_value()) << camera << " " << k;
        EXPECT_EQ(got[k].top_tan, want.top_tan);
        if (!want.nearest) continue;
        EXPECT_EQ(got[k].nearest->facade, want.nearest->facade);
        EXPECT_EQ(got[k].nearest->t, want.nearest->t);
        ++hits;
      }
    }
  }
  EXPECT_GT(hits, 100);
  // A façade corner exactly on the first column's ray, with that overflowing spacing: the
  // guess would be 0 * inf.
  const Facade& f = city.facades[3];
  const Vector2d origin = f.a - Vector2d(10.0, 0.5);
  const Vector2d forward = f.a - origin;
  const Vector2d right(forward.y(), -forward.x());
  const std::vector<double> slopes = {0.0, 1e-310};
  std::vector<ColumnCast> got;
  index.CastColumns(origin, forward, right, slopes, 1.6, 300.0, &got);
  ASSERT_EQ(got.size(), 2u);
  for (size_t k = 0; k < 2; ++k) {
    const ColumnCast want = index.CastColumn(origin, forward + slopes[k] * right, 1.6, 300.0);
    ASSERT_EQ(got[k].nearest.has_value(), want.nearest.has_value());
    EXPECT_EQ(got[k].top_tan, want.top_tan);
  }
}

INSTANTIATE_TEST_SUITE_P(CellSizes, FacadeIndexExactness,
                         ::testing::Values(0.0 /* automatic */, 1.0, 4.0, 13.7, 64.0));

TEST(FacadeIndex, ForEachHitStopsWhenTheVisitorSaysSo) {
  std::vector<Facade> facades;
  for (int k = 0; k < 5; ++k)
    AddPolygon(Box(10.0 + 20 * k, -5, 20.0 + 20 * k, 5), 5 + k, k, &facades);
  const FacadeIndex index = BuildOrDie(facades);
  // "All façades up to the first one taller than 7 m": boxes 0..2 (front and back), then stop.
  std::vector<uint32_t> seen;
  index.ForEachHit({0, 0}, {1, 0}, kInf, [&](const RayHit& hit) {
    seen.push_back(hit.facade);
    return facades[hit.facade].height_m <= 7.0;
  });
  // Front and back of the 5, 6 and 7 m boxes, then the 8 m box's front, where it stopped.
  ASSERT_EQ(seen.size(), 7u);
  EXPECT_EQ(facades[seen.back()].height_m, 8.0);
}

TEST(FacadeIndex, CastColumnGivesTheUprightImageInterval) {
  // A 10 m wall at 20 m and a 40 m tower behind it at 60 m, camera at 1.6 m.
  std::vector<Facade> facades;
  AddPolygon(Box(20, -50, 30, 50), 10.0, 0, &facades);
  AddPolygon(Box(60, -50, 70, 50), 40.0, 1, &facades);
  const FacadeIndex index = BuildOrDie(facades);
  const ColumnCast column = index.CastColumn({0, 0}, {1, 0}, 1.6, kInf);
  ASSERT_TRUE(column.nearest.has_value());
  EXPECT_DOUBLE_EQ(column.nearest->distance_m, 20.0);
  EXPECT_DOUBLE_EQ(column.foot_tan, -1.6 / 20.0);
  EXPECT_DOUBLE_EQ(column.top_tan, (40.0 - 1.6) / 60.0);  // the tower shows over the wall
  EXPECT_EQ(facades[column.top_facade].building, 1u);
  EXPECT_NEAR(column.TopAngleRad(), std::atan(38.4 / 60.0), 1e-15);
  // A lower tower does not show: the wall's top is the interval's top.
  std::vector<Facade> low;
  AddPolygon(Box(20, -50, 30, 50), 10.0, 0, &low);
  AddPolygon(Box(60, -50, 70, 50), 15.0, 1, &low);
  const ColumnCast hidden = BuildOrDie(low).CastColumn({0, 0}, {1, 0}, 1.6, kInf);
  EXPECT_DOUBLE_EQ(hidden.top_tan, (10.0 - 1.6) / 20.0);
  // Depth-scaled direction (component 1 along the optical axis): t is depth.
  const Vector2d oblique = Vector2d(1.0, 0.5);  // x_n = 0.5 with the optical axis +x
  const ColumnCast scaled = index.CastColumn({0, 0}, oblique, 1.6, kInf);
  ASSERT_TRUE(scaled.nearest.has_value());
  EXPECT_DOUBLE_EQ(scaled.nearest->t, 20.0);
  EXPECT_DOUBLE_EQ(scaled.foot_tan, -1.6 / 20.0);
}

}  // namespace
}  // namespace citypose
