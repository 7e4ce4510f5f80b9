#include "core/base/allocator.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace citypose {
namespace {

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define CITYPOSE_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define CITYPOSE_SANITIZED 1
#endif
#endif

#if defined(__GLIBC__)
#if __GLIBC_PREREQ(2, 33)  // mallinfo2
// One full-resolution float plane (1024x768) must come from the arena, not from a fresh mapping
// whose first touch page-faults (gtest runs each test in its own process here, so the setting
// does not leak into other tests).
TEST(KeepLargeBuffersInHeap, FourMegabyteBlocksComeFromTheArena) {
#if defined(CITYPOSE_SANITIZED)
  GTEST_SKIP() << "a sanitizer's allocator replaces glibc's: mallopt and mallinfo2 say nothing";
#endif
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
}
#endif
#else
TEST(KeepLargeBuffersInHeap, ReportsThatNothingChangedWithoutGlibc) {
  EXPECT_FALSE(KeepLargeBuffersInHeap());
}
#endif

}  // namespace
}  // namespace citypose
