// The policy node in process over memq://: end to end against Session::act on the same tokens,
// batching of robots with different limb counts, every fault a robot can send (counted by reason,
// never answered, never fatal), robot slots, announcements, and the lock-free hand-off.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <random>
#include <thread>

#include <lcm/lcm-cpp.hpp>

#include "amorph/node/policy_node.h"
#include "amorph/policy_writer.h"
#include "amorph/session.h"
#include "lcm/robot_client.h"
#include "support/random_policy.h"
#include "support/tolerance.h"

namespace amorph::node {
namespace {

using amorph::testing::eventually;
using amorph::testing::RobotClient;
using namespace std::chrono_literals;

constexpr int kF = 19;

std::shared_ptr<const Policy> test_policy(uint32_t seed = 11) {
  auto bytes = amorph::testing::random_policy_bytes(amorph::testing::paper_actor_config(), seed);
  LoadResult r = Policy::load_buffer(bytes.data(), bytes.size());
  EXPECT_TRUE(r.ok()) << r.message;
  return r.policy;
}

// What the policy says for these tokens, by Session::act alone (the independent truth).
std::vector<float> direct_act(const std::shared_ptr<const Policy>& p, const std::vector<float>& t,
                              int n_limbs) {
  SessionResult s = Session::create(p, n_limbs);
  EXPECT_TRUE(s.ok());
  std::vector<float> a(static_cast<size_t>(n_limbs));
  EXPECT_EQ(s.session->act(t.data(), n_limbs, a.data()), ActStatus::kOk);
  return a;
}

class NodeMemq : public ::testing::Test {
 protected:
  void start(NodeOptions o = {}) {
    policy_ = test_policy();
    lcm_ = std::make_unique<lcm::LCM>("memq://");
    ASSERT_TRUE(lcm_->good());
    NodeResult r = PolicyNode::create(policy_, o, lcm_.get());
    ASSERT_TRUE(r.ok()) << r.error;
    node_ = std::move(r.node);
    client_ = std::make_unique<RobotClient>(lcm_.get(), /*own_thread=*/false);
    node_->start();
  }
  void TearDown() override {
    if (node_) node_->stop();
    client_.reset();
    node_.reset();
  }
  uint64_t obs_drops(Drop d) const {
    return node_->stats().observation_drops[static_cast<int>(d)];
  }
  uint64_t morph_drops(Drop d) const { return node_->stats().morphology_drops[static_cast<int>(d)]; }
  // Publishes good tokens and checks the answer: the node is alive and correct.
  void expect_answer(int32_t robot, int64_t seq, int n_limbs, uint32_t seed) {
    auto tokens = amorph::testing::random_tokens(n_limbs, kF, seed);
    client_->observe(robot, seq, n_limbs, kF, tokens);
    auto a = client_->wait_for(robot, seq);
    ASSERT_TRUE(a.has_value()) << "no answer for robot " << robot << " seq " << seq;
    ASSERT_EQ(a->n_limbs, n_limbs);
    auto want = direct_act(policy_, tokens, n_limbs);
    EXPECT_TRUE(amorph::testing::all_close(a->actions, want, want.size(), 1e-5, 1e-5));
  }

  std::shared_ptr<const Policy> policy_;
  std::unique_ptr<lcm::LCM> lcm_;
  std::unique_ptr<PolicyNode> node_;
  std::unique_ptr<RobotClient> client_;
};

TEST_F(NodeMemq, AnswersEqualSessionActOnTheSameTokens) {
  start();
  for (int step = 0; step < 20; ++step) expect_answer(1, 1000 + step, 7, 100 + step);
  EXPECT_EQ(node_->stats().answered, 20u);
  EXPECT_EQ(node_->stats().observations, 20u);
}

TEST_F(NodeMemq, ManyRobotsOfDifferentLimbCountsAreEachAnsweredCorrectly) {
  start();
  const std::vector<int> limbs = {1, 3, 7, 9, 13, 32};
  std::vector<std::vector<float>> tokens;
  for (int step = 0; step < 30; ++step) {
    tokens.clear();
    for (size_t r = 0; r < limbs.size(); ++r) {
      tokens.push_back(amorph::testing::random_tokens(limbs[r], kF, 7 * step + r));
      client_->observe(static_cast<int32_t>(r), step, limbs[r], kF, tokens.back());
    }
    for (size_t r = 0; r < limbs.size(); ++r) {
      auto a = client_->wait_for(static_cast<int32_t>(r), step);
      ASSERT_TRUE(a.has_value()) << r << " " << step;
      auto want = direct_act(policy_, tokens[r], limbs[r]);
      EXPECT_TRUE(amorph::testing::all_close(a->actions, want, want.size(), 1e-5, 1e-5))
          << "robot " << r << " step " << step;
      EXPECT_GE(a->batch_robots, 1);
      EXPECT_LE(a->batch_robots, static_cast<int>(limbs.size()));
    }
  }
  const NodeStats s = node_->stats();
  EXPECT_EQ(s.answered, 30 * limbs.size());
  // Robots answered together share calls: never more calls than answers.
  EXPECT_LE(s.calls, s.answered);
}

TEST_F(NodeMemq, EveryFaultIsDroppedCountedAndNeverAnswered) {
  start();
  expect_answer(5, 1, 4, 1);
  std::mt19937 rng(3);
  // Garbage bytes.
  for (int i = 0; i < 50; ++i) {
    std::vector<uint8_t> g(1 + rng() % 300);
    for (auto& x : g) x = static_cast<uint8_t>(rng());
    client_->publish_raw(kObservationChannel, g);
  }
  client_->publish_raw(kObservationChannel, {1, 2, 3});
  // Another type on the observation channel (wrong type hash).
  amorph_lcm::action_t foreign{};
  foreign.n_limbs = 4;
  foreign.actions.assign(4, 0.0f);
  client_->publish_raw(kObservationChannel, RobotClient::encode(foreign));
  // Wrong sizes: n_tokens that disagrees with n_limbs x F; a truncated message.
  {
    amorph_lcm::observation_t m{};
    m.n_limbs = 4;
    m.features_per_limb = kF;
    m.n_tokens = 4 * kF - 1;
    m.tokens.assign(static_cast<size_t>(m.n_tokens), 0.1f);
    m.robot_id = 5;
    m.sequence = 2;
    client_->publish_raw(kObservationChannel, RobotClient::encode(m));
    m.n_tokens = 4 * kF;
    m.tokens.assign(static_cast<size_t>(m.n_tokens), 0.1f);
    auto b = RobotClient::encode(m);
    b.resize(b.size() - 3);
    client_->publish_raw(kObservationChannel, b);
  }
  // NaN and infinite tokens.
  auto nan_tokens = amorph::testing::random_tokens(4, kF, 2);
  nan_tokens[17] = NAN;
  client_->observe(5, 3, 4, kF, nan_tokens);
  nan_tokens[17] = INFINITY;
  client_->observe(5, 4, 4, kF, nan_tokens);
  // Too many limbs, no limbs, wrong features.
  client_->observe(5, 5, 33, kF, amorph::testing::random_tokens(33, kF, 3));
  client_->observe(5, 6, 0, kF, {});
  client_->observe(5, 7, 4, 21, amorph::testing::random_tokens(4, 21, 4));
  // Stale and duplicate sequence numbers (robot 5 last had sequence 1 accepted).
  client_->observe(5, 1, 4, kF, amorph::testing::random_tokens(4, kF, 5));
  client_->observe(5, 0, 4, kF, amorph::testing::random_tokens(4, kF, 6));

  ASSERT_TRUE(eventually([&] { return obs_drops(Drop::kStale) >= 2; }));
  EXPECT_EQ(obs_drops(Drop::kWrongType) + obs_drops(Drop::kTruncated), 51u + 1u)
      << "garbage: 50 random messages, one 3-byte message, one action_t";
  EXPECT_GE(obs_drops(Drop::kTruncated), 1u);  // at least the 3-byte one
  EXPECT_EQ(obs_drops(Drop::kSizeMismatch), 2u);
  EXPECT_EQ(obs_drops(Drop::kNonFinite), 2u);
  EXPECT_EQ(obs_drops(Drop::kTooManyLimbs), 1u);
  EXPECT_EQ(obs_drops(Drop::kNoLimbs), 1u);
  EXPECT_EQ(obs_drops(Drop::kWrongFeatures), 1u);
  EXPECT_EQ(obs_drops(Drop::kStale), 2u);
  EXPECT_EQ(node_->stats().observations, 1u);
  // Nothing refused was answered, and the node still serves.
  for (int64_t seq = 2; seq <= 7; ++seq) EXPECT_EQ(client_->count(5, seq), 0) << seq;
  EXPECT_EQ(client_->count(5, 1), 1) << "a duplicate observation must not be answered again";
  expect_answer(5, 8, 4, 9);
  expect_answer(6, 1, 32, 10);
}

TEST_F(NodeMemq, RobotSlotsAreLimitedAndReclaimedWhenIdle) {
  NodeOptions o;
  o.max_robots = 2;
  o.reclaim_after_ms = 300;
  start(o);
  expect_answer(1, 1, 3, 1);
  expect_answer(2, 1, 3, 2);
  client_->observe(3, 1, 3, kF, amorph::testing::random_tokens(3, kF, 3));
  ASSERT_TRUE(eventually([&] { return obs_drops(Drop::kTooManyRobots) == 1; }));
  EXPECT_EQ(client_->count(3, 1), 0);
  // Robot 2 keeps talking, robot 1 goes quiet: robot 3 takes robot 1's slot once it is idle.
  std::this_thread::sleep_for(200ms);
  expect_answer(2, 2, 3, 4);
  std::this_thread::sleep_for(200ms);
  expect_answer(3, 2, 3, 5);
  client_->observe(1, 2, 3, kF, amorph::testing::random_tokens(3, kF, 6));
  ASSERT_TRUE(eventually([&] { return obs_drops(Drop::kTooManyRobots) == 2; }));
  EXPECT_EQ(node_->live_robots(1'000'000'000), 2);
}

amorph_lcm::morphology_t announcement(int32_t robot, int n_limbs, int F = kF) {
  amorph_lcm::morphology_t m{};
  m.n_limbs = n_limbs;
  m.robot_id = robot;
  m.features_per_limb = F;
  m.name = "chain_" + std::to_string(n_limbs);
  for (int i = 0; i < n_limbs; ++i) {
    m.limb_names.push_back("limb" + std::to_string(i));
    m.parents.push_back(i - 1);
  }
  m.morphology_hash = morphology_hash(m.limb_names, m.parents, F);
  return m;
}

TEST_F(NodeMemq, AnnouncementsAreCheckedAndHoldObservationsToTheirBody) {
  start();
  const auto m = announcement(4, 5);
  client_->publish_raw(kMorphologyChannel, RobotClient::encode(m));
  ASSERT_TRUE(eventually([&] { return node_->stats().announcements == 1; }));
  // An observation carrying the announced hash with another limb count.
  client_->observe(4, 1, 6, kF, amorph::testing::random_tokens(6, kF, 1), m.morphology_hash);
  ASSERT_TRUE(eventually([&] { return obs_drops(Drop::kMorphologyMismatch) == 1; }));
  // The announced body is served.
  auto tokens = amorph::testing::random_tokens(5, kF, 2);
  client_->observe(4, 2, 5, kF, tokens, m.morphology_hash);
  ASSERT_TRUE(client_->wait_for(4, 2).has_value());

  auto bad = announcement(4, 5);
  bad.morphology_hash ^= 1;
  client_->publish_raw(kMorphologyChannel, RobotClient::encode(bad));
  client_->publish_raw(kMorphologyChannel, RobotClient::encode(announcement(8, 33)));
  client_->publish_raw(kMorphologyChannel, RobotClient::encode(announcement(9, 5, 21)));
  client_->publish_raw(kMorphologyChannel, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9});
  ASSERT_TRUE(eventually([&] { return morph_drops(Drop::kWrongType) == 1; }));
  EXPECT_EQ(morph_drops(Drop::kBadMorphology), 1u);
  EXPECT_EQ(morph_drops(Drop::kTooManyLimbs), 1u);
  EXPECT_EQ(morph_drops(Drop::kWrongFeatures), 1u);
  EXPECT_EQ(node_->stats().announcements, 1u);
}

TEST_F(NodeMemq, StopsPromptlyWhenIdle) {
  start();
  std::this_thread::sleep_for(50ms);
  const auto t0 = std::chrono::steady_clock::now();
  node_->stop();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s);
}

TEST(NodeCreate, RefusesWhatItCannotServe) {
  auto lcm = std::make_unique<lcm::LCM>("memq://");
  NodeOptions o;
  o.max_limbs = 0;
  EXPECT_FALSE(PolicyNode::create(test_policy(), o, lcm.get()).ok());
  // A critic (20 inputs, one output per limb) reads actions: the node refuses nothing about its
  // outputs, but a network with two outputs per limb is not an actor it can answer with.
  NetworkConfig c = amorph::testing::paper_actor_config();
  c.outputs_per_token = 2;
  auto bytes = amorph::testing::random_policy_bytes(c, 1);
  auto two = Policy::load_buffer(bytes.data(), bytes.size());
  ASSERT_TRUE(two.ok()) << two.message;
  NodeResult r = PolicyNode::create(two.policy, NodeOptions{}, lcm.get());
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.error.find("outputs per limb"), std::string::npos) << r.error;

  // A critic file (role "critic") is refused by its role, before anything is allocated.
  NetworkConfig critic = amorph::testing::paper_actor_config();
  critic.features_per_token = 20;
  critic.output_squash = OutputSquash::kIdentity;
  bytes = amorph::testing::random_policy_bytes(critic, 2);
  auto critic_policy = Policy::load_buffer(bytes.data(), bytes.size());
  ASSERT_TRUE(critic_policy.ok()) << critic_policy.message;
  r = PolicyNode::create(critic_policy.policy, NodeOptions{}, lcm.get());
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.error.find("role is 'critic', not 'actor'"), std::string::npos) << r.error;
}

TEST(NodeCreate, RefusesANodeTooLargeBeforeAllocatingIt) {
  auto lcm = std::make_unique<lcm::LCM>("memq://");
  NetworkConfig wide = amorph::testing::paper_actor_config();
  wide.features_per_token = 1024;
  auto bytes = amorph::testing::random_policy_bytes(wide, 3);
  auto policy = Policy::load_buffer(bytes.data(), bytes.size());
  ASSERT_TRUE(policy.ok()) << policy.message;
  NodeOptions o;
  o.max_limbs = 4096;
  o.max_robots = 4096;
  const auto start = std::chrono::steady_clock::now();
  NodeResult r = PolicyNode::create(policy.policy, o, lcm.get());
  EXPECT_LT(std::chrono::steady_clock::now() - start, 1s);  // nothing was filled first
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.error.find("over the limit of 1024 MiB"), std::string::npos) << r.error;
  EXPECT_GT(node_memory_bytes(wide, o), kMaxNodeBytes);
  EXPECT_LT(node_memory_bytes(wide, NodeOptions{}), kMaxNodeBytes);
}

TEST(NodeCreate, RefusesAPolicyThatCannotAnswerARestingRobot) {
  // Finite weights whose output overflows to infinity on any input: every act() would fail.
  NetworkConfig c = amorph::testing::paper_actor_config();
  c.output_squash = OutputSquash::kIdentity;  // no tanh to saturate the overflow
  auto tensors = amorph::testing::random_tensors(c, 4);
  for (TensorData& t : tensors)
    if (t.name == "decoder.bias")
      for (float& v : t.data) v = 3e38f;
  for (TensorData& t : tensors)
    if (t.name == "decoder.weight")
      for (float& v : t.data) v = 3e38f;
  PolicyMetadata m;
  m.role = "actor";
  auto bytes = serialize_policy(c, m, tensors);
  auto policy = Policy::load_buffer(bytes.data(), bytes.size());
  ASSERT_TRUE(policy.ok()) << policy.message;
  auto lcm = std::make_unique<lcm::LCM>("memq://");
  NodeResult r = PolicyNode::create(policy.policy, NodeOptions{}, lcm.get());
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.error.find("trial act() on a zero observation failed (non_finite_output)"),
            std::string::npos)
      << r.error;
}

// The deterministic view of batching: everything waiting goes into one act_batch call.
TEST(InferenceStep, OneCallAnswersEveryWaitingRobot) {
  auto policy = test_policy(4);
  ObservationBoard board(8, 32, kF);
  ObservationReceiver receiver(&board, ObservationLimits{kF, 32});
  auto inf = InferenceStep::create(policy, &board);
  ASSERT_TRUE(inf.ok()) << inf.error;
  const std::vector<int> limbs = {32, 1, 7, 4, 13, 9};
  std::vector<std::vector<float>> tokens;
  for (size_t r = 0; r < limbs.size(); ++r) {
    tokens.push_back(amorph::testing::random_tokens(limbs[r], kF, 50 + r, 2.0f));
    amorph_lcm::observation_t m{};
    m.n_limbs = limbs[r];
    m.features_per_limb = kF;
    m.n_tokens = limbs[r] * kF;
    m.tokens = tokens.back();
    m.robot_id = 100 + static_cast<int>(r);
    m.sequence = 5;
    auto b = RobotClient::encode(m);
    ASSERT_EQ(receiver.on_observation(b.data(), b.size(), 1), Drop::kNone);
  }
  ASSERT_EQ(inf.step->step(), static_cast<int>(limbs.size()));
  EXPECT_EQ(inf.step->calls(), 1u);
  std::vector<bool> seen(limbs.size());
  for (size_t i = 0; i < limbs.size(); ++i) {
    const EncodedAction& e = inf.step->encoded(static_cast<int>(i));
    amorph_lcm::action_t a{};
    ASSERT_EQ(decode_action(e.data, static_cast<size_t>(e.size), 32, &a), Drop::kNone);
    const int r = a.robot_id - 100;
    ASSERT_GE(r, 0);
    ASSERT_LT(r, static_cast<int>(limbs.size()));
    seen[r] = true;
    EXPECT_EQ(a.sequence, 5);
    EXPECT_EQ(a.batch_robots, static_cast<int>(limbs.size()));
    EXPECT_GT(a.compute_us, 0.0f);
    auto want = direct_act(policy, tokens[r], limbs[r]);
    EXPECT_TRUE(amorph::testing::all_close(a.actions, want, want.size(), 1e-5, 1e-5)) << r;
  }
  for (bool s : seen) EXPECT_TRUE(s);
  EXPECT_EQ(inf.step->step(), 0) << "nothing new is waiting";
  StepSample sample;
  ASSERT_TRUE(inf.step->samples().pop(&sample));
  EXPECT_EQ(sample.robots, 6);
  EXPECT_EQ(sample.limbs, 66);
}

TEST(InferenceStep, ARobotThePolicyRefusesDoesNotSinkTheBatch) {
  auto policy = test_policy(4);
  ObservationBoard board(4, 8, kF);
  ObservationReceiver receiver(&board, ObservationLimits{kF, 8});
  auto inf = InferenceStep::create(policy, &board);
  ASSERT_TRUE(inf.ok());
  // Finite tokens so large that the encoder overflows: the policy itself refuses them.
  const std::vector<float> huge(3 * kF, 3e38f);
  {
    auto s = Session::create(policy, 3);
    std::vector<float> a(3);
    ASSERT_EQ(s.session->act(huge.data(), 3, a.data()), ActStatus::kNonFiniteOutput)
        << "the test needs tokens that make this policy overflow";
  }
  for (int r = 0; r < 3; ++r) {
    amorph_lcm::observation_t m{};
    m.n_limbs = 3;
    m.features_per_limb = kF;
    m.n_tokens = 3 * kF;
    m.tokens = r == 1 ? huge : amorph::testing::random_tokens(3, kF, r);
    m.robot_id = r;
    m.sequence = 1;
    auto b = RobotClient::encode(m);
    ASSERT_EQ(receiver.on_observation(b.data(), b.size(), 1), Drop::kNone);
  }
  const int n = inf.step->step();
  EXPECT_EQ(n, 2);
  EXPECT_EQ(inf.step->drops().get(Drop::kActFailed), 1u);
  for (int i = 0; i < n; ++i) EXPECT_NE(inf.step->encoded(i).robot_id, 1);
}

TEST(ObservationBoard, TheNewestWinsAndAnUntakenOneIsSuperseded) {
  ObservationBoard board(2, 4, 3);
  const ObservationHeader* h = nullptr;
  const float* t = nullptr;
  EXPECT_FALSE(board.take(0, &h, &t));
  board.back_header(0)->sequence = 1;
  board.back_tokens(0)[0] = 1.0f;
  EXPECT_FALSE(board.publish(0));
  board.back_header(0)->sequence = 2;
  board.back_tokens(0)[0] = 2.0f;
  EXPECT_TRUE(board.publish(0)) << "sequence 1 was never taken";
  ASSERT_TRUE(board.take(0, &h, &t));
  EXPECT_EQ(h->sequence, 2);
  EXPECT_EQ(t[0], 2.0f);
  EXPECT_FALSE(board.take(0, &h, &t));
  EXPECT_FALSE(board.take(1, &h, &t));
}

TEST(ObservationBoard, ConcurrentHandOffNeverTearsAnObservation) {
  // The producer fills every token of an observation with its sequence number; the consumer
  // must never see a buffer mixing two sequences, and must see them in increasing order.
  constexpr int kLimbs = 16, kFeat = 19, kCount = 200000;
  ObservationBoard board(1, kLimbs, kFeat);
  std::atomic<bool> done{false};
  std::thread producer([&] {
    for (int s = 1; s <= kCount; ++s) {
      board.back_header(0)->sequence = s;
      board.back_header(0)->n_limbs = kLimbs;
      float* t = board.back_tokens(0);
      for (int i = 0; i < kLimbs * kFeat; ++i) t[i] = static_cast<float>(s);
      board.publish(0);
    }
    done = true;
    board.wake();
  });
  int64_t last = 0, taken = 0, torn = 0, backwards = 0;
  while (true) {
    const bool finished = done.load();
    const ObservationHeader* h = nullptr;
    const float* t = nullptr;
    while (board.take(0, &h, &t)) {
      ++taken;
      for (int i = 0; i < kLimbs * kFeat; ++i)
        if (t[i] != static_cast<float>(h->sequence)) ++torn;
      if (h->sequence <= last) ++backwards;
      last = h->sequence;
    }
    if (finished) break;
  }
  producer.join();
  EXPECT_EQ(torn, 0);
  EXPECT_EQ(backwards, 0);
  EXPECT_EQ(last, kCount) << "the last observation must always arrive";
  EXPECT_GT(taken, 0);
}

}  // namespace
}  // namespace amorph::node
