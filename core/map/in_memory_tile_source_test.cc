#include "core/map/in_memory_tile_source.h"

#include <gtest/gtest.h>

#include <set>
#include <thread>

#include "core/map/tile_test_util.h"
#include "core/map/tiling.h"

#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
#include <malloc.h>
#define CITYPOSE_CAN_MEASURE_HEAP 1
#endif

namespace citypose {
namespace {

TEST(InMemoryTileSourceTest, TilesEveryBuildingWhereverItTouches) {
  std::vector<Building> buildings = testing::MakeSyntheticCity(500, 2);
  std::reverse(buildings.begin(), buildings.end());
  auto source = InMemoryTileSource::Create(buildings);
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  const MapSummary& summary = (*source)->summary();
  EXPECT_EQ(summary.zoom, kDefaultTileZoom);
  EXPECT_EQ(summary.num_buildings, 500u);
  EXPECT_EQ(summary.num_tiles, (*source)->tile_ids().size());
  EXPECT_TRUE(std::is_sorted((*source)->tile_ids().begin(), (*source)->tile_ids().end()));
  size_t by_source = 0;
  for (size_t n : summary.height_sources) by_source += n;
  EXPECT_EQ(by_source, 500u);
  // buildings() is in index order.
  for (size_t i = 0; i < (*source)->buildings().size(); ++i) {
    EXPECT_EQ((*source)->buildings()[i].index, i);
  }

  std::map<uint32_t, std::set<TileId>> tiles_of;
  for (const TileId& id : (*source)->tile_ids()) {
    ASSERT_TRUE((*source)->HasTile(id));
    auto tile = (*source)->LoadTile(id);
    ASSERT_TRUE(tile.ok());
    EXPECT_EQ((*tile)->id, id);
    EXPECT_FALSE((*tile)->buildings.empty());
    for (const Building& b : (*tile)->buildings) {
      tiles_of[b.index].insert(id);
      EXPECT_TRUE(summary.bounds.Contains(b.rings[0][0]));
    }
  }
  ASSERT_EQ(tiles_of.size(), 500u);
  for (const Building& b : buildings) {
    const std::vector<TileId> expected = TilesTouchedBy(b, kDefaultTileZoom);
    EXPECT_EQ(std::vector<TileId>(tiles_of[b.index].begin(), tiles_of[b.index].end()), expected);
  }
}

TEST(InMemoryTileSourceTest, ZoomAndErrors) {
  InMemoryTileSourceOptions options;
  options.zoom = 15;
  auto source = InMemoryTileSource::Create(testing::MakeSyntheticCity(50, 1), options);
  ASSERT_TRUE(source.ok());
  EXPECT_EQ((*source)->summary().zoom, 15);
  for (const TileId& id : (*source)->tile_ids()) EXPECT_EQ(id.z, 15);
  EXPECT_EQ((*source)->LoadTile(TileId{15, 0, 0}).status().code(), StatusCode::kNotFound);
  EXPECT_FALSE((*source)->HasTile(TileId{15, 0, 0}));

  options.zoom = 23;
  std::string error;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_EQ(InMemoryTileSource::Create({}, options).status().code(), StatusCode::kInvalidArgument);
  auto bad = testing::MakeSyntheticCity(3, 1);
  bad[1].index = 0;
  EXPECT_EQ(InMemoryTileSource::Create(bad).status().code(), StatusCode::kInvalidArgument);

  auto empty = InMemoryTileSource::Create({});
  ASSERT_TRUE(empty.ok());
  EXPECT_EQ((*empty)->summary().num_tiles, 0u);
  EXPECT_TRUE((*empty)->summary().bounds.empty());
}

// Tile::ByteSize() is what the cache budget counts: it must match what the heap really spends.
TEST(TileByteSizeTest, MatchesTheHeap) {
#ifndef CITYPOSE_CAN_MEASURE_HEAP
  GTEST_SKIP() << "needs glibc malloc (not under a sanitizer)";
#else
  const std::vector<Building> buildings = testing::MakeSyntheticCity(2000, 4);
  // Measured on a fresh thread: its malloc arena and thread cache hold no freed chunks that the
  // copies could reuse without the arena's in-use total moving.
  size_t measured = 0, counted = 0;
  std::thread([&] {
    free(malloc(64));  // let the thread's arena come into being outside the measurement
    const struct mallinfo2 before = mallinfo2();
    auto tile = std::make_shared<Tile>();
    tile->buildings = buildings;  // copies: exact capacities, as the sources make them
    const struct mallinfo2 after = mallinfo2();
    // uordblks: arena chunks in use; hblkhd: chunks malloc served by mmap (large arrays).
    measured = (after.uordblks + after.hblkhd) - (before.uordblks + before.hblkhd);
    counted = tile->ByteSize();
  }).join();
  EXPECT_NEAR(static_cast<double>(counted) / static_cast<double>(measured), 1.0, 0.01)
      << "counted " << counted << " measured " << measured;
#endif
}

}  // namespace
}  // namespace citypose
