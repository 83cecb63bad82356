// Proof that the node's inference step allocates nothing after start-up: a counting allocator
// armed around InferenceStep::step() (what the inference thread runs between two waits: gather,
// act_batch, encode) for every limb count up to the maximum, mixed batches, and the path where
// the policy refuses a robot. Also the receive side's decode into its preallocated message, and
// the one LCM call the inference thread makes (publish) on udpm, inside a private namespace.
#include <gtest/gtest.h>

#include <lcm/lcm-cpp.hpp>

#include "amorph/node/inference.h"
#include "amorph/node/receiver.h"
#include "support/alloc_counter.h"
#include "lcm/netns.h"
#include "lcm/wire.h"
#include "support/random_policy.h"

namespace amorph::node {
namespace {

using amorph::testing::AllocCounter;

constexpr int kF = 19, kMaxLimbs = 32, kRobots = 8;

std::vector<uint8_t> observation_bytes_for(int32_t robot, int64_t seq, int n_limbs, float scale) {
  amorph_lcm::observation_t m{};
  m.n_limbs = n_limbs;
  m.features_per_limb = kF;
  m.n_tokens = n_limbs * kF;
  m.tokens = amorph::testing::random_tokens(n_limbs, kF, static_cast<uint32_t>(seq + robot));
  if (scale != 1.0f) m.tokens.assign(m.tokens.size(), scale);
  m.robot_id = robot;
  m.sequence = seq;
  return amorph::testing::encode_message(m);
}

TEST(NodeNoAlloc, CountingHookSeesAllocations) {
  AllocCounter armed;
  void* p = std::malloc(16);
  int* q = new int(3);
  asm volatile("" : : "r"(p), "r"(q) : "memory");
  std::free(p);
  delete q;
  EXPECT_GE(armed.count(), 2);
}

TEST(NodeNoAlloc, InferenceStepAllocatesNothingForAnyBatch) {
  auto bytes = amorph::testing::random_policy_bytes(amorph::testing::paper_actor_config(), 2);
  auto policy = Policy::load_buffer(bytes.data(), bytes.size()).policy;
  ASSERT_TRUE(policy);
  ObservationBoard board(kRobots, kMaxLimbs, kF);
  ObservationReceiver receiver(&board, ObservationLimits{kF, kMaxLimbs});
  auto inf = InferenceStep::create(policy, &board);
  ASSERT_TRUE(inf.ok()) << inf.error;
  int64_t seq = 1;
  for (int n = 1; n <= kMaxLimbs; ++n) {
    // A full batch of mixed bodies: n limbs and seven others spread over 1..kMaxLimbs.
    std::vector<std::vector<uint8_t>> messages;
    for (int r = 0; r < kRobots; ++r)
      messages.push_back(observation_bytes_for(r, seq, 1 + (n - 1 + 5 * r) % kMaxLimbs, 1.0f));
    {
      AllocCounter armed;
      for (const auto& m : messages)
        ASSERT_EQ(receiver.on_observation(m.data(), m.size(), seq), Drop::kNone);
      EXPECT_EQ(armed.count(), 0) << "the receiver's decode allocated at n " << n;
    }
    ++seq;
    AllocCounter armed;
    ASSERT_EQ(inf.step->step(), kRobots);
    EXPECT_EQ(armed.count(), 0) << "step() allocated for a batch with " << n << " limbs";
  }
  {
    // One robot alone, every limb count.
    for (int n = 1; n <= kMaxLimbs; ++n) {
      auto m = observation_bytes_for(3, seq++, n, 1.0f);
      ASSERT_EQ(receiver.on_observation(m.data(), m.size(), seq), Drop::kNone);
      AllocCounter armed;
      ASSERT_EQ(inf.step->step(), 1);
      EXPECT_EQ(inf.step->step(), 0);  // and the empty step
      EXPECT_EQ(armed.count(), 0) << n;
    }
  }
  {
    // The fallback when the policy refuses one robot of the batch (finite tokens that overflow).
    for (int r = 0; r < 3; ++r) {
      auto m = observation_bytes_for(r, seq, 4, r == 1 ? 3e38f : 1.0f);
      ASSERT_EQ(receiver.on_observation(m.data(), m.size(), seq), Drop::kNone);
    }
    AllocCounter armed;
    EXPECT_EQ(inf.step->step(), 2);
    EXPECT_EQ(armed.count(), 0);
    EXPECT_EQ(inf.step->drops().get(Drop::kActFailed), 1u);
  }
}

TEST(NodeNoAlloc, UdpmPublishAllocatesNothing) {
  // What the inference thread does after step(): publish each encoded action. On udpm this is a
  // sendmsg under LCM's transmit mutex, and (measured here) no allocation; memq:// is not held
  // to this (it copies each message into a queue).
  const std::string netns = amorph::testing::enter_private_network_namespace();
  ASSERT_EQ(netns, "") << netns;
  ASSERT_TRUE(amorph::testing::only_loopback());
  lcm::LCM lcm(amorph::testing::kNamespacedUdpm);
  ASSERT_TRUE(lcm.good());
  std::vector<uint8_t> small(static_cast<size_t>(action_bytes(32)), 1), big(5000, 2);
  lcm.publish(kActionChannel, small.data(), static_cast<unsigned>(small.size()));  // warm up
  AllocCounter armed;
  for (int i = 0; i < 200; ++i)
    ASSERT_EQ(lcm.publish(kActionChannel, small.data(), static_cast<unsigned>(small.size())), 0);
  for (int i = 0; i < 10; ++i)  // fragmented: more than one datagram
    ASSERT_EQ(lcm.publish(kActionChannel, big.data(), static_cast<unsigned>(big.size())), 0);
  EXPECT_EQ(armed.count(), 0);
}

}  // namespace
}  // namespace amorph::node
