// A seeded learning run: TD3 with the small configuration on cheetah_3_back (torso, back thigh,
// back shin; no termination, so every round is one 200-step episode) for 3000 counted steps,
// 1000 of them random. The exported policy file, run deterministically by the runtime, must beat
// random actions U(-1, 1) on the same initial states by a clear margin.
//
// Measured (docs/training.md): over seeds 1-5 the trained policy returned 106 to 187 (10
// episodes of 200 steps, s.e. under 4), random actions -0.3 +- 2.5; the asserted margin, 50,
// is under half the smallest gap seen. 3184 TD3 iterations: 12 s on a quiet moment of this
// 2-core machine, 50-90 s while other work shares it.
#include <gtest/gtest.h>

#include <filesystem>

#include "amorph/policy.h"
#include "amorph/trainer/evaluate.h"
#include "amorph/trainer/run.h"
#include "trainer/td3_fixtures.h"

namespace amorph::trainer {
namespace {

TEST(Td3Learning, SmallConfigBeatsRandomOnCheetah3Back) {
  TrainConfig c = small_config();
  c.envs = {"cheetah_3_back"};
  c.max_episode_steps = 200;
  c.start_timesteps = 1000;
  c.seed = 1;
  const std::string dir = testing::fresh_dir("learning");
  RunOptions opt;
  opt.out_dir = dir;
  opt.steps = 3000;
  opt.threads = 2;
  opt.checkpoint_every = 0;
  const RunResult run = run_training(c, opt);
  ASSERT_EQ(run.end, RunEnd::kFinished) << run.message;
  EXPECT_EQ(run.counters.total_steps, 3184);  // 16 rounds of 199 counted steps

  LoadResult policy = Policy::load_file(policy_path(dir));
  ASSERT_TRUE(policy.ok()) << policy.message;
  std::string error;
  std::optional<sim::Morphology> m = sim::resolve_morphology("cheetah_3_back", &error);
  ASSERT_TRUE(m) << error;
  m->rules.max_episode_steps = 200;
  EvalStats trained, random;
  const uint64_t seed = 99;
  ASSERT_TRUE(evaluate_policy(policy.policy, *m, 10, seed, {}, &trained, &error)) << error;
  ASSERT_TRUE(evaluate(*m, 10, seed, {}, random_actor(seed + 1), &random, &error)) << error;
  std::printf("trained %.2f +- %.2f, random %.2f +- %.2f (10 episodes of 200 steps)\n",
              trained.mean_return(), trained.stderr_return(), random.mean_return(),
              random.stderr_return());
  EXPECT_GT(trained.mean_return(), random.mean_return() + 50);
  std::filesystem::remove_all(dir);
}

// SMP, small preset (both-way messages, msg 16, bases 96-96, lr 3e-4, clip 0.1), the same task
// and budget. Measured (docs/training.md): seeds 1-7 returned 57, 131, -38, 175, 168, 134, 150
// (seed 3 learned to run backwards), random actions -0.3; this seed gave 175, and 161 since the
// trainer's tanh is Eigen's vectorised one: it clears the margin by far.
TEST(Td3Learning, SmpSmallConfigBeatsRandomOnCheetah3Back) {
  TrainConfig c = *preset_config("small", "smp");
  c.envs = {"cheetah_3_back"};
  c.max_episode_steps = 200;
  c.start_timesteps = 1000;
  c.seed = 4;
  const std::string dir = testing::fresh_dir("learning_smp");
  RunOptions opt;
  opt.out_dir = dir;
  opt.steps = 3000;
  opt.threads = 2;
  opt.checkpoint_every = 0;
  const RunResult run = run_training(c, opt);
  ASSERT_EQ(run.end, RunEnd::kFinished) << run.message;
  LoadResult policy = Policy::load_file(policy_path(dir));
  ASSERT_TRUE(policy.ok()) << policy.message;
  ASSERT_NE(policy.policy->config().as<SmpConfig>(), nullptr);
  std::string error;
  std::optional<sim::Morphology> m = sim::resolve_morphology("cheetah_3_back", &error);
  ASSERT_TRUE(m) << error;
  m->rules.max_episode_steps = 200;
  EvalStats trained, random;
  const uint64_t seed = 99;
  ASSERT_TRUE(evaluate_policy(policy.policy, *m, 10, seed, {}, &trained, &error)) << error;
  ASSERT_TRUE(evaluate(*m, 10, seed, {}, random_actor(seed + 1), &random, &error)) << error;
  std::printf("smp trained %.2f +- %.2f, random %.2f +- %.2f (10 episodes of 200 steps)\n",
              trained.mean_return(), trained.stderr_return(), random.mean_return(),
              random.stderr_return());
  EXPECT_GT(trained.mean_return(), random.mean_return() + 50);
  std::filesystem::remove_all(dir);
}

// NerveNet, small preset (hidden 64, 2 propagation steps, MLPs 64, lr 3e-4, clip 0.1), the
// same task and budget. Measured (docs/training.md): seeds 1-3 returned 58, 96 and 55 (5
// episodes; this seed 80 over the test's 10), random actions -0.3; the margin, 30, is about
// half the smallest.
TEST(Td3Learning, NerveNetSmallConfigBeatsRandomOnCheetah3Back) {
  TrainConfig c = *preset_config("small", "nervenet");
  c.envs = {"cheetah_3_back"};
  c.max_episode_steps = 200;
  c.start_timesteps = 1000;
  c.seed = 2;
  const std::string dir = testing::fresh_dir("learning_nervenet");
  RunOptions opt;
  opt.out_dir = dir;
  opt.steps = 3000;
  opt.threads = 2;
  opt.checkpoint_every = 0;
  const RunResult run = run_training(c, opt);
  ASSERT_EQ(run.end, RunEnd::kFinished) << run.message;
  LoadResult policy = Policy::load_file(policy_path(dir));
  ASSERT_TRUE(policy.ok()) << policy.message;
  ASSERT_NE(policy.policy->config().as<NerveNetConfig>(), nullptr);
  std::string error;
  std::optional<sim::Morphology> m = sim::resolve_morphology("cheetah_3_back", &error);
  ASSERT_TRUE(m) << error;
  m->rules.max_episode_steps = 200;
  EvalStats trained, random;
  const uint64_t seed = 99;
  ASSERT_TRUE(evaluate_policy(policy.policy, *m, 10, seed, {}, &trained, &error)) << error;
  ASSERT_TRUE(evaluate(*m, 10, seed, {}, random_actor(seed + 1), &random, &error)) << error;
  std::printf("nervenet trained %.2f +- %.2f, random %.2f +- %.2f (10 episodes of 200 steps)\n",
              trained.mean_return(), trained.stderr_return(), random.mean_return(),
              random.stderr_return());
  EXPECT_GT(trained.mean_return(), random.mean_return() + 30);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace amorph::trainer
