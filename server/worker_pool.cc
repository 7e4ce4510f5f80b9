#include "server/worker_pool.h"

#include <algorithm>

namespace citypose::server {

WorkerPool::WorkerPool(int num_threads, size_t queue_capacity)
    : queue_capacity_(queue_capacity), num_threads_(std::max(1, num_threads)) {
  threads_.reserve(static_cast<size_t>(num_threads_));
  for (int i = 0; i < num_threads_; ++i) threads_.emplace_back([this] { Run(); });
}

WorkerPool::~WorkerPool() { Shutdown(); }

bool WorkerPool::TrySubmit(std::function<void()>& job) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    // Admitted = running + waiting; a job handed to an idle worker waits here for an instant,
    // so the bound is on the sum, not on the queue alone.
    if (stopping_ || static_cast<size_t>(busy_) + queue_.size() >=
                         static_cast<size_t>(num_threads_) + queue_capacity_) {
      return false;
    }
    queue_.push_back(std::move(job));
  }
  work_available_.notify_one();
  return true;
}

bool WorkerPool::WaitIdle(std::chrono::steady_clock::duration timeout) {
  std::unique_lock<std::mutex> lock(mutex_);
  return idle_.wait_for(lock, timeout, [this] { return queue_.empty() && busy_ == 0; });
}

void WorkerPool::Shutdown() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_ && threads_.empty()) return;
    stopping_ = true;
  }
  work_available_.notify_all();
  for (std::thread& t : threads_) {
    if (t.joinable()) t.join();
  }
  threads_.clear();
}

size_t WorkerPool::queue_depth() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return queue_.size();
}

int WorkerPool::busy() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return busy_;
}

void WorkerPool::Run() {
  while (true) {
    std::function<void()> job;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      work_available_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping and drained
      job = std::move(queue_.front());
      queue_.pop_front();
      ++busy_;
    }
    job();
    job = nullptr;  // release captures before reporting idle
    {
      std::lock_guard<std::mutex> lock(mutex_);
      --busy_;
      if (queue_.empty() && busy_ == 0) idle_.notify_all();
    }
  }
}

}  // namespace citypose::server
