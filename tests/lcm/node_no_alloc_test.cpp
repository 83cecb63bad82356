// Proof that the node's inference step allocates nothing after start-up: a counting allocator
// armed around InferenceStep::step() (what the inference thread runs between two waits: gather,
// act_batch, encode) for every limb count up to the maximum, mixed batches, and the path where
// the policy refuses a robot, with every action signed (authenticated control: the MAC is part
// of the step). Also the receive side's decode and MAC check into its preallocated message, and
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

std::shared_ptr<const MessageKey> test_key() {
  uint8_t bytes[kKeyBytes] = {};
  for (size_t i = 0; i < kKeyBytes; ++i) bytes[i] = static_cast<uint8_t>(3 * i + 1);
  return MessageKey::from_bytes(bytes).key;
}

// Announces robot `robot` (a new incarnation for each body) and returns its signed observation.
std::vector<uint8_t> observation_bytes_for(ObservationReceiver& receiver, const MessageKey* key,
                                           int32_t robot, int64_t seq, int n_limbs, float scale) {
  auto tokens = amorph::testing::random_tokens(n_limbs, kF, static_cast<uint32_t>(seq + robot));
  if (scale != 1.0f) tokens.assign(tokens.size(), scale);
  return amorph::testing::announce_to(receiver, robot, n_limbs, kF, seq * 64 + robot + 1, seq,
                                      tokens, key);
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
  const auto key = test_key();
  ASSERT_TRUE(key);
  ObservationReceiver receiver(&board, ObservationLimits{kF, kMaxLimbs}, 2'000'000'000, key.get());
  auto inf = InferenceStep::create(policy, &board, 77, key.get());
  ASSERT_TRUE(inf.ok()) << inf.error;
  int64_t seq = 1;
  for (int n = 1; n <= kMaxLimbs; ++n) {
    // A full batch of mixed bodies: n limbs and seven others spread over 1..kMaxLimbs.
    std::vector<std::vector<uint8_t>> messages;
    for (int r = 0; r < kRobots; ++r)
      messages.push_back(observation_bytes_for(receiver, key.get(), r, seq,
                                               1 + (n - 1 + 5 * r) % kMaxLimbs, 1.0f));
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
    const EncodedAction& e = inf.step->encoded(0);
    EXPECT_TRUE(key->verify(e.data, static_cast<size_t>(e.size))) << "an action went unsigned";
  }
  {
    // One robot alone, every limb count.
    for (int n = 1; n <= kMaxLimbs; ++n) {
      auto m = observation_bytes_for(receiver, key.get(), 3, seq++, n, 1.0f);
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
      auto m = observation_bytes_for(receiver, key.get(), r, seq, 4, r == 1 ? 3e38f : 1.0f);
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
