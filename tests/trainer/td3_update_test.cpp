// Td3Learner and WorkerTeam: determinism for a seed and thread count, agreement between thread
// counts, what updates when, learning on a fixed batch, and errors. PyTorch parity of the whole
// iteration is in torch_parity_test.cpp.
#include "amorph/nn/td3_update.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "support/tolerance.h"

namespace amorph::nn {
namespace {

using testing::all_close;

NetworkConfig small_actor() {
  NetworkConfig c = paper_actor_config(19);
  c.transformer().d_model = 16;
  c.transformer().heads = 2;
  c.transformer().ff_dim = 24;
  c.transformer().layers = 2;
  c.transformer().encoder_scale = 4.0f;
  return c;
}

struct BatchData {
  std::vector<float> state, action, reward, not_done, next_state, noise;
  Td3Batch batch;
};

BatchData make_batch(int B, int L, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> g(0.0f, 1.0f);
  BatchData d;
  auto fill = [&](std::vector<float>& v, size_t n, float scale) {
    v.resize(n);
    for (float& x : v) x = scale * g(rng);
  };
  fill(d.state, static_cast<size_t>(B) * L * 19, 1.0f);
  fill(d.next_state, static_cast<size_t>(B) * L * 19, 1.0f);
  fill(d.action, static_cast<size_t>(B) * L, 0.5f);
  fill(d.reward, B, 1.0f);
  d.not_done.assign(B, 1.0f);
  d.not_done[0] = 0.0f;
  d.noise.resize(static_cast<size_t>(B) * L);
  draw_smoothing_noise(d.noise.data(), B * L, 0.2, 0.5, rng);
  d.batch = Td3Batch{d.state.data(), d.action.data(), d.reward.data(), d.not_done.data(),
                     d.next_state.data(), d.noise.data(), B, L};
  return d;
}

TEST(WorkerTeam, RunsEveryIndexAndSynchronises) {
  for (int threads : {1, 2, 3}) {
    WorkerTeam team(threads);
    for (int round = 0; round < 50; ++round) {
      std::vector<int> first(threads, 0), second(threads, 0);
      std::atomic<int> arrived{0};
      team.run([&](int t) {
        first[t] = round + 1;
        arrived.fetch_add(1);
        team.barrier();
        // After the barrier every thread has written its first value.
        second[t] = arrived.load() == threads ? 1 : -1;
      });
      for (int t = 0; t < threads; ++t) {
        ASSERT_EQ(first[t], round + 1);
        ASSERT_EQ(second[t], 1);
      }
    }
  }
  EXPECT_THROW(WorkerTeam(0), std::invalid_argument);
}

TEST(SmoothingNoise, IsClippedAndHasTheStd) {
  std::mt19937_64 rng(3);
  std::vector<float> noise(20000);
  draw_smoothing_noise(noise.data(), 20000, 0.2, 0.5, rng);
  double sq = 0;
  for (float v : noise) {
    ASSERT_LE(std::abs(v), 0.5f);
    sq += v * v;
  }
  EXPECT_NEAR(std::sqrt(sq / 20000), 0.2, 0.005);  // clipping at 2.5 std barely changes it
}

TEST(Td3Learner, DeterministicForSeedAndThreads) {
  for (int threads : {1, 2}) {
    Td3Learner a(small_actor(), {}, 5, 10, 4, threads), b(small_actor(), {}, 5, 10, 4, threads);
    for (int it = 0; it < 4; ++it) {
      BatchData d = make_batch(10, 4, 100 + it);
      const Td3Report ra = a.iteration(d.batch, it), rb = b.iteration(d.batch, it);
      EXPECT_EQ(ra.critic_loss, rb.critic_loss);
      EXPECT_EQ(ra.actor_loss, rb.actor_loss);
    }
    const Td3Networks &na = a.networks(), &nb = b.networks();
    for (size_t i = 0; i < na.actor.size(); ++i) ASSERT_EQ(na.actor[i], nb.actor[i]);
    for (size_t i = 0; i < na.critic.size(); ++i) ASSERT_EQ(na.critic[i], nb.critic[i]);
  }
}

TEST(Td3Learner, ThreadCountsGiveTheSameBits) {
  // An odd batch (uneven chunks) and a limb count the other tests do not use. Room for 61
  // samples makes 2 chunks; 3 threads make 3 (every thread gets one), so that one differs by
  // float rounding.
  Td3Learner one(small_actor(), {}, 6, 61, 3, 1), two(small_actor(), {}, 6, 61, 3, 2),
      three(small_actor(), {}, 6, 61, 3, 3);
  EXPECT_EQ(one.chunks(), 2);
  EXPECT_EQ(two.chunks(), 2);
  EXPECT_EQ(three.chunks(), 3);
  for (int it = 0; it < 3; ++it) {
    BatchData d = make_batch(59, 3, 200 + it);
    const Td3Report r1 = one.iteration(d.batch, it), r2 = two.iteration(d.batch, it),
                    r3 = three.iteration(d.batch, it);
    EXPECT_EQ(r1.critic_loss, r2.critic_loss);
    EXPECT_EQ(r1.actor_loss, r2.actor_loss);
    EXPECT_NEAR(r1.critic_loss, r3.critic_loss, 1e-5 * r1.critic_loss);
    EXPECT_NEAR(r1.actor_loss, r3.actor_loss, 1e-5 * std::abs(r1.actor_loss) + 1e-8);
  }
  const Td3Networks &a = one.networks(), &b = two.networks(), &c = three.networks();
  for (size_t i = 0; i < a.actor.size(); ++i) ASSERT_EQ(a.actor[i], b.actor[i]) << i;
  for (size_t i = 0; i < a.critic.size(); ++i) ASSERT_EQ(a.critic[i], b.critic[i]) << i;
  for (size_t i = 0; i < a.critic.size(); ++i)
    ASSERT_EQ(a.critic_target[i], b.critic_target[i]) << i;
  EXPECT_TRUE(all_close(c.actor.data(), a.actor.data(), a.actor.size(), 2e-6));
  EXPECT_TRUE(all_close(c.critic.data(), a.critic.data(), a.critic.size(), 2e-6));
  EXPECT_TRUE(all_close(c.critic_target.data(), a.critic_target.data(), a.critic.size(), 2e-7));
}

// Several batches per step (the large-batch mode): the loss is the mean of the batches' TD3
// losses. Against single-batch learners: two copies of one batch step as that batch does (to
// rounding: the sums run over twice the chunks), and two batches of different bodies start
// from the mean of their losses.
TEST(Td3Learner, SeveralBatchesPerStepAverageTheirLosses) {
  Td3Learner single(small_actor(), {}, 11, 40, 5, 2), wide(small_actor(), {}, 11, 40, 5, 2, {},
                                                          Td3Parallel{nullptr, 2});
  EXPECT_EQ(wide.batches_per_step(), 2);
  for (int it = 0; it < 4; ++it) {
    BatchData d = make_batch(40, 4, 300 + it);
    const Td3Batch twice[] = {d.batch, d.batch};
    const Td3Report r1 = single.iteration(d.batch, it), r2 = wide.iteration(twice, 2, it);
    EXPECT_NEAR(r2.critic_loss, r1.critic_loss, 1e-6 * r1.critic_loss);
    EXPECT_NEAR(r2.actor_loss, r1.actor_loss, 1e-6 * std::abs(r1.actor_loss) + 1e-9);
  }
  const Td3Networks &a = single.networks(), &b = wide.networks();
  EXPECT_TRUE(all_close(b.actor.data(), a.actor.data(), a.actor.size(), 2e-6));
  EXPECT_TRUE(all_close(b.critic.data(), a.critic.data(), a.critic.size(), 2e-6));

  BatchData three = make_batch(40, 3, 400), five = make_batch(40, 5, 401);
  Td3Learner on_three(small_actor(), {}, 12, 40, 5, 1), on_five(small_actor(), {}, 12, 40, 5, 1),
      on_both(small_actor(), {}, 12, 40, 5, 1, {}, Td3Parallel{nullptr, 2});
  const Td3Batch both[] = {three.batch, five.batch};
  const double l3 = on_three.iteration(three.batch, 0).critic_loss;
  const double l5 = on_five.iteration(five.batch, 0).critic_loss;
  EXPECT_NEAR(on_both.iteration(both, 2, 0).critic_loss, (l3 + l5) / 2, 1e-6 * (l3 + l5));
  EXPECT_THROW(on_three.iteration(both, 2, 1), std::invalid_argument);  // takes 1 per step
}

TEST(Td3Learner, ActorAndTargetsUpdateEveryPolicyFreqIterations) {
  Td3Learner learner(small_actor(), {}, 7, 8, 5, 2);
  Td3Networks& n = learner.networks();
  // Targets start as copies of the online networks.
  for (size_t i = 0; i < n.actor.size(); ++i) ASSERT_EQ(n.actor[i], n.actor_target[i]);
  for (size_t i = 0; i < n.critic.size(); ++i) ASSERT_EQ(n.critic[i], n.critic_target[i]);
  BatchData d = make_batch(8, 5, 1);
  const std::vector<float> actor0(n.actor.data(), n.actor.data() + n.actor.size());
  const std::vector<float> target0(n.critic_target.data(),
                                   n.critic_target.data() + n.critic_target.size());
  const std::vector<float> critic0(n.critic.data(), n.critic.data() + n.critic.size());
  const Td3Report r1 = learner.iteration(d.batch, 1);  // odd: critic only
  EXPECT_FALSE(r1.actor_updated);
  EXPECT_EQ(n.actor_adam.step, 0);
  EXPECT_EQ(n.critic_adam.step, 1);
  for (size_t i = 0; i < actor0.size(); ++i) ASSERT_EQ(n.actor[i], actor0[i]);
  for (size_t i = 0; i < target0.size(); ++i) ASSERT_EQ(n.critic_target[i], target0[i]);
  size_t changed = 0;
  for (size_t i = 0; i < critic0.size(); ++i) changed += n.critic[i] != critic0[i];
  EXPECT_GT(changed, critic0.size() / 2);
  const Td3Report r2 = learner.iteration(d.batch, 2);  // even: everything
  EXPECT_TRUE(r2.actor_updated);
  EXPECT_EQ(n.actor_adam.step, 1);
  changed = 0;
  for (size_t i = 0; i < actor0.size(); ++i) changed += n.actor[i] != actor0[i];
  EXPECT_GT(changed, actor0.size() / 2);
  // Polyak: target = tau * online + (1 - tau) * old target, checked on one element.
  const size_t k = n.critic_model->layout().slot("layers.1.linear1_weight").offset + 3;
  const float expect = 0.046f * n.critic[k] + static_cast<float>(1 - 0.046) * target0[k];
  EXPECT_FLOAT_EQ(n.critic_target[k], expect);
}

TEST(Td3Learner, OverflowingGradientsChangeNothing) {
  // Finite but huge rewards overflow the squared error's gradient sums to infinity.
  Td3Learner learner(small_actor(), {}, 10, 8, 4, 2);
  BatchData d = make_batch(8, 4, 4);
  for (float& r : d.reward) r = 3e38f;
  const Td3Networks& n = learner.networks();
  const std::vector<float> critic0(n.critic.data(), n.critic.data() + n.critic.size());
  const std::vector<float> actor0(n.actor.data(), n.actor.data() + n.actor.size());
  const Td3Report r = learner.iteration(d.batch, 0);
  EXPECT_EQ(r.status, Td3Status::kNonFiniteCriticGradient);
  EXPECT_FALSE(std::isfinite(r.critic_grad_norm));
  EXPECT_FALSE(r.actor_updated);
  EXPECT_EQ(n.critic_adam.step, 0);
  EXPECT_EQ(n.actor_adam.step, 0);
  for (size_t i = 0; i < critic0.size(); ++i) ASSERT_EQ(n.critic[i], critic0[i]);
  for (size_t i = 0; i < actor0.size(); ++i) ASSERT_EQ(n.actor[i], actor0[i]);
  // The learner goes on normally with a sane batch (gradients were left zeroed).
  BatchData good = make_batch(8, 4, 5);
  Td3Learner fresh(small_actor(), {}, 10, 8, 4, 2);
  const Td3Report ok = learner.iteration(good.batch, 0), ok_fresh = fresh.iteration(good.batch, 0);
  EXPECT_EQ(ok.status, Td3Status::kOk);
  EXPECT_TRUE(ok.actor_updated);
  EXPECT_EQ(ok.critic_loss, ok_fresh.critic_loss);
  for (size_t i = 0; i < actor0.size(); ++i) ASSERT_EQ(n.actor[i], fresh.networks().actor[i]);
}

TEST(Td3Learner, CriticLossFallsOnAFixedBatch) {
  // Regressing on a fixed batch: the critic loss must fall (the targets move slowly).
  Td3Config config;
  config.lr = 1e-3;
  Td3Learner learner(small_actor(), config, 8, 16, 3, 2);
  BatchData d = make_batch(16, 3, 2);
  const double first = learner.iteration(d.batch, 1).critic_loss;
  double last = first;
  for (int it = 2; it < 60; ++it) last = learner.iteration(d.batch, it).critic_loss;
  EXPECT_LT(last, 0.5 * first) << "first " << first << " last " << last;
}

TEST(Td3Learner, BadBatchesAreRefused) {
  Td3Learner learner(small_actor(), {}, 9, 8, 4, 2);
  BatchData d = make_batch(8, 4, 3);
  Td3Batch b = d.batch;
  b.limbs = 5;
  EXPECT_THROW(learner.iteration(b, 0), std::invalid_argument);
  b = d.batch;
  b.batch = 9;
  EXPECT_THROW(learner.iteration(b, 0), std::invalid_argument);
  b = d.batch;
  b.noise = nullptr;
  EXPECT_THROW(learner.iteration(b, 0), std::invalid_argument);
  b = d.batch;
  std::vector<float> bad_reward = d.reward;
  bad_reward[5] = std::nanf("");
  b.reward = bad_reward.data();
  try {
    learner.iteration(b, 0);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("batch.reward[5]"), std::string::npos) << e.what();
  }
  EXPECT_EQ(learner.networks().critic_adam.step, 0);  // nothing changed
  EXPECT_THROW(Td3Learner(small_actor(), {}, 9, 1, 4, 2), std::invalid_argument);
  NetworkConfig critic_like = small_actor();
  critic_like.output_squash = OutputSquash::kIdentity;
  EXPECT_THROW(Td3Learner(critic_like, {}, 9, 8, 4, 1), std::invalid_argument);
}

}  // namespace
}  // namespace amorph::nn
