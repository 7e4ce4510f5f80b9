#pragma once

// The bounded pool the estimator runs on, apart from the I/O threads. A full queue is refused
// at once (the server answers 503 + Retry-After) instead of growing: under overload, latency
// stays bounded for the requests that were accepted. A queued job may carry a deadline: when it
// passes before a worker takes the job, the job leaves the queue (freeing its place) and its
// on_expired runs instead, so the client hears 504 at its deadline, not whenever a worker frees.

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace citypose::server {

class WorkerPool {
 public:
  // `queue_capacity` counts jobs waiting for a worker (not the ones running), so at most
  // num_threads + queue_capacity requests are admitted at once.
  WorkerPool(int num_threads, size_t queue_capacity);
  ~WorkerPool();  // Shutdown()

  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  using Clock = std::chrono::steady_clock;

  // False, with `job` untouched and not run, when the queue is full or the pool is shut down.
  bool TrySubmit(std::function<void()>& job);
  bool TrySubmit(std::function<void()>&& job) { return TrySubmit(job); }
  // The same with a deadline: exactly one of `job` (on a worker) and `on_expired` (on the
  // pool's timer thread, at the deadline, if no worker has taken the job by then) runs. During
  // Shutdown() queued jobs run whatever their deadline (they see it passed themselves).
  bool TrySubmit(std::function<void()>& job, Clock::time_point deadline,
                 std::function<void()> on_expired);

  // Waits until no job is queued or running, at most `timeout`. True when idle.
  bool WaitIdle(std::chrono::steady_clock::duration timeout);

  // Refuses new jobs, runs the queued ones to completion and joins the threads. Idempotent.
  void Shutdown();

  size_t queue_depth() const;
  int busy() const;
  uint64_t expired() const;  // jobs that left the queue at their deadline
  int num_threads() const { return num_threads_; }
  size_t queue_capacity() const { return queue_capacity_; }

 private:
  struct Queued {
    std::function<void()> job;
    Clock::time_point deadline = Clock::time_point::max();
    std::function<void()> on_expired;
  };
  void Run();
  void ExpireQueued();  // the timer thread

  const size_t queue_capacity_;
  const int num_threads_;
  mutable std::mutex mutex_;
  std::condition_variable work_available_;
  std::condition_variable idle_;
  std::condition_variable deadlines_changed_;
  std::deque<Queued> queue_;
  int busy_ = 0;
  uint64_t expired_ = 0;
  bool stopping_ = false;
  std::vector<std::thread> threads_;
  std::thread timer_;
};

}  // namespace citypose::server
