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

TEST(WorkerPoolTest, QueuedJobPastItsDeadlineExpiresInsteadOfRunning) {
  WorkerPool pool(1, 4);
  std::promise<void> release;
  std::shared_future<void> gate = release.get_future().share();
  ASSERT_TRUE(pool.TrySubmit([gate] { gate.wait(); }));  // holds the only worker
  for (int i = 0; i < 500 && pool.busy() == 0; ++i) std::this_thread::sleep_for(1ms);
  ASSERT_EQ(pool.busy(), 1);
  std::atomic<int> ran{0};
  std::promise<WorkerPool::Clock::time_point> expired_at;
  const auto submitted = WorkerPool::Clock::now();
  std::function<void()> job = [&ran] { ++ran; };
  ASSERT_TRUE(pool.TrySubmit(job, submitted + 100ms,
                             [&expired_at] { expired_at.set_value(WorkerPool::Clock::now()); }));
  std::function<void()> patient = [&ran] { ++ran; };
  ASSERT_TRUE(pool.TrySubmit(patient, submitted + 60s, [] { ADD_FAILURE() << "expired"; }));
  EXPECT_EQ(pool.queue_depth(), 2u);
  // Answered at its deadline while the worker is still held, and its place is free again.
  auto when = expired_at.get_future();
  ASSERT_EQ(when.wait_for(5s), std::future_status::ready);
  const auto late = when.get() - submitted;
  EXPECT_GE(late, 100ms);
  EXPECT_LT(late, 2s);
  EXPECT_EQ(pool.queue_depth(), 1u);
  EXPECT_EQ(pool.expired(), 1u);
  release.set_value();
  EXPECT_TRUE(pool.WaitIdle(5s));
  EXPECT_EQ(ran.load(), 1);  // the patient one only
}

TEST(WorkerPoolTest, AJobTakenBeforeItsDeadlineNeverExpires) {
  WorkerPool pool(2, 4);
  std::atomic<int> ran{0};
  std::atomic<int> expired{0};
  for (int i = 0; i < 50; ++i) {
    std::function<void()> job = [&ran] { ++ran; };
    ASSERT_TRUE(pool.TrySubmit(job, WorkerPool::Clock::now() + 30ms, [&expired] { ++expired; }));
    std::this_thread::sleep_for(1ms);
  }
  EXPECT_TRUE(pool.WaitIdle(5s));
  std::this_thread::sleep_for(60ms);  // past every deadline: nothing may fire late
  EXPECT_EQ(ran.load(), 50);
  EXPECT_EQ(expired.load(), 0);
}

TEST(WorkerPoolTest, ShutdownRunsQueuedTimedJobsInsteadOfExpiringThem) {
  std::atomic<int> ran{0};
  std::atomic<int> expired{0};
  {
    WorkerPool pool(1, 8);
    for (int i = 0; i < 5; ++i) {
      std::function<void()> job = [&ran] {
        std::this_thread::sleep_for(2ms);
        ++ran;
      };
      ASSERT_TRUE(pool.TrySubmit(job, WorkerPool::Clock::now() + 60s, [&expired] { ++expired; }));
    }
    pool.Shutdown();
  }
  EXPECT_EQ(ran.load(), 5);
  EXPECT_EQ(expired.load(), 0);
}

}  // namespace
}  // namespace citypose::server
