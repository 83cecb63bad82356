// The round and update schedule of the TD3 loop against a hand count (docs/reference.md §2.3-2.4).
//
// The independent truth is a second, plain implementation of the reference's rules in this test:
// every stored transition is replayed through its own Env (same seed, so the same reset noise)
// with the stored action. The replay says where each episode really ended, what reward, done
// flag and next observation the reference would have stored, how many steps its counters
// counted, and so when the random phase must end (to the lockstep step) and how many TD3
// iterations each morphology must get. With expl_noise 0 a policy step's stored action must be
// exactly actor(obs) of the network at the start of the round, a random step's must not.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "amorph/nn/transformer.h"
#include "trainer/td3_fixtures.h"

namespace amorph::trainer {
namespace {

using testing::make_trainer;
using testing::same_floats;
using testing::tiny_config;

// One env of the replay: the same body, seed and options as the trainer's env i.
struct ReplayEnv {
  std::unique_ptr<sim::Env> env;
  std::vector<float> tokens, final_tokens;
};

ReplayEnv replay_env(const Trainer& t, int i) {
  sim::Morphology m = t.morphology(i);
  sim::EnvResult e = sim::Env::create(m, derive_seed(t.config().seed, 1000 + i),
                                      t.config().env_options);
  EXPECT_TRUE(e.ok()) << e.error;
  ReplayEnv r{std::move(e.env), {}, {}};
  r.tokens.resize(static_cast<size_t>(r.env->limbs()) * r.env->features_per_limb());
  r.final_tokens.resize(r.tokens.size());
  return r;
}

// Checks every round of a run of `rounds` rounds against the replay; counts the lockstep steps
// that took random actions and those that took policy actions.
void check_rounds(const TrainConfig& config, int rounds, int* random_out = nullptr,
                  int* policy_out = nullptr) {
  std::unique_ptr<Trainer> t = make_trainer(config);
  ASSERT_TRUE(t);
  const int n = t->num_envs();
  const CollectionOptions& opt = t->config().collection;
  const int max_steps = t->config().max_episode_steps;
  const int64_t random_limit = t->config().start_timesteps * n;
  std::vector<ReplayEnv> replay;
  for (int i = 0; i < n; ++i) replay.push_back(replay_env(*t, i));
  int random_steps = 0, policy_steps = 0;

  for (int round = 1; round <= rounds; ++round) {
    SCOPED_TRACE("round " + std::to_string(round));
    const int64_t total_before = t->counters().total_steps;
    const int64_t updates_before = t->counters().updates;
    std::vector<int64_t> added_before(n);
    for (int i = 0; i < n; ++i) added_before[i] = t->buffer(i).added();
    const nn::Td3Networks& nets = t->networks();
    std::vector<float> actor(nets.actor.data(), nets.actor.data() + nets.actor.size());

    ASSERT_EQ(t->advance(), Trainer::Outcome::kRoundDone);
    const RoundStats& rs = t->last_round();
    EXPECT_EQ(rs.round, round);
    EXPECT_EQ(rs.random_phase, total_before < random_limit);

    // Replay each env's new transitions; counted[i][s] says whether lockstep step s counted.
    std::vector<std::vector<char>> counted(n);
    std::vector<int> first_length(n, 0), counted_length(n, 0);
    std::vector<double> first_return(n, 0);
    for (int i = 0; i < n; ++i) {
      SCOPED_TRACE(t->env_names()[i]);
      const ReplayBuffer& buf = t->buffer(i);
      ReplayEnv& r = replay[i];
      const int L = buf.limbs(), S = buf.features();
      const size_t ls = static_cast<size_t>(L) * S;
      r.env->reset();  // the round's reset
      bool done_once = false;
      double ret = 0;
      for (int64_t k = added_before[i]; k < buf.added(); ++k) {
        const float* rec = buf.at(k);
        r.env->observe(r.tokens.data());
        ASSERT_TRUE(same_floats(rec, r.tokens.data(), ls)) << "obs of transition " << k;
        const sim::StepResult res = r.env->step(rec + 2 * ls);
        const bool end = res.done();
        EXPECT_EQ(rec[2 * ls + L], static_cast<float>(res.reward));
        const float done = end && r.env->episode_steps() != max_steps ? 1.0f : 0.0f;
        EXPECT_EQ(rec[2 * ls + L + 1], done) << "done flag of transition " << k;
        if (!done_once) ret += res.reward;
        const bool was_done = done_once;
        const float* expected_next = r.tokens.data();
        if (end) {
          r.env->observe(r.final_tokens.data());
          if (!done_once) {
            first_length[i] = r.env->episode_steps();
            first_return[i] = ret;
            done_once = true;
          }
          if (opt.continue_finished_envs || opt.post_reset_next_obs) r.env->reset();
          r.env->observe(r.tokens.data());
          if (!opt.post_reset_next_obs) expected_next = r.final_tokens.data();
        } else {
          r.env->observe(r.tokens.data());
        }
        ASSERT_TRUE(same_floats(rec + ls, expected_next, ls)) << "next_obs of transition " << k;
        const bool counts = !was_done && (!end || opt.count_episode_end_step);
        counted[i].push_back(counts);
        counted_length[i] += counts;
      }
      ASSERT_TRUE(done_once) << "the round ended before this env's first episode did";
    }
    const int lockstep = *std::max_element(first_length.begin(), first_length.end());
    EXPECT_EQ(rs.lockstep_steps, lockstep);
    int64_t counted_sum = 0;
    for (int i = 0; i < n; ++i) {
      const EnvRoundStats& e = rs.envs[i];
      const int64_t expected_transitions = opt.continue_finished_envs ? lockstep : first_length[i];
      EXPECT_EQ(static_cast<int64_t>(counted[i].size()), expected_transitions);
      EXPECT_EQ(e.transitions, expected_transitions);
      EXPECT_EQ(e.first_length, first_length[i]);
      EXPECT_EQ(e.counted_length, counted_length[i]);
      EXPECT_EQ(e.counted_length,
                opt.count_episode_end_step ? first_length[i] : first_length[i] - 1);
      EXPECT_EQ(e.first_return, first_return[i]);
      counted_sum += counted_length[i];
    }
    // per_morph_iter = sum of the round's (counted) episode lengths // num_envs, for every env;
    // `it` restarts per env, so each gets ceil(P / policy_freq) actor updates.
    const int64_t P = counted_sum / n;
    EXPECT_EQ(rs.per_morph_iter, P);
    EXPECT_EQ(t->counters().total_steps, total_before + counted_sum);
    EXPECT_EQ(t->counters().updates, updates_before + n * P);
    const int freq = t->config().td3.policy_freq;
    for (int i = 0; i < n; ++i) {
      EXPECT_EQ(rs.envs[i].updates, P);
      EXPECT_EQ(rs.envs[i].actor_updates, (P + freq - 1) / freq);
    }

    // Random or policy, decided before each lockstep step from the counted total so far.
    auto ws = nets.actor_model->workspace(1, t->max_limbs());
    const auto params = nets.actor_model->bind(actor.data());
    int64_t total = total_before;
    for (int s = 0; s < lockstep; ++s) {
      const bool random = total < random_limit;
      (random ? random_steps : policy_steps)++;
      for (int i = 0; i < n; ++i) {
        if (s >= static_cast<int>(counted[i].size())) continue;
        const ReplayBuffer& buf = t->buffer(i);
        const int L = buf.limbs();
        const float* rec = buf.at(added_before[i] + s);
        nets.actor_model->forward(*ws, *params, rec, nullptr, 1, L);
        const float* stored = rec + 2 * static_cast<size_t>(L) * buf.features();
        bool equal = true;
        for (int l = 0; l < L; ++l) {
          EXPECT_LE(std::abs(stored[l]), 1.0f);
          equal = equal && stored[l] == ws->output()[l];
        }
        EXPECT_EQ(equal, !random) << t->env_names()[i] << " lockstep step " << s
                                  << (random ? ": random phase, but the actor's action"
                                             : ": policy phase, but not the actor's action");
      }
      for (int i = 0; i < n; ++i)
        if (s < static_cast<int>(counted[i].size())) total += counted[i][s];
    }
  }
  if (random_out) *random_out = random_steps;
  if (policy_out) *policy_out = policy_steps;
}

TrainConfig schedule_config() {
  // A cheetah never terminates (30-step timeouts), the walker and hopper fall early under
  // random actions: timeouts, terminations and early finishers in every round.
  TrainConfig c = tiny_config({"walker_2_main", "cheetah_2_back", "hopper_3"});
  c.expl_noise = 0;
  return c;
}

TEST(Td3Schedule, ReferenceCollectionMatchesHandCount) {
  int random = 0, policy = 0;
  check_rounds(schedule_config(), 6, &random, &policy);
  // 25 x 3 counted steps of random actions; a lockstep step counts at most 3.
  EXPECT_GE(random, 25);
  EXPECT_GT(policy, 0);
}

TEST(Td3Schedule, QuirksOffAndEndStepCountedMatchHandCount) {
  TrainConfig c = schedule_config();
  c.collection.continue_finished_envs = false;
  c.collection.post_reset_next_obs = false;
  c.collection.count_episode_end_step = true;
  int random = 0, policy = 0;
  check_rounds(c, 6, &random, &policy);
  EXPECT_GE(random, 25);
  EXPECT_GT(policy, 0);
}

TEST(Td3Schedule, PostResetNextObsWithoutContinuing) {
  TrainConfig c = schedule_config();
  c.collection.continue_finished_envs = false;
  check_rounds(c, 3);
}

TEST(Td3Schedule, EnvsAreSortedAndUpdatedInNameOrder) {
  std::unique_ptr<Trainer> t = make_trainer(schedule_config());
  ASSERT_TRUE(t);
  EXPECT_EQ(t->env_names(),
            (std::vector<std::string>{"cheetah_2_back", "hopper_3", "walker_2_main"}));
  // Stop after the first iteration of the round: it belongs to the first env in name order, and
  // only its buffer has been sampled (the others' updates are still 0).
  int asked = 0;
  ASSERT_EQ(t->advance([&] { return ++asked > 1; }), Trainer::Outcome::kStopped);
  ASSERT_GT(t->last_round().per_morph_iter, 1);
  EXPECT_EQ(t->last_round().envs[0].updates, 1);
  EXPECT_EQ(t->last_round().envs[1].updates, 0);
  EXPECT_EQ(t->last_round().envs[2].updates, 0);
}

TEST(Td3Schedule, ReplayCapacityFollowsTheReferenceRule) {
  TrainConfig c = paper_config();
  EXPECT_EQ(replay_capacity(c, 1), 1000000);
  EXPECT_EQ(replay_capacity(c, 10), 1000000);
  EXPECT_EQ(replay_capacity(c, 12), 833333);  // 10e6 // 12 (Cheetah++)
  EXPECT_EQ(replay_capacity(c, 25), 400000);  // CWHH++
  c.replay_size = 1234;
  EXPECT_EQ(replay_capacity(c, 25), 1234);
}

TEST(Td3Schedule, PaperDefaultsAreTheReferenceValues) {
  const TrainConfig c = paper_config();
  EXPECT_EQ(c.start_timesteps, 10000);
  EXPECT_DOUBLE_EQ(c.expl_noise, 0.126);
  EXPECT_EQ(c.batch_size, 100);
  EXPECT_DOUBLE_EQ(c.td3.discount, 0.99);
  EXPECT_DOUBLE_EQ(c.td3.tau, 0.046);
  EXPECT_DOUBLE_EQ(c.td3.policy_noise, 0.2);
  EXPECT_DOUBLE_EQ(c.td3.noise_clip, 0.5);
  EXPECT_EQ(c.td3.policy_freq, 2);
  EXPECT_DOUBLE_EQ(c.td3.lr, 1e-4);
  EXPECT_DOUBLE_EQ(c.td3.grad_clip, 0.1);
  EXPECT_EQ(c.max_episode_steps, 1000);
  EXPECT_EQ(c.rb_max, 10000000);
  EXPECT_EQ(c.actor.transformer().d_model, 128);
  EXPECT_EQ(c.actor.transformer().layers, 3);
  EXPECT_EQ(c.actor.transformer().heads, 2);
  EXPECT_EQ(c.actor.transformer().ff_dim, 256);
  EXPECT_TRUE(c.actor.transformer().final_norm);
  EXPECT_TRUE(c.actor.transformer().condition_decoder);
  EXPECT_TRUE(c.collection.continue_finished_envs);
  EXPECT_TRUE(c.collection.post_reset_next_obs);
  EXPECT_FALSE(c.collection.count_episode_end_step);
}

}  // namespace
}  // namespace amorph::trainer
