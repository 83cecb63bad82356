// Proof that Env::reset / step / observe / healthy allocate nothing after create(): a counting
// allocator (support/alloc_counter.h) armed around many steps, resets and observations,
// including terminations, the time limit and the rejected-action path.
#include <gtest/gtest.h>

#include <optional>
#include <vector>

#include "amorph/sim/env.h"
#include "amorph/sim/rng.h"
#include "sim_bridge/env_fixtures.h"
#include "support/alloc_counter.h"

namespace amorph::sim {
namespace {

using amorph::testing::AllocCounter;

TEST(EnvNoAlloc, CountingHookSeesAllocations) {
  AllocCounter counter;
  auto* v = new std::vector<int>(100);
  asm volatile("" : : "r"(v) : "memory");
  delete v;
  EXPECT_GE(counter.count(), 2);
}

void run_without_allocating(const Morphology& morphology, const EnvOptions& options) {
  EnvResult r = Env::create(morphology, 11, options);
  ASSERT_TRUE(r.ok()) << r.error;
  Env& env = *r.env;
  std::vector<float> actions(env.limbs()), tokens(env.limbs() * env.features_per_limb());
  Rng rng(3);
  int episodes = 0;
  long allocations = 0;
  {
    AllocCounter counter;
    for (int k = 0; k < 2000; ++k) {
      for (float& a : actions) a = static_cast<float>(rng.uniform(-1.5, 1.5));
      const StepResult s = env.step(actions.data());
      env.observe(tokens.data());
      (void)env.healthy();
      if (s.done()) {
        env.reset();
        env.observe(tokens.data());
        ++episodes;
      }
    }
    actions[1] = NAN;
    (void)env.step(actions.data());
    allocations = counter.count();
  }
  EXPECT_EQ(allocations, 0);
  EXPECT_GE(episodes, 2);  // resets and terminations were on the measured path
}

TEST(EnvNoAlloc, StepObserveResetAllocateNothing) {
  Morphology m = testing::planar_morphology();
  m.rules.max_episode_steps = 300;
  run_without_allocating(m, {});
  EnvOptions o;
  o.recompute_kinematics_after_step = true;
  run_without_allocating(m, o);
  m.reset_noise = ResetNoise::kCheetah;
  m.rules.site_heights = {{"head", 0.5}};
  m.rules.require_finite_bounded_state = true;
  run_without_allocating(m, {});
}

TEST(EnvNoAlloc, RealMorphologiesAllocateNothing) {
  // RK4 with contacts (walker), Euler (cheetah), site checks and 21-float tokens (NerveNet).
  for (const char* name : {"walker_7_main", "cheetah_7_full", "nervenet_ostrich",
                           "humanoid_2d_9_full"}) {
    SCOPED_TRACE(name);
    std::optional<Morphology> m = find_morphology(name);
    ASSERT_TRUE(m.has_value());
    m->rules.max_episode_steps = 400;  // truncations on the measured path too
    run_without_allocating(*m, {});
  }
}

}  // namespace
}  // namespace amorph::sim
