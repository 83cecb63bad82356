// ReplayBuffer: the transitions of ONE morphology (docs/reference.md §2.2). The trainer keeps one
// per training env, so a sampled batch never mixes morphologies (every sample has the same limb
// count, which is what Td3Batch needs).
//
// A FIFO ring of at most `capacity` transitions: add() appends until the buffer is full, then
// overwrites the oldest one (the reference's list + ptr). sample() draws indices uniformly with
// replacement from the transitions held (np.random.randint(0, len(storage), batch)).
//
// Transition layout, L limbs of S features (the robot's own limbs, no padding):
//   obs (L x S), next_obs (L x S), action (L, the torso's slot included), reward, done.
// `done` is the reference's done_bool: 1 only when the episode ended by termination (a timeout
// on the last allowed step stores 0).
//
// Cost: storage grows in chunks of kChunkTransitions as transitions arrive, so a buffer of
// capacity 1e6 that holds 20k transitions uses memory for 20k (about 1.1 KB per transition for
// a 7-limb walker). add() allocates only when it opens a new chunk; sample() never allocates.
// Thread safety: none; one owner. Errors: sizes below 1 throw std::invalid_argument in the
// constructor; add/sample/at check nothing else (the trainer sizes its arrays from limbs()).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "amorph/sim/rng.h"

namespace amorph::trainer {

// One sampled batch of B transitions, row-major, in Td3Batch's layout.
struct SampledBatch {
  std::vector<float> state;       // (B x L x S)
  std::vector<float> next_state;  // (B x L x S)
  std::vector<float> action;      // (B x L)
  std::vector<float> reward;      // (B)
  std::vector<float> not_done;    // (B) 1 - done
  std::vector<int64_t> index;     // (B) which stored transitions (0 = oldest held)
  int batch = 0, limbs = 0, features = 0;
  void resize(int batch, int limbs, int features);
};

class ReplayBuffer {
 public:
  static constexpr int64_t kChunkTransitions = 4096;

  ReplayBuffer(int limbs, int features, int64_t capacity);

  int limbs() const { return limbs_; }
  int features() const { return features_; }
  int64_t capacity() const { return capacity_; }
  int64_t size() const { return size_; }           // transitions held, <= capacity
  int64_t added() const { return added_; }         // transitions ever added
  size_t floats_per_transition() const { return record_; }

  // Appends one transition (overwrites the oldest when full).
  void add(const float* obs /*(L x S)*/, const float* next_obs /*(L x S)*/,
           const float* action /*(L)*/, float reward, float done);

  // Fills out (resized to batch x L x S once, then reused) with `batch` transitions drawn
  // uniformly with replacement. size() must be > 0.
  void sample(SampledBatch& out, int batch, sim::Rng& rng) const;

  // The i-th held transition in age order (0 = the oldest), as one record laid out
  // obs | next_obs | action | reward | done (floats_per_transition() floats).
  const float* at(int64_t i) const;

  // The raw ring, for checkpoints. Slots 0..size()-1 live in runs of contiguous records:
  // run r starts at slot r * kChunkTransitions and holds run_records(r) records.
  int64_t ptr() const { return ptr_; }  // the next slot add() overwrites once full
  int64_t runs() const { return (size_ + kChunkTransitions - 1) / kChunkTransitions; }
  int64_t run_records(int64_t r) const;
  const float* run(int64_t r) const { return chunks_[r].get(); }
  // Empties the buffer and sets the ring's counters (a checkpoint's size, ptr, added), then
  // calls fill(run, dst, records) once per run for the caller to write the records into dst.
  // Throws std::invalid_argument when the counters do not fit the capacity (nothing changes).
  template <typename Fill>
  void restore(int64_t size, int64_t ptr, int64_t added, Fill&& fill) {
    check_restore(size, ptr, added);
    chunks_.clear();
    size_ = 0;
    for (int64_t k = 0; k < size; k += kChunkTransitions) slot_mut(k);
    size_ = size;
    ptr_ = ptr;
    added_ = added;
    for (int64_t r = 0; r < runs(); ++r) fill(r, chunks_[r].get(), run_records(r));
  }

 private:
  float* slot_mut(int64_t k);
  const float* slot(int64_t k) const;
  void check_restore(int64_t size, int64_t ptr, int64_t added) const;
  int limbs_, features_;
  int64_t capacity_;
  size_t record_;
  int64_t size_ = 0, ptr_ = 0, added_ = 0;
  std::vector<std::unique_ptr<float[]>> chunks_;
};

// A uniform integer in [0, n) from 64 random bits (Lemire's multiply-shift; the bias is below
// n / 2^64, far under anything a sample size can show). n >= 1.
inline int64_t uniform_index(sim::Rng& rng, int64_t n) {
  return static_cast<int64_t>((static_cast<unsigned __int128>(rng.next()) *
                               static_cast<uint64_t>(n)) >> 64);
}

}  // namespace amorph::trainer
