#include "amorph/node/inference.h"

#include <cstring>

#include "amorph/clock.h"

namespace amorph::node {

SampleRing::SampleRing(size_t capacity_pow2) : buf_(capacity_pow2), mask_(capacity_pow2 - 1) {}

void SampleRing::push(const StepSample& s) noexcept {
  const size_t head = head_.load(std::memory_order_relaxed);
  if (head - tail_.load(std::memory_order_acquire) > mask_) {
    overflowed_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  buf_[head & mask_] = s;
  head_.store(head + 1, std::memory_order_release);
}

bool SampleRing::pop(StepSample* s) noexcept {
  const size_t tail = tail_.load(std::memory_order_relaxed);
  if (tail == head_.load(std::memory_order_acquire)) return false;
  *s = buf_[tail & mask_];
  tail_.store(tail + 1, std::memory_order_release);
  return true;
}

InferenceStep::~InferenceStep() = default;

InferenceResult InferenceStep::create(std::shared_ptr<const Policy> policy,
                                      ObservationBoard* board, int64_t node_id,
                                      const MessageKey* key) {
  InferenceResult r;
  const NetworkConfig& c = policy->config();
  if (c.outputs_per_token != 1) {
    r.error = "the policy has " + std::to_string(c.outputs_per_token) +
              " outputs per limb; the node answers with one action per limb (an actor)";
    return r;
  }
  if (c.features_per_token != board->features_per_limb()) {
    r.error = "the policy reads " + std::to_string(c.features_per_token) +
              " features per limb, the board holds " + std::to_string(board->features_per_limb());
    return r;
  }
  SessionResult s = Session::create(policy, board->max_limbs(), board->slots());
  if (!s.ok()) {
    r.error = s.message;
    return r;
  }
  std::unique_ptr<InferenceStep> st(new InferenceStep());
  st->board_ = board;
  st->key_ = key;
  st->session_ = std::move(s.session);
  st->features_ = c.features_per_token;
  const size_t robots = static_cast<size_t>(board->slots());
  const size_t max_limbs = static_cast<size_t>(board->max_limbs());
  st->tokens_.resize(robots * max_limbs * c.features_per_token);
  st->actions_.resize(robots * max_limbs);
  st->limbs_.resize(robots);
  st->parents_.resize(robots * max_limbs);
  st->headers_.resize(robots);
  st->failed_.resize(robots);
  reserve_action(&st->message_, board->max_limbs());
  st->message_.node_id = node_id;
  st->wire_stride_ = action_bytes(board->max_limbs());
  st->wire_.resize(robots * static_cast<size_t>(st->wire_stride_));
  st->encoded_.resize(robots);
  // One trial call on a resting observation (all zeros, one limb): a policy that cannot answer
  // that, e.g. one whose output overflows, is refused now rather than failing every robot.
  st->parents_[0] = -1;  // a one-limb robot: the torso alone
  if (const ActStatus trial = st->session_->act(st->tokens_.data(), st->parents_.data(), 1,
                                                st->actions_.data());
      trial != ActStatus::kOk) {
    r.error = std::string("a trial act() on a zero observation failed (") + to_string(trial) +
              "): the policy cannot answer robots";
    return r;
  }
  r.step = std::move(st);
  return r;
}

int InferenceStep::step() noexcept {
  const int F = features_;
  int n = 0;
  size_t limbs_total = 0;
  for (int s = 0; s < board_->slots(); ++s) {
    const ObservationHeader* h = nullptr;
    const float* tokens = nullptr;
    const int* parents = nullptr;
    if (!board_->take(s, &h, &tokens, &parents)) continue;
    std::memcpy(tokens_.data() + limbs_total * F, tokens,
                static_cast<size_t>(h->n_limbs) * F * sizeof(float));
    std::memcpy(parents_.data() + limbs_total, parents,
                static_cast<size_t>(h->n_limbs) * sizeof(int));
    headers_[n] = *h;
    limbs_[n] = h->n_limbs;
    limbs_total += static_cast<size_t>(h->n_limbs);
    ++n;
  }
  if (n == 0) return 0;

  const int64_t t0 = monotonic_ns();
  ActStatus st =
      session_->act_batch(tokens_.data(), parents_.data(), limbs_.data(), n, actions_.data());
  std::memset(failed_.data(), 0, static_cast<size_t>(n));
  if (st != ActStatus::kOk) {
    // One robot's tokens made the network overflow (finite but huge inputs): answer the others.
    size_t at = 0;
    for (int r = 0; r < n; ++r) {
      if (session_->act(tokens_.data() + at * F, parents_.data() + at, limbs_[r],
                        actions_.data() + at) != ActStatus::kOk) {
        failed_[r] = 1;
        drops_.add(Drop::kActFailed);
      }
      at += static_cast<size_t>(limbs_[r]);
    }
  }
  const int64_t t1 = monotonic_ns();
  const float act_us = static_cast<float>(t1 - t0) * 1e-3f;

  int out = 0;
  size_t at = 0;
  for (int r = 0; r < n; ++r) {
    const size_t nl = static_cast<size_t>(limbs_[r]);
    if (!failed_[r]) {
      message_.n_limbs = limbs_[r];
      message_.robot_id = headers_[r].robot_id;
      message_.incarnation = headers_[r].incarnation;
      message_.sequence = headers_[r].sequence;
      message_.compute_us = act_us;
      message_.batch_robots = n;
      message_.actions.assign(actions_.data() + at, actions_.data() + at + nl);  // within capacity
      uint8_t* wire = wire_.data() + static_cast<size_t>(out) * wire_stride_;
      const int size = encode_message(message_, wire, wire_stride_, key_);
      if (size > 0) {
        encoded_[out] = EncodedAction{wire, size, headers_[r].robot_id, headers_[r].sequence};
        ++out;
      }
    }
    at += nl;
  }
  calls_.fetch_add(1, std::memory_order_relaxed);
  answered_.fetch_add(static_cast<uint64_t>(out), std::memory_order_relaxed);
  samples_.push(StepSample{act_us, n, static_cast<int32_t>(limbs_total)});
  return out;
}

}  // namespace amorph::node
