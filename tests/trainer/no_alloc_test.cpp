// A training step allocates nothing in steady state: a counting allocator (operator new and the C
// allocator, on every thread) armed around Td3Learner::iteration for the paper networks at the
// paper batch, with 1 and 2 threads, and across a change of limb count (a new morphology).
#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "amorph/nn/td3_update.h"
#include "support/random_policy.h"
#include "support/alloc_counter.h"

namespace amorph::nn {
namespace {

using Armed = testing::AllocCounter;

TEST(NoAlloc, CountingHookSeesAllocations) {
  // The hook must see both kinds of allocation the trainer makes, or the test below proves
  // nothing: plain ones and AlignedBuffer's aligned operator new.
  {
    Armed armed;
    void* p = std::malloc(16);
    asm volatile("" : : "r"(p) : "memory");
    std::free(p);
    EXPECT_GE(armed.count(), 1);
  }
  {
    Armed armed;
    AlignedBuffer<float> b(8);
    asm volatile("" : : "r"(b.data()) : "memory");
    EXPECT_GE(armed.count(), 1);
  }
}

TEST(NoAlloc, Td3IterationAtThePaperSize) {
  const int B = 100, L = 7, S = 19;
  std::mt19937_64 rng(1);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<float> state(B * L * S), next_state(B * L * S), action(B * L), reward(B),
      not_done(B, 1.0f), noise(B * L);
  for (auto* v : {&state, &next_state, &action, &reward})
    for (float& x : *v) x = g(rng);
  for (int threads : {1, 2}) {
    Td3Learner learner(paper_actor_config(), {}, 3, B, L, threads);
    for (const int limbs : {7, 3}) {
      Td3Batch batch{state.data(), action.data(), reward.data(), not_done.data(),
                     next_state.data(), noise.data(), B, limbs};
      learner.iteration(batch, 0);  // warm-up: first touches of every buffer
      learner.iteration(batch, 1);
      Armed armed;
      for (int it = 2; it < 6; ++it) {
        draw_smoothing_noise(noise.data(), B * limbs, 0.2, 0.5, rng);
        learner.iteration(batch, it);
      }
      EXPECT_EQ(armed.count(), 0) << threads << " thread(s), " << limbs << " limbs";
    }
  }
}

TEST(NoAlloc, Td3IterationOfTheGraphPolicies) {
  // SMP (its twin critic in one network) and NerveNet, small, on a walker's tree and a chain.
  const int B = 20, S = 19;
  std::mt19937_64 rng(2);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<float> state(B * 7 * S), next_state(B * 7 * S), action(B * 7), reward(B),
      not_done(B, 1.0f), noise(B * 7);
  for (auto* v : {&state, &next_state, &action, &reward})
    for (float& x : *v) x = g(rng);
  NetworkConfig smp = amorph::testing::small_smp_config(SmpMessages::kBothWays, false,
                                                        GraphKind::kMorphology, 2);
  NetworkConfig nervenet = amorph::testing::small_nervenet_config(GraphKind::kMorphology);
  const std::vector<int> walker = {-1, 0, 1, 2, 0, 4, 5}, chain = {-1, 0, 1};
  for (const NetworkConfig& actor : {smp, nervenet}) {
    Td3Learner learner(actor, {}, 3, B, 7, 2);
    for (const std::vector<int>& tree : {walker, chain}) {
      const int limbs = static_cast<int>(tree.size());
      Td3Batch batch{state.data(), action.data(), reward.data(), not_done.data(),
                     next_state.data(), noise.data(), B, limbs, tree.data()};
      learner.iteration(batch, 0);
      learner.iteration(batch, 1);
      Armed armed;
      for (int it = 2; it < 6; ++it) learner.iteration(batch, it);
      EXPECT_EQ(armed.count(), 0) << actor.architecture_name() << ", " << limbs << " limbs";
    }
  }
}

}  // namespace
}  // namespace amorph::nn
