// Built only in the RealtimeSanitizer build (-DAMORPH_RTSAN=ON, clang-22 -fsanitize=realtime):
// the policy node's inference step (gather from the board, one act_batch, encode every action)
// and the board hand-off carry [[clang::nonblocking]], so the sanitizer aborts the process if
// they allocate, lock or make a system call. Passes only if none of that happens, for every limb
// count and mixed batches, with every action signed (libsodium's MAC inside the step). (tests/runtime/realtime_sanitizer_test.cpp proves the sanitizer is
// live in this build.)
#include <gtest/gtest.h>

#include "amorph/node/inference.h"
#include "amorph/node/receiver.h"
#include "lcm/wire.h"
#include "support/random_policy.h"

namespace amorph::node {
namespace {

constexpr int kF = 19, kMaxLimbs = 32, kRobots = 6;


TEST(NodeRealtime, InferenceStepIsNonblockingForEveryBatch) {
  auto bytes = amorph::testing::random_policy_bytes(amorph::testing::paper_actor_config(), 4);
  auto policy = Policy::load_buffer(bytes.data(), bytes.size()).policy;
  ASSERT_TRUE(policy);
  ObservationBoard board(kRobots, kMaxLimbs, kF);
  uint8_t key_bytes[kKeyBytes] = {};
  for (size_t i = 0; i < kKeyBytes; ++i) key_bytes[i] = static_cast<uint8_t>(5 * i + 2);
  const auto key = MessageKey::from_bytes(key_bytes).key;
  ASSERT_TRUE(key);
  ObservationReceiver receiver(&board, ObservationLimits{kF, kMaxLimbs}, 2'000'000'000, key.get());
  auto inference = InferenceStep::create(policy, &board, 77, key.get());
  ASSERT_TRUE(inference.ok()) << inference.error;
  int64_t seq = 1;
  for (int n = 1; n <= kMaxLimbs; ++n, ++seq) {
    for (int r = 0; r < kRobots; ++r) {
      const int limbs = 1 + (n - 1 + 7 * r) % kMaxLimbs;  // mixed bodies, a new incarnation each
      auto m = amorph::testing::announce_to(
          receiver, r, limbs, kF, seq * 64 + r + 1, seq,
          amorph::testing::random_tokens(limbs, kF, static_cast<uint32_t>(seq * 31 + r)), key.get());
      ASSERT_EQ(receiver.on_observation(m.data(), m.size(), seq), Drop::kNone);
    }
    ASSERT_EQ(inference.step->step(), kRobots);
    ASSERT_EQ(inference.step->step(), 0);  // nothing waiting
  }
  EXPECT_EQ(inference.step->answered(), static_cast<uint64_t>(kRobots * kMaxLimbs));
}

}  // namespace
}  // namespace amorph::node
