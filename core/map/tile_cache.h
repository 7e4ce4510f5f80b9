#pragma once

// The tile cache every worker shares: LRU with a byte budget in front of a TileSource.
//
// - Thread-safe; one mutex guards the index and the LRU list. Every operation under it is O(1)
//   (hash lookup, list splice); loads and waits happen outside it.
// - Single flight: when several threads ask for a tile that is not resident, exactly one calls
//   TileSource::LoadTile and the others block until it finishes and get the same result. A
//   failed load is not cached: its waiters all receive the error, the next Get() retries.
// - The budget counts Tile::ByteSize() of resident tiles and is never exceeded: the least
//   recently used tiles are evicted first, and a tile larger than the whole budget is returned
//   to its caller but not kept.
// - Tiles are handed out as shared_ptr<const Tile>, so a caller's tile stays valid after the
//   cache evicts it (the memory is then the caller's until it lets go).
// - Tiles the source does not have (HasTile() false) are answered NotFound without a load.

#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/base/status.h"
#include "core/map/tile_id.h"
#include "core/map/tile_source.h"

namespace citypose {

struct TileCacheOptions {
  // Budget for resident tiles, in Tile::ByteSize() bytes. 256 MiB holds a large city at z17
  // (about 1 KB per building and tile).
  size_t max_bytes = size_t{256} << 20;

  bool IsValid(std::string* error) const;
};

// A consistent snapshot of the cache's counters (all taken under one lock).
struct TileCacheStats {
  uint64_t hits = 0;           // Get() found the tile resident
  uint64_t misses = 0;         // Get() did not (it loaded the tile or waited for a load)
  uint64_t coalesced = 0;      // misses that waited for another thread's in-flight load
  uint64_t loads = 0;          // TileSource::LoadTile calls that succeeded
  uint64_t load_failures = 0;  // TileSource::LoadTile calls that failed
  uint64_t not_found = 0;      // Get() of a tile the source does not have (no load attempted)
  uint64_t evictions = 0;      // resident tiles dropped to stay within budget
  uint64_t oversized = 0;      // loaded tiles larger than the whole budget (returned, not kept)
  size_t bytes = 0;            // resident bytes now (<= max_bytes)
  size_t tiles = 0;            // resident tiles now
  size_t max_bytes = 0;        // the budget
  size_t in_flight = 0;        // loads running now

  double HitRate() const {
    const uint64_t total = hits + misses;
    return total == 0 ? 0.0 : static_cast<double>(hits) / static_cast<double>(total);
  }
};

class TileCache {
 public:
  static StatusOr<std::shared_ptr<TileCache>> Create(std::shared_ptr<const TileSource> source,
                                                     const TileCacheOptions& options = {});

  TileCache(const TileCache&) = delete;
  TileCache& operator=(const TileCache&) = delete;

  // The tile, from memory or loaded once from the source. NotFound when the map has no such
  // tile; otherwise the source's error (e.g. DataLoss for a damaged pack).
  StatusOr<std::shared_ptr<const Tile>> Get(const TileId& id);

  TileCacheStats stats() const;
  const TileSource& source() const { return *source_; }
  const std::shared_ptr<const TileSource>& shared_source() const { return source_; }
  const TileCacheOptions& options() const { return options_; }

  // Resident tiles, most recently used first (for tests and the /v1/map cache report).
  std::vector<TileId> ResidentTiles() const;
  // True when the tile is resident; does not count as a use (no LRU change, no counters).
  bool IsResident(const TileId& id) const;
  // Drops every resident tile (counters other than bytes/tiles are kept). In-flight loads
  // finish normally and are inserted when they complete.
  void Clear();

 private:
  // One load in progress; its waiters hold a shared_ptr to it, so it outlives its map entry.
  struct InFlight {
    std::condition_variable done_cv;
    bool done = false;
    std::optional<StatusOr<std::shared_ptr<const Tile>>> result;
  };
  struct Resident {
    std::shared_ptr<const Tile> tile;
    size_t bytes = 0;
    std::list<TileId>::iterator lru_position;
  };

  TileCache(std::shared_ptr<const TileSource> source, const TileCacheOptions& options)
      : source_(std::move(source)), options_(options) {}

  // Publishes a load's result to its waiters and, on success, inserts the tile. Takes mu_.
  void FinishLoad(const TileId& id, const std::shared_ptr<InFlight>& flight,
                  const StatusOr<std::shared_ptr<const Tile>>& result, size_t bytes);
  // Inserts a freshly loaded tile of `bytes`, evicting from the LRU tail to make room.
  // Requires mu_.
  void InsertLocked(const TileId& id, std::shared_ptr<const Tile> tile, size_t bytes);
  void EvictOneLocked();

  const std::shared_ptr<const TileSource> source_;
  const TileCacheOptions options_;

  mutable std::mutex mu_;
  std::list<TileId> lru_;  // front = most recently used
  std::unordered_map<TileId, Resident, TileIdHash> resident_;
  std::unordered_map<TileId, std::shared_ptr<InFlight>, TileIdHash> in_flight_;
  TileCacheStats stats_;  // bytes/tiles/in_flight kept current under mu_
};

}  // namespace citypose
