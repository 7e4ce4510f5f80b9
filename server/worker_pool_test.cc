#include "server/worker_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <future>

namespace citypose::server {
namespace {

using namespace std::chrono_literals;

TEST(WorkerPoolTest, RunsJobsOnItsThreads) {
  WorkerPool pool(2, 8);
  std::atomic<int> done{0};
  const auto caller = std::this_thread::get_id();
  std::atomic<bool> ran_elsewhere{true};
  for (int i = 0; i < 8; ++i) {
    ASSERT_TRUE(pool.TrySubmit([&] {
      if (std::this_thread::get_id() == caller) ran_elsewhere = false;
      ++done;
    }));
  }
  EXPECT_TRUE(pool.WaitIdle(5s));
  EXPECT_EQ(done.load(), 8);
  EXPECT_TRUE(ran_elsewhere.load());
}

TEST(WorkerPoolTest, RefusesBeyondWorkersPlusCapacity) {
  WorkerPool pool(2, 3);
  std::promise<void> release;
  std::shared_future<void> gate = release.get_future().share();
  std::atomic<int> done{0};
  int accepted = 0;
  for (int i = 0; i < 10; ++i) {
    if (pool.TrySubmit([gate, &done] {
          gate.wait();
          ++done;
        })) {
      ++accepted;
    }
  }
  EXPECT_EQ(accepted, 5);  // 2 running + 3 waiting
  std::function<void()> refused = [] {};
  EXPECT_FALSE(pool.TrySubmit(refused));
  EXPECT_TRUE(static_cast<bool>(refused));  // a refused job is left with the caller
  EXPECT_FALSE(pool.WaitIdle(50ms));
  release.set_value();
  EXPECT_TRUE(pool.WaitIdle(5s));
  EXPECT_EQ(done.load(), 5);
  EXPECT_EQ(pool.queue_depth(), 0u);
  EXPECT_EQ(pool.busy(), 0);
  // Capacity is free again.
  EXPECT_TRUE(pool.TrySubmit([&done] { ++done; }));
  EXPECT_TRUE(pool.WaitIdle(5s));
}

TEST(WorkerPoolTest, ZeroCapacityStillUsesIdleWorkers) {
  WorkerPool pool(1, 0);
  std::promise<void> release;
  std::shared_future<void> gate = release.get_future().share();
  EXPECT_TRUE(pool.TrySubmit([gate] { gate.wait(); }));
  EXPECT_FALSE(pool.TrySubmit([] {}));
  release.set_value();
  EXPECT_TRUE(pool.WaitIdle(5s));
}

TEST(WorkerPoolTest, ShutdownRunsQueuedJobsThenRefuses) {
  std::atomic<int> done{0};
  WorkerPool pool(1, 16);
  for (int i = 0; i < 10; ++i) {
    ASSERT_TRUE(pool.TrySubmit([&done] {
      std::this_thread::sleep_for(1ms);
      ++done;
    }));
  }
  pool.Shutdown();
  EXPECT_EQ(done.load(), 10);
  EXPECT_FALSE(pool.TrySubmit([] {}));
  pool.Shutdown();  // idempotent
}

}  // namespace
}  // namespace citypose::server
