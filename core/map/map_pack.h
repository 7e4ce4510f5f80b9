#pragma once

// The map pack: a whole tiled city in one file, written once by `citypose-mapbuild` and read by
// the server, tile by tile, through the TileCache.
//
// Layout (format 1, all integers little-endian):
//   [0, 192)        header: magic "CPMAP\r\n\x1a", format version, header size, zoom, tile codec
//                   format, file size, building / tile / building-in-tile counts, section
//                   offsets and sizes, bounds (4 x f64), buildings per height source (4 x u64),
//                   reserved zeros, and at byte 188 the CRC-32 of header bytes [0, 188) followed
//                   by the whole index
//   [192, +24*T)    index, sorted by TileId::Key(): u64 key | u64 payload offset | u32 payload
//                   size | u32 CRC-32 of the payload
//   [.., end)       payloads: one tile_codec.h encoding per tile, in index order
// The magic's CR LF and ^Z catch text-mode mangling; the recorded file size catches truncation
// before anything else is trusted; the header/index CRC catches damage to what locates tiles;
// each tile's CRC catches damage to its payload when it is loaded.
//
// Reading is per tile with pread(), not mmap: tiles are decoded into Buildings (and then held by
// the TileCache), so a mapping would save no copy; pread is thread-safe on one descriptor; and an
// I/O error or a file truncated underneath us surfaces as a DataLoss Status instead of a SIGBUS
// that would kill the whole server. The index is read into memory at Open (24 bytes a tile).

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/map/building.h"
#include "core/map/tile_id.h"
#include "core/map/tile_source.h"

namespace citypose {

inline constexpr uint32_t kMapPackFormatVersion = 1;

struct MapPackOptions {
  int zoom = kDefaultTileZoom;  // 0..kMaxTileZoom
  // fsync the file before the rename and the directory after it, so that after a crash the
  // path holds either the old pack or the complete new one. Tests may turn it off for speed.
  bool sync = true;

  bool IsValid(std::string* error) const;
};

struct MapPackStats {
  MapSummary summary;            // what a reader of the pack will report
  size_t num_building_refs = 0;  // sum over tiles of buildings per tile (>= num_buildings)
  uint64_t file_bytes = 0;
  uint64_t header_bytes = 0;
  uint64_t index_bytes = 0;
  uint64_t payload_bytes = 0;
  std::vector<TileId> tile_ids;      // sorted
  std::vector<uint32_t> tile_bytes;  // payload bytes per tile, parallel to tile_ids

  double BytesPerBuilding() const {
    return summary.num_buildings == 0
               ? 0.0
               : static_cast<double>(file_bytes) / static_cast<double>(summary.num_buildings);
  }
};

// Called after each tile is written: (tiles written, tiles in total). Runs on the writer's thread.
using MapPackProgressFn = std::function<void(size_t done, size_t total)>;

// Tiles `buildings` (which must pass ValidateMapBuildings, tiling.h) and writes the pack to
// `path` through a temporary file in the same directory that is renamed over `path` only when
// complete, so a crash or error never leaves a half-written pack at `path`.
StatusOr<MapPackStats> WriteMapPack(const std::string& path, const std::vector<Building>& buildings,
                                    const MapPackOptions& options = {},
                                    const MapPackProgressFn& progress = nullptr);

class MapPackReader final : public TileSource {
 public:
  // Opens and validates the header and index. NotFound for a missing file; InvalidArgument for
  // a file that is not a map pack; FailedPrecondition for a pack of an unsupported format
  // version; DataLoss for an empty, truncated or damaged one. Messages name the path.
  static StatusOr<std::shared_ptr<MapPackReader>> Open(const std::string& path);

  ~MapPackReader() override;
  MapPackReader(const MapPackReader&) = delete;
  MapPackReader& operator=(const MapPackReader&) = delete;

  const MapSummary& summary() const override { return summary_; }
  const std::vector<TileId>& tile_ids() const override { return tile_ids_; }
  bool HasTile(const TileId& id) const override;
  // Reads, checks (CRC) and decodes one tile; thread-safe. DataLoss names the pack and the tile.
  StatusOr<std::shared_ptr<const Tile>> LoadTile(const TileId& id) const override;

  // Loads every tile once (e.g. `citypose-mapbuild --verify`, or a strict server start).
  Status VerifyAllTiles() const;

  const std::string& path() const { return path_; }
  uint64_t file_bytes() const { return file_bytes_; }
  size_t num_building_refs() const { return num_building_refs_; }

 private:
  struct IndexEntry {
    uint64_t key;
    uint64_t offset;
    uint32_t size;
    uint32_t crc;
  };

  MapPackReader() = default;
  const IndexEntry* Find(const TileId& id) const;

  std::string path_;
  int fd_ = -1;
  uint64_t file_bytes_ = 0;
  size_t num_building_refs_ = 0;
  MapSummary summary_;
  std::vector<TileId> tile_ids_;
  std::vector<IndexEntry> index_;  // sorted by key, parallel to tile_ids_
};

}  // namespace citypose
