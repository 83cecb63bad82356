// Shared pieces of the TD3 loop tests: a tiny configuration that runs a round in milliseconds,
// and helpers to compare trainer states bit for bit.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <unistd.h>
#include <filesystem>
#include <string>
#include <vector>

#include "amorph/trainer/trainer.h"

namespace amorph::trainer::testing {

// The paper's structure at toy size: rounds of at most 30 steps, random actions for the first
// 25 x num_envs counted steps, batches of 8.
inline TrainConfig tiny_config(std::vector<std::string> envs, uint64_t seed = 7) {
  TrainConfig c = small_config();
  c.preset = "tiny";
  c.envs = std::move(envs);
  c.actor.transformer().d_model = 16;
  c.actor.transformer().encoder_scale = 4.0f;
  c.actor.transformer().layers = 1;
  c.actor.transformer().heads = 2;
  c.actor.transformer().ff_dim = 16;
  c.batch_size = 8;
  c.start_timesteps = 25;
  c.max_episode_steps = 30;
  c.seed = seed;
  return c;
}

// The same at toy size for SMP (both-way messages, msg 4, up 8, bases 16-16; the reference's
// twin critic in one network).
inline TrainConfig tiny_smp_config(std::vector<std::string> envs, uint64_t seed = 7) {
  TrainConfig c = tiny_config(std::move(envs), seed);
  const std::string preset = c.preset;
  TrainConfig smp = *preset_config("small", "smp");
  c.actor.architecture = smp.actor.architecture;
  SmpConfig& s = *c.actor.as<SmpConfig>();
  s.msg_dim = 4;
  s.up_hidden = 8;
  s.mlp_hidden1 = 16;
  s.mlp_hidden2 = 16;
  c.preset = preset;
  return c;
}

inline std::unique_ptr<Trainer> make_trainer(const TrainConfig& c, int threads = 1) {
  TrainerResult r = Trainer::create(c, threads);
  EXPECT_TRUE(r.ok()) << r.message;
  return std::move(r.trainer);
}

inline bool same_floats(const float* a, const float* b, size_t n) {
  return std::memcmp(a, b, n * sizeof(float)) == 0;
}

// Every learned number and every stored transition, bit for bit.
inline void expect_same_state(const Trainer& a, const Trainer& b) {
  const nn::Td3Networks& x = a.networks();
  const nn::Td3Networks& y = b.networks();
  EXPECT_TRUE(same_floats(x.actor.data(), y.actor.data(), x.actor.size())) << "actor";
  EXPECT_TRUE(same_floats(x.actor_target.data(), y.actor_target.data(), x.actor.size()))
      << "actor target";
  EXPECT_TRUE(same_floats(x.critic.data(), y.critic.data(), x.critic.size())) << "critics";
  EXPECT_TRUE(same_floats(x.critic_target.data(), y.critic_target.data(), x.critic.size()))
      << "critic targets";
  EXPECT_EQ(x.actor_adam.step, y.actor_adam.step);
  EXPECT_EQ(x.critic_adam.step, y.critic_adam.step);
  EXPECT_TRUE(same_floats(x.actor_adam.m.data(), y.actor_adam.m.data(), x.actor.size()));
  EXPECT_TRUE(same_floats(x.actor_adam.v.data(), y.actor_adam.v.data(), x.actor.size()));
  EXPECT_TRUE(same_floats(x.critic_adam.m.data(), y.critic_adam.m.data(), x.critic.size()));
  EXPECT_TRUE(same_floats(x.critic_adam.v.data(), y.critic_adam.v.data(), x.critic.size()));
  EXPECT_EQ(a.counters().total_steps, b.counters().total_steps);
  EXPECT_EQ(a.counters().rounds, b.counters().rounds);
  EXPECT_EQ(a.counters().updates, b.counters().updates);
  EXPECT_EQ(a.counters().transitions, b.counters().transitions);
  EXPECT_EQ(a.counters().episodes, b.counters().episodes);
  ASSERT_EQ(a.num_envs(), b.num_envs());
  for (int i = 0; i < a.num_envs(); ++i) {
    const ReplayBuffer& p = a.buffer(i);
    const ReplayBuffer& q = b.buffer(i);
    ASSERT_EQ(p.size(), q.size()) << a.env_names()[i];
    EXPECT_EQ(p.added(), q.added());
    EXPECT_EQ(p.ptr(), q.ptr());
    for (int64_t k = 0; k < p.size(); ++k)
      ASSERT_TRUE(same_floats(p.at(k), q.at(k), p.floats_per_transition()))
          << a.env_names()[i] << " transition " << k;
  }
}

// A fresh directory under the build tree's temp space, removed first.
inline std::string fresh_dir(const std::string& name) {
  const std::string d = std::filesystem::temp_directory_path().string() + "/amorph_td3_" + name +
                        "_" + std::to_string(::getpid());
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace amorph::trainer::testing
