#include "core/map/tile_cache.h"

#include <utility>

namespace citypose {

bool TileCacheOptions::IsValid(std::string* error) const {
  if (max_bytes == 0) {
    if (error) *error = "max_bytes must be positive";
    return false;
  }
  return true;
}

StatusOr<std::shared_ptr<TileCache>> TileCache::Create(std::shared_ptr<const TileSource> source,
                                                       const TileCacheOptions& options) {
  if (!source) return InvalidArgumentError("TileCache needs a tile source");
  std::string error;
  if (!options.IsValid(&error)) return InvalidArgumentError("TileCacheOptions: " + error);
  std::shared_ptr<TileCache> cache(new TileCache(std::move(source), options));
  cache->stats_.max_bytes = options.max_bytes;
  return cache;
}

StatusOr<std::shared_ptr<const Tile>> TileCache::Get(const TileId& id) {
  // HasTile() is an in-memory lookup for every source; answering empty tiles here keeps them
  // out of the load counters and the in-flight table.
  if (!source_->HasTile(id)) {
    std::lock_guard<std::mutex> lock(mu_);
    ++stats_.not_found;
    return NotFoundError("no buildings in tile " + id.ToString());
  }

  std::shared_ptr<InFlight> flight;
  {
    std::unique_lock<std::mutex> lock(mu_);
    if (auto it = resident_.find(id); it != resident_.end()) {
      ++stats_.hits;
      lru_.splice(lru_.begin(), lru_, it->second.lru_position);
      return it->second.tile;
    }
    ++stats_.misses;
    if (auto it = in_flight_.find(id); it != in_flight_.end()) {
      ++stats_.coalesced;
      std::shared_ptr<InFlight> other = it->second;
      other->done_cv.wait(lock, [&] { return other->done; });
      return *other->result;
    }
    flight = std::make_shared<InFlight>();
    in_flight_.emplace(id, flight);
    stats_.in_flight = in_flight_.size();
  }

  // If LoadTile() unwinds (the library does not throw, but allocation can), the guard still
  // publishes a result so that waiters never block forever.
  struct FinishGuard {
    TileCache* cache;
    const TileId& id;
    const std::shared_ptr<InFlight>& flight;
    bool finished = false;
    ~FinishGuard() {
      if (!finished)
        cache->FinishLoad(id, flight, InternalError("load of " + id.ToString() + " aborted"), 0);
    }
  } guard{this, id, flight};

  // The load runs without the lock so other tiles stay available meanwhile.
  StatusOr<std::shared_ptr<const Tile>> result = source_->LoadTile(id);
  if (result.ok() && *result == nullptr) {
    result = InternalError("tile source returned no tile for " + id.ToString());
  }
  // Sized outside the lock: ByteSize() walks every ring.
  const size_t bytes = result.ok() ? (*result)->ByteSize() : 0;
  guard.finished = true;
  FinishLoad(id, flight, result, bytes);
  return result;
}

void TileCache::FinishLoad(const TileId& id, const std::shared_ptr<InFlight>& flight,
                           const StatusOr<std::shared_ptr<const Tile>>& result, size_t bytes) {
  std::lock_guard<std::mutex> lock(mu_);
  in_flight_.erase(id);
  stats_.in_flight = in_flight_.size();
  if (result.ok()) {
    ++stats_.loads;
    InsertLocked(id, *result, bytes);
  } else {
    ++stats_.load_failures;
  }
  flight->result = result;
  flight->done = true;
  flight->done_cv.notify_all();
}

void TileCache::InsertLocked(const TileId& id, std::shared_ptr<const Tile> tile, size_t bytes) {
  if (bytes > options_.max_bytes) {
    ++stats_.oversized;
    return;
  }
  // Another load of the same id cannot be resident: single flight admits one loader per id
  // at a time, and Clear() only removes. Guard anyway so accounting can never drift.
  if (auto it = resident_.find(id); it != resident_.end()) {
    stats_.bytes -= it->second.bytes;
    lru_.erase(it->second.lru_position);
    resident_.erase(it);
  }
  while (stats_.bytes + bytes > options_.max_bytes && !lru_.empty()) EvictOneLocked();
  lru_.push_front(id);
  resident_.emplace(id, Resident{std::move(tile), bytes, lru_.begin()});
  stats_.bytes += bytes;
  stats_.tiles = resident_.size();
}

void TileCache::EvictOneLocked() {
  const TileId victim = lru_.back();
  auto it = resident_.find(victim);
  stats_.bytes -= it->second.bytes;
  resident_.erase(it);
  lru_.pop_back();
  ++stats_.evictions;
  stats_.tiles = resident_.size();
}

TileCacheStats TileCache::stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stats_;
}

std::vector<TileId> TileCache::ResidentTiles() const {
  std::lock_guard<std::mutex> lock(mu_);
  return {lru_.begin(), lru_.end()};
}

bool TileCache::IsResident(const TileId& id) const {
  std::lock_guard<std::mutex> lock(mu_);
  return resident_.contains(id);
}

void TileCache::Clear() {
  std::lock_guard<std::mutex> lock(mu_);
  lru_.clear();
  resident_.clear();
  stats_.bytes = 0;
  stats_.tiles = 0;
}

}  // namespace citypose
