// WorkerTeam: a fixed set of threads that run one function together, each on its own share of
// the work (the trainer splits a batch across them), with a barrier for the steps in between.
//
// Determinism: the team never decides who does what; the function does, from its thread index,
// so a computation split this way gives the same bits on every run with the same thread count.
//
// Ownership and lifetime: the team owns its threads; the destructor stops and joins them.
// Cost: the constructor starts threads - 1 threads; run() allocates nothing and wakes them
// through a condition variable (tens of microseconds). Threads sleep between runs.
// Thread safety: run() is called from one thread at a time (the team's owner), which becomes
// thread 0 of the run. The function must not throw (an escaping exception terminates).
#pragma once

#include <barrier>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

namespace amorph::nn {

class WorkerTeam {
 public:
  // threads >= 1 (throws std::invalid_argument otherwise). cpus: when not empty, worker i (i >= 1)
  // is pinned to cpus[i % cpus.size()]; pin the calling thread yourself (amorph::pin_this_thread, amorph/clock.h).
  explicit WorkerTeam(int threads, std::vector<int> cpus = {});
  ~WorkerTeam();
  WorkerTeam(const WorkerTeam&) = delete;
  WorkerTeam& operator=(const WorkerTeam&) = delete;

  int size() const { return threads_; }

  // Calls fn(thread_index) on every thread of the team, the caller being thread 0, and returns
  // when all calls have returned.
  template <typename Fn>
  void run(Fn&& fn) {
    run_job([](void* f, int t) { (*static_cast<Fn*>(f))(t); }, &fn);
  }

  // Inside run(): blocks until every thread of the team has arrived here.
  void barrier() { barrier_.arrive_and_wait(); }

 private:
  void run_job(void (*call)(void*, int), void* fn);
  void worker(int index);

  int threads_;
  std::vector<std::thread> workers_;
  std::barrier<> barrier_;
  std::mutex mutex_;
  std::condition_variable start_, done_;
  void (*call_)(void*, int) = nullptr;
  void* fn_ = nullptr;
  long generation_ = 0;
  int running_ = 0;
  bool stop_ = false;
};

}  // namespace amorph::nn
