#pragma once
/// @file
/// @brief A persistent team of threads for work items that must run at the same time (the
/// SGM's wavefront, where each worker waits for its neighbour's progress): no thread creation
/// and no allocation per call once the team has grown to the largest size asked for.
///
/// `ThreadTeam::runEach(n, f)` calls f(0) on the calling thread and f(1) .. f(n - 1) on n - 1
/// helper threads, all concurrently, and returns when all have finished; n <= 1 runs f(0)
/// alone. Unlike f6d::parallelFor, which may run chunks one after another, every item gets its
/// own thread, so items may wait for each other. `run(threads, f)` is the two-item form: f(0)
/// and f(1) on two threads when threads >= 2, one after the other otherwise.
/// The work split is fixed by the caller, so results must not depend on which thread runs an
/// item. An exception thrown by any item is rethrown by the call after all items finished (the
/// one of the lowest item index).
/// Threading: one call at a time per team; helpers are started on first use and joined by the
/// destructor.

#include <condition_variable>
#include <exception>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace f6d::detail {

class ThreadTeam {
 public:
  ThreadTeam() = default;
  ThreadTeam(const ThreadTeam&) = delete;
  ThreadTeam& operator=(const ThreadTeam&) = delete;
  ~ThreadTeam() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      quit_ = true;
    }
    cv_.notify_all();
    for (auto& h : helpers_) h.join();
  }

  /// f(0) .. f(n - 1), each on its own thread (see the file comment).
  template <class F>
  void runEach(int n, F& f) {
    if (n <= 1) {
      f(0);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      while (int(helpers_.size()) < n - 1) {
        const int index = int(helpers_.size()) + 1;
        errors_.resize(helpers_.size() + 2);
        helpers_.emplace_back([this, index] { loop(index); });
      }
      task_ = &f;
      call_ = [](void* p, int i) { (*static_cast<F*>(p))(i); };
      active_ = n;
      pending_ = n - 1;
      for (auto& e : errors_) e = nullptr;
      ++generation_;
    }
    cv_.notify_all();
    std::exception_ptr mine;
    try {
      f(0);
    } catch (...) {
      mine = std::current_exception();
    }
    std::unique_lock<std::mutex> lock(mutex_);
    cv_done_.wait(lock, [this] { return pending_ == 0; });
    if (mine) std::rethrow_exception(mine);
    for (auto& e : errors_)
      if (e) std::rethrow_exception(e);
  }

  /// Two items: f(0) and f(1), on two threads when threads >= 2, else in sequence.
  template <class F>
  void run(int threads, F& f) {
    if (threads < 2) {
      f(0);
      f(1);
      return;
    }
    runEach(2, f);
  }

  /// Helper threads started so far.
  int helpers() const noexcept { return int(helpers_.size()); }

 private:
  void loop(int index) {
    unsigned long seen = 0;
    for (;;) {
      void* task;
      void (*call)(void*, int);
      {
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait(lock, [&] { return quit_ || (generation_ != seen && index < active_); });
        if (quit_) return;
        seen = generation_;
        task = task_;
        call = call_;
      }
      std::exception_ptr err;
      try {
        call(task, index);
      } catch (...) {
        err = std::current_exception();
      }
      bool last;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        errors_[std::size_t(index)] = err;
        last = --pending_ == 0;
      }
      if (last) cv_done_.notify_all();
    }
  }

  std::vector<std::thread> helpers_;
  std::vector<std::exception_ptr> errors_;  // by item index (guarded by mutex_)
  std::mutex mutex_;
  std::condition_variable cv_, cv_done_;
  void* task_ = nullptr;
  void (*call_)(void*, int) = nullptr;
  unsigned long generation_ = 0;
  int active_ = 0, pending_ = 0;
  bool quit_ = false;
};

}  // namespace f6d::detail
