#include "core/map/tile_source.h"

#include <algorithm>

namespace citypose {
namespace {

// What one heap allocation of `bytes` really costs with glibc's malloc (the allocator this
// service runs on): an 8-byte chunk header, 16-byte granularity, 32-byte minimum chunk. Counting
// this rather than the requested size keeps the cache's byte budget close to the process's real
// memory: footprint rings are small, so the overhead is a visible share of them.
// Blocks from 128 KiB up (glibc's default mmap threshold) are whole pages of their own.
size_t HeapBlockBytes(size_t bytes) {
  if (bytes == 0) return 0;
  constexpr size_t kMmapThreshold = size_t{128} << 10;
  constexpr size_t kPage = 4096;
  if (bytes + 16 >= kMmapThreshold) return (bytes + 16 + kPage - 1) & ~(kPage - 1);
  return std::max<size_t>(32, (bytes + 8 + 15) & ~size_t{15});
}

// std::make_shared puts the object after a control block of a vtable pointer and two counters.
constexpr size_t kSharedControlBlockBytes = 2 * sizeof(int) + sizeof(void*);

}  // namespace

size_t Tile::ByteSize() const {
  // The Tile object itself: tiles are handed out through make_shared.
  size_t total = HeapBlockBytes(sizeof(Tile) + kSharedControlBlockBytes);
  total += HeapBlockBytes(buildings.capacity() * sizeof(Building));
  for (const Building& building : buildings) {
    total += HeapBlockBytes(building.rings.capacity() * sizeof(Ring));
    for (const Ring& ring : building.rings) {
      total += HeapBlockBytes(ring.capacity() * sizeof(LatLon));
    }
  }
  return total;
}

}  // namespace citypose
