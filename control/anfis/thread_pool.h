#pragma once

/// @file
/// A small fixed pool of worker threads for the batch work of training (split over samples).
/// Not for the real-time thread: Run() blocks on a condition variable.

#include <algorithm>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <mutex>
#include <thread>
#include <type_traits>
#include <vector>

namespace cubreach::anfis {

/// Fixed-size pool; the calling thread takes part as worker 0, so a pool of size 1 starts no
/// thread. Not copyable or movable. Run() is not reentrant and must be called from one thread
/// at a time.
class ThreadPool {
 public:
  /// `num_threads` ≤ 0 means std::thread::hardware_concurrency() (at least 1).
  explicit ThreadPool(int num_threads = 0);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  /// Number of workers, including the calling thread.
  int size() const { return static_cast<int>(workers_.size()) + 1; }

  /// Calls fn(task, worker) for every task in [0, num_tasks), spread over the workers, and
  /// returns when all have finished. `worker` is in [0, size()) and identifies per-worker
  /// scratch space. The first exception thrown by fn is rethrown here (after all tasks ran).
  template <typename Fn>
  void Run(int num_tasks, Fn&& fn) {
    auto trampoline = [](void* ctx, int task, int worker) {
      (*static_cast<std::remove_reference_t<Fn>*>(ctx))(task, worker);
    };
    RunErased(num_tasks, trampoline, static_cast<void*>(&fn));
  }

  /// Splits [0, count) into size() contiguous ranges (fewer if count is smaller) and calls
  /// fn(begin, end, part) once per range, part in [0, size()). Per-part scratch and partial
  /// sums indexed by `part` give results that do not depend on which thread ran which range,
  /// so reductions over parts in part order are deterministic.
  template <typename Fn>
  void ParallelFor(std::int64_t count, Fn&& fn) {
    const int parts =
        static_cast<int>(std::min<std::int64_t>(size(), std::max<std::int64_t>(count, 1)));
    Run(parts, [&](int task, int /*worker*/) {
      const std::int64_t begin = count * task / parts;
      const std::int64_t end = count * (task + 1) / parts;
      if (begin < end) fn(begin, end, task);
    });
  }

 private:
  using Erased = void (*)(void*, int, int);
  void RunErased(int num_tasks, Erased fn, void* ctx);
  void WorkerLoop(int worker);
  void Drain(int worker);

  std::vector<std::jthread> workers_;
  std::mutex mutex_;
  std::condition_variable start_cv_;
  std::condition_variable done_cv_;
  std::uint64_t generation_{0};
  bool stopping_{false};
  Erased fn_{nullptr};
  void* ctx_{nullptr};
  int num_tasks_{0};
  int next_task_{0};
  int active_{0};
  std::exception_ptr error_;
};

}  // namespace cubreach::anfis
