// Built only in the RealtimeSanitizer build (-DAMORPH_RTSAN=ON, clang-22 -fsanitize=realtime):
// the sim bridge's stepping threads run each share of a control step (StepPool::run_share)
// under [[clang::nonblocking]], so the sanitizer aborts the process if a robot's step (taking the
// answer, MuJoCo's mj_step, observe, encode and sign, the hand-over atomics, the samples)
// allocates, locks or makes a system call, on any thread of the pool. The two stated exceptions,
// each in a StepPool::SystemCall scope, are the publish of each observation and thread 0's reads
// of the action channel. A whole run in lockstep and in real time against a policy node in this
// process, udpm inside a network namespace of the test's own, with a key (signing is in the step).
// (tests/runtime/realtime_sanitizer_test.cpp proves the sanitizer is live in this build.)
#include <gtest/gtest.h>

#include "amorph/node/auth.h"
#include "amorph/node/policy_node.h"
#include "amorph/sim/bridge.h"
#include "lcm/netns.h"
#include "support/random_policy.h"

namespace amorph::sim {
namespace {

TEST(BridgeRealtime, PooledStepsAreNonblockingOnEveryThread) {
  const std::string netns = amorph::testing::enter_private_network_namespace();
  ASSERT_EQ(netns, "") << netns;
  ASSERT_TRUE(amorph::testing::only_loopback()) << "refusing udpm outside a private namespace";
  auto bytes = amorph::testing::random_policy_bytes(amorph::testing::paper_actor_config(), 8);
  auto policy = Policy::load_buffer(bytes.data(), bytes.size()).policy;
  ASSERT_TRUE(policy);
  uint8_t key_bytes[node::kKeyBytes] = {};
  for (size_t i = 0; i < node::kKeyBytes; ++i) key_bytes[i] = static_cast<uint8_t>(7 * i + 3);
  std::shared_ptr<const node::MessageKey> key = node::MessageKey::from_bytes(key_bytes).key;
  ASSERT_TRUE(key);
  node::NodeOptions no;
  no.lcm_url = amorph::testing::kNamespacedUdpm;
  no.auth_key = key;
  auto node = node::PolicyNode::create(policy, no);
  ASSERT_TRUE(node.ok()) << node.error;
  node.node->start();
  for (const bool lockstep : {true, false}) {
    BridgeOptions o;
    // The paper's families (19 features, as the policy reads): RK4 and Euler, contacts,
    // terminations and resets over 300 steps.
    o.envs = {"walker_7_main", "cheetah_7_full", "humanoid_2d_9_full", "hopper_4",
              "walker_4_flipped", "walker_2_main", "cheetah_4_front", "hopper_3"};
    o.rate_hz = 200;
    o.seconds = 1.5;
    o.lockstep = lockstep;
    o.policy_timeout_ms = 500;
    o.lcm_url = amorph::testing::kNamespacedUdpm;
    o.auth_key = key;
    o.threads = 3;
    o.progress_period_s = 0.2;
    long reports = 0;
    o.on_progress = [&reports](const BridgeProgress&) { ++reports; };
    BridgeResult b = SimBridge::create(o);
    ASSERT_TRUE(b.ok()) << b.error;
    const BridgeReport rep = b.bridge->run();
    EXPECT_EQ(rep.control_steps, 300);
    EXPECT_GT(reports, 0);
    for (const RobotReport& r : rep.robots) {
      EXPECT_EQ(r.steps, 300) << r.env;
      EXPECT_GT(r.answered, 0) << r.env << ": the node never answered";
    }
  }
  node.node->stop();
}

}  // namespace
}  // namespace amorph::sim
