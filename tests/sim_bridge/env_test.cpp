// Env: tokens against hand-computed kinematics, the action mapping, reward, termination, the
// time limit, reset noise, determinism and the MJCF checks, on a small hand-written robot
// (env_fixtures.h). The real morphologies are covered in env_morphologies_test.cpp.
#include "amorph/sim/env.h"

#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "amorph/sim/rng.h"
#include "sim_bridge/env_fixtures.h"
#include "support/tolerance.h"

namespace amorph::sim {
namespace {

using amorph::testing::all_close;
using testing::planar_morphology;
using testing::planar_with;

// Counts MuJoCo warnings instead of letting the default handler print and write MUJOCO_LOG.TXT.
int g_mujoco_warnings = 0;
std::string g_last_warning;
void count_warning(const char* message) {
  ++g_mujoco_warnings;
  g_last_warning = message;
}
class EnvTest : public ::testing::Test {
 protected:
  void SetUp() override {
    g_mujoco_warnings = 0;
    mju_user_warning = count_warning;
  }
  void TearDown() override { mju_user_warning = nullptr; }
};

std::unique_ptr<Env> make_env(const Morphology& m, uint64_t seed = 1, EnvOptions o = {}) {
  EnvResult r = Env::create(m, seed, o);
  EXPECT_TRUE(r.ok()) << r.error;
  return std::move(r.env);
}

// Sets qpos / qvel (nullptr: leave) and runs mj_forward, as a test placing the robot.
void place(Env& env, const std::vector<double>& qpos, const std::vector<double>& qvel) {
  mjData* d = env.mutable_data();
  const mjModel* m = env.model();
  for (int i = 0; i < m->nq && i < static_cast<int>(qpos.size()); ++i) d->qpos[i] = qpos[i];
  for (int i = 0; i < m->nv && i < static_cast<int>(qvel.size()); ++i) d->qvel[i] = qvel[i];
  mj_forward(m, d);
}

std::vector<float> observe(const Env& env) {
  std::vector<float> t(static_cast<size_t>(env.limbs()) * env.features_per_limb());
  env.observe(t.data());
  return t;
}

// Planar rotation about +y by phi applied to (x, z).
void rot_y(double phi, double x, double z, double* ox, double* oz) {
  *ox = std::cos(phi) * x + std::sin(phi) * z;
  *oz = -std::sin(phi) * x + std::cos(phi) * z;
}
// The expected exponential map of a rotation about +y by phi: (0, phi wrapped to (-pi, pi], 0).
double wrap(double phi) {
  while (phi > M_PI) phi -= 2 * M_PI;
  while (phi <= -M_PI) phi += 2 * M_PI;
  return phi;
}

TEST_F(EnvTest, LimbTreeAndSizes) {
  auto env = make_env(planar_morphology());
  EXPECT_EQ(env->limbs(), 3);
  EXPECT_EQ(env->features_per_limb(), 19);
  EXPECT_STREQ(env->token_layout(), "smp-limb-19");
  EXPECT_EQ(env->limb_names(), (std::vector<std::string>{"torso", "thigh1", "shin2"}));
  EXPECT_EQ(env->parents(), (std::vector<int>{-1, 0, 1}));
  EXPECT_EQ(env->limb_type_slots(), (std::vector<int>{0, 1, 2}));
  EXPECT_DOUBLE_EQ(env->dt(), 0.008);
}

TEST_F(EnvTest, TokensMatchHandComputedKinematics) {
  auto env = make_env(planar_morphology());
  const double x = 0.3, z = 1.1, th = 0.2, q1 = 0.4, q2 = -0.9;
  const double vx = 0.5, vz = -0.2, wth = 0.7, w1 = 1.3, w2 = -2.1;
  place(*env, {x, z, th, q1, q2}, {vx, vz, wth, w1, w2});

  // Positions: torso origin p0 = (x, z) (rootz has ref 1.25 at a body placed at 1.25); the thigh
  // hangs 0.3 below it in the torso frame, the shin 0.45 below the thigh in the thigh frame.
  // Orientations about +y: torso th, thigh th - q1, shin th - q1 - q2 (the hinges turn about -y).
  const double phi[3] = {th, th - q1, th - q1 - q2};
  double px[3], pz[3], dx, dz;
  px[0] = x, pz[0] = z;
  rot_y(phi[0], 0, -0.3, &dx, &dz);
  px[1] = px[0] + dx, pz[1] = pz[0] + dz;
  rot_y(phi[1], 0, -0.45, &dx, &dz);
  px[2] = px[1] + dx, pz[2] = pz[1] + dz;
  // Velocities of the frame origins: v_child = v_parent + w_parent x (p_child - p_parent), with
  // (0, w, 0) x (dx, 0, dz) = (w dz, 0, -w dx).
  const double w[3] = {wth, wth - w1, wth - w1 - w2};
  double vxs[3], vzs[3];
  vxs[0] = vx, vzs[0] = vz;
  for (int i = 1; i < 3; ++i) {
    vxs[i] = vxs[i - 1] + w[i - 1] * (pz[i] - pz[i - 1]);
    vzs[i] = vzs[i - 1] - w[i - 1] * (px[i] - px[i - 1]);
  }
  const double lo[3] = {0, -75, -150}, hi[3] = {0, 75, 0};
  const double q_deg[3] = {0, q1 * 180 / M_PI, q2 * 180 / M_PI};

  std::vector<double> expected;
  for (int i = 0; i < 3; ++i) {
    const double row[19] = {px[i] - x, 0, pz[i],               // xpos, x relative to the torso
                            vxs[i], 0, vzs[i],                  // xvelp
                            0, w[i], 0,                         // xvelr
                            0, wrap(phi[i]), 0,                 // expmap
                            i == 0 ? 1. : 0, i == 1 ? 1. : 0, i == 2 ? 1. : 0, 0,  // type
                            i == 0 ? 0 : (q_deg[i] - lo[i]) / (hi[i] - lo[i]),
                            i == 0 ? 0 : (180 + lo[i]) / 360, i == 0 ? 0 : (180 + hi[i]) / 360};
    expected.insert(expected.end(), row, row + 19);
  }
  const std::vector<float> tokens = observe(*env);
  ASSERT_EQ(tokens.size(), expected.size());
  EXPECT_TRUE(all_close(tokens, expected, expected.size(), 2e-6, 1e-6));
}

TEST_F(EnvTest, MujocoPyXposAliasingAsTheReferenceCodeComputedIt) {
  // The reference zeroed the torso's x in data.xpos before reading the other limbs: they carry
  // their world x, and the torso's velocity is that of the torso-fixed point at world x = 0.
  EnvOptions o;
  o.mujoco_py_xpos_aliasing = true;
  auto aliased = make_env(planar_morphology(), 1, o);
  auto plain = make_env(planar_morphology());
  const double x = 0.7, th = 0.2, vz = -0.2, wth = 0.7;
  for (Env* e : {aliased.get(), plain.get()}) place(*e, {x, 1.1, th, 0.4, -0.9}, {0.5, vz, wth, 1.3, -2.1});
  const std::vector<float> a = observe(*aliased), p = observe(*plain);
  EXPECT_FLOAT_EQ(a[0], 0.0f);                                      // torso x
  EXPECT_FLOAT_EQ(a[19 + 0], static_cast<float>(p[19 + 0] + x));    // thigh: world x
  EXPECT_FLOAT_EQ(a[38 + 0], static_cast<float>(p[38 + 0] + x));    // shin: world x
  // (0, w, 0) x (0 - x, 0, 0) = (0, 0, w x): only the torso's z velocity changes.
  EXPECT_NEAR(a[5], vz + wth * x, 1e-6);
  EXPECT_FLOAT_EQ(a[3], p[3]);
  for (size_t k = 0; k < a.size(); ++k) {
    if (k == 0 || k == 5 || k == 19 || k == 38) continue;
    EXPECT_EQ(a[k], p[k]) << "feature " << k;
  }
}

TEST_F(EnvTest, LinearVelocityClippedAngularNot) {
  auto env = make_env(planar_morphology());
  place(*env, {0, 1.25, 0, 0, 0}, {50, -30, 25, 0, 0});
  const std::vector<float> t = observe(*env);
  EXPECT_FLOAT_EQ(t[3], 10.0f);    // torso vx 50 -> 10
  EXPECT_FLOAT_EQ(t[5], -10.0f);   // torso vz -30 -> -10
  EXPECT_FLOAT_EQ(t[7], 25.0f);    // torso wy 25, not clipped
  // The thigh origin 0.3 below the torso: vx = 50 + 25 * (-0.3), still clipped.
  EXPECT_FLOAT_EQ(t[19 + 3], 10.0f);
}

TEST_F(EnvTest, ExpmapTakesTheShortWayRound) {
  auto env = make_env(planar_morphology());
  for (double th : {3.5, -3.5, 3.0, M_PI - 1e-3, 6.0}) {
    place(*env, {0, 1.25, th, 0, 0}, {});
    const std::vector<float> t = observe(*env);
    EXPECT_NEAR(t[10], wrap(th), 2e-6) << "rooty " << th;
    EXPECT_NEAR(t[9], 0, 1e-6);
    EXPECT_NEAR(t[11], 0, 1e-6);
  }
}

TEST_F(EnvTest, ExpmapOfAGeneralAxis) {
  // A thigh hinged about (1, 1, 1) / sqrt(3) under an unrotated torso: its world orientation is
  // that rotation, so the expmap is axis * q, or -axis * (2 pi - q) past pi.
  Morphology m = planar_morphology(planar_with(
      "name=\"thigh1_joint\" type=\"hinge\" axis=\"0 -1 0\"",
      "name=\"thigh1_joint\" type=\"hinge\" axis=\"1 1 1\""));
  auto env = make_env(m);
  const double u = 1 / std::sqrt(3.0);
  for (double q : {0.4, -1.3, 2.9, 4.0}) {
    place(*env, {0, 1.25, 0, q, 0}, {});
    const std::vector<float> t = observe(*env);
    const double angle = q > M_PI ? -(2 * M_PI - q) : q;
    const double expected[3] = {u * angle, u * angle, u * angle};
    EXPECT_TRUE(all_close(t.data() + 19 + 9, expected, 3, 2e-6)) << "q " << q;
  }
}

TEST_F(EnvTest, AngleNormalisedOutsideTheRangeToo) {
  // The reference does not clip the normalised angle: a joint past its limit reads < 0 or > 1.
  auto env = make_env(planar_morphology());
  const double q1 = -80 * M_PI / 180;  // 5 degrees below the thigh's -75
  place(*env, {0, 1.25, 0, q1, 0}, {});
  const std::vector<float> t = observe(*env);
  EXPECT_NEAR(t[19 + 16], (-80.0 + 75.0) / 150.0, 1e-6);
}

TEST_F(EnvTest, ActionsMapToTheMotorOnTheLimbJointAndAreClipped) {
  auto env = make_env(planar_morphology());
  const mjModel* m = env->model();
  const int shin_motor = mj_name2id(m, mjOBJ_ACTUATOR, "shin2_motor");
  const int thigh_motor = mj_name2id(m, mjOBJ_ACTUATOR, "thigh1_motor");
  ASSERT_EQ(shin_motor, 0);  // declared first: the limb order is not the actuator order
  const float actions[3] = {0.9f, 0.25f, -3.0f};
  env->step(actions);
  EXPECT_DOUBLE_EQ(env->data()->ctrl[thigh_motor], 0.25);
  EXPECT_DOUBLE_EQ(env->data()->ctrl[shin_motor], -1.0);  // clipped to the ctrlrange
}

TEST_F(EnvTest, TorsoActionIsIgnored) {
  auto a = make_env(planar_morphology(), 7);
  auto b = make_env(planar_morphology(), 7);
  for (int k = 0; k < 20; ++k) {
    const float act_a[3] = {1.0f, 0.3f, -0.4f}, act_b[3] = {-1.0f, 0.3f, -0.4f};
    const StepResult ra = a->step(act_a), rb = b->step(act_b);
    EXPECT_EQ(ra.reward, rb.reward);  // the control cost leaves the torso out too
  }
  EXPECT_EQ(0, std::memcmp(a->data()->qpos, b->data()->qpos, sizeof(double) * 5));
}

TEST_F(EnvTest, RewardIsForwardSpeedPlusAliveMinusControlCost) {
  auto env = make_env(planar_morphology());
  const float actions[3] = {0.5f, 0.6f, -2.0f};  // the shin's -2 is clipped to -1
  const double x_before = env->data()->qpos[0];
  const StepResult r = env->step(actions);
  const double x_after = env->data()->qpos[0];
  const double expected = (x_after - x_before) / 0.008 + 1.0 - 1e-3 * (0.6 * 0.6 + 1.0 * 1.0);
  EXPECT_NEAR(r.reward, expected, 1e-9);
  EXPECT_NE(x_after, x_before);  // the step moved the robot: the speed term is exercised
  EXPECT_EQ(r.status, StepStatus::kOk);
}

TEST_F(EnvTest, OneStepIsFrameSkipMujocoSteps) {
  auto env = make_env(planar_morphology());
  const double t0 = env->data()->time;
  const float actions[3] = {0, 0, 0};
  env->step(actions);
  EXPECT_NEAR(env->data()->time - t0, 4 * 0.002, 1e-12);
  EXPECT_EQ(env->episode_steps(), 1);
}

// Contacts off, so the robot can be placed at any height; then one step from just inside a bound
// with the velocity pointing out of it must terminate, and pointing in must not.
StepResult step_from(Env& env, double height, double angle, double v_height, double w_angle) {
  const_cast<mjModel*>(env.model())->opt.disableflags |= mjDSBL_CONTACT;
  env.reset();
  place(env, {0, height, angle}, {0, v_height, w_angle, 0, 0});
  std::vector<float> zero(env.limbs(), 0.0f);
  return env.step(zero.data());
}

TEST_F(EnvTest, TerminationAtEachBound) {
  auto env = make_env(planar_morphology());
  // min height 0.8 (exclusive): 1 mm above it, falling at 0.5 m/s for 8 ms ends ~3 mm below.
  EXPECT_TRUE(step_from(*env, 0.801, 0, -0.5, 0).terminated);
  EXPECT_FALSE(step_from(*env, 0.801, 0, +0.5, 0).terminated);
  EXPECT_TRUE(step_from(*env, 1.999, 0, +0.5, 0).terminated);
  EXPECT_FALSE(step_from(*env, 1.999, 0, -0.5, 0).terminated);
  EXPECT_TRUE(step_from(*env, 1.25, 0.999, 0, +0.5).terminated);
  EXPECT_FALSE(step_from(*env, 1.25, 0.999, 0, -0.5).terminated);
  EXPECT_TRUE(step_from(*env, 1.25, -0.999, 0, -0.5).terminated);
  EXPECT_FALSE(step_from(*env, 1.25, -0.999, 0, +0.5).terminated);
  // The bounds are exclusive, as the reference's `0.8 < h < 2.0`.
  place(*env, {0, 0.8, 0}, {});
  EXPECT_FALSE(env->healthy());
  place(*env, {0, 0.8 + 1e-9, 0}, {});
  EXPECT_TRUE(env->healthy());
  place(*env, {0, 1.25, NAN}, {});
  EXPECT_FALSE(env->healthy());
}

TEST_F(EnvTest, NoTerminationWhenTheRulesSaySo) {
  Morphology m = planar_morphology();
  m.rules.terminates = false;
  m.rules.alive_bonus = 0;
  m.rules.ctrl_cost = 0.1;
  auto env = make_env(m);
  const StepResult r = step_from(*env, 0.1, 2.5, -1, 1);
  EXPECT_FALSE(r.terminated);
  EXPECT_FALSE(r.truncated);
}

TEST_F(EnvTest, FiniteBoundedStateRule) {
  Morphology m = planar_morphology();
  m.rules = TaskRules{};
  m.rules.require_finite_bounded_state = true;
  auto env = make_env(m);
  place(*env, {0, 1.25, 0, 0, 0}, {99, 0, 0, 0, 0});
  EXPECT_TRUE(env->healthy());
  place(*env, {0, 1.25, 0, 0, 0}, {101, 0, 0, 0, 0});  // qvel[0] counts: |s[2:]| covers qvel
  EXPECT_FALSE(env->healthy());
  place(*env, {150, 150, 0, 0, 0}, {0, 0, 0, 0, 0});   // qpos[0:2] may be large
  EXPECT_TRUE(env->healthy());
  place(*env, {0, 1.25, 0, 0, 0}, {0, 0, 0, -100, 0});  // the bound is exclusive
  EXPECT_FALSE(env->healthy());
}

TEST_F(EnvTest, SiteHeightRule) {
  Morphology m = planar_morphology();
  m.rules = TaskRules{};
  m.rules.site_heights = {{"head", 1.5}};  // the head site is 0.3 above the torso origin
  auto env = make_env(m);
  place(*env, {0, 1.21, 0, 0, 0}, {});
  EXPECT_TRUE(env->healthy());
  place(*env, {0, 1.19, 0, 0, 0}, {});
  EXPECT_FALSE(env->healthy());
}

TEST_F(EnvTest, TimeLimitTruncatesAndDoesNotTerminate) {
  Morphology m = planar_morphology();
  m.rules.terminates = false;
  m.rules.max_episode_steps = 30;
  auto env = make_env(m);
  std::vector<float> zero(3, 0.0f);
  for (int k = 1; k <= 30; ++k) {
    const StepResult r = env->step(zero.data());
    EXPECT_FALSE(r.terminated);
    EXPECT_EQ(r.truncated, k == 30) << "step " << k;
  }
  env->reset();
  EXPECT_EQ(env->episode_steps(), 0);
  EXPECT_FALSE(env->step(zero.data()).truncated);
}

TEST_F(EnvTest, TerminationWinsOverTheTimeLimit) {
  Morphology m = planar_morphology();
  m.rules.max_episode_steps = 1;
  auto env = make_env(m);
  const StepResult r = step_from(*env, 0.801, 0, -0.5, 0);
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);  // gym's TimeLimit: truncated = not done
}

TEST_F(EnvTest, ResetNoiseWithinTheReferenceBounds) {
  auto env = make_env(planar_morphology(), 3);
  const mjModel* m = env->model();
  double max_qpos = 0, max_qvel = 0;
  for (int k = 0; k < 200; ++k) {
    env->reset();
    for (int i = 0; i < m->nq; ++i)
      max_qpos = std::max(max_qpos, std::abs(env->data()->qpos[i] - m->qpos0[i]));
    for (int i = 0; i < m->nv; ++i) max_qvel = std::max(max_qvel, std::abs(env->data()->qvel[i]));
  }
  EXPECT_LE(max_qpos, 0.005);
  EXPECT_LE(max_qvel, 0.005);
  EXPECT_GT(max_qpos, 0.004);  // the noise is there and spans its range
  EXPECT_GT(max_qvel, 0.004);
  EXPECT_DOUBLE_EQ(m->qpos0[1], 1.25);  // rootz's ref: the noise is around the initial height
}

TEST_F(EnvTest, CheetahResetNoise) {
  Morphology morph = planar_morphology();
  morph.reset_noise = ResetNoise::kCheetah;
  auto env = make_env(morph, 3);
  const mjModel* m = env->model();
  double max_qpos = 0, sum_sq = 0, sum = 0;
  int count = 0;
  for (int k = 0; k < 400; ++k) {
    env->reset();
    for (int i = 0; i < m->nq; ++i)
      max_qpos = std::max(max_qpos, std::abs(env->data()->qpos[i] - m->qpos0[i]));
    for (int i = 0; i < m->nv; ++i, ++count) {
      sum += env->data()->qvel[i];
      sum_sq += env->data()->qvel[i] * env->data()->qvel[i];
    }
  }
  EXPECT_LE(max_qpos, 0.1);
  EXPECT_GT(max_qpos, 0.09);
  // qvel ~ 0.1 N(0, 1): 2000 draws, the sample std within 5% and the mean within 4 sigma/sqrt(n).
  const double mean = sum / count, stddev = std::sqrt(sum_sq / count - mean * mean);
  EXPECT_NEAR(stddev, 0.1, 0.005);
  EXPECT_NEAR(mean, 0.0, 4 * 0.1 / std::sqrt(count));
}

// Runs `steps` steps with actions U(-1, 1) from `action_seed`, resetting after done; returns
// every qpos, qvel and token value in order.
std::vector<double> trajectory(Env& env, int steps, uint64_t action_seed) {
  Rng rng(action_seed);
  std::vector<double> out;
  std::vector<float> actions(env.limbs()), tokens(env.limbs() * env.features_per_limb());
  const mjModel* m = env.model();
  for (int k = 0; k < steps; ++k) {
    for (float& a : actions) a = static_cast<float>(rng.uniform(-1, 1));
    const StepResult r = env.step(actions.data());
    env.observe(tokens.data());
    out.insert(out.end(), env.data()->qpos, env.data()->qpos + m->nq);
    out.insert(out.end(), env.data()->qvel, env.data()->qvel + m->nv);
    out.insert(out.end(), tokens.begin(), tokens.end());
    out.push_back(r.reward);
    if (r.done()) env.reset();
  }
  return out;
}

TEST_F(EnvTest, SameSeedSameTrajectoryBitForBit) {
  Morphology m = planar_morphology();
  m.rules.max_episode_steps = 60;  // several resets inside the run
  auto a = make_env(m, 42), b = make_env(m, 42), c = make_env(m, 43);
  const auto ta = trajectory(*a, 300, 5), tb = trajectory(*b, 300, 5), tc = trajectory(*c, 300, 5);
  ASSERT_EQ(ta.size(), tb.size());
  EXPECT_EQ(0, std::memcmp(ta.data(), tb.data(), ta.size() * sizeof(double)));
  EXPECT_NE(0, std::memcmp(ta.data(), tc.data(), ta.size() * sizeof(double)));
}

TEST_F(EnvTest, KinematicsAsMujocoPyLeftThemOrRecomputed) {
  // The reference's tokens read xpos as mj_step left it (the last forward pass inside the
  // step); with the option the tokens describe the state after the step.
  for (bool recompute : {false, true}) {
    EnvOptions o;
    o.recompute_kinematics_after_step = recompute;
    auto env = make_env(planar_morphology(), 9, o);
    const float actions[3] = {0, 1, 1};
    for (int k = 0; k < 5; ++k) env->step(actions);
    const std::vector<float> tokens = observe(*env);
    mjData* fresh = mj_copyData(nullptr, env->model(), env->data());
    mj_kinematics(env->model(), fresh);
    const double* left = env->data()->xpos;
    const int shin = 3;
    const double expected_z = recompute ? fresh->xpos[3 * shin + 2] : left[3 * shin + 2];
    EXPECT_FLOAT_EQ(tokens[2 * 19 + 2], static_cast<float>(expected_z));
    if (!recompute) {
      EXPECT_GT(std::abs(fresh->xpos[3 * shin + 2] - left[3 * shin + 2]), 1e-7);
    }
    mj_deleteData(fresh);
  }
}

TEST_F(EnvTest, NonFiniteActionIsRejectedAndChangesNothing) {
  auto env = make_env(planar_morphology());
  const double t0 = env->data()->time;
  const float actions[3] = {0, NAN, 0};
  const StepResult r = env->step(actions);
  EXPECT_EQ(r.status, StepStatus::kNonFiniteAction);
  EXPECT_EQ(env->data()->time, t0);
  EXPECT_EQ(env->episode_steps(), 0);
  const float torso_nan[3] = {NAN, 0, 0};  // the torso's is ignored, even a NaN
  EXPECT_EQ(env->step(torso_nan).status, StepStatus::kOk);
}

TEST_F(EnvTest, UnstableSimulationTerminates) {
  auto env = make_env(planar_morphology());
  place(*env, {}, {0, 0, 0, 1e12, 0});  // above MuJoCo's mjMAXVAL: it warns and resets
  const float zero[3] = {0, 0, 0};
  const StepResult r = env->step(zero);
  EXPECT_EQ(r.status, StepStatus::kUnstable);
  EXPECT_TRUE(r.terminated);
  EXPECT_EQ(r.reward, 0);
  EXPECT_GE(g_mujoco_warnings, 1) << g_last_warning;
  EXPECT_STREQ(to_string(r.status), "unstable");
}

// --- MJCF checks: each error names what is wrong. ---

std::string create_error(const Morphology& m) {
  EnvResult r = Env::create(m, 0);
  EXPECT_FALSE(r.ok());
  return r.error;
}
Morphology planar_unlisted(const std::string& mjcf) {
  Morphology m = planar_morphology(mjcf);
  m.limb_names.clear();  // the compiled tree is taken as it is
  m.parents.clear();
  return m;
}

TEST_F(EnvTest, ErrorMujocoCompileFailure) {
  const std::string e = create_error(planar_morphology("<mujoco><worldbody><body></mujoco>"));
  EXPECT_NE(e.find("MuJoCo could not compile"), std::string::npos) << e;
  EXPECT_NE(e.find("planar3"), std::string::npos) << e;
}

TEST_F(EnvTest, ErrorMotorOnAMissingJoint) {
  const std::string e = create_error(
      planar_morphology(planar_with("joint=\"shin2_joint\" gear", "joint=\"ankle\" gear")));
  EXPECT_NE(e.find("ankle"), std::string::npos) << e;
}

TEST_F(EnvTest, ErrorTwoRootBodies) {
  const std::string e = create_error(planar_unlisted(planar_with(
      "<body name=\"torso\"", "<body name=\"rock\" pos=\"3 0 0\"><geom size=\"0.1\"/></body>"
                              "<body name=\"torso\"")));
  EXPECT_NE(e.find("exactly one body"), std::string::npos) << e;
  EXPECT_NE(e.find("'rock'"), std::string::npos) << e;
  EXPECT_NE(e.find("'torso'"), std::string::npos) << e;
}

TEST_F(EnvTest, ErrorLimbWithTwoJoints) {
  const std::string e = create_error(planar_unlisted(planar_with(
      "<joint name=\"shin2_joint\"",
      "<joint name=\"shin2_twist\" type=\"hinge\" axis=\"0 0 1\" range=\"-5 5\"/>"
      "<joint name=\"shin2_joint\"")));
  EXPECT_NE(e.find("body 'shin2' has 2 joints"), std::string::npos) << e;
}

TEST_F(EnvTest, ErrorLimbJointWithoutMotor) {
  const std::string e = create_error(planar_unlisted(planar_with(
      "<motor name=\"shin2_motor\" joint=\"shin2_joint\" gear=\"50\" ctrllimited=\"true\" "
      "ctrlrange=\"-1 1\"/>",
      "")));
  EXPECT_NE(e.find("body 'shin2'"), std::string::npos) << e;
  EXPECT_NE(e.find("'shin2_joint' has no motor"), std::string::npos) << e;
}

TEST_F(EnvTest, ErrorTwoMotorsOnOneJoint) {
  const std::string e = create_error(planar_unlisted(planar_with(
      "</actuator>", "<motor name=\"extra\" joint=\"thigh1_joint\" gear=\"5\"/></actuator>")));
  EXPECT_NE(e.find("body 'thigh1'"), std::string::npos) << e;
  EXPECT_NE(e.find("two actuators"), std::string::npos) << e;
}

TEST_F(EnvTest, ErrorMotorOnTheTorso) {
  const std::string e = create_error(planar_unlisted(planar_with(
      "</actuator>", "<motor name=\"push\" joint=\"rootx\" gear=\"5\"/></actuator>")));
  EXPECT_NE(e.find("torso 'torso'"), std::string::npos) << e;
  EXPECT_NE(e.find("'push'"), std::string::npos) << e;
}

TEST_F(EnvTest, ErrorLimbWithoutJoint) {
  const std::string e = create_error(planar_unlisted(planar_with(
      "<geom name=\"foot_ball\"",
      "<body name=\"toe3\" pos=\"0 0 -0.4\"><geom size=\"0.02\"/></body><geom name=\"foot_ball\"")));
  EXPECT_NE(e.find("body 'toe3' has 0 joints"), std::string::npos) << e;
}

TEST_F(EnvTest, ErrorLimbJointNotAHingeOrUnlimited) {
  std::string e = create_error(planar_unlisted(
      planar_with("name=\"shin2_joint\" type=\"hinge\"", "name=\"shin2_joint\" type=\"slide\"")));
  EXPECT_NE(e.find("body 'shin2'"), std::string::npos) << e;
  EXPECT_NE(e.find("not a hinge"), std::string::npos) << e;
  e = create_error(planar_unlisted(planar_with("range=\"-150 0\"", "limited=\"false\"")));
  EXPECT_NE(e.find("body 'shin2'"), std::string::npos) << e;
  EXPECT_NE(e.find("needs a range"), std::string::npos) << e;
}

TEST_F(EnvTest, ErrorTorsoWithoutPlanarRoot) {
  const std::string e = create_error(planar_unlisted(planar_with(
      "<joint name=\"rootz\" type=\"slide\" axis=\"0 0 1\"", "<joint name=\"rootz\" type=\"slide\" axis=\"0 1 0\"")));
  EXPECT_NE(e.find("torso 'torso'"), std::string::npos) << e;
  EXPECT_NE(e.find("planar root"), std::string::npos) << e;
}

TEST_F(EnvTest, ErrorLimbListDisagreesWithMujoco) {
  Morphology m = planar_morphology();
  m.limb_names = {"torso", "shin2", "thigh1"};
  const std::string e = create_error(m);
  EXPECT_NE(e.find("MuJoCo compiled [torso, thigh1, shin2]"), std::string::npos) << e;
}

TEST_F(EnvTest, ErrorMissingSiteAndBadSlots) {
  Morphology m = planar_morphology();
  m.rules.site_heights = {{"beak", 1.0}};
  EXPECT_NE(create_error(m).find("site 'beak'"), std::string::npos);
  m = planar_morphology();
  m.limb_types.push_back({"shin", 4});
  EXPECT_NE(create_error(m).find("slot 4"), std::string::npos);
}

TEST_F(EnvTest, ErrorUnnamedLimb) {
  const std::string e = create_error(planar_unlisted(planar_with("body name=\"shin2\"", "body")));
  EXPECT_NE(e.find("body #3 has no name"), std::string::npos) << e;
}

TEST_F(EnvTest, FixedLimbTypesUseTheIntendedRulesOnlyWhenAsked) {
  Morphology m = planar_morphology();
  m.family = Family::kHumanoid2d;
  m.limb_types = {{"hip", 0}, {"knee", 1}, {"shoulder", 2}, {"elbow", 3}};  // joint names
  m.intended_limb_types = {{"thigh", 0}, {"shin", 1}};
  auto reference = make_env(m);
  EXPECT_EQ(reference->limb_type_slots(), (std::vector<int>{-1, -1, -1}));
  const std::vector<float> t = observe(*reference);
  for (int i = 0; i < 3; ++i)
    for (int k = 12; k < 16; ++k) EXPECT_EQ(t[i * 19 + k], 0.0f);
  EnvOptions fixed;
  fixed.fixed_humanoid_limb_types = true;
  auto env = make_env(m, 1, fixed);
  EXPECT_EQ(env->limb_type_slots(), (std::vector<int>{-1, 0, 1}));
  EXPECT_EQ(observe(*env)[19 + 12], 1.0f);
  // The humanoid switch leaves other families alone, and the NerveNet one is separate.
  m.family = Family::kNerveNetFullCheetah;
  EXPECT_EQ(make_env(m, 1, fixed)->limb_type_slots(), (std::vector<int>{-1, -1, -1}));
  EnvOptions nervenet;
  nervenet.fixed_nervenet_cheetah_limb_types = true;
  EXPECT_EQ(make_env(m, 1, nervenet)->limb_type_slots(), (std::vector<int>{-1, 0, 1}));
}

}  // namespace
}  // namespace amorph::sim
