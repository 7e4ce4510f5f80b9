#include "server/worker_pool.h"

#include <algorithm>
#include <utility>

namespace citypose::server {

WorkerPool::WorkerPool(int num_threads, size_t queue_capacity)
    : queue_capacity_(queue_capacity), num_threads_(std::max(1, num_threads)) {
  threads_.reserve(static_cast<size_t>(num_threads_));
  for (int i = 0; i < num_threads_; ++i) threads_.emplace_back([this] { Run(); });
  timer_ = std::thread([this] { ExpireQueued(); });
}

WorkerPool::~WorkerPool() { Shutdown(); }

bool WorkerPool::TrySubmit(std::function<void()>& job) {
  return TrySubmit(job, Clock::time_point::max(), nullptr);
}

bool WorkerPool::TrySubmit(std::function<void()>& job, Clock::time_point deadline,
                           std::function<void()> on_expired) {
  const bool timed = on_expired != nullptr && deadline != Clock::time_point::max();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    // Admitted = running + waiting; a job handed to an idle worker waits here for an instant,
    // so the bound is on the sum, not on the queue alone.
    if (stopping_ || static_cast<size_t>(busy_) + queue_.size() >=
                         static_cast<size_t>(num_threads_) + queue_capacity_) {
      return false;
    }
    queue_.push_back({std::move(job), timed ? deadline : Clock::time_point::max(),
                      timed ? std::move(on_expired) : nullptr});
  }
  work_available_.notify_one();
  if (timed) deadlines_changed_.notify_one();
  return true;
}

void WorkerPool::ExpireQueued() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stopping_) {
    // The queue holds at most queue_capacity jobs: a scan is cheaper than keeping a heap.
    Clock::time_point next = Clock::time_point::max();
    for (const Queued& q : queue_) next = std::min(next, q.deadline);
    if (next == Clock::time_point::max()) {
      deadlines_changed_.wait(lock);
      continue;
    }
    if (Clock::now() < next) {
      deadlines_changed_.wait_until(lock, next);
      continue;
    }
    const Clock::time_point now = Clock::now();
    std::vector<std::function<void()>> expired;
    for (auto it = queue_.begin(); it != queue_.end();) {
      if (it->deadline <= now) {
        expired.push_back(std::move(it->on_expired));
        it = queue_.erase(it);
      } else {
        ++it;
      }
    }
    expired_ += expired.size();
    const bool idle = queue_.empty() && busy_ == 0;
    lock.unlock();
    if (idle) idle_.notify_all();
    for (std::function<void()>& f : expired) f();  // outside the lock: it may submit or query
    expired.clear();                               // release captures outside the lock too
    lock.lock();
  }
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
  deadlines_changed_.notify_all();
  if (timer_.joinable()) timer_.join();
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

uint64_t WorkerPool::expired() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return expired_;
}

void WorkerPool::Run() {
  while (true) {
    std::function<void()> job;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      work_available_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping and drained
      job = std::move(queue_.front().job);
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
