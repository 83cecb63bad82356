// StepPool: a fixed team of threads that steps a fixed set of robots once per control step, each
// robot always on the same thread. `amorph sim` (SimBridge, bridge.h) steps its MuJoCo robots on
// one.
//
// Why: one thread steps 32 mixed MuJoCo bodies in 3-4 ms on this project's 2-core machine, so it
// cannot hold 500 Hz (docs/lcm.md, Performance); N threads step N disjoint shares side by side.
// Thread 0 is the owner, the thread that calls begin_tick(): it steps its own share in
// run_own_share() and can do its I/O between its robots and while it waits for the others. A
// pool of one thread is therefore the single-threaded loop exactly.
//
// Assignment, fixed at create(): robots by decreasing cost estimate (ties: lower index first),
// each to the thread with the least estimated work so far (ties: the lower thread); each thread
// then steps its robots in increasing index order. Deterministic: the same costs and thread
// count give the same shares on every run. Which thread steps a robot changes only timing, never
// what the robot does (each robot's state belongs to its thread alone during a tick).
//
// Invariants: every robot belongs to exactly one thread. Between begin_tick(k) and the moment
// finished() returns true, Work::step(thread, robot, k) is called exactly once for every robot,
// on the robot's own thread, and never for another tick. begin_tick(k + 1) must not be called
// before finished() has returned true for tick k (the ticks are separated by a full barrier).
// Memory: what the owner wrote before begin_tick(k) is visible to every worker during tick k,
// and what a worker wrote during tick k is visible to the owner once finished() returned true
// (release / acquire on the tick counter and on the count of threads still stepping).
//
// Waiting: between ticks the workers sleep in a futex wait (std::atomic::wait), never spin, so
// an idle pool leaves its CPUs to whoever shares them (the policy node, on a small machine).
// begin_tick() wakes them with one futex wake; the last worker to finish a tick makes done_fd()
// readable with one eventfd write, so the owner can wait for the tick's end and for its sockets
// in one poll().
//
// Cost: create() allocates, starts threads - 1 threads and pins them to their CPUs (system
// calls). Per tick: begin_tick() is two atomic writes and a futex wake; a thread's share
// (run_share) allocates nothing, takes no lock and makes no system call of its own: it is
// AMORPH_NONBLOCKING, so the RealtimeSanitizer build aborts if it, or a Work::step under it,
// does any of that (tests/lcm/bridge_realtime_test.cpp), except inside a SystemCall scope (below);
// then one eventfd write by the last worker to finish. tests/lcm/step_pool_test.cpp counts the
// allocations of whole runs with a counting allocator.
// Thread safety: create(), begin_tick(), run_own_share(), finished(), wait(), clear_done(),
// tick_timing() and the destructor are for the owner thread. Work::step runs concurrently for
// robots of different threads: it may touch only its robot's state, or synchronise by itself.
// Failure: create() returns an error for a bad thread count, a cost that is not a positive
// number, or a thread that cannot start. A CPU a worker could not be pinned to is reported by
// pinned(); the worker then runs unpinned.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "amorph/realtime.h"

namespace amorph::sim {

class StepPool;
struct StepPoolResult {
  std::unique_ptr<StepPool> pool;  // null on failure
  std::string error;
  bool ok() const { return pool != nullptr; }
};

// When the threads of one tick started and finished their shares [ns, CLOCK_MONOTONIC].
struct TickTiming {
  int64_t begun_ns = 0;        // begin_tick()
  int64_t latest_start_ns = 0; // the last thread to start its share (the slowest wake-up)
  int64_t latest_end_ns = 0;   // the last thread to finish its share: the tick's stepping is over
};

class StepPool {
 public:
  // The most threads a pool has: far more than a machine that runs one sim has cores.
  static constexpr int kMaxThreads = 256;

  // What the pool runs for each robot and tick.
  class Work {
   public:
    // Steps `robot` for control step `tick`, on pool thread `thread` (0: the owner). Called
    // exactly once per robot and tick; must not throw.
    virtual void step(int thread, int robot, int64_t tick) noexcept = 0;

   protected:
    ~Work() = default;
  };

  // A scope inside Work::step in which a system call or a lock is allowed: in the
  // RealtimeSanitizer build it suspends the sanitizer's checks for its lifetime, elsewhere it is
  // nothing. Each use is a stated exception to the real-time promise (the bridge's: publishing
  // a robot's observation is one sendmsg), not a way around it.
  class SystemCall {
   public:
    SystemCall() noexcept;
    ~SystemCall();
    SystemCall(const SystemCall&) = delete;
    SystemCall& operator=(const SystemCall&) = delete;
  };

  // costs: one estimate per robot (any unit, > 0). threads: 1..kMaxThreads (more threads than
  // robots leaves some without work). cpus: empty (no pinning) or one CPU per thread: worker i
  // (i >= 1) pins itself to cpus[i] at start; the owner pins itself (cpus[0]: pin_this_thread in
  // amorph/clock.h). `work` must outlive the pool.
  static StepPoolResult create(const std::vector<double>& costs, int threads,
                               std::vector<int> cpus, Work* work);
  ~StepPool();  // stops and joins the workers; call it between ticks (finished() true)
  StepPool(const StepPool&) = delete;
  StepPool& operator=(const StepPool&) = delete;

  int threads() const { return threads_; }
  int robots() const { return static_cast<int>(thread_of_.size()); }
  int thread_of(int robot) const { return thread_of_[static_cast<size_t>(robot)]; }
  const std::vector<int>& robots_of(int thread) const {
    return shares_[static_cast<size_t>(thread)];
  }
  // Worker `thread` was pinned to its CPU (true for the owner, and for every thread without cpus).
  // Valid once the worker has started: after the first tick.
  bool pinned(int thread) const;

  // Starts tick `tick`: every worker steps its share. The owner then calls run_own_share().
  void begin_tick(int64_t tick) noexcept;
  // The owner's share of the tick begun (thread 0's robots), on the calling thread.
  void run_own_share() noexcept;
  // True once every thread has finished its share of the tick begun (true before the first).
  bool finished() const noexcept {
    return pending_.load(std::memory_order_acquire) == 0;
  }
  // Readable (POLLIN) when a tick has finished since the last clear_done(); it may also be
  // readable from an earlier tick, so wait on finished(), not on the descriptor alone.
  int done_fd() const { return done_fd_; }
  void clear_done() noexcept;  // reads done_fd() (non-blocking)
  // Blocks until finished() (poll on done_fd()): for an owner with nothing else to wait for.
  void wait() noexcept;
  // The tick just finished; valid once finished() returned true.
  TickTiming tick_timing() const noexcept;

  // The CPUs `threads` threads are pinned to: the CPUs this process may run on
  // (sched_getaffinity), starting at the first one >= first_cpu and wrapping around; thread i
  // gets the i-th (modulo how many there are). Empty when first_cpu < 0 (do not pin).
  static std::vector<int> cpus_from(int first_cpu, int threads);
  // How many CPUs this process may run on (at least 1).
  static int available_cpus();

 private:
  StepPool() = default;
  void worker(int thread);
  // One thread's robots for the current tick, then its end time.
  void run_share(int thread) noexcept AMORPH_NONBLOCKING;

  int threads_ = 1;
  Work* work_ = nullptr;
  std::vector<int> thread_of_;            // robot -> thread
  std::vector<std::vector<int>> shares_;  // thread -> its robots, increasing
  std::vector<int> cpus_;
  // Per thread, on its own cache line: written by that thread only.
  struct alignas(64) PerThread {
    int64_t start_ns = 0, end_ns = 0;
    std::atomic<bool> pinned{true};
  };
  std::unique_ptr<PerThread[]> per_thread_;
  std::vector<std::thread> workers_;
  int done_fd_ = -1;
  int64_t tick_ = 0;        // the tick begun; written by the owner before generation_ moves
  int64_t begun_ns_ = 0;
  alignas(64) std::atomic<uint32_t> generation_{0};  // +1 per tick (and at stop): wakes workers
  alignas(64) std::atomic<int> pending_{0};          // threads still stepping the current tick
  std::atomic<bool> stop_{false};
};

}  // namespace amorph::sim
