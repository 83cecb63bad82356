// The per-morphology replay buffer (docs/reference.md §2.2): FIFO ring wrap, uniform sampling with
// replacement within what is held, batches that are exactly the stored transitions, and, in the
// trainer, one buffer per morphology whose transitions are that morphology's own.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>
#include <vector>

#include "amorph/trainer/replay_buffer.h"
#include "trainer/td3_fixtures.h"

namespace amorph::trainer {
namespace {

// A transition whose every float encodes its index i, so a stored record names itself.
void add_numbered(ReplayBuffer& b, int i) {
  const int L = b.limbs(), S = b.features();
  std::vector<float> obs(L * S), next(L * S), act(L);
  for (int k = 0; k < L * S; ++k) {
    obs[k] = i + 0.001f * k;
    next[k] = -i - 0.001f * k;
  }
  for (int l = 0; l < L; ++l) act[l] = 0.5f * i + l;
  b.add(obs.data(), next.data(), act.data(), static_cast<float>(i), i % 3 == 0 ? 1.0f : 0.0f);
}

int record_number(const ReplayBuffer& b, const float* rec) {
  return static_cast<int>(rec[2 * b.limbs() * b.features() + b.limbs()]);
}

TEST(Td3ReplayBuffer, FillsThenWrapsOverwritingTheOldest) {
  ReplayBuffer b(3, 4, 5);
  for (int i = 0; i < 4; ++i) add_numbered(b, i);
  EXPECT_EQ(b.size(), 4);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(record_number(b, b.at(k)), k);
  for (int i = 4; i < 12; ++i) add_numbered(b, i);
  // The reference: append until len == max_size, then storage[ptr] = data; ptr = (ptr + 1) % max.
  EXPECT_EQ(b.size(), 5);
  EXPECT_EQ(b.added(), 12);
  EXPECT_EQ(b.ptr(), (12 - 5) % 5);
  for (int k = 0; k < 5; ++k) EXPECT_EQ(record_number(b, b.at(k)), 7 + k) << "age " << k;
  // Every field of a record survives the wrap.
  const float* r = b.at(2);  // transition 9
  const int LS = 12;
  for (int k = 0; k < LS; ++k) {
    EXPECT_FLOAT_EQ(r[k], 9 + 0.001f * k);
    EXPECT_FLOAT_EQ(r[LS + k], -9 - 0.001f * k);
  }
  for (int l = 0; l < 3; ++l) EXPECT_FLOAT_EQ(r[2 * LS + l], 4.5f + l);
  EXPECT_EQ(r[2 * LS + 3 + 1], 1.0f);  // 9 % 3 == 0: done
}

TEST(Td3ReplayBuffer, WrapsAcrossStorageChunks) {
  const int64_t cap = ReplayBuffer::kChunkTransitions + 7;
  ReplayBuffer b(1, 1, cap);
  for (int i = 0; i < cap + 100; ++i) add_numbered(b, i);
  EXPECT_EQ(b.size(), cap);
  for (int64_t k : {int64_t{0}, int64_t{1}, cap / 2, cap - 1})
    EXPECT_EQ(record_number(b, b.at(k)), 100 + k);
}

TEST(Td3ReplayBuffer, SamplesUniformlyWithReplacementFromWhatIsHeld) {
  ReplayBuffer b(2, 3, 8);
  for (int i = 0; i < 13; ++i) add_numbered(b, i);  // holds 5..12
  sim::Rng rng(42);
  SampledBatch batch;
  std::map<int, int> hits;
  const int draws = 400, B = 100;
  bool repeated = false;
  for (int d = 0; d < draws; ++d) {
    b.sample(batch, B, rng);
    std::set<int> seen;
    for (int s = 0; s < B; ++s) {
      const int i = static_cast<int>(batch.reward[s]);
      ASSERT_GE(i, 5);
      ASSERT_LE(i, 12);
      ASSERT_GE(batch.index[s], 0);
      ASSERT_LT(batch.index[s], b.size());
      EXPECT_EQ(record_number(b, b.at(batch.index[s])), i);
      // The batch holds exactly the stored transition: state, next state, action, not_done.
      const float* rec = b.at(batch.index[s]);
      EXPECT_TRUE(testing::same_floats(batch.state.data() + s * 6, rec, 6));
      EXPECT_TRUE(testing::same_floats(batch.next_state.data() + s * 6, rec + 6, 6));
      EXPECT_TRUE(testing::same_floats(batch.action.data() + s * 2, rec + 12, 2));
      EXPECT_EQ(batch.not_done[s], 1.0f - rec[15]);
      repeated = repeated || !seen.insert(i).second;
      ++hits[i];
    }
  }
  EXPECT_TRUE(repeated) << "100 draws from 8 without a repeat: not with replacement";
  ASSERT_EQ(hits.size(), 8u);
  // 40000 draws over 8 slots: 5000 each, standard deviation ~66; 5 sigma is ~330.
  for (const auto& [i, count] : hits) {
    EXPECT_GT(count, 5000 - 400) << i;
    EXPECT_LT(count, 5000 + 400) << i;
  }
}

TEST(Td3ReplayBuffer, UniformIndexStaysInRange) {
  sim::Rng rng(1);
  for (int64_t n : {int64_t{1}, int64_t{2}, int64_t{3}, int64_t{1000003}, int64_t{1} << 40})
    for (int k = 0; k < 10000; ++k) {
      const int64_t i = uniform_index(rng, n);
      ASSERT_GE(i, 0);
      ASSERT_LT(i, n);
    }
}

TEST(Td3ReplayBuffer, RestoreRefusesCountersThatDoNotFit) {
  ReplayBuffer b(1, 1, 4);
  auto fill = [](int64_t, float*, int64_t) {};
  EXPECT_THROW(b.restore(5, 0, 5, fill), std::invalid_argument);   // over capacity
  EXPECT_THROW(b.restore(3, 1, 3, fill), std::invalid_argument);   // ptr moves only when full
  EXPECT_THROW(b.restore(4, 4, 9, fill), std::invalid_argument);   // ptr outside the ring
  EXPECT_THROW(b.restore(4, 0, 3, fill), std::invalid_argument);   // fewer added than held
  EXPECT_NO_THROW(b.restore(4, 2, 9, fill));
  EXPECT_EQ(b.size(), 4);
}

TEST(Td3ReplayBuffer, RejectsEmptyShapes) {
  EXPECT_THROW(ReplayBuffer(0, 19, 10), std::invalid_argument);
  EXPECT_THROW(ReplayBuffer(3, 19, 0), std::invalid_argument);
}

// In the trainer: one buffer per morphology, each holding only its own robot's tokens. The
// limb-type one-hot of every stored token must be the one of that env's limb at that position.
TEST(Td3ReplayBuffer, TrainerKeepsOneBufferPerMorphologyWithoutMixing) {
  auto t = testing::make_trainer(
      testing::tiny_config({"walker_5_main", "hopper_3", "cheetah_4_front"}));
  ASSERT_TRUE(t);
  for (int r = 0; r < 3; ++r) ASSERT_EQ(t->advance(), Trainer::Outcome::kRoundDone);
  for (int i = 0; i < t->num_envs(); ++i) {
    const ReplayBuffer& b = t->buffer(i);
    const sim::Env& env = t->env(i);
    SCOPED_TRACE(t->env_names()[i]);
    EXPECT_EQ(b.limbs(), env.limbs());
    EXPECT_EQ(b.features(), env.features_per_limb());
    ASSERT_GT(b.size(), 0);
    const std::vector<int>& slots = env.limb_type_slots();
    const int S = b.features(), type0 = 12, types = S - 15;
    for (int64_t k = 0; k < b.size(); ++k) {
      const float* rec = b.at(k);
      for (int half = 0; half < 2; ++half)  // obs and next_obs
        for (int l = 0; l < b.limbs(); ++l)
          for (int s = 0; s < types; ++s)
            ASSERT_EQ(rec[(half * b.limbs() + l) * S + type0 + s], slots[l] == s ? 1.0f : 0.0f)
                << "transition " << k << " limb " << l;
    }
    // Sampling draws from this buffer only: every sampled state is one of its transitions.
    SampledBatch batch;
    sim::Rng rng(3);
    b.sample(batch, 50, rng);
    EXPECT_EQ(batch.limbs, env.limbs());
    for (int s = 0; s < 50; ++s)
      EXPECT_TRUE(testing::same_floats(batch.state.data() + s * b.limbs() * S,
                                       b.at(batch.index[s]), b.limbs() * S));
  }
  // Sorted by name, with 4, 3 and 5 limbs: a mixed batch could not even be formed.
  EXPECT_EQ(t->buffer(0).limbs(), 4);  // cheetah_4_front
  EXPECT_EQ(t->buffer(1).limbs(), 3);  // hopper_3
  EXPECT_EQ(t->buffer(2).limbs(), 5);  // walker_5_main
}

}  // namespace
}  // namespace amorph::trainer
