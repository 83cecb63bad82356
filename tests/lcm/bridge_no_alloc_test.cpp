// Proof that the sim bridge's run allocates nothing per control step, whatever the number of
// stepping threads: a counting allocator (support/alloc_counter.h, installed for every thread of
// this executable: the pool's workers too) armed around whole SimBridge::run() calls, short and
// ten times as long, in lockstep and in real time, with progress reports on. The start and the
// end of a run allocate a fixed amount (reserving the samples, copying the report), so the two
// counts are equal exactly when nothing in between allocated. The policy node runs as a separate
// process (`amorph serve`), so that its allocations are not counted here; udpm inside a network
// namespace of the test's own (netns.h).
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "amorph/sim/bridge.h"
#include "lcm/child_process.h"
#include "lcm/netns.h"
#include "support/alloc_counter.h"
#include "support/random_policy.h"

namespace amorph::sim {
namespace {

using namespace std::chrono_literals;
using amorph::testing::AllocCounter;

const std::vector<std::string> kBodies = {"walker_7_main", "humanoid_2d_9_full",
                                          "cheetah_4_front", "hopper_3", "walker_4_flipped"};

class BridgeNoAlloc : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string netns = amorph::testing::enter_private_network_namespace();
    ASSERT_EQ(netns, "") << netns;
    ASSERT_TRUE(amorph::testing::only_loopback()) << "refusing udpm outside a private namespace";
    dir_ = ::testing::TempDir() + "/amorph_bridge_no_alloc_" + std::to_string(getpid());
    std::filesystem::create_directories(dir_);
    const auto bytes = amorph::testing::random_policy_bytes(amorph::testing::paper_actor_config(), 5);
    std::ofstream(dir_ + "/actor.amorph", std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    ASSERT_TRUE(serve_.start({AMORPH_BINARY, "serve", "--policy", dir_ + "/actor.amorph",
                              "--lcm-url", amorph::testing::kNamespacedUdpm, "--stats-seconds", "0"},
                             dir_ + "/serve.out", dir_ + "/serve.err"));
    for (int i = 0; i < 500 && serve_.err().find("for up to") == std::string::npos; ++i)
      std::this_thread::sleep_for(10ms);
    ASSERT_NE(serve_.err().find("for up to"), std::string::npos) << serve_.err();
  }
  void TearDown() override {
    serve_.signal(SIGTERM);
    serve_.wait(3000ms);
    std::filesystem::remove_all(dir_);
  }

  // Allocations during one run() of `steps` control steps; the run's report in *out.
  long allocations_of_run(int threads, bool lockstep, double rate, int64_t steps,
                          BridgeReport* out) {
    BridgeOptions o;
    o.envs = kBodies;
    o.rate_hz = rate;
    o.seconds = static_cast<double>(steps) / rate;
    o.lockstep = lockstep;
    o.policy_timeout_ms = 2000;
    o.lcm_url = amorph::testing::kNamespacedUdpm;
    o.threads = threads;
    o.cpu = 0;
    o.announce_period_s = 0.1;   // several announcements on the counted path
    o.progress_period_s = 0.05;  // and several progress reports
    o.on_progress = [this](const BridgeProgress& p) { progress_reports_ += p.control_steps > 0; };
    BridgeResult b = SimBridge::create(o);
    EXPECT_TRUE(b.ok()) << b.error;
    if (!b.ok()) return -1;
    long count = 0;
    {
      AllocCounter armed;
      *out = b.bridge->run();
      count = armed.count();
    }
    return count;
  }

  std::string dir_;
  amorph::testing::ChildProcess serve_;
  long progress_reports_ = 0;
};

TEST_F(BridgeNoAlloc, CountingHookSeesAllocations) {
  AllocCounter armed;
  auto* v = new std::vector<double>(100);
  asm volatile("" : : "r"(v) : "memory");
  delete v;
  EXPECT_GE(armed.count(), 2);
}

TEST_F(BridgeNoAlloc, ARunAllocatesTheSameWhateverItsLength) {
  BridgeReport warm_up;
  allocations_of_run(2, true, 200, 20, &warm_up);  // whatever the libraries set up once
  for (const bool lockstep : {true, false}) {
    for (const int threads : {1, 3}) {
      SCOPED_TRACE(std::string(lockstep ? "lockstep" : "real time") + ", " +
                   std::to_string(threads) + " threads");
      // Real time at 200 Hz: 0.5 s and 3 s.
      const int64_t short_steps = lockstep ? 60 : 100, long_steps = 6 * short_steps;
      BridgeReport short_run, long_run;
      progress_reports_ = 0;
      const long short_count = allocations_of_run(threads, lockstep, 200, short_steps, &short_run);
      const long reports_in_short = progress_reports_;
      const long long_count = allocations_of_run(threads, lockstep, 200, long_steps, &long_run);
      ASSERT_EQ(long_run.control_steps, long_steps);
      ASSERT_EQ(long_run.threads, threads);
      EXPECT_GT(progress_reports_, reports_in_short) << "the long run reported progress more often";
      for (const BridgeReport* rep : {&short_run, &long_run})
        for (const RobotReport& r : rep->robots)
          ASSERT_GT(r.answered, 0) << r.env << ": the node never answered, nothing was measured";
      EXPECT_EQ(long_count, short_count)
          << "the longer run allocated more: something allocates per control step";
      EXPECT_LT(short_count, 200) << "the fixed cost of a run (reserve, report) grew";
    }
  }
}

}  // namespace
}  // namespace amorph::sim
