#include "core/map/map_pack.h"

#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <thread>

#include "core/map/in_memory_tile_source.h"
#include "core/map/tile_cache.h"
#include "core/map/tile_test_util.h"

namespace citypose {
namespace {

namespace fs = std::filesystem;

class MapPackTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("citypose_map_pack_test_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

  // A pack of a synthetic city and its bytes.
  std::string WritePack(const std::string& name, size_t buildings = 400) {
    const std::string path = Path(name);
    MapPackOptions options;
    options.sync = false;
    auto stats = WriteMapPack(path, testing::MakeSyntheticCity(buildings, 17), options);
    EXPECT_TRUE(stats.ok()) << stats.status().ToString();
    return path;
  }

  static std::string Read(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  static void Write(const std::string& path, const std::string& bytes) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
  // Rewrites the header/index CRC, for damage that must be caught by later checks.
  static void FixChecksum(std::string* bytes) {
    const uint64_t tiles = Get64(*bytes, 40);
    uLong crc = crc32(0, reinterpret_cast<const Bytef*>(bytes->data()), 188);
    crc = crc32(crc, reinterpret_cast<const Bytef*>(bytes->data() + 192),
                static_cast<uInt>(tiles * 24));
    for (int i = 0; i < 4; ++i) (*bytes)[188 + i] = static_cast<char>(crc >> (8 * i));
  }
  static uint64_t Get64(const std::string& b, size_t at) {
    uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= uint64_t{static_cast<uint8_t>(b[at + i])} << (8 * i);
    return v;
  }
  static void Put64(std::string* b, size_t at, uint64_t v) {
    for (int i = 0; i < 8; ++i) (*b)[at + i] = static_cast<char>(v >> (8 * i));
  }

  fs::path dir_;
};

TEST_F(MapPackTest, RoundTripMatchesTheInMemorySource) {
  const std::vector<Building> buildings = testing::MakeSyntheticCity(3000, 21);
  const std::string path = Path("city.cpmap");
  std::vector<std::pair<size_t, size_t>> progress;
  auto stats = WriteMapPack(path, buildings, MapPackOptions{}, [&](size_t done, size_t total) {
    progress.push_back({done, total});
  });
  ASSERT_TRUE(stats.ok()) << stats.status().ToString();
  auto memory = InMemoryTileSource::Create(buildings);
  ASSERT_TRUE(memory.ok());

  EXPECT_EQ(stats->summary.num_buildings, 3000u);
  EXPECT_EQ(stats->summary.num_tiles, (*memory)->tile_ids().size());
  EXPECT_EQ(stats->tile_ids, (*memory)->tile_ids());
  EXPECT_EQ(stats->file_bytes, fs::file_size(path));
  EXPECT_EQ(stats->file_bytes, stats->header_bytes + stats->index_bytes + stats->payload_bytes);
  ASSERT_EQ(progress.size(), stats->summary.num_tiles);
  EXPECT_EQ(progress.back(), std::make_pair(progress.size(), progress.size()));
  uint64_t sum = 0;
  for (uint32_t b : stats->tile_bytes) sum += b;
  EXPECT_EQ(sum, stats->payload_bytes);
  // Nothing but the pack is left in the directory (the temporary file was renamed).
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 1);

  auto reader = MapPackReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  const MapSummary& s = (*reader)->summary();
  const MapSummary& m = (*memory)->summary();
  EXPECT_EQ(s.zoom, m.zoom);
  EXPECT_EQ(s.num_buildings, m.num_buildings);
  EXPECT_EQ(s.num_tiles, m.num_tiles);
  EXPECT_EQ(s.height_sources, m.height_sources);
  EXPECT_EQ(s.bounds.min_lat, m.bounds.min_lat);
  EXPECT_EQ(s.bounds.max_lon, m.bounds.max_lon);
  EXPECT_EQ((*reader)->tile_ids(), (*memory)->tile_ids());
  EXPECT_EQ((*reader)->num_building_refs(), stats->num_building_refs);
  EXPECT_TRUE((*reader)->VerifyAllTiles().ok());

  std::set<uint32_t> seen;
  size_t memory_bytes = 0;
  for (const TileId& id : (*reader)->tile_ids()) {
    auto from_pack = (*reader)->LoadTile(id);
    ASSERT_TRUE(from_pack.ok()) << from_pack.status().ToString();
    const Tile& a = **from_pack;
    const Tile& b = **(*memory)->LoadTile(id);
    ASSERT_EQ(a.buildings.size(), b.buildings.size());
    memory_bytes += a.ByteSize();
    for (size_t i = 0; i < a.buildings.size(); ++i) {
      // The synthetic city is on OSM's 1e-7 grid with cm heights: the round trip is exact.
      EXPECT_EQ(a.buildings[i].index, b.buildings[i].index);
      EXPECT_EQ(a.buildings[i].source_id, b.buildings[i].source_id);
      EXPECT_EQ(a.buildings[i].height_m, b.buildings[i].height_m);
      EXPECT_EQ(a.buildings[i].min_height_m, b.buildings[i].min_height_m);
      EXPECT_EQ(a.buildings[i].is_part, b.buildings[i].is_part);
      ASSERT_EQ(a.buildings[i].rings.size(), b.buildings[i].rings.size());
      for (size_t r = 0; r < a.buildings[i].rings.size(); ++r) {
        const Ring& ra = a.buildings[i].rings[r];
        const Ring& rb = b.buildings[i].rings[r];
        ASSERT_EQ(ra.size(), rb.size());
        for (size_t v = 0; v < ra.size(); ++v) {
          EXPECT_EQ(ra[v].lat, rb[v].lat);
          EXPECT_EQ(ra[v].lon, rb[v].lon);
        }
      }
      seen.insert(a.buildings[i].index);
    }
  }
  EXPECT_EQ(seen.size(), 3000u);
  EXPECT_FALSE((*reader)->HasTile(TileId{17, 0, 0}));
  EXPECT_EQ((*reader)->LoadTile(TileId{17, 0, 0}).status().code(), StatusCode::kNotFound);

  std::printf(
      "pack: %zu buildings, %zu tiles, %zu building-in-tile refs, %llu bytes (%.1f bytes per "
      "building, %.1f per ref); decoded in memory: %.1f bytes per ref\n",
      stats->summary.num_buildings, stats->summary.num_tiles, stats->num_building_refs,
      static_cast<unsigned long long>(stats->file_bytes), stats->BytesPerBuilding(),
      static_cast<double>(stats->payload_bytes) / static_cast<double>(stats->num_building_refs),
      static_cast<double>(memory_bytes) / static_cast<double>(stats->num_building_refs));
}

TEST_F(MapPackTest, EmptyMapRoundTrips) {
  const std::string path = Path("empty.cpmap");
  auto stats = WriteMapPack(path, {});
  ASSERT_TRUE(stats.ok());
  EXPECT_EQ(stats->file_bytes, 192u);
  auto reader = MapPackReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  EXPECT_EQ((*reader)->summary().num_tiles, 0u);
  EXPECT_TRUE((*reader)->summary().bounds.empty());
}

TEST_F(MapPackTest, FailedWriteLeavesTheOldPackAndNoTemporaryFile) {
  const std::string path = WritePack("city.cpmap");
  const std::string before = Read(path);
  auto bad = testing::MakeSyntheticCity(10, 1);
  bad[3].index = 0;
  EXPECT_EQ(WriteMapPack(path, bad).status().code(), StatusCode::kInvalidArgument);
  MapPackOptions zoom;
  zoom.zoom = 30;
  EXPECT_EQ(WriteMapPack(path, {}, zoom).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(Read(path), before);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 1);
  EXPECT_EQ(WriteMapPack(Path("no/such/dir/x.cpmap"), {}).status().code(),
            StatusCode::kFailedPrecondition);
  // Overwriting an existing pack works (and a reader that had it open keeps its old file).
  auto reader = MapPackReader::Open(path);
  ASSERT_TRUE(reader.ok());
  ASSERT_TRUE(WriteMapPack(path, testing::MakeSyntheticCity(50, 2)).ok());
  EXPECT_EQ((*reader)->summary().num_buildings, 400u);
  EXPECT_TRUE((*reader)->VerifyAllTiles().ok());
  EXPECT_EQ((*MapPackReader::Open(path))->summary().num_buildings, 50u);
}

TEST_F(MapPackTest, MissingEmptyAndForeignFilesAreRefusedClearly) {
  auto missing = MapPackReader::Open(Path("nope.cpmap"));
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("nope.cpmap"), std::string::npos);

  Write(Path("empty.cpmap"), "");
  auto empty = MapPackReader::Open(Path("empty.cpmap"));
  EXPECT_EQ(empty.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(empty.status().message().find("empty"), std::string::npos);

  Write(Path("city.osm"), "<?xml version='1.0'?><osm version='0.6'></osm>\n");
  auto foreign = MapPackReader::Open(Path("city.osm"));
  EXPECT_EQ(foreign.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(foreign.status().message().find("not a citypose map pack"), std::string::npos);

  EXPECT_EQ(MapPackReader::Open(dir_.string()).status().code(), StatusCode::kInvalidArgument);
}

TEST_F(MapPackTest, UnsupportedVersionIsRefused) {
  const std::string path = WritePack("city.cpmap");
  std::string bytes = Read(path);
  bytes[8] = 2;  // format version 2, from some future build
  Write(path, bytes);
  auto reader = MapPackReader::Open(path);
  EXPECT_EQ(reader.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(reader.status().message().find("format version 2"), std::string::npos)
      << reader.status().message();
}

TEST_F(MapPackTest, EveryTruncationIsRefused) {
  const std::string path = WritePack("city.cpmap", 60);
  const std::string bytes = Read(path);
  const std::string cut = Path("cut.cpmap");
  for (size_t n = 0; n < bytes.size(); n += (n < 200 ? 1 : 131)) {
    Write(cut, bytes.substr(0, n));
    auto reader = MapPackReader::Open(cut);
    ASSERT_FALSE(reader.ok()) << n << " bytes";
    EXPECT_EQ(reader.status().code(), StatusCode::kDataLoss) << reader.status().message();
  }
  Write(cut, bytes.substr(0, bytes.size() - 1));
  auto reader = MapPackReader::Open(cut);
  EXPECT_NE(reader.status().message().find("truncated"), std::string::npos);
  Write(cut, bytes + "x");
  EXPECT_NE(MapPackReader::Open(cut).status().message().find("trailing"), std::string::npos);
}

TEST_F(MapPackTest, EveryFlippedHeaderByteAndRandomIndexDamageIsRefused) {
  const std::string path = WritePack("city.cpmap", 200);
  const std::string bytes = Read(path);
  const std::string bad = Path("bad.cpmap");
  for (size_t i = 0; i < 192; ++i) {
    std::string damaged = bytes;
    damaged[i] ^= 0x01;
    Write(bad, damaged);
    auto reader = MapPackReader::Open(bad);
    ASSERT_FALSE(reader.ok()) << "header byte " << i;
  }
  const uint64_t tiles = Get64(bytes, 40);
  std::mt19937 rng(3);
  for (int round = 0; round < 100; ++round) {
    std::string damaged = bytes;
    damaged[192 + rng() % (tiles * 24)] ^= static_cast<char>(1 + rng() % 255);
    Write(bad, damaged);
    auto reader = MapPackReader::Open(bad);
    ASSERT_FALSE(reader.ok());
    EXPECT_EQ(reader.status().code(), StatusCode::kDataLoss);
    EXPECT_NE(reader.status().message().find("checksum mismatch"), std::string::npos);
  }
}

TEST_F(MapPackTest, OffsetsOutsideTheFileAreRefusedEvenWithAValidChecksum) {
  const std::string path = WritePack("city.cpmap", 100);
  std::string bytes = Read(path);
  const std::string bad = Path("bad.cpmap");
  // First tile's offset pointed past the end, checksum recomputed so only the range check can
  // catch it.
  Put64(&bytes, 192 + 8, bytes.size() + 1000);
  FixChecksum(&bytes);
  Write(bad, bytes);
  auto reader = MapPackReader::Open(bad);
  EXPECT_EQ(reader.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(reader.status().message().find("outside the payload"), std::string::npos)
      << reader.status().message();
  // Pointing into the header is just as wrong.
  bytes = Read(path);
  Put64(&bytes, 192 + 8, 10);
  FixChecksum(&bytes);
  Write(bad, bytes);
  EXPECT_NE(MapPackReader::Open(bad).status().message().find("outside the payload"),
            std::string::npos);
  // An absurd tile count cannot make Open allocate: it is checked against the file size.
  bytes = Read(path);
  Put64(&bytes, 40, uint64_t{1} << 60);
  Write(bad, bytes);
  EXPECT_EQ(MapPackReader::Open(bad).status().code(), StatusCode::kDataLoss);
}

TEST_F(MapPackTest, DamagedPayloadIsDataLossNamingTheTile) {
  const std::string path = WritePack("city.cpmap", 400);
  auto good = MapPackReader::Open(path);
  ASSERT_TRUE(good.ok());
  const TileId victim = (*good)->tile_ids()[2];
  std::string bytes = Read(path);
  // Index entry 2's payload offset, then flip a byte in the middle of that payload.
  const uint64_t offset = Get64(bytes, 192 + 2 * 24 + 8);
  const uint32_t size = static_cast<uint32_t>(Get64(bytes, 192 + 2 * 24 + 16) & 0xffffffff);
  bytes[offset + size / 2] ^= 0x10;
  const std::string bad = Path("bad.cpmap");
  Write(bad, bytes);
  auto reader = MapPackReader::Open(bad);
  ASSERT_TRUE(reader.ok()) << "payload damage is found when the tile is loaded";
  auto tile = (*reader)->LoadTile(victim);
  ASSERT_FALSE(tile.ok());
  EXPECT_EQ(tile.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(tile.status().message().find(victim.ToString()), std::string::npos);
  EXPECT_NE(tile.status().message().find("checksum mismatch"), std::string::npos);
  EXPECT_TRUE((*reader)->LoadTile((*reader)->tile_ids()[0]).ok());  // other tiles still load
  EXPECT_EQ((*reader)->VerifyAllTiles().code(), StatusCode::kDataLoss);

  // Through the cache, the failure reaches the caller and is not cached as a tile.
  auto cache = TileCache::Create(*reader);
  ASSERT_TRUE(cache.ok());
  EXPECT_EQ((*cache)->Get(victim).status().code(), StatusCode::kDataLoss);
  EXPECT_FALSE((*cache)->IsResident(victim));
  EXPECT_EQ((*cache)->stats().load_failures, 1u);
}

TEST_F(MapPackTest, ConcurrentReadsThroughTheCache) {
  const std::string path = WritePack("city.cpmap", 2000);
  auto reader = MapPackReader::Open(path);
  ASSERT_TRUE(reader.ok());
  TileCacheOptions options;
  options.max_bytes = 64 << 10;  // small: forces evictions and reloads
  auto cache = TileCache::Create(*reader, options);
  ASSERT_TRUE(cache.ok());
  const std::vector<TileId>& ids = (*reader)->tile_ids();
  std::atomic<int> errors{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&, t] {
      std::mt19937 rng(t);
      for (int i = 0; i < 200; ++i) {
        const TileId& id = ids[rng() % ids.size()];
        auto tile = (*cache)->Get(id);
        if (!tile.ok() || (*tile)->id != id || (*tile)->buildings.empty()) ++errors;
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(errors.load(), 0);
  EXPECT_LE((*cache)->stats().bytes, options.max_bytes);
}

}  // namespace
}  // namespace citypose
