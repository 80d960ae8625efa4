#include "control/anfis/thread_pool.h"

#include <algorithm>
#include <exception>

namespace cubreach::anfis {

ThreadPool::ThreadPool(int num_threads) {
  if (num_threads <= 0) {
    num_threads = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  }
  workers_.reserve(static_cast<std::size_t>(num_threads - 1));
  for (int w = 1; w < num_threads; ++w) {
    workers_.emplace_back([this, w] { WorkerLoop(w); });
  }
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  start_cv_.notify_all();
  workers_.clear();  // joins
}

void ThreadPool::Drain(int worker) {
  for (;;) {
    int task = 0;
    {
      std::lock_guard lock(mutex_);
      if (next_task_ >= num_tasks_) return;
      task = next_task_++;
    }
    try {
      fn_(ctx_, task, worker);
    } catch (...) {
      std::lock_guard lock(mutex_);
      if (!error_) error_ = std::current_exception();
    }
  }
}

void ThreadPool::WorkerLoop(int worker) {
  std::uint64_t seen = 0;
  for (;;) {
    {
      std::unique_lock lock(mutex_);
      start_cv_.wait(lock, [&] { return stopping_ || generation_ != seen; });
      if (stopping_) return;
      seen = generation_;
      ++active_;
    }
    Drain(worker);
    {
      std::lock_guard lock(mutex_);
      --active_;
    }
    done_cv_.notify_all();
  }
}

void ThreadPool::RunErased(int num_tasks, Erased fn, void* ctx) {
  if (num_tasks <= 0) return;
  {
    std::lock_guard lock(mutex_);
    fn_ = fn;
    ctx_ = ctx;
    num_tasks_ = num_tasks;
    next_task_ = 0;
    error_ = nullptr;
    ++generation_;
  }
  if (!workers_.empty() && num_tasks > 1) start_cv_.notify_all();
  Drain(0);
  std::exception_ptr error;
  {
    std::unique_lock lock(mutex_);
    // Every task has been taken; wait for workers still running one.
    done_cv_.wait(lock, [&] { return active_ == 0; });
    error = error_;
    error_ = nullptr;
    num_tasks_ = 0;
  }
  if (error) std::rethrow_exception(error);
}

}  // namespace cubreach::anfis
