// Built only in the RealtimeSanitizer build (-DAMORPH_RTSAN=ON, clang-22 -fsanitize=realtime):
// Env::reset / step / observe carry [[clang::nonblocking]], so the sanitizer aborts the process if
// anything they reach, MuJoCo's mj_step included, allocates, locks or makes a system call. These
// tests pass only if none of that happens, over every family, terminations and time limits.
// (tests/runtime/realtime_sanitizer_test.cpp proves the sanitizer is live in this build.)
#include <gtest/gtest.h>

#include <vector>

#include "amorph/sim/env.h"
#include "amorph/sim/morphology.h"
#include "amorph/sim/rng.h"

namespace amorph::sim {
namespace {

class EnvRealtime : public ::testing::TestWithParam<const char*> {};

TEST_P(EnvRealtime, StepObserveResetAreNonblocking) {
  std::string error;
  auto morphology = resolve_morphology(GetParam(), &error);
  ASSERT_TRUE(morphology) << error;
  EnvResult r = Env::create(*morphology, 5);
  ASSERT_TRUE(r.ok()) << r.error;
  Env& env = *r.env;
  std::vector<float> actions(env.limbs()), tokens(env.limbs() * env.features_per_limb());
  Rng rng(7);
  int episodes = 0;
  env.reset();
  for (int k = 0; k < 1500; ++k) {
    for (float& a : actions) a = static_cast<float>(rng.uniform(-1.0, 1.0));
    const StepResult s = env.step(actions.data());
    env.observe(tokens.data());
    if (s.done()) {
      ++episodes;
      env.reset();
    }
  }
  EXPECT_GE(episodes, 1) << "no episode ended: termination and reset not exercised";
}

// One body per family (RK4 and Euler integrators, contacts, sites); the time limit is reached by
// the cheetah, which never terminates.
INSTANTIATE_TEST_SUITE_P(Families, EnvRealtime,
                         ::testing::Values("walker_7_main", "cheetah_7_full", "humanoid_2d_9_full",
                                           "hopper_4", "nervenet_ostrich",
                                           "nervenet_halfcheetah"));

}  // namespace
}  // namespace amorph::sim
