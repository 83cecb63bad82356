#include "amorph/trainer/replay_buffer.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace amorph::trainer {

void SampledBatch::resize(int b, int l, int f) {
  if (b == batch && l == limbs && f == features) return;
  batch = b;
  limbs = l;
  features = f;
  const size_t tokens = static_cast<size_t>(b) * l;
  state.assign(tokens * f, 0.0f);
  next_state.assign(tokens * f, 0.0f);
  action.assign(tokens, 0.0f);
  reward.assign(b, 0.0f);
  not_done.assign(b, 0.0f);
  index.assign(b, 0);
}

ReplayBuffer::ReplayBuffer(int limbs, int features, int64_t capacity)
    : limbs_(limbs), features_(features), capacity_(capacity) {
  if (limbs < 1 || features < 1 || capacity < 1)
    throw std::invalid_argument("ReplayBuffer: limbs " + std::to_string(limbs) + ", features " +
                                std::to_string(features) + ", capacity " +
                                std::to_string(capacity) + ": each must be >= 1");
  record_ = 2 * static_cast<size_t>(limbs) * features + limbs + 2;
}

float* ReplayBuffer::slot_mut(int64_t k) {
  const int64_t chunk = k / kChunkTransitions;
  while (static_cast<int64_t>(chunks_.size()) <= chunk) {
    const int64_t first = static_cast<int64_t>(chunks_.size()) * kChunkTransitions;
    const int64_t n = std::min(kChunkTransitions, capacity_ - first);
    chunks_.emplace_back(new float[static_cast<size_t>(n) * record_]);
  }
  return chunks_[chunk].get() + static_cast<size_t>(k % kChunkTransitions) * record_;
}

const float* ReplayBuffer::slot(int64_t k) const {
  return chunks_[k / kChunkTransitions].get() +
         static_cast<size_t>(k % kChunkTransitions) * record_;
}

void ReplayBuffer::add(const float* obs, const float* next_obs, const float* action, float reward,
                       float done) {
  int64_t k;
  if (size_ < capacity_) {
    k = size_++;
  } else {
    k = ptr_;
    ptr_ = (ptr_ + 1) % capacity_;
  }
  float* r = slot_mut(k);
  const size_t ls = static_cast<size_t>(limbs_) * features_;
  std::copy_n(obs, ls, r);
  std::copy_n(next_obs, ls, r + ls);
  std::copy_n(action, limbs_, r + 2 * ls);
  r[2 * ls + limbs_] = reward;
  r[2 * ls + limbs_ + 1] = done;
  ++added_;
}

const float* ReplayBuffer::at(int64_t i) const {
  // Until the ring is full, slot order is age order; after, the oldest sits at ptr.
  return slot(size_ < capacity_ ? i : (ptr_ + i) % capacity_);
}

void ReplayBuffer::sample(SampledBatch& out, int batch, sim::Rng& rng) const {
  out.resize(batch, limbs_, features_);
  const size_t ls = static_cast<size_t>(limbs_) * features_;
  for (int b = 0; b < batch; ++b) {
    // The reference samples storage positions, not ages; the distribution is the same.
    const int64_t k = uniform_index(rng, size_);
    const float* r = slot(k);
    out.index[b] = size_ < capacity_ ? k : (k - ptr_ + capacity_) % capacity_;
    std::copy_n(r, ls, out.state.data() + b * ls);
    std::copy_n(r + ls, ls, out.next_state.data() + b * ls);
    std::copy_n(r + 2 * ls, limbs_, out.action.data() + static_cast<size_t>(b) * limbs_);
    out.reward[b] = r[2 * ls + limbs_];
    out.not_done[b] = 1.0f - r[2 * ls + limbs_ + 1];
  }
}

int64_t ReplayBuffer::run_records(int64_t r) const {
  return std::min(kChunkTransitions, size_ - r * kChunkTransitions);
}

void ReplayBuffer::check_restore(int64_t size, int64_t ptr, int64_t added) const {
  const bool full = size == capacity_;
  if (size < 0 || size > capacity_ || ptr < 0 || (full ? ptr >= capacity_ : ptr != 0) ||
      added < size)
    throw std::invalid_argument("replay buffer: size " + std::to_string(size) + ", ptr " +
                                std::to_string(ptr) + ", added " + std::to_string(added) +
                                " do not fit a ring of capacity " + std::to_string(capacity_));
}

}  // namespace amorph::trainer
