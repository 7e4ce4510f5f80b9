#include "core/map/tile_codec.h"

#include <cmath>
#include <cstdint>
#include <limits>

namespace citypose {
namespace {

constexpr double kCoordScale = 1e7;     // units per degree
constexpr double kHeightScale = 100.0;  // units per metre
constexpr double kMaxAbsHeightM = 1e6;
constexpr int64_t kMaxLatUnits = 900000000;
constexpr int64_t kMaxLonUnits = 1800000000;
// The fewest bytes a building / ring / vertex can take: what bounds counts read from the data.
constexpr size_t kMinBuildingBytes = 6;
constexpr size_t kMinRingBytes = 1;
constexpr size_t kMinVertexBytes = 2;

uint64_t ZigZag(int64_t v) {
  return (static_cast<uint64_t>(v) << 1) ^ static_cast<uint64_t>(v >> 63);
}
int64_t UnZigZag(uint64_t v) { return static_cast<int64_t>((v >> 1) ^ (~(v & 1) + 1)); }

// Signed difference with wrap-around, so that extreme ids cannot overflow (the decoder adds the
// delta back with the same wrap).
int64_t WrapDelta(int64_t a, int64_t b) {
  return static_cast<int64_t>(static_cast<uint64_t>(a) - static_cast<uint64_t>(b));
}
int64_t WrapAdd(int64_t a, int64_t b) {
  return static_cast<int64_t>(static_cast<uint64_t>(a) + static_cast<uint64_t>(b));
}

void PutVarint(uint64_t v, std::string* out) {
  while (v >= 0x80) {
    out->push_back(static_cast<char>(static_cast<uint8_t>(v) | 0x80));
    v >>= 7;
  }
  out->push_back(static_cast<char>(v));
}
void PutSigned(int64_t v, std::string* out) { PutVarint(ZigZag(v), out); }

// The north-west corner of the tile in quantised units: the delta origin of the first vertex.
void TileOrigin(const TileId& id, int64_t* lat, int64_t* lon) {
  const LatLon nw = TileNorthWest(id);
  *lat = std::llround(nw.lat * kCoordScale);
  *lon = std::llround(nw.lon * kCoordScale);
}

bool ValidTileId(const TileId& id) {
  return id.z >= 0 && id.z <= kMaxTileZoom && (uint64_t{id.x} >> id.z) == 0 &&
         (uint64_t{id.y} >> id.z) == 0;
}

class Reader {
 public:
  explicit Reader(std::string_view bytes) : data_(bytes) {}

  size_t position() const { return pos_; }
  size_t remaining() const { return data_.size() - pos_; }

  bool Byte(uint8_t* v) {
    if (pos_ >= data_.size()) return Fail("truncated");
    *v = static_cast<uint8_t>(data_[pos_++]);
    return true;
  }
  bool Varint(uint64_t* v) {
    uint64_t result = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      if (pos_ >= data_.size()) return Fail("truncated varint");
      const auto b = static_cast<uint8_t>(data_[pos_++]);
      // The 10th byte may only hold the top bit of a 64-bit value.
      if (shift == 63 && b > 1) return Fail("varint overflows 64 bits");
      result |= static_cast<uint64_t>(b & 0x7f) << shift;
      if ((b & 0x80) == 0) {
        *v = result;
        return true;
      }
    }
    return Fail("varint longer than 10 bytes");
  }
  bool Signed(int64_t* v) {
    uint64_t u = 0;
    if (!Varint(&u)) return false;
    *v = UnZigZag(u);
    return true;
  }
  // A count of items that each need at least min_bytes of what is left.
  bool Count(const char* what, size_t min_bytes, uint64_t* v) {
    const size_t at = pos_;
    if (!Varint(v)) return false;
    if (*v > remaining() / min_bytes) {
      pos_ = at;
      return Fail(std::string(what) + " count " + std::to_string(*v) + " exceeds what the " +
                  std::to_string(remaining()) + " remaining bytes can hold");
    }
    return true;
  }

  bool Fail(const std::string& what) {
    if (error_.empty()) {
      error_ = "tile payload damaged: " + what + " at byte " + std::to_string(pos_) + " of " +
               std::to_string(data_.size());
    }
    return false;
  }
  Status status() const { return DataLossError(error_); }

 private:
  std::string_view data_;
  size_t pos_ = 0;
  std::string error_;
};

}  // namespace

Status EncodeTile(const Tile& tile, std::string* out) {
  out->clear();
  if (!ValidTileId(tile.id)) return InvalidArgumentError("invalid tile id " + tile.id.ToString());
  out->push_back(static_cast<char>(kTileCodecFormat));
  PutVarint(static_cast<uint64_t>(tile.id.z), out);
  PutVarint(tile.id.x, out);
  PutVarint(tile.id.y, out);
  PutVarint(tile.buildings.size(), out);

  int64_t prev_index = 0;
  int64_t prev_source_id = 0;
  int64_t prev_lat, prev_lon;
  TileOrigin(tile.id, &prev_lat, &prev_lon);
  for (const Building& b : tile.buildings) {
    const std::string name = "tile " + tile.id.ToString() + ", building " + std::to_string(b.index);
    const auto origin = static_cast<uint8_t>(b.origin);
    const auto source = static_cast<uint8_t>(b.height_source);
    if (origin > 3 || source > 3)
      return InvalidArgumentError(name + ": unknown origin or height source");
    if (!(std::abs(b.height_m) <= kMaxAbsHeightM) ||
        !(std::abs(b.min_height_m) <= kMaxAbsHeightM)) {
      return InvalidArgumentError(name + ": height not finite or beyond 1e6 m");
    }
    PutSigned(WrapDelta(b.index, prev_index), out);
    prev_index = b.index;
    PutSigned(WrapDelta(b.source_id, prev_source_id), out);
    prev_source_id = b.source_id;
    out->push_back(static_cast<char>(origin | (source << 2) | (b.is_part ? 0x10 : 0) |
                                     (b.has_parts ? 0x20 : 0)));
    PutSigned(std::llround(b.height_m * kHeightScale), out);
    PutSigned(std::llround(b.min_height_m * kHeightScale), out);
    PutVarint(b.rings.size(), out);
    for (const Ring& ring : b.rings) {
      PutVarint(ring.size(), out);
      for (const LatLon& p : ring) {
        if (!IsValidLatLon(p.lat, p.lon)) {
          return InvalidArgumentError(name + ": vertex is not a valid WGS84 position");
        }
        const int64_t lat = std::llround(p.lat * kCoordScale);
        const int64_t lon = std::llround(p.lon * kCoordScale);
        PutSigned(lat - prev_lat, out);
        PutSigned(lon - prev_lon, out);
        prev_lat = lat;
        prev_lon = lon;
      }
    }
  }
  return Status::Ok();
}

StatusOr<Tile> DecodeTile(std::string_view bytes) {
  Reader in(bytes);
  Tile tile;
  uint8_t format = 0;
  if (!in.Byte(&format)) return in.status();
  if (format != kTileCodecFormat) {
    in.Fail("unknown tile format " + std::to_string(format));
    return in.status();
  }
  uint64_t z = 0, x = 0, y = 0, count = 0;
  if (!in.Varint(&z) || !in.Varint(&x) || !in.Varint(&y)) return in.status();
  if (z > kMaxTileZoom || (x >> z) != 0 || (y >> z) != 0) {
    in.Fail("invalid tile id " + std::to_string(z) + "/" + std::to_string(x) + "/" +
            std::to_string(y));
    return in.status();
  }
  tile.id = TileId{static_cast<int>(z), static_cast<uint32_t>(x), static_cast<uint32_t>(y)};
  if (!in.Count("building", kMinBuildingBytes, &count)) return in.status();
  tile.buildings.resize(count);

  int64_t prev_index = 0;
  int64_t prev_source_id = 0;
  int64_t lat, lon;
  TileOrigin(tile.id, &lat, &lon);
  for (Building& b : tile.buildings) {
    int64_t index_delta = 0, source_delta = 0, height = 0, min_height = 0;
    uint8_t flags = 0;
    if (!in.Signed(&index_delta) || !in.Signed(&source_delta) || !in.Byte(&flags) ||
        !in.Signed(&height) || !in.Signed(&min_height)) {
      return in.status();
    }
    prev_index = WrapAdd(prev_index, index_delta);
    if (prev_index < 0 || prev_index > std::numeric_limits<uint32_t>::max()) {
      in.Fail("building index out of range");
      return in.status();
    }
    b.index = static_cast<uint32_t>(prev_index);
    prev_source_id = WrapAdd(prev_source_id, source_delta);
    b.source_id = prev_source_id;
    if (flags & 0xc0) {
      in.Fail("reserved flag bits set");
      return in.status();
    }
    b.origin = static_cast<BuildingOrigin>(flags & 3);
    b.height_source = static_cast<HeightSource>((flags >> 2) & 3);
    b.is_part = (flags & 0x10) != 0;
    b.has_parts = (flags & 0x20) != 0;
    constexpr auto kMaxHeightUnits = static_cast<int64_t>(kMaxAbsHeightM * kHeightScale);
    if (height < -kMaxHeightUnits || height > kMaxHeightUnits || min_height < -kMaxHeightUnits ||
        min_height > kMaxHeightUnits) {
      in.Fail("height out of range");
      return in.status();
    }
    b.height_m = static_cast<double>(height) / kHeightScale;
    b.min_height_m = static_cast<double>(min_height) / kHeightScale;

    uint64_t rings = 0;
    if (!in.Count("ring", kMinRingBytes, &rings)) return in.status();
    b.rings.resize(rings);
    for (Ring& ring : b.rings) {
      uint64_t vertices = 0;
      if (!in.Count("vertex", kMinVertexBytes, &vertices)) return in.status();
      ring.resize(vertices);
      for (LatLon& p : ring) {
        int64_t dlat = 0, dlon = 0;
        if (!in.Signed(&dlat) || !in.Signed(&dlon)) return in.status();
        // Bounding the deltas first keeps the sums far from overflow.
        if (dlat < -2 * kMaxLatUnits || dlat > 2 * kMaxLatUnits || dlon < -2 * kMaxLonUnits ||
            dlon > 2 * kMaxLonUnits) {
          in.Fail("coordinate delta out of range");
          return in.status();
        }
        lat += dlat;
        lon += dlon;
        if (lat < -kMaxLatUnits || lat > kMaxLatUnits || lon < -kMaxLonUnits ||
            lon > kMaxLonUnits) {
          in.Fail("coordinate out of range");
          return in.status();
        }
        p.lat = static_cast<double>(lat) / kCoordScale;
        p.lon = static_cast<double>(lon) / kCoordScale;
      }
    }
  }
  if (in.remaining() != 0) {
    in.Fail(std::to_string(in.remaining()) + " trailing bytes");
    return in.status();
  }
  return tile;
}

}  // namespace citypose
