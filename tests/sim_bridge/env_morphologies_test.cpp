// Env on the real morphologies: every named one loads and steps; per family the reward, the
// termination bounds, dt, the reset noise and the limb types against the numbers of
// docs/reference.md §3.1, 3.2, 4.2 and 4.7 (typed here from it, not read from the Morphology).
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <vector>

#include "amorph/body_graph.h"
#include "amorph/sim/env.h"
#include "amorph/sim/rng.h"

namespace amorph::sim {
namespace {

void quiet_warning(const char*) {}

std::unique_ptr<Env> make(const std::string& name, uint64_t seed = 1) {
  std::optional<Morphology> m = find_morphology(name);
  EXPECT_TRUE(m.has_value()) << name;
  if (!m) return nullptr;
  EnvResult r = Env::create(*m, seed);
  EXPECT_TRUE(r.ok()) << r.error;
  return std::move(r.env);
}

TEST(EnvMorphologies, EveryMorphologyLoadsAndSteps) {
  mju_user_warning = quiet_warning;
  const std::vector<std::string> names = morphology_names();
  ASSERT_EQ(names.size(), 43u);  // 38 SMP variants + 5 NerveNet walkers (docs/reference.md §4.1, 6)
  Rng rng(17);
  for (const std::string& name : names) {
    auto env = make(name);
    ASSERT_TRUE(env) << name;
    const Morphology& m = env->morphology();
    EXPECT_EQ(env->limbs(), static_cast<int>(m.limb_names.size())) << name;
    EXPECT_EQ(env->features_per_limb(), m.type_slots == 6 ? 21 : 19) << name;
    std::vector<float> actions(env->limbs()), tokens(env->limbs() * env->features_per_limb());
    for (int k = 0; k < 100; ++k) {
      for (float& a : actions) a = static_cast<float>(rng.uniform(-1, 1));
      const StepResult r = env->step(actions.data());
      ASSERT_EQ(r.status, StepStatus::kOk) << name << " step " << k;
      ASSERT_TRUE(std::isfinite(r.reward)) << name << " step " << k;
      env->observe(tokens.data());
      for (float t : tokens) ASSERT_TRUE(std::isfinite(t)) << name << " step " << k;
      if (r.done()) env->reset();
    }
  }
  mju_user_warning = nullptr;
}

// One step from qpos0 with contacts off, so the robot can be placed anywhere: the state is
// qpos0 with qpos[index] = value and qvel[index] = velocity.
StepResult step_from(Env& env, int index, double value, double velocity) {
  const_cast<mjModel*>(env.model())->opt.disableflags |= mjDSBL_CONTACT;
  env.reset();
  mjData* d = env.mutable_data();
  const mjModel* m = env.model();
  for (int i = 0; i < m->nq; ++i) d->qpos[i] = m->qpos0[i];
  for (int i = 0; i < m->nv; ++i) d->qvel[i] = 0;
  d->qpos[index] = value;
  d->qvel[index] = velocity;
  mj_forward(m, d);
  std::vector<float> zero(env.limbs(), 0.0f);
  return env.step(zero.data());
}

struct Bound {
  int index;      // 1: height, 2: angle
  double value;   // the exclusive bound
  int side;       // +1: the state must stay above it, -1: below
};
struct FamilyCase {
  const char* name;
  double dt, alive_bonus, ctrl_cost;
  std::vector<Bound> bounds;
};

// docs/reference.md §4.2 (dt) and 4.7 / 6 (rewards, terminations).
const FamilyCase kCases[] = {
    {"walker_7_main", 0.008, 1.0, 1e-3, {{1, 0.8, +1}, {1, 2.0, -1}, {2, -1, +1}, {2, 1, -1}}},
    {"walker_2_main", 0.008, 1.0, 1e-3, {{1, 0.8 - 0.26, +1}, {1, 2.0 - 0.26, -1}}},
    {"walker_4_flipped", 0.008, 1.0, 1e-3, {{1, 0.8 - 0.136, +1}, {1, 2.0 - 0.136, -1}}},
    {"hopper_3", 0.008, 1.0, 1e-3, {{1, 0.45, +1}, {2, -1, +1}, {2, 1, -1}}},
    {"hopper_4", 0.008, 1.0, 1e-3, {{1, 0.6, +1}}},
    {"hopper_5", 0.008, 1.0, 1e-3, {{1, 0.95, +1}}},
    {"humanoid_2d_9_full", 0.008, 1.0, 1e-3, {{1, 0.4, +1}, {1, 2.1, -1}, {2, -1, +1}, {2, 1, -1}}},
    {"cheetah_7_full", 0.04, 0.0, 0.1, {}},
    {"nervenet_hopper", 0.008, 1.0, 1e-3, {{1, 0.7, +1}, {2, -0.2, +1}, {2, 0.2, -1}}},
    {"nervenet_halfhumanoid", 0.008, 1.0, 1e-3, {{1, 0.8, +1}, {1, 2.0, -1}}},
    {"nervenet_halfcheetah", 0.008, 1.0, 0.1, {}},
};

TEST(EnvMorphologies, RewardPerFamily) {
  for (const FamilyCase& c : kCases) {
    auto env = make(c.name, 5);
    ASSERT_TRUE(env);
    EXPECT_DOUBLE_EQ(env->dt(), c.dt) << c.name;
    const int n = env->limbs();
    std::vector<float> actions(n);
    double control_sq = 0;
    for (int i = 0; i < n; ++i) {
      actions[i] = i == 1 ? 1.7f : 0.3f * static_cast<float>(i % 3) - 0.2f;  // limb 1 clips to 1
      if (i > 0) control_sq += i == 1 ? 1.0 : double(actions[i]) * actions[i];
    }
    for (int k = 0; k < 3; ++k) {
      const double x_before = env->x();
      const StepResult r = env->step(actions.data());
      const double expected =
          (env->x() - x_before) / c.dt + c.alive_bonus - c.ctrl_cost * control_sq;
      EXPECT_NEAR(r.reward, expected, 1e-9 * (1 + std::abs(expected))) << c.name;
      EXPECT_NE(env->x(), x_before) << c.name;
    }
  }
}

TEST(EnvMorphologies, TerminationAtEachBoundPerFamily) {
  for (const FamilyCase& c : kCases) {
    auto env = make(c.name);
    ASSERT_TRUE(env);
    for (const Bound& b : c.bounds) {
      // 1 mm (1 mrad) inside the bound; 0.5 m/s (rad/s) for 8 ms carries it ~3 mm outside.
      const double inside = b.value + b.side * 1e-3;
      EXPECT_TRUE(step_from(*env, b.index, inside, -b.side * 0.5).terminated)
          << c.name << " qpos[" << b.index << "] bound " << b.value;
      EXPECT_FALSE(step_from(*env, b.index, inside, b.side * 0.5).terminated)
          << c.name << " qpos[" << b.index << "] bound " << b.value;
    }
  }
}

TEST(EnvMorphologies, CheetahNeverTerminatesAndTruncatesAt1000) {
  auto env = make("cheetah_7_full");
  EXPECT_FALSE(step_from(*env, 1, -3.0, -5).terminated);
  EXPECT_FALSE(step_from(*env, 2, 3.0, 5).terminated);
  env->reset();
  Rng rng(2);
  std::vector<float> actions(env->limbs());
  for (int k = 1; k <= 1000; ++k) {
    for (float& a : actions) a = static_cast<float>(rng.uniform(-1, 1));
    const StepResult r = env->step(actions.data());
    ASSERT_FALSE(r.terminated);
    ASSERT_EQ(r.truncated, k == 1000) << "step " << k;
  }
}

TEST(EnvMorphologies, HopperStateBound) {
  // |qpos[2:]| and |qvel| < 100 (docs/reference.md §4.7), checked on placed states.
  auto env = make("hopper_4");
  mjData* d = env->mutable_data();
  env->reset();
  d->qvel[3] = 99.0;
  EXPECT_TRUE(env->healthy());
  d->qvel[3] = -100.5;
  EXPECT_FALSE(env->healthy());
  d->qvel[3] = 0;
  d->qpos[3] = NAN;
  EXPECT_FALSE(env->healthy());
}

TEST(EnvMorphologies, NerveNetSiteHeights) {
  // Ostrich: healthy only while the head site is above 1.1 (docs/reference.md §6). With the torso
  // at a healthy 0.9, bend the neck (the head limb's hinge) until the head site sits 1 mm above or
  // below 1.1, by bisection on the neck angle.
  auto env = make("nervenet_ostrich");
  const mjModel* m = env->model();
  const int head_site = mj_name2id(m, mjOBJ_SITE, "head");
  const int head_body = mj_name2id(m, mjOBJ_BODY, "head");
  ASSERT_GE(head_site, 0);
  ASSERT_GE(head_body, 0);
  const int neck = m->jnt_qposadr[m->body_jntadr[head_body]];
  mjData* d = env->mutable_data();
  auto head_z_at = [&](double neck_angle) {
    for (int i = 0; i < m->nq; ++i) d->qpos[i] = m->qpos0[i];
    for (int i = 0; i < m->nv; ++i) d->qvel[i] = 0;
    d->qpos[1] = 0.9;
    d->qpos[neck] = neck_angle;
    mj_forward(m, d);
    return d->site_xpos[3 * head_site + 2];
  };
  const double lo = m->jnt_range[2 * m->body_jntadr[head_body]];
  const double hi = m->jnt_range[2 * m->body_jntadr[head_body] + 1];
  for (double target : {1.1 + 1e-3, 1.1 - 1e-3}) {
    // The head's height is monotonic in the neck angle from 0 towards one end of the range.
    ASSERT_GT(head_z_at(0), target);
    const double toward = head_z_at(lo) < head_z_at(hi) ? lo : hi;
    ASSERT_LT(head_z_at(toward), target) << "the neck cannot lower the head that far";
    double a = 0, b = toward;
    for (int it = 0; it < 60; ++it) {
      const double mid = 0.5 * (a + b);
      (head_z_at(mid) > target ? a : b) = mid;
    }
    head_z_at(0.5 * (a + b));
    EXPECT_NEAR(d->site_xpos[3 * head_site + 2], target, 1e-6);
    EXPECT_EQ(env->healthy(), target > 1.1) << "head z " << d->site_xpos[3 * head_site + 2];
  }
}

std::vector<int> slots(const std::string& name, EnvOptions o = {}) {
  EnvResult r = Env::create(*find_morphology(name), 0, o);
  EXPECT_TRUE(r.ok()) << r.error;
  return r.env->limb_type_slots();
}

TEST(EnvMorphologies, LimbTypesAsTheReferenceGaveThem) {
  // docs/reference.md §3.1, body by body.
  EXPECT_EQ(slots("walker_7_main"), (std::vector<int>{0, 1, 2, 3, 1, 2, 3}));
  EXPECT_EQ(slots("cheetah_7_full"), (std::vector<int>{0, 1, 2, 3, 1, 2, 3}));
  EXPECT_EQ(slots("hopper_5"), (std::vector<int>{0, 1, 2, 2, 3}));
  EXPECT_EQ(slots("humanoid_2d_9_full"), std::vector<int>(9, -1));  // the quirk
  EnvOptions fixed;
  fixed.fixed_humanoid_limb_types = true;
  // torso, r thigh, r shin, l thigh, l shin, r upper arm, r lower arm, l upper, l lower.
  EXPECT_EQ(slots("humanoid_2d_9_full", fixed), (std::vector<int>{-1, 0, 1, 0, 1, 2, 3, 2, 3}));
  // Ostrich: torso, tail, head, thigh_1, leg_1, foot_1, thigh_2, leg_2, foot_2.
  EXPECT_EQ(slots("nervenet_ostrich"), (std::vector<int>{0, 5, 4, 1, 2, 3, 1, 2, 3}));
  // HalfCheetah: torso, headbody, thigh_1, leg_1, foot_1, thigh_2, leg_2, foot_2: leg_k and
  // headbody match none of torso/thigh/shin/foot.
  EXPECT_EQ(slots("nervenet_halfcheetah"), (std::vector<int>{0, -1, 1, -1, 3, 1, -1, 3}));
}

TEST(EnvMorphologies, JointRangeFeatures) {
  // walker: every limb hinge -75..75 deg; hopper_4 thigh -150..0 deg; cheetah bthigh
  // [-0.52, 1.05] rad (docs/reference.md §4.3, 4.6, 4.4).
  struct Case {
    const char* name;
    int limb;
    double lo_deg, hi_deg;
  } cases[] = {{"walker_7_main", 1, -75, 75},
               {"hopper_4", 1, -150, 0},
               {"cheetah_7_full", 1, -0.52 * 180 / M_PI, 1.05 * 180 / M_PI}};
  for (const Case& c : cases) {
    auto env = make(c.name);
    const int F = env->features_per_limb();
    std::vector<float> t(env->limbs() * F);
    env->observe(t.data());
    EXPECT_NEAR(t[c.limb * F + F - 2], (180 + c.lo_deg) / 360, 1e-6) << c.name;
    EXPECT_NEAR(t[c.limb * F + F - 1], (180 + c.hi_deg) / 360, 1e-6) << c.name;
    for (int k = F - 3; k < F; ++k) EXPECT_EQ(t[k], 0.0f) << c.name << ": torso angle/range";
  }
}

TEST(EnvMorphologies, ResetNoisePerFamily) {
  // docs/reference.md §3.2: walker-like U(-0.005, 0.005); cheetahs qpos U(-0.1, 0.1).
  for (const char* name : {"walker_5_main", "cheetah_4_front", "nervenet_fullcheetah"}) {
    auto env = make(name, 8);
    const mjModel* m = env->model();
    double max_dev = 0;
    for (int k = 0; k < 50; ++k) {
      env->reset();
      for (int i = 0; i < m->nq; ++i)
        max_dev = std::max(max_dev, std::abs(env->data()->qpos[i] - m->qpos0[i]));
    }
    const bool cheetah = std::string(name).find("cheetah") != std::string::npos;
    EXPECT_LE(max_dev, cheetah ? 0.1 : 0.005) << name;
    EXPECT_GT(max_dev, cheetah ? 0.05 : 0.0025) << name;
  }
}

TEST(EnvMorphologies, FlippedWalkersCarrySmpsMarkInTheirGraph) {
  // The same MJCF, the same tree; only the root's mark differs (body_graph.h, kFlippedRoot).
  for (int n : {2, 3, 4, 5, 6, 7}) {
    auto main_env = make("walker_" + std::to_string(n) + "_main");
    auto flipped = make("walker_" + std::to_string(n) + "_flipped");
    ASSERT_TRUE(main_env && flipped);
    EXPECT_EQ(main_env->parents()[0], -1);
    EXPECT_EQ(flipped->parents()[0], kFlippedRoot);
    EXPECT_TRUE(std::equal(main_env->parents().begin() + 1, main_env->parents().end(),
                           flipped->parents().begin() + 1));
  }
  EXPECT_EQ(make("cheetah_7_full")->parents()[0], -1);
}

}  // namespace
}  // namespace amorph::sim
