#include "core/map/city_map.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <numbers>
#include <random>
#include <set>
#include <thread>

#include "core/map/enu_projector.h"
#include "core/map/in_memory_tile_source.h"
#include "core/map/osm_import.h"
#include "core/map/tile_test_util.h"
#include "core/map/tiling.h"

namespace citypose {
namespace {

constexpr double kLat = 40.7203;
constexpr double kLon = -73.9890;

// Exact rings (no edge merging), so the brute force below and the query agree on distances.
CityMapOptions ExactOptions() {
  CityMapOptions options;
  options.local_map.min_edge_length_m = 0.0;
  options.local_map.collinear_tolerance_deg = 0.0;
  return options;
}

std::shared_ptr<InMemoryTileSource> MakeSource(std::vector<Building> buildings, int zoom) {
  InMemoryTileSourceOptions options;
  options.zoom = zoom;
  auto source = InMemoryTileSource::Create(std::move(buildings), options);
  EXPECT_TRUE(source.ok()) << source.status().ToString();
  return std::move(source).value();
}

CityMap MakeMap(std::shared_ptr<const TileSource> source,
                const CityMapOptions& options = ExactOptions()) {
  StatusOr<CityMap> map = CityMap::Create(std::move(source), options);
  EXPECT_TRUE(map.ok()) << map.status().ToString();
  return std::move(map).value();
}

// Indices of the buildings whose footprint comes within radius of center, over every building.
std::vector<uint32_t> BruteForce(const std::vector<Building>& buildings, const LatLon& center,
                                 double radius, bool skip_outlines_with_parts) {
  const EnuProjector projector(center);
  std::vector<uint32_t> out;
  for (const Building& b : buildings) {
    if (skip_outlines_with_parts && b.has_parts) continue;
    std::vector<std::vector<Eigen::Vector2d>> rings;
    for (const Ring& ring : b.rings) {
      auto& local = rings.emplace_back();
      for (const LatLon& p : ring) local.push_back(projector.Project(p));
    }
    if (DistanceToFootprint(Eigen::Vector2d::Zero(), rings) <= radius) out.push_back(b.index);
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<uint32_t> IndicesOf(const LocalMap& map) {
  std::vector<uint32_t> out;
  for (const LocalBuilding& b : map.buildings) out.push_back(b.index);
  return out;
}

TEST(CityMap, NeighbourhoodIsTheBruteForceSelectionWithoutDuplicates) {
  const std::vector<Building> buildings = testing::MakeSyntheticCity(600, 4, kLat, kLon);
  // Zoom 19 tiles are ~58 m wide, so most buildings straddle a border and appear in 2-4 tiles.
  const std::shared_ptr<InMemoryTileSource> source = MakeSource(buildings, 19);
  size_t copies = 0;
  for (const TileId& id : source->tile_ids()) copies += (*source->LoadTile(id))->buildings.size();
  ASSERT_GT(copies, buildings.size() * 3 / 2);  // the de-dup is really exercised
  const CityMap map = MakeMap(source);
  int checked = 0;
  for (const double radius : {20.0, 75.0, 150.0, 300.0}) {
    for (const LatLon center : {LatLon{kLat, kLon}, LatLon{kLat + 0.0011, kLon - 0.0017},
                                LatLon{kLat - 0.0023, kLon + 0.0004}}) {
      StatusOr<LocalMap> local = map.QueryNeighbourhood(center, radius);
      ASSERT_TRUE(local.ok()) << local.status().ToString();
      const std::vector<uint32_t> got = IndicesOf(*local);
      EXPECT_EQ(got, BruteForce(buildings, center, radius, true)) << radius;
      EXPECT_EQ(std::set<uint32_t>(got.begin(), got.end()).size(), got.size());
      EXPECT_EQ(local->frame.origin().lat, center.lat);
      EXPECT_EQ(local->frame.origin().lon, center.lon);
      for (const LocalBuilding& b : local->buildings) EXPECT_LE(b.distance_m, radius);
      EXPECT_EQ(local->index.num_facades(), local->facades.size());
      checked += static_cast<int>(got.size());
    }
  }
  EXPECT_GT(checked, 500);
  // A 150 m neighbourhood at the centre holds a realistic number of buildings.
  EXPECT_GT(map.QueryNeighbourhood({kLat, kLon}, 150.0)->buildings.size(), 50u);
}

TEST(CityMap, BuildingsWithinKeepsEveryBuildingInWgs84) {
  const std::vector<Building> buildings = testing::MakeSyntheticCity(400, 9, kLat, kLon);
  const CityMap map = MakeMap(MakeSource(buildings, 18));
  const LatLon center{kLat + 0.0004, kLon + 0.0006};
  StatusOr<std::vector<Building>> within = map.BuildingsWithin(center, 120.0);
  ASSERT_TRUE(within.ok()) << within.status().ToString();
  std::vector<uint32_t> got;
  for (const Building& b : *within) {
    got.push_back(b.index);
    EXPECT_EQ(b.rings.size(), buildings[b.index].rings.size());
    EXPECT_EQ(b.rings[0][0].lat, buildings[b.index].rings[0][0].lat);
    EXPECT_EQ(b.height_m, buildings[b.index].height_m);
  }
  EXPECT_EQ(got, BruteForce(buildings, center, 120.0, false));
  // Outlines with parts are in the overlay, not in the estimator's neighbourhood.
  std::vector<uint32_t> without_outlines;
  for (const Building& b : *within) {
    if (!b.has_parts) without_outlines.push_back(b.index);
  }
  const std::vector<uint32_t> estimator = IndicesOf(*map.QueryNeighbourhood(center, 120.0));
  EXPECT_EQ(estimator, without_outlines);
  for (uint32_t index : estimator) EXPECT_FALSE(buildings[index].has_parts);
}

TEST(CityMap, UncoveredPointsSayWhereTheCoverageIs) {
  const CityMap map = MakeMap(MakeSource(testing::MakeSyntheticCity(100, 1, kLat, kLon), 17));
  EXPECT_TRUE(map.Covers({kLat, kLon}));
  EXPECT_TRUE(map.CheckCoverage({kLat, kLon}).ok());
  // Just outside the buildings' bounds but within the margin: still covered.
  const LatLonBox& bounds = map.summary().bounds;
  EXPECT_TRUE(map.Covers({bounds.max_lat + 0.0005, kLon}));  // ~55 m north
  const Status far = map.CheckCoverage({48.8584, 2.2945});
  EXPECT_EQ(far.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(far.message().find("covers lat ["), std::string::npos) << far.message();
  EXPECT_NE(far.message().find("100 buildings"), std::string::npos) << far.message();
  EXPECT_NE(far.message().find("km outside"), std::string::npos) << far.message();
  EXPECT_FALSE(map.Covers({48.8584, 2.2945}));
  EXPECT_EQ(map.QueryNeighbourhood({48.8584, 2.2945}, 150).status().code(),
            StatusCode::kFailedPrecondition);
  StatusOr<std::vector<Building>> none = map.BuildingsWithin({48.8584, 2.2945}, 150);
  ASSERT_TRUE(none.ok());
  EXPECT_TRUE(none->empty());
  // Invalid input is the caller's error, not a coverage problem.
  EXPECT_EQ(map.CheckCoverage({91.0, 0.0}).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(map.QueryNeighbourhood({kLat, kLon}, 0.0).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(map.QueryNeighbourhood({kLat, kLon}, 1e6).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(map.QueryNeighbourhood({kLat, std::nan("")}, 150).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(map.BuildingsWithin({kLat, kLon}, -1).status().code(), StatusCode::kInvalidArgument);
}

TEST(CityMap, AnEmptyPatchInsideTheCoverageIsAnEmptyNeighbourhood) {
  // Two buildings 1 km apart: the middle is covered (inside the bounds) but has no tiles.
  std::vector<Building> buildings = {testing::MakeBox(0, kLat, kLon, 0.0001, 0.0001),
                                     testing::MakeBox(1, kLat + 0.009, kLon, 0.0001, 0.0001)};
  const CityMap map = MakeMap(MakeSource(buildings, 17));
  StatusOr<LocalMap> local = map.QueryNeighbourhood({kLat + 0.0045, kLon}, 50.0);
  ASSERT_TRUE(local.ok()) << local.status().ToString();
  EXPECT_TRUE(local->buildings.empty());
  EXPECT_FALSE(local->index.FirstHit({0, 0}, {1, 0}, 100).has_value());
}

// A source whose tiles are all damaged.
class DamagedSource final : public TileSource {
 public:
  explicit DamagedSource(std::shared_ptr<const TileSource> inner) : inner_(std::move(inner)) {}
  const MapSummary& summary() const override { return inner_->summary(); }
  const std::vector<TileId>& tile_ids() const override { return inner_->tile_ids(); }
  bool HasTile(const TileId& id) const override { return inner_->HasTile(id); }
  StatusOr<std::shared_ptr<const Tile>> LoadTile(const TileId& id) const override {
    return DataLossError("tile " + id.ToString() + ": checksum mismatch");
  }

 private:
  std::shared_ptr<const TileSource> inner_;
};

TEST(CityMap, DamagedTilesAreReportedNotSkipped) {
  auto source = std::make_shared<DamagedSource>(
      MakeSource(testing::MakeSyntheticCity(50, 3, kLat, kLon), 17));
  const CityMap map = MakeMap(source);
  EXPECT_EQ(map.QueryNeighbourhood({kLat, kLon}, 100).status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(map.BuildingsWithin({kLat, kLon}, 100).status().code(), StatusCode::kDataLoss);
}

TEST(CityMap, SharesACacheAndAnswersConcurrentQueriesAlike) {
  const std::vector<Building> buildings = testing::MakeSyntheticCity(900, 5, kLat, kLon);
  StatusOr<std::shared_ptr<TileCache>> cache = TileCache::Create(MakeSource(buildings, 18));
  ASSERT_TRUE(cache.ok());
  StatusOr<CityMap> created = CityMap::Create(*cache, ExactOptions());
  ASSERT_TRUE(created.ok());
  const CityMap map = *created;
  const CityMap copy = map;  // a handle: same cache
  EXPECT_EQ(copy.cache().get(), cache->get());

  std::vector<LatLon> centers;
  for (int i = 0; i < 16; ++i)
    centers.push_back({kLat + 0.0003 * (i % 4), kLon - 0.0004 * (i / 4)});
  std::vector<std::vector<uint32_t>> want;
  for (const LatLon& c : centers) want.push_back(BruteForce(buildings, c, 150.0, true));

  std::vector<std::thread> threads;
  std::atomic<int> mismatches{0};
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&, t] {
      for (int round = 0; round < 5; ++round) {
        for (size_t i = 0; i < centers.size(); ++i) {
          const CityMap& m = (t % 2 == 0) ? map : copy;
          StatusOr<LocalMap> local = m.QueryNeighbourhood(centers[(i + t) % centers.size()], 150);
          if (!local.ok() || IndicesOf(*local) != want[(i + t) % centers.size()]) ++mismatches;
        }
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  EXPECT_EQ(mismatches.load(), 0);
  const TileCacheStats stats = map.cache_stats();
  EXPECT_GT(stats.hits, stats.misses);
  EXPECT_LE(stats.loads, map.summary().num_tiles);  // each tile loaded once
}

TEST(CityMap, RejectsBadOptions) {
  CityMapOptions options;
  options.coverage_margin_m = -1;
  std::string why;
  EXPECT_FALSE(options.IsValid(&why));
  const auto source = MakeSource(testing::MakeSyntheticCity(10, 3, kLat, kLon), 17);
  EXPECT_EQ(CityMap::Create(source, options).status().code(), StatusCode::kInvalidArgument);
  options = {};
  options.local_map.min_edge_length_m = -1;
  EXPECT_EQ(CityMap::Create(source, options).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(CityMap::Create(std::shared_ptr<const TileSource>()).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(CityMap::Create(std::shared_ptr<TileCache>()).status().code(),
            StatusCode::kInvalidArgument);
}

// Real data: the Lower East Side extract (../shared/data/osm/), with its part/outline structure,
// shared party walls and courtyards.
TEST(CityMapRealData, LowerEastSideNeighbourhoodsAreConsistent) {
  const std::string path =
      std::string(CITYPOSE_SHARED_DATA_DIR) + "/osm/nyc-lower-east-side.osm.pbf";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not found (no ../shared/data)";
  StatusOr<ImportResult> imported = ImportOsmFile(path, ImportOptions{});
  ASSERT_TRUE(imported.ok()) << imported.status().ToString();
  const std::vector<Building>& buildings = imported->buildings;
  const std::shared_ptr<InMemoryTileSource> source = MakeSource(buildings, kDefaultTileZoom);
  const CityMap exact = MakeMap(source);
  const CityMap merged = MakeMap(source, CityMapOptions{});

  std::mt19937 rng(17);
  std::uniform_real_distribution<double> unit(0, 1);
  const LatLonBox& b = exact.summary().bounds;
  size_t facades = 0, outward_violations = 0, queries = 0, shared = 0, convex = 0;
  for (int i = 0; i < 25; ++i) {
    const LatLon c{b.min_lat + unit(rng) * (b.max_lat - b.min_lat),
                   b.min_lon + unit(rng) * (b.max_lon - b.min_lon)};
    StatusOr<LocalMap> local = exact.QueryNeighbourhood(c, 150.0);
    ASSERT_TRUE(local.ok()) << local.status().ToString();
    EXPECT_EQ(IndicesOf(*local), BruteForce(buildings, c, 150.0, true));
    ++queries;

    StatusOr<LocalMap> m = merged.QueryNeighbourhood(c, 150.0);
    ASSERT_TRUE(m.ok());
    // Normals point out of their own building: a step out along n leaves the footprint, a
    // step in enters it.
    for (const Facade& f : m->facades) {
      ++facades;
      EXPECT_GE(f.length_m, 0.3 * 0.999);
      const Eigen::Vector2d mid = 0.5 * (f.a + f.b);
      const auto& rings = m->buildings[f.building].rings;
      if (DistanceToFootprint(mid + 0.05 * f.normal, rings) == 0.0 ||
          DistanceToFootprint(mid - 0.05 * f.normal, rings) != 0.0) {
        ++outward_violations;
      }
    }
    for (const Corner& corner : m->corners) {
      shared += corner.shared;
      convex += corner.convex;
    }
    // Ray casts from the centre agree with the brute force.
    for (int r = 0; r < 200; ++r) {
      const double a = 2 * std::numbers::pi * unit(rng);
      const Eigen::Vector2d d(std::cos(a), std::sin(a));
      const Eigen::Vector2d o(20 * unit(rng) - 10, 20 * unit(rng) - 10);
      const std::optional<RayHit> got = m->index.FirstHit(o, d, 300.0);
      const std::optional<RayHit> want = m->index.FirstHitBruteForce(o, d, 300.0);
      ASSERT_EQ(got.has_value(), want.has_value());
      if (got) {
        EXPECT_EQ(got->facade, want->facade);
      }
    }
  }
  EXPECT_EQ(queries, 25u);
  EXPECT_GT(facades, 5000u);
  // Slivers thinner than 10 cm are the only way to fail the step test.
  EXPECT_LE(outward_violations, facades / 1000) << outward_violations << " of " << facades;
  // Manhattan blocks are rows of houses: many convex corners are on party walls.
  EXPECT_GT(shared, convex / 10);
}

}  // namespace
}  // namespace citypose
