#include "core/base/allocator.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>

// As in core/map/in_memory_tile_source_test.cc: glibc's heap is only observable without a
// sanitizer, whose allocator replaces it.
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
#include <malloc.h>
#define CITYPOSE_CAN_MEASURE_HEAP 1
#endif

namespace citypose {
namespace {

// One full-resolution float plane (1024x768) must come from the arena, not from a fresh mapping
// whose first touch page-faults (gtest runs each test in its own process here, so the setting
// does not leak into other tests).
TEST(KeepLargeBuffersInHeap, FourMegabyteBlocksComeFromTheArena) {
#ifndef CITYPOSE_CAN_MEASURE_HEAP
  GTEST_SKIP() << "needs glibc malloc (not under a sanitizer)";
#else
  ASSERT_TRUE(KeepLargeBuffersInHeap());
  constexpr size_t kBytes = 4 << 20;
  // volatile: the compiler may not elide an allocation whose address escapes.
  void* volatile block = std::malloc(kBytes);
  ASSERT_NE(block, nullptr);
  std::memset(block, 1, kBytes);
  const struct mallinfo2 info = mallinfo2();  // "struct": the function has the same name
  EXPECT_EQ(info.hblks, 0u) << "the block was mmapped";
  EXPECT_GE(info.uordblks, kBytes);
  std::free(block);
  // Freed, it stays in the heap for the next request instead of going back to the system.
  EXPECT_GE(mallinfo2().fordblks, kBytes);
#endif
}

}  // namespace
}  // namespace citypose
