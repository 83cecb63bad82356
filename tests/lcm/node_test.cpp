// The policy node in process over memq://: end to end against Session::act on the same tokens,
// batching of robots with different limb counts, every fault a robot can send (counted by reason,
// never answered, never fatal), robot slots and squatters, announcements, restarts and
// incarnations, authenticated control, a second node, and the lock-free hand-off.
#include <gtest/gtest.h>

#include <chrono>
#include <map>
#include <cmath>
#include <random>
#include <thread>

#include <lcm/lcm-cpp.hpp>

#include "amorph/node/policy_node.h"
#include "amorph/policy_writer.h"
#include "amorph/session.h"
#include "lcm/robot_client.h"
#include "lcm/wire.h"
#include "support/random_policy.h"
#include "support/tolerance.h"

namespace amorph::node {
namespace {

using amorph::testing::chain_announcement;
using amorph::testing::eventually;
using amorph::testing::observation_of;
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
    client_ = std::make_unique<RobotClient>(lcm_.get(), /*own_thread=*/false, o.auth_key.get());
    node_->start();
  }
  // Announces robot `robot` as a chain of n_limbs (memq keeps the order: the node has it before
  // any observation published after it).
  void announce(int32_t robot, int n_limbs, int64_t incarnation = 0) {
    client_->announce(robot, n_limbs, kF, incarnation);
    announced_[robot] = n_limbs;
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
  // Publishes good tokens (announcing the robot first if it was not) and checks the answer: the
  // node is alive and correct.
  void expect_answer(int32_t robot, int64_t seq, int n_limbs, uint32_t seed) {
    if (!announced_.count(robot)) announce(robot, n_limbs);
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
  std::map<int32_t, int> announced_;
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
      if (step == 0) announce(static_cast<int32_t>(r), limbs[r]);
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
  client_->publish_raw(kObservationChannel, client_->encode(foreign));
  // Wrong sizes: n_tokens that disagrees with n_limbs x F; a truncated message.
  {
    amorph_lcm::observation_t m{};
    m.n_limbs = 4;
    m.features_per_limb = kF;
    m.n_tokens = 4 * kF - 1;
    m.tokens.assign(static_cast<size_t>(m.n_tokens), 0.1f);
    m.robot_id = 5;
    m.sequence = 2;
    client_->publish_raw(kObservationChannel, client_->encode(m));
    m.n_tokens = 4 * kF;
    m.tokens.assign(static_cast<size_t>(m.n_tokens), 0.1f);
    auto b = client_->encode(m);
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
  // Sequences that leap ahead (a corrupt or forged one would lock the robot out).
  client_->observe(5, 2 + kMaxSequenceStep, 4, kF, amorph::testing::random_tokens(4, kF, 7));
  client_->observe(5, INT64_MAX, 4, kF, amorph::testing::random_tokens(4, kF, 7));
  // A robot nobody announced, robot 5 under another incarnation, robot 5 with another body.
  const auto body5 = chain_announcement(5, 4, kF, 1 + 5);
  client_->publish_raw(kObservationChannel,
                       client_->encode(observation_of(chain_announcement(77, 4, kF, 78), 1,
                                                      amorph::testing::random_tokens(4, kF, 8))));
  auto other_run = observation_of(body5, 5, amorph::testing::random_tokens(4, kF, 8));
  other_run.incarnation = 12345;
  client_->publish_raw(kObservationChannel, client_->encode(other_run));
  auto other_body = observation_of(body5, 6, amorph::testing::random_tokens(4, kF, 8));
  other_body.morphology_hash ^= 1;
  client_->publish_raw(kObservationChannel, client_->encode(other_body));

  ASSERT_TRUE(eventually([&] { return obs_drops(Drop::kMorphologyMismatch) >= 1; }));
  EXPECT_EQ(obs_drops(Drop::kWrongType) + obs_drops(Drop::kTruncated), 51u + 1u)
      << "garbage: 50 random messages, one 3-byte message, one action_t";
  EXPECT_GE(obs_drops(Drop::kTruncated), 1u);  // at least the 3-byte one
  EXPECT_EQ(obs_drops(Drop::kSizeMismatch), 2u);
  EXPECT_EQ(obs_drops(Drop::kNonFinite), 2u);
  EXPECT_EQ(obs_drops(Drop::kTooManyLimbs), 1u);
  EXPECT_EQ(obs_drops(Drop::kNoLimbs), 1u);
  EXPECT_EQ(obs_drops(Drop::kWrongFeatures), 1u);
  EXPECT_EQ(obs_drops(Drop::kStale), 2u);
  EXPECT_EQ(obs_drops(Drop::kSequenceJump), 2u);
  EXPECT_EQ(obs_drops(Drop::kUnannounced), 2u);
  EXPECT_EQ(obs_drops(Drop::kMorphologyMismatch), 1u);
  EXPECT_EQ(node_->stats().observations, 1u);
  // Nothing refused was answered, and the node still serves.
  for (int64_t seq = 2; seq <= 7; ++seq) EXPECT_EQ(client_->count(5, seq), 0) << seq;
  EXPECT_EQ(client_->count(5, INT64_MAX), 0);
  EXPECT_EQ(client_->count(77, 1), 0);
  EXPECT_EQ(client_->count(5, 1), 1) << "a duplicate observation must not be answered again";
  expect_answer(5, 8, 4, 9);
  expect_answer(6, 1, 32, 10);
}

TEST_F(NodeMemq, RobotSlotsGoToAnnouncedRobotsAndAreReclaimedWhenIdle) {
  NodeOptions o;
  o.max_robots = 2;
  o.reclaim_after_ms = 300;
  start(o);
  expect_answer(1, 1, 3, 1);
  expect_answer(2, 1, 3, 2);
  announce(3, 3);
  ASSERT_TRUE(eventually([&] { return morph_drops(Drop::kTooManyRobots) == 1; }));
  client_->observe(3, 1, 3, kF, amorph::testing::random_tokens(3, kF, 3));
  ASSERT_TRUE(eventually([&] { return obs_drops(Drop::kUnannounced) == 1; }));
  EXPECT_EQ(client_->count(3, 1), 0);
  // Robot 2 keeps talking, robot 1 goes quiet: robot 3 takes robot 1's slot once it is idle.
  std::this_thread::sleep_for(200ms);
  expect_answer(2, 2, 3, 4);
  std::this_thread::sleep_for(200ms);
  announce(3, 3);
  expect_answer(3, 2, 3, 5);
  // Robot 1 lost its slot: its observations are unannounced, its announcement finds no slot.
  client_->observe(1, 2, 3, kF, amorph::testing::random_tokens(3, kF, 6));
  announce(1, 3);
  ASSERT_TRUE(eventually([&] { return morph_drops(Drop::kTooManyRobots) == 2; }));
  EXPECT_EQ(obs_drops(Drop::kUnannounced), 2u);
  EXPECT_EQ(node_->live_robots(1'000'000'000), 2);
}

// The attack of the hardening review: made-up robot ids flood observations before and while the
// real robots start. They get no slot; announcements that never observe give theirs up.
TEST_F(NodeMemq, SquattersCannotStarveAnnouncedRobots) {
  NodeOptions o;
  o.max_robots = 4;
  o.reclaim_after_ms = 200;
  start(o);
  for (int32_t fake = 1000; fake < 1100; ++fake)
    client_->observe(fake, 1, 3, kF, amorph::testing::random_tokens(3, kF, fake));
  ASSERT_TRUE(eventually([&] { return obs_drops(Drop::kUnannounced) == 100; }));
  for (int32_t robot = 0; robot < 4; ++robot) expect_answer(robot, 1, 3, 10 + robot);
  // Announcements from squatters while every slot serves a robot: refused, nobody evicted.
  for (int32_t fake = 2000; fake < 2010; ++fake) client_->announce(fake, 3, kF);
  ASSERT_TRUE(eventually([&] { return morph_drops(Drop::kTooManyRobots) == 10; }));
  for (int32_t robot = 0; robot < 4; ++robot) expect_answer(robot, 2, 3, 20 + robot);
  // A squatter that announces into a slot but never observes gives it up to a real robot once
  // it has been idle for reclaim_after_ms (announcing again does not keep it).
  std::this_thread::sleep_for(300ms);
  for (int32_t robot = 0; robot < 3; ++robot) expect_answer(robot, 3, 3, 30 + robot);
  client_->announce(3000, 3, kF);  // takes robot 3's slot: robot 3 was idle for 300 ms
  ASSERT_TRUE(eventually([&] { return node_->stats().announcements == 4 + 1; }));
  for (int i = 0; i < 3; ++i) {
    std::this_thread::sleep_for(100ms);
    client_->announce(3000, 3, kF);
    for (int32_t robot = 0; robot < 3; ++robot) expect_answer(robot, 4 + i, 3, 40 + robot);
  }
  announce(4, 3);
  expect_answer(4, 1, 3, 50);
  EXPECT_EQ(client_->count(3000, 1), 0);
}

// A robot that restarts announces a new incarnation and is served at once (before this, its
// lower sequence numbers were "stale" until the node restarted); the incarnation it left is not
// taken back (a replayed announcement), and its old observations are unannounced.
TEST_F(NodeMemq, ARestartedRobotIsServedAtOnceAndItsOldRunIsRefused) {
  start();
  const int64_t first_run = 111, second_run = 222;
  announce(7, 5, first_run);
  for (int64_t seq = 1'000'000; seq < 1'000'005; ++seq) expect_answer(7, seq, 5, 1);
  const auto old_body = chain_announcement(7, 5, kF, first_run);
  announce(7, 5, second_run);
  expect_answer(7, 0, 5, 2);
  expect_answer(7, 1, 5, 3);
  EXPECT_EQ(node_->stats().restarts, 1u);
  client_->publish_raw(kMorphologyChannel, client_->encode(old_body));
  client_->publish_raw(kObservationChannel,
                       client_->encode(observation_of(old_body, 2'000'000,
                                                      amorph::testing::random_tokens(5, kF, 4))));
  ASSERT_TRUE(eventually([&] { return obs_drops(Drop::kUnannounced) == 1; }));
  EXPECT_EQ(morph_drops(Drop::kReplayed), 1u);
  EXPECT_EQ(client_->count(7, 2'000'000), 0);
  expect_answer(7, 2, 5, 5);
  // The same incarnation cannot change its body.
  client_->publish_raw(kMorphologyChannel,
                       client_->encode(chain_announcement(7, 6, kF, second_run)));
  ASSERT_TRUE(eventually([&] { return morph_drops(Drop::kMorphologyMismatch) == 1; }));
  expect_answer(7, 3, 5, 6);
}

// A sender whose counter goes backwards without a new incarnation: stale for kResyncAfterNs,
// then served again from its new numbers.
TEST_F(NodeMemq, ASequenceThatWentBackwardsIsResyncedAfterASecond) {
  start();
  expect_answer(3, 5000, 4, 1);
  const auto t0 = std::chrono::steady_clock::now();
  int64_t seq = 10;
  while (std::chrono::steady_clock::now() - t0 <
         std::chrono::nanoseconds(kResyncAfterNs) - 300ms) {
    client_->observe(3, seq++, 4, kF, amorph::testing::random_tokens(4, kF, 2));
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(
      eventually([&] { return obs_drops(Drop::kStale) == static_cast<uint64_t>(seq - 10); }));
  EXPECT_EQ(node_->stats().observations, 1u);
  std::this_thread::sleep_for(500ms);
  expect_answer(3, seq, 4, 3);
  expect_answer(3, seq + 1, 4, 4);
  EXPECT_EQ(node_->stats().resyncs, 1u);
}

TEST_F(NodeMemq, WithAKeyOnlySignedMessagesAreTakenAndEveryActionIsSigned) {
  uint8_t bytes[kKeyBytes], other[kKeyBytes];
  for (size_t i = 0; i < kKeyBytes; ++i) {
    bytes[i] = static_cast<uint8_t>(i * 7 + 1);
    other[i] = static_cast<uint8_t>(i * 7 + 2);
  }
  NodeOptions o;
  o.auth_key = MessageKey::from_bytes(bytes).key;
  ASSERT_TRUE(o.auth_key);
  start(o);  // the client signs with the same key and verifies every action (decode_action)
  expect_answer(1, 1, 6, 1);
  const auto body = chain_announcement(2, 6, kF, 3);
  const auto tokens = amorph::testing::random_tokens(6, kF, 2);
  // Unsigned, signed under another key, signed and then altered: all bad_mac, nothing taken.
  const auto wrong_key = MessageKey::from_bytes(other).key;
  client_->publish_raw(kMorphologyChannel, amorph::testing::encode_message(body));
  client_->publish_raw(kMorphologyChannel, amorph::testing::encode_message(body, wrong_key.get()));
  auto altered = client_->encode(body);
  altered[30] ^= 1;
  client_->publish_raw(kMorphologyChannel, altered);
  const auto obs = observation_of(chain_announcement(1, 6, kF, 1 + 1), 2, tokens);
  client_->publish_raw(kObservationChannel, amorph::testing::encode_message(obs));
  client_->publish_raw(kObservationChannel, amorph::testing::encode_message(obs, wrong_key.get()));
  auto altered_obs = client_->encode(obs);
  altered_obs[100] ^= 0x40;  // a token's bits
  client_->publish_raw(kObservationChannel, altered_obs);
  ASSERT_TRUE(eventually([&] { return obs_drops(Drop::kBadMac) == 3; }));
  EXPECT_EQ(morph_drops(Drop::kBadMac), 3u);
  EXPECT_EQ(node_->stats().announcements, 1u);
  EXPECT_EQ(client_->count(1, 2), 0);
  // A replay of a signed observation the node took: stale, not answered again.
  client_->publish_raw(kObservationChannel, client_->encode(obs));
  ASSERT_TRUE(client_->wait_for(1, 2).has_value());
  client_->publish_raw(kObservationChannel, client_->encode(obs));
  ASSERT_TRUE(eventually([&] { return obs_drops(Drop::kStale) == 1; }));
  EXPECT_EQ(client_->count(1, 2), 1);
  expect_answer(1, 3, 6, 4);
}

// Another node's actions on the action channel are counted with its id; our own are not.
TEST_F(NodeMemq, AnotherNodesActionsAreReported) {
  start();
  expect_answer(1, 1, 4, 1);
  EXPECT_EQ(node_->stats().other_node_actions, 0u) << "the node heard its own action as another's";
  amorph_lcm::action_t a{};
  a.n_limbs = 4;
  a.robot_id = 1;
  a.incarnation = 2;
  a.sequence = 1;
  a.node_id = node_->node_id() ^ 0x5a5a;
  a.batch_robots = 1;
  a.actions.assign(4, 0.25f);
  for (int i = 0; i < 3; ++i) client_->publish_raw(kActionChannel, client_->encode(a));
  ASSERT_TRUE(eventually([&] { return node_->stats().other_node_actions == 3; }));
  EXPECT_EQ(node_->stats().other_node_id, node_->node_id() ^ 0x5a5a);
  EXPECT_FALSE(node_->stats().other_node_authenticated);
}

TEST_F(NodeMemq, AnnouncementsAreCheckedAndHoldObservationsToTheirBody) {
  start();
  announce(4, 5);
  ASSERT_TRUE(eventually([&] { return node_->stats().announcements == 1; }));
  // An observation carrying the announced hash with another limb count.
  client_->observe(4, 1, 6, kF, amorph::testing::random_tokens(6, kF, 1));
  ASSERT_TRUE(eventually([&] { return obs_drops(Drop::kMorphologyMismatch) == 1; }));
  // The announced body is served.
  auto tokens = amorph::testing::random_tokens(5, kF, 2);
  client_->observe(4, 2, 5, kF, tokens);
  ASSERT_TRUE(client_->wait_for(4, 2).has_value());

  auto bad = chain_announcement(4, 5, kF, 5);
  bad.morphology_hash ^= 1;
  auto no_incarnation = chain_announcement(10, 5, kF, 0);
  client_->publish_raw(kMorphologyChannel, client_->encode(bad));
  client_->publish_raw(kMorphologyChannel, client_->encode(no_incarnation));
  client_->publish_raw(kMorphologyChannel, client_->encode(chain_announcement(8, 33, kF, 9)));
  client_->publish_raw(kMorphologyChannel, client_->encode(chain_announcement(9, 5, 21, 10)));
  client_->publish_raw(kMorphologyChannel, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9});
  ASSERT_TRUE(eventually([&] { return morph_drops(Drop::kWrongType) == 1; }));
  EXPECT_EQ(morph_drops(Drop::kBadMorphology), 2u);
  EXPECT_EQ(morph_drops(Drop::kTooManyLimbs), 1u);
  EXPECT_EQ(morph_drops(Drop::kWrongFeatures), 1u);
  EXPECT_EQ(node_->stats().announcements, 1u);
}

TEST(NodeSmp, AnswersEachRobotAlongItsOwnGraphAndRefusesGraphsThePolicyCannotRun) {
  // An SMP policy on the morphology graph with two message slots per limb.
  const NetworkConfig c = amorph::testing::small_smp_config(SmpMessages::kBothWays, false,
                                                            GraphKind::kMorphology, 2);
  auto bytes = amorph::testing::random_policy_bytes(c, 5);
  LoadResult p = Policy::load_buffer(bytes.data(), bytes.size());
  ASSERT_TRUE(p.ok()) << p.message;
  auto lcm = std::make_unique<lcm::LCM>("memq://");
  NodeResult r = PolicyNode::create(p.policy, NodeOptions{}, lcm.get());
  ASSERT_TRUE(r.ok()) << r.error;
  RobotClient client(lcm.get(), /*own_thread=*/false);
  r.node->start();
  const std::vector<int> walker = {-1, 0, 1, 2, 0, 4, 5}, chain = {-1, 0, 1, 2},
                         star = {-1, 0, 0, 0, 0};
  client.announce_body(amorph::testing::tree_announcement(1, walker, kF, 11));
  client.announce_body(amorph::testing::tree_announcement(2, chain, kF, 12));
  client.announce_body(amorph::testing::tree_announcement(3, star, kF, 13));  // 4 children
  ASSERT_TRUE(eventually([&] {
    return r.node->stats().morphology_drops[static_cast<int>(Drop::kUnsupportedGraph)] == 1;
  }));
  auto session = Session::create(p.policy, 7);
  for (int step = 1; step <= 5; ++step)
    for (const auto& [robot, tree] : {std::pair{1, walker}, std::pair{2, chain}}) {
      const int n = static_cast<int>(tree.size());
      auto tokens = amorph::testing::random_tokens(n, kF, 40 + step * 3 + robot);
      client.observe(robot, step, n, kF, tokens);
      auto a = client.wait_for(robot, step);
      ASSERT_TRUE(a.has_value()) << "robot " << robot << " step " << step;
      std::vector<float> want(static_cast<size_t>(n));
      ASSERT_EQ(session.session->act(tokens.data(), tree.data(), n, want.data()), ActStatus::kOk);
      EXPECT_TRUE(amorph::testing::all_close(a->actions, want, want.size(), 1e-6, 1e-6));
    }
  // The star never got a slot: its observations are unannounced.
  client.observe(3, 1, 5, kF, amorph::testing::random_tokens(5, kF, 1));
  ASSERT_TRUE(eventually([&] {
    return r.node->stats().observation_drops[static_cast<int>(Drop::kUnannounced)] == 1;
  }));
  EXPECT_EQ(r.node->stats().announcements, 2u);
  r.node->stop();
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
  EXPECT_GT(node_memory_bytes(*policy.policy, o), kMaxNodeBytes);
  EXPECT_LT(node_memory_bytes(*policy.policy, NodeOptions{}), kMaxNodeBytes);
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
    const auto body = chain_announcement(100 + static_cast<int>(r), limbs[r], kF, 9);
    auto a = amorph::testing::encode_message(body);
    ASSERT_EQ(receiver.on_morphology(a.data(), a.size(), 1), Drop::kNone);
    auto b = amorph::testing::encode_message(observation_of(body, 5, tokens.back()));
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
    EXPECT_EQ(a.incarnation, 9);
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
    const auto body = chain_announcement(r, 3, kF, 9);
    auto a = amorph::testing::encode_message(body);
    ASSERT_EQ(receiver.on_morphology(a.data(), a.size(), 1), Drop::kNone);
    auto b = amorph::testing::encode_message(
        observation_of(body, 1, r == 1 ? huge : amorph::testing::random_tokens(3, kF, r)));
    ASSERT_EQ(receiver.on_observation(b.data(), b.size(), 1), Drop::kNone);
  }
  const int n = inf.step->step();
  EXPECT_EQ(n, 2);
  EXPECT_EQ(inf.step->drops().get(Drop::kActFailed), 1u);
  for (int i = 0; i < n; ++i) EXPECT_NE(inf.step->encoded(i).robot_id, 1);
}

// Each observation reaches the inference step with its robot's announced graph (graph policies
// need it; the transformer ignores it).
TEST(ObservationBoard, EveryObservationCarriesItsRobotsAnnouncedGraph) {
  ObservationBoard board(2, 8, kF);
  ObservationReceiver receiver(&board, ObservationLimits{kF, 8});
  auto body = chain_announcement(4, 5, kF, 3);
  body.parents = {-1, 0, 0, 2, 2};  // not the chain: a torso with two branches
  body.morphology_hash = morphology_hash(body.limb_names, body.parents, kF);
  const auto a = amorph::testing::encode_message(body);
  ASSERT_EQ(receiver.on_morphology(a.data(), a.size(), 1), Drop::kNone);
  const auto o = amorph::testing::encode_message(
      observation_of(body, 1, amorph::testing::random_tokens(5, kF, 1)));
  ASSERT_EQ(receiver.on_observation(o.data(), o.size(), 1), Drop::kNone);
  const ObservationHeader* h = nullptr;
  const float* t = nullptr;
  const int* parents = nullptr;
  int slot = 0;
  while (slot < board.slots() && !board.take(slot, &h, &t, &parents)) ++slot;
  ASSERT_LT(slot, board.slots());
  EXPECT_EQ(std::vector<int>(parents, parents + h->n_limbs), (std::vector<int>{-1, 0, 0, 2, 2}));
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
