#include "core/base/allocator.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace citypose {
namespace {

#if defined(__GLIBC__)
// One full-resolution float plane (1024x768) must come from the arena, not from a fresh mapping
// whose first touch page-faults (gtest runs each test in its own process here, so the setting
// does not leak into other tests).
TEST(KeepLargeBuffersInHeap, FourMegabyteBlocksComeFromTheArena) {
  ASSERT_TRUE(KeepLargeBuffersInHeap());
  constexpr size_t kBytes = 4 << 20;
  void* block = std::malloc(kBytes);
  ASSERT_NE(block, nullptr);
  std::memset(block, 1, kBytes);
  const struct mallinfo2 info = mallinfo2();
  EXPECT_EQ(info.hblks, 0u) << "the block was mmapped";
  EXPECT_GE(info.uordblks, kBytes);
  std::free(block);
  // Freed, it stays in the heap for the next request instead of going back to the system.
  EXPECT_GE(mallinfo2().fordblks, kBytes);
}
#else
TEST(KeepLargeBuffersInHeap, ReportsThatNothingChangedWithoutGlibc) {
  EXPECT_FALSE(KeepLargeBuffersInHeap());
}
#endif

}  // namespace
}  // namespace citypose
