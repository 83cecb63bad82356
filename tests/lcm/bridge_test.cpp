// The sim bridge against a policy node, both in this process on udpm inside a network namespace
// the test makes (netns.h): lockstep control equals a closed loop run directly with Session::act;
// the node killed and restarted mid-run (the bridge holds the last action, counts misses, and
// control resumes once the node learns the bodies again); duplicate, late, future, misshapen and
// foreign actions from a misbehaving node are ignored and counted; the robots stepped by a pool
// of threads follow the trajectories of one thread and of the closed loop bit for bit, each
// robot stepped once per control step, and each answer's arrival comes before its handling.
#include <gtest/gtest.h>

#include <mutex>
#include <set>
#include <thread>

#include <lcm/lcm-cpp.hpp>

#include "amorph/node/policy_node.h"
#include "amorph/session.h"
#include "amorph/sim/bridge.h"
#include "lcm/netns.h"
#include "lcm/wire.h"
#include "support/random_policy.h"
#include "support/tolerance.h"

namespace amorph {
namespace {

using namespace std::chrono_literals;
using node::Drop;

const std::vector<std::string> kBodies = {"walker_7_main", "humanoid_2d_9_full",
                                          "cheetah_4_front", "hopper_3"};

std::shared_ptr<const Policy> test_policy() {
  auto bytes = testing::random_policy_bytes(testing::paper_actor_config(), 31);
  return Policy::load_buffer(bytes.data(), bytes.size()).policy;
}

// The reference: each robot's closed loop run directly, as the bridge runs it in lockstep
// (step k applies the answer to observation k - 1; step 0 applies zeros).
double closed_loop_return(const std::string& body, uint64_t seed, int64_t steps,
                          const std::shared_ptr<const Policy>& policy, float constant = NAN) {
  std::string error;
  auto m = sim::resolve_morphology(body, &error);
  EXPECT_TRUE(m.has_value()) << error;
  auto env = sim::Env::create(*m, seed);
  EXPECT_TRUE(env.ok()) << env.error;
  const int n = env.env->limbs();
  auto s = Session::create(policy, n);
  std::vector<float> tokens(static_cast<size_t>(n) * env.env->features_per_limb());
  std::vector<float> action(static_cast<size_t>(n), 0.0f);
  double ret = 0;
  for (int64_t k = 0; k < steps; ++k) {
    auto r = env.env->step(action.data());
    ret += r.reward;
    if (r.done()) env.env->reset();
    env.env->observe(tokens.data());
    if (std::isnan(constant)) {
      EXPECT_EQ(s.session->act(tokens.data(), n, action.data()), ActStatus::kOk);
    } else {
      action.assign(action.size(), constant);
    }
  }
  return ret;
}

class BridgeNetns : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string netns = testing::enter_private_network_namespace();
    ASSERT_EQ(netns, "") << netns;
    ASSERT_TRUE(testing::only_loopback()) << "refusing udpm outside a private namespace";
    policy_ = test_policy();
    ASSERT_TRUE(policy_);
  }
  std::unique_ptr<node::PolicyNode> start_node() {
    node::NodeOptions o;
    o.lcm_url = testing::kNamespacedUdpm;
    auto r = node::PolicyNode::create(policy_, o);
    EXPECT_TRUE(r.ok()) << r.error;
    if (r.ok()) r.node->start();
    return std::move(r.node);
  }
  sim::BridgeOptions options(double rate, double seconds, bool lockstep) {
    sim::BridgeOptions o;
    o.envs = kBodies;
    o.rate_hz = rate;
    o.seconds = seconds;
    o.lockstep = lockstep;
    o.lcm_url = testing::kNamespacedUdpm;
    o.seed = 40;
    return o;
  }
  std::shared_ptr<const Policy> policy_;
};

TEST_F(BridgeNetns, LockstepEqualsTheClosedLoopRunDirectly) {
  auto node = start_node();
  ASSERT_TRUE(node);
  auto o = options(200, 1.0, true);  // 200 steps
  o.policy_timeout_ms = 2000;        // generous: a miss here would be a failure, not noise
  auto b = sim::SimBridge::create(o);
  ASSERT_TRUE(b.ok()) << b.error;
  const sim::BridgeReport rep = b.bridge->run();
  ASSERT_EQ(rep.robots.size(), kBodies.size());
  EXPECT_EQ(rep.control_steps, 200);
  for (size_t r = 0; r < kBodies.size(); ++r) {
    const sim::RobotReport& rr = rep.robots[r];
    EXPECT_EQ(rr.steps, 200) << rr.env;
    EXPECT_EQ(rr.deadline_misses, 0) << rr.env;
    EXPECT_EQ(rr.answered, 200) << rr.env;
    EXPECT_EQ(rr.rtt_us.size(), 200u);
    const double want = closed_loop_return(kBodies[r], 40 + r, 200, policy_);
    EXPECT_NEAR(rr.total_return, want, 1e-9 * std::max(1.0, std::abs(want))) << rr.env;
  }
  // Every body was announced and served under its own id.
  EXPECT_GE(node->stats().announcements, kBodies.size());
  EXPECT_EQ(node->stats().answered, 200 * kBodies.size());
}

// A node that answers every observation alone, with Session::act on its tokens: unlike the
// policy node, which batches whoever is waiting (act_batch equals act to float rounding only),
// its answers do not depend on timing, so two runs with the same actions are the same bit for bit.
class ActingNode {
 public:
  explicit ActingNode(std::shared_ptr<const Policy> policy)
      : lcm_(testing::kNamespacedUdpm), session_(Session::create(policy, kMaxLimbs).session) {
    sub_ = lcm_.subscribe(node::kObservationChannel, &ActingNode::on_obs, this);
    thread_ = std::thread([this] {
      while (!stop_) lcm_.handleTimeout(10);
    });
  }
  ~ActingNode() {
    stop_ = true;
    thread_.join();
    lcm_.unsubscribe(sub_);
  }
  bool good() { return lcm_.good() && session_; }

 private:
  static constexpr int kMaxLimbs = 32;
  void on_obs(const lcm::ReceiveBuffer* rbuf, const std::string&) {
    amorph_lcm::observation_t o{};
    if (node::decode_observation(rbuf->data, rbuf->data_size, {19, kMaxLimbs}, &o) != Drop::kNone)
      return;
    amorph_lcm::action_t a{};
    a.n_limbs = o.n_limbs;
    a.robot_id = o.robot_id;
    a.incarnation = o.incarnation;
    a.node_id = 77;
    a.sequence = o.sequence;
    a.compute_us = 1;
    a.batch_robots = 1;
    a.actions.assign(static_cast<size_t>(o.n_limbs), 0.0f);
    if (session_->act(o.tokens.data(), o.n_limbs, a.actions.data()) != ActStatus::kOk) return;
    const std::vector<uint8_t> b = amorph::testing::encode_message(a);
    lcm_.publish(node::kActionChannel, b.data(), static_cast<unsigned>(b.size()));
  }
  lcm::LCM lcm_;
  std::unique_ptr<Session> session_;
  lcm::Subscription* sub_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// Eight robots stepped by one thread, by two and by three, in lockstep against a node whose
// answers depend on the tokens alone: every robot's run is the same bit for bit (its return and
// its tokens after the last step), and equal to its closed loop run directly (the truth that
// knows nothing of threads). Which thread steps a robot changes only timing.
TEST_F(BridgeNetns, PooledSteppingGivesTheOneThreadTrajectoriesBitForBit) {
  ActingNode acting(policy_);
  ASSERT_TRUE(acting.good());
  std::vector<std::string> bodies = kBodies;
  bodies.insert(bodies.end(), kBodies.begin(), kBodies.end());
  constexpr int64_t kSteps = 120;
  struct Run {
    std::vector<double> returns;
    std::vector<std::vector<float>> tokens;
    std::set<int> threads_used;
  };
  std::vector<Run> runs;
  for (int threads : {1, 2, 3}) {
    SCOPED_TRACE(std::to_string(threads) + " threads");
    auto o = options(kSteps, 1.0, true);
    o.envs = bodies;
    o.threads = threads;
    o.policy_timeout_ms = 2000;  // a miss here would be a failure, not noise
    auto b = sim::SimBridge::create(o);
    ASSERT_TRUE(b.ok()) << b.error;
    ASSERT_EQ(b.bridge->threads(), threads);
    const sim::BridgeReport rep = b.bridge->run();
    ASSERT_EQ(rep.control_steps, kSteps);
    ASSERT_EQ(rep.threads, threads);
    Run run;
    for (size_t r = 0; r < bodies.size(); ++r) {
      const sim::RobotReport& rr = rep.robots[r];
      EXPECT_EQ(rr.steps, kSteps) << rr.env;
      EXPECT_EQ(rr.answered, kSteps) << rr.env;
      EXPECT_EQ(rr.deadline_misses, 0) << rr.env;
      EXPECT_EQ(rr.thread, b.bridge->thread_of(static_cast<int>(r)));
      run.returns.push_back(rr.total_return);
      const sim::Env& env = b.bridge->env(static_cast<int>(r));
      run.tokens.emplace_back(static_cast<size_t>(env.limbs() * env.features_per_limb()));
      env.observe(run.tokens.back().data());
      run.threads_used.insert(rr.thread);
    }
    EXPECT_EQ(run.threads_used.size(), static_cast<size_t>(threads)) << "every thread had robots";
    runs.push_back(std::move(run));
  }
  for (size_t r = 0; r < bodies.size(); ++r) {
    SCOPED_TRACE(bodies[r]);
    const double want = closed_loop_return(bodies[r], 40 + r, kSteps, policy_);
    for (const Run& run : runs) {
      EXPECT_EQ(run.returns[r], want);
      EXPECT_EQ(run.tokens[r], runs[0].tokens[r]);
    }
  }
}

// Real time with three threads: each robot published once per control step (its sequence
// numbers are the steps, so none was stepped twice or skipped: the node's duplicates or gaps would
// show up as drops), every step ended answered or missed, every answer's arrival at the socket
// came no later than its handling, and a control step's samples line up.
TEST_F(BridgeNetns, RealTimeWithAPoolEveryRobotStepsOncePerControlStep) {
  auto node = start_node();
  ASSERT_TRUE(node);
  auto o = options(200, 1.0, false);  // 200 steps, 5 ms deadlines
  std::vector<std::string> bodies = kBodies;
  bodies.insert(bodies.end(), kBodies.begin(), kBodies.end());
  o.envs = bodies;
  o.threads = 3;
  o.cpu = 0;
  auto b = sim::SimBridge::create(o);
  ASSERT_TRUE(b.ok()) << b.error;
  const sim::BridgeReport rep = b.bridge->run();
  EXPECT_EQ(rep.control_steps, 200);
  EXPECT_EQ(rep.cpus.size(), 3u);
  EXPECT_EQ(rep.tick_us.size(), 200u);
  EXPECT_EQ(rep.wake_us.size(), 200u);
  for (size_t k = 0; k < rep.tick_us.size(); ++k) ASSERT_LE(rep.wake_us[k], rep.tick_us[k]) << k;
  uint64_t answers = 0;
  for (const sim::RobotReport& r : rep.robots) {
    EXPECT_EQ(r.steps, 200) << r.env;
    EXPECT_EQ(r.answered + r.deadline_misses, r.steps) << r.env;
    EXPECT_EQ(r.step_us.size(), 200u) << r.env;
    EXPECT_EQ(r.drops[static_cast<int>(Drop::kDuplicate)], 0u) << r.env;
    EXPECT_EQ(r.drops[static_cast<int>(Drop::kUnexpectedSequence)], 0u) << r.env;
    ASSERT_EQ(r.rtt_us.size(), r.arrival_rtt_us.size());
    for (size_t i = 0; i < r.rtt_us.size(); ++i) {
      ASSERT_GE(r.arrival_rtt_us[i], 0) << r.env;
      ASSERT_LE(r.arrival_rtt_us[i], r.rtt_us[i]) << r.env << " answer " << i;
    }
    answers += r.rtt_us.size();
  }
  EXPECT_GT(answers, 0u);
  // The node took one observation per robot and step: none twice (the node refuses a repeated
  // sequence as stale), none skipped but what the kernel dropped at its socket under load.
  std::this_thread::sleep_for(50ms);  // the last step's observations reach it
  const node::NodeStats st = node->stats();
  EXPECT_EQ(st.observation_drops[static_cast<int>(Drop::kStale)], 0u);
  EXPECT_LE(st.observations, 200 * bodies.size());
  EXPECT_GE(st.observations + st.input.kernel_drops, 200 * bodies.size());
}

TEST_F(BridgeNetns, NodeKilledAndRestartedMidRunTheSimHoldsAndControlResumes) {
  auto node = start_node();
  ASSERT_TRUE(node);
  auto o = options(100, 2.0, false);  // 200 steps, 10 ms deadlines
  o.announce_period_s = 0.1;
  auto b = sim::SimBridge::create(o);
  ASSERT_TRUE(b.ok()) << b.error;
  std::atomic<uint64_t> answered_before_kill{0}, announcements_after_restart{0};
  std::thread chaos([&] {
    std::this_thread::sleep_for(500ms);
    answered_before_kill = node->stats().answered;
    node.reset();  // the node dies: threads stopped, LCM closed
    std::this_thread::sleep_for(500ms);
    node = start_node();
    std::this_thread::sleep_for(700ms);
    if (node) announcements_after_restart = node->stats().announcements;
  });
  const sim::BridgeReport rep = b.bridge->run();
  chaos.join();
  ASSERT_TRUE(node);
  EXPECT_GT(answered_before_kill.load(), 0u);
  EXPECT_GT(announcements_after_restart.load(), 0u) << "the restarted node learnt no bodies";
  for (const sim::RobotReport& r : rep.robots) {
    EXPECT_EQ(r.steps, 200) << r.env;
    // About 50 steps had no node; allow for start-up and a loaded machine, but control must
    // have come back for most of the remaining ~150.
    EXPECT_GE(r.deadline_misses, 40) << r.env;
    EXPECT_LE(r.deadline_misses, 120) << r.env;
    EXPECT_GE(r.answered, 80) << r.env;
    EXPECT_EQ(r.answered + r.deadline_misses, r.steps) << r.env;
  }
  EXPECT_GT(node->stats().answered, 0u) << "the restarted node answered nothing";
}

// A node that misbehaves on purpose: answers everything twice (the second with other values),
// one step in ten too late, and sends a future sequence, a wrong limb count, garbage, an action
// for a robot that does not exist, one for an earlier incarnation of the robot, and one as if
// from a second node.
class MisbehavingNode {
 public:
  explicit MisbehavingNode(int32_t robot_limbs) : lcm_(testing::kNamespacedUdpm), limbs_(robot_limbs) {
    sub_ = lcm_.subscribe(node::kObservationChannel, &MisbehavingNode::on_obs, this);
    thread_ = std::thread([this] {
      while (!stop_) lcm_.handleTimeout(10);
    });
  }
  ~MisbehavingNode() {
    stop_ = true;
    thread_.join();
    lcm_.unsubscribe(sub_);
  }
  bool good() { return lcm_.good(); }
  int64_t first_sequence = -1;
  static constexpr int64_t kNodeId = 42;

 private:
  void answer(int32_t robot, int64_t seq, int n, float value, int64_t node_id = kNodeId,
              int64_t incarnation_offset = 0) {
    amorph_lcm::action_t a{};
    a.n_limbs = n;
    a.robot_id = robot;
    a.incarnation = incarnation_ + incarnation_offset;
    a.node_id = node_id;
    a.sequence = seq;
    a.compute_us = 1;
    a.batch_robots = 1;
    a.actions.assign(static_cast<size_t>(n), value);
    const std::vector<uint8_t> b = amorph::testing::encode_message(a);
    lcm_.publish(node::kActionChannel, b.data(), static_cast<unsigned>(b.size()));
  }
  void on_obs(const lcm::ReceiveBuffer* rbuf, const std::string&) {
    amorph_lcm::observation_t o{};
    if (node::decode_observation(rbuf->data, rbuf->data_size, {19, 64}, &o) != Drop::kNone)
      return;
    if (first_sequence < 0) first_sequence = o.sequence;
    incarnation_ = o.incarnation;
    const int64_t k = o.sequence - first_sequence;
    if (k % 10 == 3) {  // too late: answered with the next one
      held_ = o.sequence;
      return;
    }
    if (held_ >= 0) {
      answer(o.robot_id, held_, o.n_limbs, 0.5f);
      held_ = -1;
    }
    answer(o.robot_id, o.sequence, o.n_limbs, 0.5f);
    answer(o.robot_id, o.sequence, o.n_limbs, -0.9f);  // duplicate
    if (k == 5) answer(o.robot_id, o.sequence + 3, o.n_limbs, -0.9f);  // from the future
    if (k == 6) answer(o.robot_id, o.sequence, o.n_limbs - 1, -0.9f);  // another body
    if (k == 7) {
      const uint8_t junk[] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13};
      lcm_.publish(node::kActionChannel, junk, sizeof junk);
    }
    if (k == 8) answer(999, o.sequence, o.n_limbs, -0.9f);  // not our robot
    if (k == 9) answer(o.robot_id, o.sequence, o.n_limbs, -0.9f, kNodeId + 1);  // a second node
    if (k == 10) answer(o.robot_id, o.sequence, o.n_limbs, -0.9f, kNodeId, 1);  // an earlier run
  }
  lcm::LCM lcm_;
  lcm::Subscription* sub_;
  int32_t limbs_;
  int64_t held_ = -1;
  int64_t incarnation_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

TEST_F(BridgeNetns, DuplicateLateFutureAndForeignActionsAreIgnoredBySequence) {
  MisbehavingNode bad(7);
  ASSERT_TRUE(bad.good());
  auto o = options(100, 1.0, true);  // 100 steps
  o.envs = {"walker_7_main"};
  o.policy_timeout_ms = 40;
  std::vector<std::string> warnings;
  o.on_warning = [&](const std::string& w) { warnings.push_back(w); };
  auto b = sim::SimBridge::create(o);
  ASSERT_TRUE(b.ok()) << b.error;
  const sim::BridgeReport rep = b.bridge->run();
  ASSERT_EQ(rep.robots.size(), 1u);
  const sim::RobotReport& r = rep.robots[0];
  EXPECT_EQ(r.steps, 100);
  EXPECT_EQ(r.deadline_misses, 10) << "steps 3, 13, ..., 93 were answered too late";
  EXPECT_EQ(r.answered, 90);
  // Every answered step's duplicate, except that the last one may come after the run ended.
  EXPECT_GE(r.drops[static_cast<int>(Drop::kDuplicate)], 89u);
  EXPECT_LE(r.drops[static_cast<int>(Drop::kDuplicate)], 90u);
  EXPECT_EQ(r.drops[static_cast<int>(Drop::kStale)], 10u + 1u)
      << "the late answers, each arriving with the next step's answer, and the earlier run's";
  EXPECT_EQ(r.drops[static_cast<int>(Drop::kOtherNode)], 1u);
  ASSERT_EQ(warnings.size(), 1u) << "one warning per robot and other node";
  EXPECT_NE(warnings[0].find("two policy nodes"), std::string::npos) << warnings[0];
  EXPECT_EQ(r.node_ids, (std::vector<int64_t>{MisbehavingNode::kNodeId, MisbehavingNode::kNodeId + 1}));
  EXPECT_EQ(r.node_switches, 0);
  EXPECT_EQ(r.drops[static_cast<int>(Drop::kUnexpectedSequence)], 1u);
  EXPECT_EQ(r.drops[static_cast<int>(Drop::kMorphologyMismatch)], 1u);
  EXPECT_EQ(rep.foreign_actions, 1u);
  EXPECT_EQ(rep.drops[static_cast<int>(Drop::kWrongType)] +
                rep.drops[static_cast<int>(Drop::kTruncated)],
            1u);
  // Had any duplicate (-0.9) been applied, the trajectory would differ from constant 0.5.
  const double want = closed_loop_return("walker_7_main", 40, 100, policy_, 0.5f);
  EXPECT_EQ(r.total_return, want);
}

TEST_F(BridgeNetns, WithNoNodeEveryStepIsAMissAndTheRunEndsOnTime) {
  auto o = options(200, 0.5, false);
  auto b = sim::SimBridge::create(o);
  ASSERT_TRUE(b.ok());
  const sim::BridgeReport rep = b.bridge->run();
  EXPECT_LT(rep.wall_s, 1.5);
  for (const sim::RobotReport& r : rep.robots) {
    EXPECT_EQ(r.steps, 100);
    EXPECT_EQ(r.deadline_misses, 100);
    EXPECT_TRUE(r.rtt_us.empty());
  }
  // Lockstep with a dead node: bounded by the timeout, never a hang.
  auto l = options(1000, 0.02, true);  // 20 steps
  l.policy_timeout_ms = 10;
  auto lb = sim::SimBridge::create(l);
  ASSERT_TRUE(lb.ok());
  const sim::BridgeReport lrep = lb.bridge->run();
  EXPECT_LT(lrep.wall_s, 2.0);
  for (const sim::RobotReport& r : lrep.robots) EXPECT_EQ(r.deadline_misses, 20);
}

TEST(BridgeCreate, NamesWhatIsWrong) {
  sim::BridgeOptions o;
  o.lcm_url = "memq://";
  o.envs = {"walker_7_main", "no_such_robot"};
  auto r = sim::SimBridge::create(o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error.find("no_such_robot"), std::string::npos) << r.error;
  o.envs = {};
  EXPECT_FALSE(sim::SimBridge::create(o).ok());
  o.envs = {"hopper_3"};
  o.rate_hz = 0;
  EXPECT_FALSE(sim::SimBridge::create(o).ok());
  o.rate_hz = 100;
  o.lcm_url = "nosuchprovider://";
  r = sim::SimBridge::create(o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error.find("LCM did not start"), std::string::npos) << r.error;
}

}  // namespace
}  // namespace amorph
