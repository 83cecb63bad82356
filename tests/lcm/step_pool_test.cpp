// The sim bridge's stepping threads (amorph/sim/step_pool.h), on their own: every robot stepped
// exactly once per tick, always on its own thread, never in another tick; what a worker writes
// during a tick is what the owner reads after it; the shares are the longest-first assignment
// worked out by hand; whole runs allocate nothing (a counting allocator, which this executable
// installs for all of its threads); the CPU lists wrap over the CPUs this process may use.
#include <gtest/gtest.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <vector>

#include "amorph/sim/step_pool.h"
#include "support/alloc_counter.h"

namespace amorph::sim {
namespace {

using amorph::testing::AllocCounter;

// Records every call; checks the pool's promises from inside the calls. Each robot's slots are
// written by the robot's thread only (the pool's contract), so plain fields suffice; a break of
// the contract shows up as a wrong count, a wrong tick or a wrong thread.
class Recorder final : public StepPool::Work {
 public:
  explicit Recorder(int robots)
      : calls(static_cast<size_t>(robots), 0),
        last_tick(static_cast<size_t>(robots), -1),
        value(static_cast<size_t>(robots), 0),
        os_thread(static_cast<size_t>(StepPool::kMaxThreads), 0) {}
  void step(int thread, int robot, int64_t tick) noexcept override {
    const size_t r = static_cast<size_t>(robot);
    ++calls[r];
    if (last_tick[r] != tick - 1) wrong_tick.store(true);
    last_tick[r] = tick;
    if (pool && pool->thread_of(robot) != thread) wrong_thread.store(true);
    // Which OS thread runs pool thread `thread`: the same one every time.
    const long tid = ::syscall(SYS_gettid);
    long& seen = os_thread[static_cast<size_t>(thread)];
    if (seen == 0) seen = tid;
    else if (seen != tid) moved.store(true);
    // State that depends on every earlier tick: the owner checks it after each tick.
    value[r] = value[r] * 31 + static_cast<uint64_t>(tick) + r;
  }
  const StepPool* pool = nullptr;
  std::vector<int64_t> calls, last_tick;
  std::vector<uint64_t> value;
  std::vector<long> os_thread;
  std::atomic<bool> wrong_tick{false}, wrong_thread{false}, moved{false};
};

std::vector<double> mixed_costs(int robots) {
  std::vector<double> c;
  for (int r = 0; r < robots; ++r) c.push_back(1.0 + (r * 7) % 5);  // 1..5, in no order
  return c;
}

TEST(StepPool, EveryRobotIsSteppedExactlyOncePerTickOnItsOwnThread) {
  constexpr int64_t kTicks = 300;
  for (int threads : {1, 2, 3, 5}) {
    for (int robots : {1, 4, 13}) {
      SCOPED_TRACE(std::to_string(threads) + " threads, " + std::to_string(robots) + " robots");
      Recorder rec(robots);
      auto made = StepPool::create(mixed_costs(robots), threads, {}, &rec);
      ASSERT_TRUE(made.ok()) << made.error;
      StepPool& pool = *made.pool;
      rec.pool = &pool;
      std::vector<uint64_t> want(static_cast<size_t>(robots), 0);
      for (int64_t k = 0; k < kTicks; ++k) {
        pool.begin_tick(k);
        pool.run_own_share();
        pool.wait();
        ASSERT_TRUE(pool.finished());
        // After the tick: every robot stepped k + 1 times, its state as if stepped in order.
        for (int r = 0; r < robots; ++r) {
          want[static_cast<size_t>(r)] = want[static_cast<size_t>(r)] * 31 +
                                         static_cast<uint64_t>(k) + static_cast<uint64_t>(r);
          ASSERT_EQ(rec.calls[static_cast<size_t>(r)], k + 1) << "robot " << r << " tick " << k;
          ASSERT_EQ(rec.value[static_cast<size_t>(r)], want[static_cast<size_t>(r)]) << r;
        }
        const TickTiming t = pool.tick_timing();
        ASSERT_LE(t.begun_ns, t.latest_start_ns);
        ASSERT_LE(t.latest_start_ns, t.latest_end_ns);
      }
      EXPECT_FALSE(rec.wrong_tick.load());
      EXPECT_FALSE(rec.wrong_thread.load());
      EXPECT_FALSE(rec.moved.load()) << "a pool thread ran on two OS threads";
      // The owner is thread 0; the workers are other threads, one each.
      EXPECT_EQ(rec.os_thread[0], ::syscall(SYS_gettid)) << "thread 0 is the owner";
      std::vector<long> tids;
      for (int t = 0; t < threads; ++t)
        if (rec.os_thread[static_cast<size_t>(t)] != 0) tids.push_back(rec.os_thread[static_cast<size_t>(t)]);
      std::sort(tids.begin(), tids.end());
      EXPECT_EQ(std::adjacent_find(tids.begin(), tids.end()), tids.end()) << "two pool threads shared one OS thread";
      // The shares partition the robots, each in increasing order.
      std::vector<int> owner(static_cast<size_t>(robots), -1);
      for (int t = 0; t < threads; ++t) {
        const std::vector<int>& share = pool.robots_of(t);
        EXPECT_TRUE(std::is_sorted(share.begin(), share.end()));
        for (int r : share) {
          EXPECT_EQ(owner[static_cast<size_t>(r)], -1) << "robot " << r << " in two shares";
          owner[static_cast<size_t>(r)] = t;
          EXPECT_EQ(pool.thread_of(r), t);
        }
      }
      EXPECT_EQ(std::count(owner.begin(), owner.end(), -1), 0) << "a robot in no share";
    }
  }
}

TEST(StepPool, SharesAreTheLongestFirstAssignment) {
  // By hand: by decreasing cost (ties by index) 0 (5), 1 (3), 2 (3), 3 (2), 4 (2), 5 (1); each
  // to the least-loaded thread (ties: the lower one): 0 -> t0 (5); 1 -> t1 (3); 2 -> t1 (6);
  // 3 -> t0 (7); 4 -> t1 (8); 5 -> t0 (8).
  Recorder rec(6);
  auto made = StepPool::create({5, 3, 3, 2, 2, 1}, 2, {}, &rec);
  ASSERT_TRUE(made.ok()) << made.error;
  EXPECT_EQ(made.pool->robots_of(0), (std::vector<int>{0, 3, 5}));
  EXPECT_EQ(made.pool->robots_of(1), (std::vector<int>{1, 2, 4}));
  // Three threads, equal costs: round robin by index.
  auto equal = StepPool::create({1, 1, 1, 1, 1, 1, 1}, 3, {}, &rec);
  ASSERT_TRUE(equal.ok());
  EXPECT_EQ(equal.pool->robots_of(0), (std::vector<int>{0, 3, 6}));
  EXPECT_EQ(equal.pool->robots_of(1), (std::vector<int>{1, 4}));
  EXPECT_EQ(equal.pool->robots_of(2), (std::vector<int>{2, 5}));
  // More threads than robots: the last ones have nothing, and a tick still finishes.
  auto wide = StepPool::create({2, 1}, 4, {}, &rec);
  ASSERT_TRUE(wide.ok());
  EXPECT_TRUE(wide.pool->robots_of(3).empty());
  rec.pool = wide.pool.get();
  wide.pool->begin_tick(0);
  wide.pool->run_own_share();
  wide.pool->wait();
  EXPECT_EQ(rec.calls[0], 1);
  EXPECT_EQ(rec.calls[1], 1);
}

TEST(StepPool, CountingHookSeesAllocations) {
  AllocCounter armed;
  std::vector<int>* v = new std::vector<int>(10);
  asm volatile("" : : "r"(v) : "memory");
  delete v;
  EXPECT_GE(armed.count(), 2);
}

// Whole ticks, the owner's wait and the workers' wake-ups included, allocate nothing.
TEST(StepPool, TicksAllocateNothing) {
  for (int threads : {1, 2, 4}) {
    Recorder rec(9);
    auto made = StepPool::create(mixed_costs(9), threads, StepPool::cpus_from(0, threads), &rec);
    ASSERT_TRUE(made.ok()) << made.error;
    StepPool& pool = *made.pool;
    pool.begin_tick(0);  // the workers' first wake-up (thread start-up) outside the count
    pool.run_own_share();
    pool.wait();
    long allocations = 0;
    {
      AllocCounter armed;
      for (int64_t k = 1; k <= 2000; ++k) {
        pool.begin_tick(k);
        pool.run_own_share();
        pool.wait();
        (void)pool.tick_timing();
      }
      allocations = armed.count();
    }
    EXPECT_EQ(allocations, 0) << threads << " threads";
    EXPECT_EQ(rec.calls[8], 2001);
    for (int t = 1; t < threads; ++t) EXPECT_TRUE(pool.pinned(t)) << t;
  }
}

TEST(StepPool, CpuListsWrapOverTheCpusThisProcessMayUse) {
  EXPECT_TRUE(StepPool::cpus_from(-1, 4).empty());
  const int n = StepPool::available_cpus();
  ASSERT_GE(n, 1);
  const std::vector<int> cpus = StepPool::cpus_from(0, 2 * n + 1);
  ASSERT_EQ(cpus.size(), static_cast<size_t>(2 * n + 1));
  for (int i = 0; i < n; ++i) {
    EXPECT_EQ(cpus[static_cast<size_t>(i)], cpus[static_cast<size_t>(i + n)]);
    if (i > 0) {
      EXPECT_LT(cpus[static_cast<size_t>(i - 1)], cpus[static_cast<size_t>(i)]);
    }
  }
  // Starting past the last CPU wraps to the first; starting at the second CPU puts it first.
  EXPECT_EQ(StepPool::cpus_from(100000, 1), std::vector<int>{cpus[0]});
  if (n > 1) {
    EXPECT_EQ(StepPool::cpus_from(cpus[1], 1), std::vector<int>{cpus[1]});
  }
}

TEST(StepPool, RefusesBadArguments) {
  Recorder rec(2);
  EXPECT_FALSE(StepPool::create({1, 1}, 0, {}, &rec).ok());
  EXPECT_FALSE(StepPool::create({1, 1}, StepPool::kMaxThreads + 1, {}, &rec).ok());
  EXPECT_FALSE(StepPool::create({1, 0}, 1, {}, &rec).ok());
  EXPECT_FALSE(StepPool::create({1, NAN}, 1, {}, &rec).ok());
  EXPECT_FALSE(StepPool::create({1, 1}, 2, {0}, &rec).ok()) << "one CPU for two threads";
  EXPECT_FALSE(StepPool::create({1, 1}, 1, {}, nullptr).ok());
}

}  // namespace
}  // namespace amorph::sim
