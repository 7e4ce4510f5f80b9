#include "core/map/tile_cache.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <latch>
#include <map>
#include <random>
#include <set>
#include <thread>

#include "core/map/in_memory_tile_source.h"
#include "core/map/tile_test_util.h"

namespace citypose {
namespace {

// A TileSource whose tiles are made to measure (a tile's size is set by its vertex count), with
// load counting, an optional delay to force overlapping loads, and injectable failures.
class CountingSource final : public TileSource {
 public:
  // tiles[i] has id (17, i, 0) and one building of vertices[i] vertices.
  explicit CountingSource(const std::vector<int>& vertices) {
    for (size_t i = 0; i < vertices.size(); ++i) {
      auto tile = std::make_shared<Tile>();
      tile->id = TileId{17, static_cast<uint32_t>(i), 0};
      Building b = testing::MakeBox(static_cast<uint32_t>(i), 40.0, -74.0, 1e-4, 1e-4);
      b.rings[0].resize(static_cast<size_t>(vertices[i]), LatLon{40.0, -74.0});
      b.rings[0].shrink_to_fit();
      tile->buildings.push_back(std::move(b));
      ids_.push_back(tile->id);
      tiles_[tile->id] = std::move(tile);
    }
    summary_.num_tiles = ids_.size();
  }

  const MapSummary& summary() const override { return summary_; }
  const std::vector<TileId>& tile_ids() const override { return ids_; }
  bool HasTile(const TileId& id) const override { return tiles_.contains(id); }
  StatusOr<std::shared_ptr<const Tile>> LoadTile(const TileId& id) const override {
    loads_.fetch_add(1);
    if (delay_ms_ > 0) std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms_));
    if (failures_left_.fetch_sub(1) > 0) {
      return DataLossError("map pack test.pack: tile " + id.ToString() + " is damaged");
    }
    // A fresh copy each time, as a pack reader returns, so identity tells loads apart.
    return std::shared_ptr<const Tile>(std::make_shared<Tile>(*tiles_.at(id)));
  }

  size_t TileBytes(size_t i) const { return tiles_.at(ids_[i])->ByteSize(); }
  int loads() const { return loads_.load(); }
  void set_delay_ms(int ms) { delay_ms_ = ms; }
  void fail_next(int n) { failures_left_.store(n); }

 private:
  MapSummary summary_;
  std::vector<TileId> ids_;
  std::map<TileId, std::shared_ptr<const Tile>> tiles_;
  mutable std::atomic<int> loads_{0};
  mutable std::atomic<int> failures_left_{0};
  int delay_ms_ = 0;
};

TileId Id(uint32_t i) { return {17, i, 0}; }

std::shared_ptr<TileCache> MakeCache(std::shared_ptr<const TileSource> source, size_t max_bytes) {
  TileCacheOptions options;
  options.max_bytes = max_bytes;
  StatusOr<std::shared_ptr<TileCache>> cache = TileCache::Create(std::move(source), options);
  EXPECT_TRUE(cache.ok()) << cache.status().ToString();
  return *cache;
}

TEST(TileCacheOptionsTest, Validates) {
  std::string error;
  EXPECT_TRUE(TileCacheOptions{}.IsValid(&error));
  TileCacheOptions zero;
  zero.max_bytes = 0;
  EXPECT_FALSE(zero.IsValid(&error));
  EXPECT_NE(error.find("max_bytes"), std::string::npos);
  auto source = std::make_shared<CountingSource>(std::vector<int>{4});
  EXPECT_EQ(TileCache::Create(source, zero).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(TileCache::Create(nullptr).status().code(), StatusCode::kInvalidArgument);
}

TEST(TileCacheTest, HitsMissesAndNotFound) {
  auto source = std::make_shared<CountingSource>(std::vector<int>{4, 4});
  auto cache = MakeCache(source, 1 << 20);
  auto a1 = cache->Get(Id(0));
  ASSERT_TRUE(a1.ok());
  auto a2 = cache->Get(Id(0));
  ASSERT_TRUE(a2.ok());
  EXPECT_EQ(a1->get(), a2->get());  // served from memory, not reloaded
  EXPECT_EQ(cache->Get(Id(7)).status().code(), StatusCode::kNotFound);
  const TileCacheStats s = cache->stats();
  EXPECT_EQ(s.hits, 1u);
  EXPECT_EQ(s.misses, 1u);
  EXPECT_EQ(s.loads, 1u);
  EXPECT_EQ(s.not_found, 1u);
  EXPECT_EQ(s.tiles, 1u);
  EXPECT_EQ(s.bytes, source->TileBytes(0));
  EXPECT_EQ(s.max_bytes, size_t{1} << 20);
  EXPECT_DOUBLE_EQ(s.HitRate(), 0.5);
  EXPECT_EQ(source->loads(), 1);
}

TEST(TileCacheTest, LruOrderIsExact) {
  auto source = std::make_shared<CountingSource>(std::vector<int>{8, 8, 8, 8, 8});
  const size_t tile = source->TileBytes(0);
  auto cache = MakeCache(source, 3 * tile);  // room for exactly three
  for (uint32_t i : {0u, 1u, 2u}) ASSERT_TRUE(cache->Get(Id(i)).ok());
  EXPECT_EQ(cache->ResidentTiles(), (std::vector<TileId>{Id(2), Id(1), Id(0)}));
  ASSERT_TRUE(cache->Get(Id(0)).ok());  // 0 becomes most recent; 1 is now the oldest
  EXPECT_EQ(cache->ResidentTiles(), (std::vector<TileId>{Id(0), Id(2), Id(1)}));
  ASSERT_TRUE(cache->Get(Id(3)).ok());  // evicts 1
  EXPECT_EQ(cache->ResidentTiles(), (std::vector<TileId>{Id(3), Id(0), Id(2)}));
  EXPECT_FALSE(cache->IsResident(Id(1)));
  ASSERT_TRUE(cache->Get(Id(1)).ok());  // evicts 2, reloads 1
  EXPECT_EQ(cache->ResidentTiles(), (std::vector<TileId>{Id(1), Id(3), Id(0)}));
  const TileCacheStats s = cache->stats();
  EXPECT_EQ(s.evictions, 2u);
  EXPECT_EQ(s.loads, 5u);
  EXPECT_EQ(s.hits, 1u);
  EXPECT_EQ(s.bytes, 3 * tile);
}

TEST(TileCacheTest, BudgetNeverExceededOverARandomWorkload) {
  std::mt19937 rng(5);
  std::vector<int> vertices;
  for (int i = 0; i < 60; ++i) vertices.push_back(3 + static_cast<int>(rng() % 400));
  auto source = std::make_shared<CountingSource>(vertices);
  size_t total = 0;
  for (size_t i = 0; i < vertices.size(); ++i) total += source->TileBytes(i);
  const size_t budget = total / 5;
  auto cache = MakeCache(source, budget);
  // Zipf-ish access: low ids are hot.
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int step = 0; step < 5000; ++step) {
    const auto i = static_cast<uint32_t>(std::pow(unit(rng), 2.0) * vertices.size());
    ASSERT_TRUE(cache->Get(Id(i)).ok());
    const TileCacheStats s = cache->stats();
    ASSERT_LE(s.bytes, budget) << "step " << step;
    size_t resident = 0;
    for (const TileId& id : cache->ResidentTiles()) resident += source->TileBytes(id.x);
    ASSERT_EQ(s.bytes, resident) << "step " << step;
    ASSERT_EQ(s.tiles, cache->ResidentTiles().size());
  }
  const TileCacheStats s = cache->stats();
  EXPECT_EQ(s.hits + s.misses, 5000u);
  EXPECT_EQ(s.loads, s.misses);
  EXPECT_GT(s.evictions, 0u);
  EXPECT_GT(s.hits, 0u);
  EXPECT_EQ(s.loads, s.tiles + s.evictions);  // every loaded tile is resident or was evicted
}

TEST(TileCacheTest, OversizedTileIsReturnedButNotKept) {
  auto source = std::make_shared<CountingSource>(std::vector<int>{4, 5000});
  auto cache = MakeCache(source, source->TileBytes(1) / 2);
  ASSERT_TRUE(cache->Get(Id(0)).ok());
  auto big = cache->Get(Id(1));
  ASSERT_TRUE(big.ok());
  EXPECT_EQ((*big)->buildings[0].rings[0].size(), 5000u);
  EXPECT_FALSE(cache->IsResident(Id(1)));
  EXPECT_TRUE(cache->IsResident(Id(0)));  // not evicted to make room for nothing
  const TileCacheStats s = cache->stats();
  EXPECT_EQ(s.oversized, 1u);
  EXPECT_EQ(s.evictions, 0u);
  EXPECT_LE(s.bytes, source->TileBytes(1) / 2);
}

TEST(TileCacheTest, TileStaysValidAfterEviction) {
  auto source = std::make_shared<CountingSource>(std::vector<int>{16, 16});
  auto cache = MakeCache(source, source->TileBytes(0));  // one tile fits
  std::shared_ptr<const Tile> held = *cache->Get(Id(0));
  ASSERT_TRUE(cache->Get(Id(1)).ok());
  EXPECT_FALSE(cache->IsResident(Id(0)));
  cache->Clear();
  EXPECT_EQ(cache->stats().bytes, 0u);
  EXPECT_EQ(held->id, Id(0));
  EXPECT_EQ(held->buildings.at(0).rings.at(0).size(), 16u);
}

TEST(TileCacheTest, SingleLoadUnderEightConcurrentReaders) {
  auto source = std::make_shared<CountingSource>(std::vector<int>{32});
  source->set_delay_ms(100);  // long enough that all eight arrive during the load
  auto cache = MakeCache(source, 1 << 20);
  constexpr int kThreads = 8;
  std::latch start(kThreads);
  std::vector<std::shared_ptr<const Tile>> got(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      start.arrive_and_wait();
      auto tile = cache->Get(Id(0));
      ASSERT_TRUE(tile.ok()) << tile.status().ToString();
      got[t] = *tile;
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(source->loads(), 1);
  for (int t = 1; t < kThreads; ++t) EXPECT_EQ(got[t].get(), got[0].get());
  const TileCacheStats s = cache->stats();
  EXPECT_EQ(s.loads, 1u);
  EXPECT_EQ(s.misses + s.hits, static_cast<uint64_t>(kThreads));
  EXPECT_EQ(s.coalesced + 1 + s.hits, static_cast<uint64_t>(kThreads));
  EXPECT_EQ(s.in_flight, 0u);
}

TEST(TileCacheTest, FailedLoadWakesAllWaitersAndIsNotCached) {
  auto source = std::make_shared<CountingSource>(std::vector<int>{32});
  source->set_delay_ms(100);
  source->fail_next(1);
  auto cache = MakeCache(source, 1 << 20);
  constexpr int kThreads = 8;
  std::latch start(kThreads);
  std::vector<Status> statuses(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      start.arrive_and_wait();
      statuses[t] = cache->Get(Id(0)).status();
    });
  }
  for (auto& th : threads) th.join();
  // Threads that arrived during the failing load share its error; a straggler arriving after it
  // would start a fresh (successful) load, so count rather than demand all eight.
  int failed = 0;
  for (const Status& s : statuses) {
    if (!s.ok()) {
      ++failed;
      EXPECT_EQ(s.code(), StatusCode::kDataLoss);
      EXPECT_NE(s.message().find("17/0/0"), std::string::npos) << s.message();
    }
  }
  EXPECT_GE(failed, 1);
  const TileCacheStats s = cache->stats();
  EXPECT_EQ(s.load_failures, 1u);
  EXPECT_EQ(static_cast<int>(s.loads + s.load_failures), source->loads());
  // The failure was not cached: the next Get loads again and succeeds.
  source->set_delay_ms(0);
  auto tile = cache->Get(Id(0));
  ASSERT_TRUE(tile.ok()) << tile.status().ToString();
  EXPECT_TRUE(cache->IsResident(Id(0)));
}

// Many threads, many tiles, a tight budget: what ThreadSanitizer runs to check the locking.
TEST(TileCacheTest, ConcurrentRandomWorkloadKeepsInvariants) {
  std::vector<int> vertices;
  for (int i = 0; i < 40; ++i) vertices.push_back(4 + (i * 37) % 200);
  auto source = std::make_shared<CountingSource>(vertices);
  source->set_delay_ms(1);
  size_t total = 0;
  for (size_t i = 0; i < vertices.size(); ++i) total += source->TileBytes(i);
  const size_t budget = total / 4;
  auto cache = MakeCache(source, budget);
  constexpr int kThreads = 8;
  std::atomic<bool> over_budget{false};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      std::mt19937 rng(100 + t);
      for (int i = 0; i < 300; ++i) {
        const auto id = Id(static_cast<uint32_t>(rng() % vertices.size()));
        auto tile = cache->Get(id);
        if (!tile.ok() || (*tile)->id != id) over_budget = true;
        if (cache->stats().bytes > budget) over_budget = true;
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_FALSE(over_budget.load());
  const TileCacheStats s = cache->stats();
  EXPECT_EQ(s.hits + s.misses, static_cast<uint64_t>(kThreads * 300));
  EXPECT_EQ(s.misses, s.loads + s.coalesced);
  EXPECT_EQ(static_cast<int>(s.loads), source->loads());
  EXPECT_EQ(s.loads, s.tiles + s.evictions);
}

TEST(TileCacheTest, WorksOverAnInMemorySource) {
  auto source = InMemoryTileSource::Create(testing::MakeSyntheticCity(200, 9));
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  auto cache = MakeCache(*source, 1 << 20);
  std::set<uint32_t> seen;
  for (const TileId& id : (*source)->tile_ids()) {
    auto tile = cache->Get(id);
    ASSERT_TRUE(tile.ok());
    for (const Building& b : (*tile)->buildings) seen.insert(b.index);
  }
  EXPECT_EQ(seen.size(), 200u);  // every building is in some tile
}

}  // namespace
}  // namespace citypose
