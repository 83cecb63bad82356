// Proof that the hot path allocates nothing: a counting allocator (operator new and, outside the
// RealtimeSanitizer build, malloc and friends) armed around act() / act_batch() for every limb
// count, the batched path, and the attention output; for SMP every message variant, actor and
// critic, on chains, bushy trees and batches mixing graphs.
#include <gtest/gtest.h>

#include <cstdlib>

#include "amorph/session.h"
#include "support/alloc_counter.h"
#include "support/graph_calls.h"
#include "support/kernel_names.h"
#include "support/random_policy.h"

namespace amorph {
namespace {

using Armed = testing::AllocCounter;

std::shared_ptr<const Policy> paper_policy(KernelChoice kernels) {
  auto bytes = testing::random_policy_bytes(testing::paper_actor_config(), 1);
  LoadOptions o;
  o.kernels = kernels;
  auto r = Policy::load_buffer(bytes.data(), bytes.size(), o);
  return r.policy;
}

TEST(NoAlloc, CountingHookSeesAllocations) {
  // The hook itself must work, or the tests below prove nothing.
  Armed armed;
  void* p = std::malloc(16);
  std::free(p);
  int* q = new int(3);
  asm volatile("" : : "r"(p), "r"(q) : "memory");  // keep the compiler from eliding the pair
  delete q;
#ifndef AMORPH_RTSAN
  EXPECT_GE(armed.count(), 2);
#else
  EXPECT_GE(armed.count(), 1);
#endif
}

class NoAllocKernels : public ::testing::TestWithParam<KernelChoice> {};

TEST_P(NoAllocKernels, ActEveryLimbCountAllocatesNothing) {
  auto policy = paper_policy(GetParam());
  if (!policy) GTEST_SKIP() << "kernel set not available on this CPU";
  const int max_limbs = 40;
  auto s = Session::create(policy, max_limbs, 8);
  ASSERT_TRUE(s.ok());
  auto tokens = testing::random_tokens(max_limbs * 8, 19, 3);
  std::vector<float> actions(max_limbs * 8);
  std::vector<float> attention(3 * 2 * max_limbs * max_limbs * 8);
  for (int n = 1; n <= max_limbs; ++n) {
    Armed armed;
    ASSERT_EQ(s.session->act(tokens.data(), n, actions.data()), ActStatus::kOk);
    ASSERT_EQ(s.session->act(tokens.data(), n, actions.data(), attention.data()), ActStatus::kOk);
    EXPECT_EQ(armed.count(), 0) << "act() allocated at n_limbs " << n;
  }
  const int limbs[8] = {40, 1, 7, 13, 4, 20, 9, 32};
  std::vector<int> parents;  // each robot a chain: the graph overloads too
  for (int n : limbs)
    for (int i = 0; i < n; ++i) parents.push_back(i - 1);
  {
    Armed armed;
    ASSERT_EQ(s.session->act_batch(tokens.data(), limbs, 8, actions.data()), ActStatus::kOk);
    ASSERT_EQ(s.session->act_batch(tokens.data(), parents.data(), limbs, 8, actions.data()),
              ActStatus::kOk);
    ASSERT_EQ(s.session->act(tokens.data(), parents.data(), 40, actions.data()), ActStatus::kOk);
    parents[1] = 5;
    EXPECT_EQ(s.session->act(tokens.data(), parents.data(), 40, actions.data()),
              ActStatus::kBadGraph);
    parents[1] = 0;
    ASSERT_EQ(s.session->act_batch(tokens.data(), limbs, 8, actions.data(), attention.data()),
              ActStatus::kOk);
    EXPECT_EQ(armed.count(), 0) << "act_batch() allocated";
  }
  {
    // The error paths too.
    Armed armed;
    tokens[0] = NAN;
    EXPECT_EQ(s.session->act(tokens.data(), 5, actions.data()), ActStatus::kNonFiniteInput);
    EXPECT_EQ(s.session->act(tokens.data(), max_limbs + 1, actions.data()),
              ActStatus::kTooManyLimbs);
    EXPECT_EQ(armed.count(), 0);
  }
}

TEST_P(NoAllocKernels, SmpEveryVariantLimbCountAndGraphAllocatesNothing) {
  for (SmpMessages m : kAllSmpMessages)
    for (bool critic : {false, true}) {
      const NetworkConfig c = testing::small_smp_config(m, critic);
      auto bytes = testing::random_policy_bytes(c, 1);
      LoadOptions o;
      o.kernels = GetParam();
      auto r = Policy::load_buffer(bytes.data(), bytes.size(), o);
      if (!r.ok()) GTEST_SKIP() << r.message;
      auto s = Session::create(r.policy, 30, 6);
      ASSERT_TRUE(s.ok());
      testing::GraphCalls calls(30, 6, c.features_per_token, c.outputs_per_token, 3);
      Armed armed;
      EXPECT_TRUE(calls.run(*s.session, m != SmpMessages::kNone));
      EXPECT_EQ(armed.count(), 0) << "an SMP call allocated";
    }
}

TEST_P(NoAllocKernels, NerveNetEveryGraphAndLimbCountAllocatesNothing) {
  for (GraphKind g : kAllGraphKinds)
    for (bool critic : {false, true}) {
      const NetworkConfig c = testing::small_nervenet_config(g, critic);
      auto bytes = testing::random_policy_bytes(c, 1);
      LoadOptions o;
      o.kernels = GetParam();
      auto r = Policy::load_buffer(bytes.data(), bytes.size(), o);
      if (!r.ok()) GTEST_SKIP() << r.message;
      auto s = Session::create(r.policy, 30, 6);
      ASSERT_TRUE(s.ok());
      testing::GraphCalls calls(30, 6, c.features_per_token, c.outputs_per_token, 3);
      Armed armed;
      EXPECT_TRUE(calls.run(*s.session, /*slots_limit_children=*/false));
      EXPECT_EQ(armed.count(), 0) << "a NerveNet call allocated";
    }
}

INSTANTIATE_TEST_SUITE_P(AllKernels, NoAllocKernels,
                         testing::kAllKernelChoices,
                         testing::kernel_choice_name);

}  // namespace
}  // namespace amorph
