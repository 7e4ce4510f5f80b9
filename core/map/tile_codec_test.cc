#include "core/map/tile_codec.h"

#include <gtest/gtest.h>

#include <limits>
#include <random>

#include "core/map/in_memory_tile_source.h"
#include "core/map/tile_test_util.h"

namespace citypose {
namespace {

std::string Encode(const Tile& tile) {
  std::string bytes;
  const Status status = EncodeTile(tile, &bytes);
  EXPECT_TRUE(status.ok()) << status.ToString();
  return bytes;
}

// The tiles of a synthetic city (coordinates on the 1e-7 degree grid, heights in cm, like OSM).
std::vector<std::shared_ptr<const Tile>> CityTiles(size_t buildings, uint32_t seed) {
  auto source = InMemoryTileSource::Create(testing::MakeSyntheticCity(buildings, seed));
  EXPECT_TRUE(source.ok());
  std::vector<std::shared_ptr<const Tile>> tiles;
  for (const TileId& id : (*source)->tile_ids()) tiles.push_back(*(*source)->LoadTile(id));
  return tiles;
}

void ExpectSameTile(const Tile& a, const Tile& b, double coord_tol, double height_tol) {
  ASSERT_EQ(a.id, b.id);
  ASSERT_EQ(a.buildings.size(), b.buildings.size());
  for (size_t i = 0; i < a.buildings.size(); ++i) {
    const Building& x = a.buildings[i];
    const Building& y = b.buildings[i];
    EXPECT_EQ(x.index, y.index);
    EXPECT_EQ(x.source_id, y.source_id);
    EXPECT_EQ(x.origin, y.origin);
    EXPECT_EQ(x.is_part, y.is_part);
    EXPECT_EQ(x.has_parts, y.has_parts);
    EXPECT_EQ(x.height_source, y.height_source);
    EXPECT_NEAR(x.height_m, y.height_m, height_tol);
    EXPECT_NEAR(x.min_height_m, y.min_height_m, height_tol);
    ASSERT_EQ(x.rings.size(), y.rings.size());
    for (size_t r = 0; r < x.rings.size(); ++r) {
      ASSERT_EQ(x.rings[r].size(), y.rings[r].size());
      for (size_t v = 0; v < x.rings[r].size(); ++v) {
        EXPECT_NEAR(x.rings[r][v].lat, y.rings[r][v].lat, coord_tol);
        EXPECT_NEAR(x.rings[r][v].lon, y.rings[r][v].lon, coord_tol);
      }
    }
  }
}

TEST(TileCodecTest, RoundTripsACityExactlyOnTheOsmGrid) {
  size_t bytes = 0, refs = 0, vertices = 0, memory = 0;
  for (const auto& tile : CityTiles(2000, 1)) {
    const std::string encoded = Encode(*tile);
    StatusOr<Tile> decoded = DecodeTile(encoded);
    ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
    // Inputs are on the 1e-7 grid and in whole cm, so the round trip is exact.
    ExpectSameTile(*tile, *decoded, 0.0, 0.0);
    EXPECT_EQ(Encode(*decoded), encoded);  // re-encoding is stable
    bytes += encoded.size();
    refs += tile->buildings.size();
    memory += tile->ByteSize();
    for (const Building& b : tile->buildings)
      for (const Ring& r : b.rings) vertices += r.size();
  }
  const double per_building = static_cast<double>(bytes) / static_cast<double>(refs);
  const double per_vertex = static_cast<double>(bytes) / static_cast<double>(vertices);
  std::printf("encoded: %.1f bytes/building (%.2f bytes/vertex); in memory: %.1f bytes/building\n",
              per_building, per_vertex, static_cast<double>(memory) / static_cast<double>(refs));
  EXPECT_LT(per_vertex, 6.0);  // the point of the delta coding: far below 16 bytes of doubles
}

TEST(TileCodecTest, QuantisesArbitraryCoordinatesAndHeights) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Tile tile;
  tile.id = TileContaining({48.4, 8.7}, 17);
  for (uint32_t i = 0; i < 20; ++i) {
    Building b = testing::MakeBox(i * 3, 48.4 + 0.001 * unit(rng), 8.7 + 0.001 * unit(rng),
                                  0.0001 * unit(rng), 0.0001 * unit(rng), 100.0 * unit(rng));
    b.min_height_m = unit(rng);
    tile.buildings.push_back(b);
  }
  StatusOr<Tile> decoded = DecodeTile(Encode(tile));
  ASSERT_TRUE(decoded.ok());
  ExpectSameTile(tile, *decoded, 0.5e-7 + 1e-12, 0.005 + 1e-9);
}

TEST(TileCodecTest, ExtremeValuesRoundTrip) {
  Tile tile;
  tile.id = TileId{17, (1u << 17) - 1, (1u << 17) - 1};
  Building a = testing::MakeBuilding(std::numeric_limits<uint32_t>::max(),
                                     {{{-90.0, 180.0}, {90.0, -180.0}, {0.0, 0.0}}}, 1e6);
  a.source_id = std::numeric_limits<int64_t>::min();
  a.min_height_m = -1e6;
  Building b = testing::MakeBuilding(0, {{{89.9999999, 179.9999999}}}, 0.0);
  b.source_id = std::numeric_limits<int64_t>::max();
  b.origin = BuildingOrigin::kGeoJson;
  b.height_source = HeightSource::kLevels;
  b.is_part = true;
  b.has_parts = true;
  Building empty = testing::MakeBuilding(7, {});
  tile.buildings = {a, b, empty};
  StatusOr<Tile> decoded = DecodeTile(Encode(tile));
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  ExpectSameTile(tile, *decoded, 1e-12, 0.0);

  Tile none;
  none.id = TileId{0, 0, 0};
  StatusOr<Tile> decoded_none = DecodeTile(Encode(none));
  ASSERT_TRUE(decoded_none.ok());
  EXPECT_TRUE(decoded_none->buildings.empty());
}

TEST(TileCodecTest, EncoderRefusesWhatItCannotRepresent) {
  std::string out;
  Tile tile;
  tile.id = TileId{17, 1u << 17, 0};
  EXPECT_EQ(EncodeTile(tile, &out).code(), StatusCode::kInvalidArgument);
  tile.id = TileId{17, 5, 5};
  tile.buildings.push_back(testing::MakeBox(0, 40.0, -74.0, 1e-4, 1e-4));
  tile.buildings[0].rings[0][1].lon = std::nan("");
  EXPECT_EQ(EncodeTile(tile, &out).code(), StatusCode::kInvalidArgument);
  tile.buildings[0] = testing::MakeBox(0, 40.0, -74.0, 1e-4, 1e-4, 2e6);
  EXPECT_EQ(EncodeTile(tile, &out).code(), StatusCode::kInvalidArgument);
  tile.buildings[0].height_m = INFINITY;
  EXPECT_EQ(EncodeTile(tile, &out).code(), StatusCode::kInvalidArgument);
}

TEST(TileCodecTest, EveryTruncationIsDataLoss) {
  const auto tiles = CityTiles(200, 2);
  const std::string encoded = Encode(*tiles.at(0));
  for (size_t n = 0; n < encoded.size(); ++n) {
    StatusOr<Tile> decoded = DecodeTile(std::string_view(encoded).substr(0, n));
    ASSERT_FALSE(decoded.ok()) << "prefix of " << n << " bytes decoded";
    EXPECT_EQ(decoded.status().code(), StatusCode::kDataLoss);
    EXPECT_NE(decoded.status().message().find("tile payload damaged"), std::string::npos);
  }
  StatusOr<Tile> trailing = DecodeTile(encoded + '\0');
  ASSERT_FALSE(trailing.ok());
  EXPECT_NE(trailing.status().message().find("trailing"), std::string::npos);
}

TEST(TileCodecTest, CorruptCountsAndVarintsAreDataLossWithoutHugeAllocations) {
  auto varint = [](uint64_t v) {
    std::string s;
    while (v >= 0x80) {
      s.push_back(static_cast<char>((v & 0x7f) | 0x80));
      v >>= 7;
    }
    s.push_back(static_cast<char>(v));
    return s;
  };
  const std::string head = std::string(1, '\1') + varint(17) + varint(5) + varint(5);
  // A count of 2^60 buildings in a 20-byte buffer: refused before any allocation.
  StatusOr<Tile> huge = DecodeTile(head + varint(uint64_t{1} << 60) + std::string(10, '\0'));
  ASSERT_FALSE(huge.ok());
  EXPECT_NE(huge.status().message().find("building count"), std::string::npos);
  // One building whose vertex count is absurd.
  const std::string building = varint(0) + varint(0) + std::string(1, '\0') + varint(0) +
                               varint(0) + varint(1) + varint(uint64_t{1} << 40);
  StatusOr<Tile> vertices = DecodeTile(head + varint(1) + building + std::string(8, '\0'));
  ASSERT_FALSE(vertices.ok());
  EXPECT_NE(vertices.status().message().find("vertex count"), std::string::npos);
  // 11-byte varint; 10-byte varint overflowing 64 bits.
  EXPECT_EQ(DecodeTile(head + std::string(11, '\xff')).status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(DecodeTile(head + std::string(9, '\xff') + '\x02').status().code(),
            StatusCode::kDataLoss);
  // Unknown format, bad tile id, reserved flags.
  EXPECT_NE(DecodeTile("\x02").status().message().find("format"), std::string::npos);
  EXPECT_EQ(DecodeTile(std::string(1, '\1') + varint(17) + varint(1u << 17) + varint(0) + varint(0))
                .status()
                .code(),
            StatusCode::kDataLoss);
  const std::string flags =
      varint(0) + varint(0) + std::string(1, '\x40') + varint(0) + varint(0) + varint(0);
  EXPECT_NE(DecodeTile(head + varint(1) + flags).status().message().find("flag"),
            std::string::npos);
  EXPECT_EQ(DecodeTile("").status().code(), StatusCode::kDataLoss);
}

// Fuzz-ish: random byte flips, insertions and garbage never crash the decoder (run it under
// ASan to make "never reads past the buffer" a checked claim); damage either is caught or
// decodes to a well-formed tile (a flipped delta bit can be a valid, different tile).
TEST(TileCodecTest, RandomDamageNeverCrashes) {
  std::mt19937 rng(42);
  const auto tiles = CityTiles(300, 5);
  size_t caught = 0, total = 0;
  for (int round = 0; round < 20000; ++round) {
    std::string bytes = Encode(*tiles[rng() % tiles.size()]);
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int f = 0; f < flips; ++f) {
      switch (rng() % 3) {
        case 0:
          bytes[rng() % bytes.size()] ^= static_cast<char>(1u << (rng() % 8));
          break;
        case 1:
          bytes[rng() % bytes.size()] = static_cast<char>(rng());
          break;
        default:
          bytes.resize(rng() % (bytes.size() + 1));
          if (bytes.empty()) bytes.push_back('\1');
          break;
      }
    }
    StatusOr<Tile> decoded = DecodeTile(bytes);
    ++total;
    if (!decoded.ok()) {
      ++caught;
      EXPECT_EQ(decoded.status().code(), StatusCode::kDataLoss);
      continue;
    }
    for (const Building& b : decoded->buildings) {
      for (const Ring& r : b.rings) {
        for (const LatLon& p : r) ASSERT_TRUE(IsValidLatLon(p.lat, p.lon));
      }
    }
  }
  for (int round = 0; round < 5000; ++round) {
    std::string garbage(rng() % 200, '\0');
    for (char& c : garbage) c = static_cast<char>(rng());
    if (!garbage.empty() && rng() % 2) garbage[0] = '\1';
    (void)DecodeTile(garbage);
  }
  std::printf(
      "random damage caught by the decoder alone: %zu of %zu (the pack's CRC catches all)\n",
      caught, total);
  EXPECT_GT(caught, total / 2);
}

}  // namespace
}  // namespace citypose
