// Built only with -DAMORPH_RTSAN=ON (clang-22, -fsanitize=realtime): Session::act carries
// [[clang::nonblocking]], so RealtimeSanitizer aborts the process if anything it calls allocates,
// locks or makes a system call. These tests pass only if it does none of that.
#include <gtest/gtest.h>

#include <vector>

#include "amorph/session.h"
#include "support/graph_calls.h"
#include "support/kernel_names.h"
#include "support/random_policy.h"

namespace amorph {
namespace {

// The sanitizer must be live, or the real tests prove nothing.
[[clang::noinline]] int allocating_in_nonblocking(int n) [[clang::nonblocking]] {
  std::vector<int> v(static_cast<size_t>(n), 1);  // malloc inside a nonblocking function
  return v[0];
}

TEST(RealtimeSanitizerDeathTest, CatchesAllocationInNonblockingFunction) {
  EXPECT_DEATH(allocating_in_nonblocking(100), "RealtimeSanitizer");
}

class Realtime : public ::testing::TestWithParam<KernelChoice> {};

TEST_P(Realtime, ActAndBatchAreNonblocking) {
  auto bytes = testing::random_policy_bytes(testing::paper_actor_config(), 2);
  LoadOptions o;
  o.kernels = GetParam();
  auto r = Policy::load_buffer(bytes.data(), bytes.size(), o);
  if (!r.ok()) GTEST_SKIP() << r.message;
  auto s = Session::create(r.policy, 33, 6);
  ASSERT_TRUE(s.ok());
  auto tokens = testing::random_tokens(33 * 6, 19, 1);
  std::vector<float> actions(33 * 6), attention(3 * 2 * 33 * 33 * 6);
  for (int n = 1; n <= 33; ++n) {
    ASSERT_EQ(s.session->act(tokens.data(), n, actions.data()), ActStatus::kOk);
    ASSERT_EQ(s.session->act(tokens.data(), n, actions.data(), attention.data()), ActStatus::kOk);
  }
  const int limbs[6] = {33, 1, 7, 12, 5, 20};
  ASSERT_EQ(s.session->act_batch(tokens.data(), limbs, 6, actions.data(), attention.data()),
            ActStatus::kOk);
  std::vector<int> parents;  // each robot a star: the graph overload, its check included
  for (int n : limbs)
    for (int i = 0; i < n; ++i) parents.push_back(i == 0 ? -1 : 0);
  ASSERT_EQ(s.session->act_batch(tokens.data(), parents.data(), limbs, 6, actions.data()),
            ActStatus::kOk);
  parents[3] = 7;
  ASSERT_EQ(s.session->act(tokens.data(), parents.data(), 33, actions.data()),
            ActStatus::kBadGraph);
  tokens[3] = NAN;
  ASSERT_EQ(s.session->act(tokens.data(), 4, actions.data()), ActStatus::kNonFiniteInput);
}

TEST_P(Realtime, SmpCallsAreNonblocking) {
  for (SmpMessages m : kAllSmpMessages)
    for (bool critic : {false, true}) {
      const NetworkConfig c = testing::small_smp_config(m, critic);
      auto bytes = testing::random_policy_bytes(c, 2);
      LoadOptions o;
      o.kernels = GetParam();
      auto r = Policy::load_buffer(bytes.data(), bytes.size(), o);
      if (!r.ok()) GTEST_SKIP() << r.message;
      auto s = Session::create(r.policy, 25, 5);
      ASSERT_TRUE(s.ok());
      testing::GraphCalls calls(25, 5, c.features_per_token, c.outputs_per_token, 3);
      EXPECT_TRUE(calls.run(*s.session, m != SmpMessages::kNone));
    }
}

TEST_P(Realtime, NerveNetCallsAreNonblocking) {
  for (GraphKind g : kAllGraphKinds) {
    const NetworkConfig c = testing::small_nervenet_config(g);
    auto bytes = testing::random_policy_bytes(c, 2);
    LoadOptions o;
    o.kernels = GetParam();
    auto r = Policy::load_buffer(bytes.data(), bytes.size(), o);
    if (!r.ok()) GTEST_SKIP() << r.message;
    auto s = Session::create(r.policy, 25, 5);
    ASSERT_TRUE(s.ok());
    testing::GraphCalls calls(25, 5, c.features_per_token, c.outputs_per_token, 3);
    EXPECT_TRUE(calls.run(*s.session, /*slots_limit_children=*/false));
  }
}

INSTANTIATE_TEST_SUITE_P(AllKernels, Realtime,
                         testing::kAllKernelChoices,
                         testing::kernel_choice_name);

}  // namespace
}  // namespace amorph
