#include "core/map/tiling.h"

#include <gtest/gtest.h>

#include <random>
#include <set>

#include "core/geo/local_frame.h"
#include "core/map/tile_test_util.h"

namespace citypose {
namespace {

using testing::LatLonFromTileSpace;
using testing::MakeBuilding;
using testing::RingFromTileSpace;

constexpr int kZ = 17;
// A tile in Manhattan at z17 (any tile works; this one keeps the numbers realistic).
const TileId kBase = TileContaining({40.7203, -73.9890}, kZ);

// Tile-space points relative to kBase.
Ring Rel(const std::vector<std::pair<double, double>>& pts) {
  std::vector<std::pair<double, double>> abs;
  for (const auto& [u, v] : pts) abs.push_back({kBase.x + u, kBase.y + v});
  return RingFromTileSpace(abs, kZ);
}

TileId T(int dx, int dy) {
  return {kZ, kBase.x + static_cast<uint32_t>(dx), kBase.y + static_cast<uint32_t>(dy)};
}

TEST(TilesTouchedByTest, SmallBuildingInsideOneTile) {
  const Building b = MakeBuilding(0, {Rel({{0.4, 0.4}, {0.6, 0.4}, {0.6, 0.6}, {0.4, 0.6}})});
  EXPECT_EQ(TilesTouchedBy(b, kZ), std::vector<TileId>{T(0, 0)});
}

TEST(TilesTouchedByTest, BuildingOnATileCornerIsInFourTiles) {
  const Building b =
      MakeBuilding(0, {Rel({{0.99, 0.99}, {1.01, 0.99}, {1.01, 1.01}, {0.99, 1.01}})});
  EXPECT_EQ(TilesTouchedBy(b, kZ), (std::vector<TileId>{T(0, 0), T(0, 1), T(1, 0), T(1, 1)}));
}

TEST(TilesTouchedByTest, BuildingAcrossAnEdgeIsInTwoTiles) {
  const Building b = MakeBuilding(0, {Rel({{0.3, 0.98}, {0.5, 0.98}, {0.5, 1.02}, {0.3, 1.02}})});
  EXPECT_EQ(TilesTouchedBy(b, kZ), (std::vector<TileId>{T(0, 0), T(0, 1)}));
}

TEST(TilesTouchedByTest, ThinDiagonalBuildingOnlyInTheTilesItCrosses) {
  // A sliver along v = u + 0.3 from u = 0.1 to 4.6: it crosses (k, k) and (k, k+1) only, though
  // its bounding box spans 5 x 6 tiles.
  const Building b = MakeBuilding(0, {Rel({{0.1, 0.4}, {4.6, 4.9}, {4.6, 4.902}, {0.1, 0.402}})});
  std::vector<TileId> expected;
  for (int k = 0; k <= 4; ++k) {
    expected.push_back(T(k, k));
    if (k < 4) expected.push_back(T(k, k + 1));
  }
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(TilesTouchedBy(b, kZ), expected);
}

TEST(TilesTouchedByTest, BigBuildingIncludesInteriorTilesWithoutVertices) {
  // Covers 3 x 3 tiles; the centre tile has no vertex and no edge, only the inside test finds it.
  const Building b = MakeBuilding(0, {Rel({{0.5, 0.5}, {2.5, 0.5}, {2.5, 2.5}, {0.5, 2.5}})});
  std::vector<TileId> expected;
  for (int x = 0; x < 3; ++x)
    for (int y = 0; y < 3; ++y) expected.push_back(T(x, y));
  EXPECT_EQ(TilesTouchedBy(b, kZ), expected);
}

TEST(TilesTouchedByTest, TileInsideACourtyardIsNotTouched) {
  const Building b = MakeBuilding(0, {Rel({{0.5, 0.5}, {4.5, 0.5}, {4.5, 4.5}, {0.5, 4.5}}),
                                      Rel({{1.5, 1.5}, {1.5, 3.5}, {3.5, 3.5}, {3.5, 1.5}})});
  const std::vector<TileId> tiles = TilesTouchedBy(b, kZ);
  EXPECT_EQ(tiles.size(), 24u);
  EXPECT_FALSE(std::binary_search(tiles.begin(), tiles.end(), T(2, 2)));
  EXPECT_TRUE(std::binary_search(tiles.begin(), tiles.end(), T(1, 1)));
}

TEST(TilesTouchedByTest, ConcaveBuildingSkipsTheTileInItsNotch) {
  // An L: bottom row of three tiles plus the left column; tile (2, 0) is in the bbox only.
  const Building b = MakeBuilding(
      0, {Rel({{0.5, 0.5}, {0.9, 0.5}, {0.9, 1.5}, {2.5, 1.5}, {2.5, 1.9}, {0.5, 1.9}})});
  EXPECT_EQ(TilesTouchedBy(b, kZ), (std::vector<TileId>{T(0, 0), T(0, 1), T(1, 1), T(2, 1)}));
}

TEST(TilesTouchedByTest, EdgeOnATileBorderTouchesBothTiles) {
  // Closed tiles: a footprint whose west wall lies on x = 1 is also in the tile west of it.
  const Building b = MakeBuilding(0, {{LatLonFromTileSpace(kBase.x + 1.0, kBase.y + 0.2, kZ),
                                       LatLonFromTileSpace(kBase.x + 1.3, kBase.y + 0.2, kZ),
                                       LatLonFromTileSpace(kBase.x + 1.3, kBase.y + 0.4, kZ),
                                       LatLonFromTileSpace(kBase.x + 1.0, kBase.y + 0.4, kZ)}});
  const std::vector<TileId> tiles = TilesTouchedBy(b, kZ);
  EXPECT_TRUE(std::binary_search(tiles.begin(), tiles.end(), T(1, 0)));
  EXPECT_LE(tiles.size(), 2u);
}

TEST(TilesTouchedByTest, EmptyAndZoomEdgeCases) {
  EXPECT_TRUE(TilesTouchedBy(std::vector<Ring>{}, kZ).empty());
  EXPECT_TRUE(TilesTouchedBy(std::vector<Ring>{Ring{}}, kZ).empty());
  const Building b = testing::MakeBox(0, 40.72, -73.99, 0.0001, 0.0001);
  EXPECT_EQ(TilesTouchedBy(b, 0), (std::vector<TileId>{TileId{0, 0, 0}}));
  EXPECT_TRUE(TilesTouchedBy(b, -1).empty());
  EXPECT_TRUE(TilesTouchedBy(b, kMaxTileZoom + 1).empty());
  // A footprint at lon 180 stays in the last column rather than an invalid x = 2^z.
  const Building east = testing::MakeBox(0, 10.0, 179.9999, 0.0001, 0.0001);
  for (const TileId& id : TilesTouchedBy(east, kZ)) EXPECT_LT(id.x, 1u << kZ);
}

// Dense sampling can only under-approximate the set; every sample's tile must be in it, and
// every tile in it must be needed (some sample within a sliver of its border).
TEST(TilesTouchedByTest, AgreesWithDenseSamplingOnRandomPolygons) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    const double cu = 1.0 + 2.0 * unit(rng), cv = 1.0 + 2.0 * unit(rng);
    const double r = 0.1 + 1.2 * unit(rng);
    const int n = 3 + static_cast<int>(unit(rng) * 8);
    std::vector<std::pair<double, double>> pts;
    for (int k = 0; k < n; ++k) {
      const double a = 2.0 * std::numbers::pi * k / n;
      const double rr = r * (0.3 + 0.7 * unit(rng));
      pts.push_back({cu + rr * std::cos(a), cv + rr * std::sin(a)});
    }
    const std::vector<TileId> tiles = TilesTouchedBy(MakeBuilding(0, {Rel(pts)}), kZ);
    std::set<TileId> sampled;
    // Sample each (star-shaped) polygon along rays from its centre to each edge.
    for (int k = 0; k < n; ++k) {
      const auto& [au, av] = pts[k];
      const auto& [bu, bv] = pts[(k + 1) % n];
      for (int i = 0; i <= 60; ++i) {
        const double s = i / 60.0;
        const double eu = au + s * (bu - au), ev = av + s * (bv - av);
        for (int j = 0; j <= 60; ++j) {
          const double t = j / 60.0;
          const double u = cu + t * (eu - cu), v = cv + t * (ev - cv);
          sampled.insert(T(static_cast<int>(std::floor(u)), static_cast<int>(std::floor(v))));
        }
      }
    }
    for (const TileId& id : sampled) {
      EXPECT_TRUE(std::binary_search(tiles.begin(), tiles.end(), id))
          << "trial " << trial << " misses " << id.ToString();
    }
    // Sampling at this density can miss only a sliver corner; allow a tile or two.
    EXPECT_LE(tiles.size(), sampled.size() + 2) << "trial " << trial;
  }
}

TEST(ValidateMapBuildingsTest, RejectsBrokenMaps) {
  std::vector<Building> ok = testing::MakeSyntheticCity(5, 1);
  EXPECT_TRUE(ValidateMapBuildings(ok).ok());
  auto dup = ok;
  dup[3].index = 1;
  EXPECT_EQ(ValidateMapBuildings(dup).code(), StatusCode::kInvalidArgument);
  auto sparse = ok;
  sparse[4].index = 9;
  EXPECT_NE(ValidateMapBuildings(sparse).message().find("dense"), std::string::npos);
  auto bad_vertex = ok;
  bad_vertex[2].rings[0][1].lat = std::nan("");
  EXPECT_EQ(ValidateMapBuildings(bad_vertex).code(), StatusCode::kInvalidArgument);
  auto bad_height = ok;
  bad_height[0].height_m = INFINITY;
  EXPECT_EQ(ValidateMapBuildings(bad_height).code(), StatusCode::kInvalidArgument);
  auto tiny = ok;
  tiny[1].rings[0].resize(2);
  EXPECT_EQ(ValidateMapBuildings(tiny).code(), StatusCode::kInvalidArgument);
}

TEST(AssignBuildingsToTilesTest, EveryBuildingInEveryTileItTouches) {
  std::vector<Building> buildings = testing::MakeSyntheticCity(300, 3);
  std::reverse(buildings.begin(), buildings.end());  // positions != indices
  const auto tiles = AssignBuildingsToTiles(buildings, kZ);
  size_t refs = 0;
  for (const auto& [id, positions] : tiles) {
    refs += positions.size();
    for (size_t i = 1; i < positions.size(); ++i) {
      EXPECT_LT(buildings[positions[i - 1]].index, buildings[positions[i]].index);
    }
  }
  size_t expected_refs = 0;
  for (const Building& b : buildings) expected_refs += TilesTouchedBy(b, kZ).size();
  EXPECT_EQ(refs, expected_refs);
  EXPECT_GT(tiles.size(), 1u);
}

TEST(TilesWithinRadiusTest, SmallDiscInTheMiddleOfATile) {
  const LatLon c = LatLonFromTileSpace(kBase.x + 0.5, kBase.y + 0.5, kZ);
  EXPECT_EQ(TilesWithinRadius(c, 10.0, kZ), std::vector<TileId>{kBase});
  EXPECT_EQ(TilesWithinRadius(c, 0.0, kZ), std::vector<TileId>{kBase});
  EXPECT_EQ(TilesWithinRadius(c, -5.0, kZ), std::vector<TileId>{kBase});
  EXPECT_EQ(TilesWithinRadius(c, std::nan(""), kZ), std::vector<TileId>{kBase});
  EXPECT_TRUE(TilesWithinRadius({91.0, 0.0}, 10.0, kZ).empty());
}

TEST(TilesWithinRadiusTest, DiscNearACornerTouchesFourTiles) {
  const LatLon corner = TileNorthWest(kBase);
  const LatLon c{corner.lat - 0.000005, corner.lon + 0.000005};  // ~0.5 m inside kBase
  const std::vector<TileId> tiles = TilesWithinRadius(c, 3.0, kZ);
  EXPECT_EQ(tiles, (std::vector<TileId>{TileId{kZ, kBase.x - 1, kBase.y - 1},
                                        TileId{kZ, kBase.x - 1, kBase.y},
                                        TileId{kZ, kBase.x, kBase.y - 1}, kBase}));
}

// Every tile holding a point of the disc is returned, and every returned tile comes within the
// radius (plus the documented tolerance) of the centre.
TEST(TilesWithinRadiusTest, MatchesSampledDiscs) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int trial = 0; trial < 40; ++trial) {
    const LatLon c = LatLonFromTileSpace(kBase.x + 3.0 * unit(rng), kBase.y + 3.0 * unit(rng), kZ);
    const double r = 400.0 * unit(rng);
    const std::vector<TileId> tiles = TilesWithinRadius(c, r, kZ);
    ASSERT_TRUE(std::is_sorted(tiles.begin(), tiles.end()));
    const LocalEnuFrame frame(c);
    for (int i = 0; i < 400; ++i) {
      const double a = 2.0 * std::numbers::pi * unit(rng);
      const double d = r * std::sqrt(unit(rng)) * 0.999;
      const Wgs84Point p = frame.Wgs84FromEnu({d * std::cos(a), d * std::sin(a), 0.0});
      const TileId id = TileContaining({p.lat, p.lon}, kZ);
      EXPECT_TRUE(std::binary_search(tiles.begin(), tiles.end(), id)) << id.ToString();
    }
    for (const TileId& id : tiles) {
      const LatLon nw = TileNorthWest(id), se = TileSouthEast(id);
      const LatLon nearest{std::clamp(c.lat, se.lat, nw.lat), std::clamp(c.lon, nw.lon, se.lon)};
      EXPECT_LE(GeodesicDistanceM(c, nearest), r * 1.00001 + 0.02);
    }
  }
}

}  // namespace
}  // namespace citypose
