#pragma once

// The bounded pool the estimator runs on, apart from the I/O threads. A full queue is refused
// at once (the server answers 503 + Retry-After) instead of growing: under overload, latency
// stays bounded for the requests that were accepted.

#include <chrono>
#include <condition_variable>
#include <cstddef>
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

  // False, with `job` untouched and not run, when the queue is full or the pool is shut down.
  bool TrySubmit(std::function<void()>& job);
  bool TrySubmit(std::function<void()>&& job) { return TrySubmit(job); }

  // Waits until no job is queued or running, at most `timeout`. True when idle.
  bool WaitIdle(std::chrono::steady_clock::duration timeout);

  // Refuses new jobs, runs the queued ones to completion and joins the threads. Idempotent.
  void Shutdown();

  size_t queue_depth() const;
  int busy() const;
  int num_threads() const { return num_threads_; }
  size_t queue_capacity() const { return queue_capacity_; }

 private:
  void Run();

  const size_t queue_capacity_;
  const int num_threads_;
  mutable std::mutex mutex_;
  std::condition_variable work_available_;
  std::condition_variable idle_;
  std::deque<std::function<void()>> queue_;
  int busy_ = 0;
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace citypose::server
