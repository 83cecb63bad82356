// Session: the checks every architecture shares, then the policy's Network (network.h) over the
// session's scratch, then the output squash. Architecture code never sees an unchecked call.
#include "amorph/session.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "amorph/body_graph.h"
#include "network.h"

namespace amorph {

namespace {

constexpr size_t round_up16(size_t n) { return (n + 15) / 16 * 16; }  // keep blocks 64-byte aligned

}  // namespace

size_t Session::scratch_floats(const Policy& policy, int max_limbs, int max_robots) {
  const detail::ScratchSize s = policy.network().scratch(max_limbs, max_robots);
  const size_t T = static_cast<size_t>(max_limbs) * static_cast<size_t>(max_robots);
  // The network's floats, the output before the squash (T x O), the ints (as floats' room).
  return round_up16(s.floats) + round_up16(T * policy.config().outputs_per_token) +
         round_up16(s.ints);
}

SessionResult Session::create(std::shared_ptr<const Policy> policy, int max_limbs,
                              int max_robots) {
  SessionResult r;
  if (!policy) {
    r.error = LoadError::kBadArgument;
    r.message = "no policy";
    return r;
  }
  if (max_limbs < 1 || max_robots < 1) {
    r.error = LoadError::kBadArgument;
    r.message = "max_limbs and max_robots must be >= 1 (got " + std::to_string(max_limbs) +
                ", " + std::to_string(max_robots) + ")";
    return r;
  }
  auto too_big = [&] {
    r.error = LoadError::kBadArgument;
    r.message = "a session for " + std::to_string(max_robots) + " robots of " +
                std::to_string(max_limbs) + " limbs would need more than 1 GiB of scratch";
    return std::move(r);
  };
  if (max_limbs > 65536 || max_robots > 65536) return too_big();
  const size_t total = scratch_floats(*policy, max_limbs, max_robots);
  if (total * sizeof(float) > kMaxScratchBytes) return too_big();
  std::unique_ptr<Session> s(new Session());
  s->policy_ = std::move(policy);
  s->max_limbs_ = max_limbs;
  s->max_robots_ = max_robots;
  s->scratch_floats_ = total;
  s->arena_ = detail::aligned_alloc_floats(total);
  std::memset(s->arena_, 0, total * sizeof(float));  // touch every page now, not in act()
  const detail::ScratchSize net = s->policy_->network().scratch(max_limbs, max_robots);
  const size_t T = static_cast<size_t>(max_limbs) * static_cast<size_t>(max_robots);
  s->out_ = s->arena_ + round_up16(net.floats);
  // The ints get their own block of the arena: int and float are both 4 bytes, and the block is
  // only ever accessed as ints.
  static_assert(sizeof(int) == sizeof(float));
  const size_t out_floats = T * static_cast<size_t>(s->policy_->config().outputs_per_token);
  s->ints_ = reinterpret_cast<int*>(s->out_ + round_up16(out_floats));
  r.session = std::move(s);
  return r;
}

Session::~Session() { detail::aligned_free_floats(arena_); }

size_t Session::attention_floats(const int* limbs, int n_robots) const noexcept {
  return policy_->network().attention_floats(limbs, n_robots);
}

ActStatus Session::act(const float* tokens, int n_limbs, float* actions,
                       float* attention) noexcept AMORPH_NONBLOCKING {
  return run(tokens, nullptr, &n_limbs, 1, actions, attention);
}

ActStatus Session::act(const float* tokens, const int* parents, int n_limbs, float* actions,
                       float* attention) noexcept AMORPH_NONBLOCKING {
  if (!parents) return ActStatus::kNullArgument;
  return run(tokens, parents, &n_limbs, 1, actions, attention);
}

ActStatus Session::act_batch(const float* tokens, const int* limbs, int n_robots, float* actions,
                             float* attention) noexcept AMORPH_NONBLOCKING {
  return run(tokens, nullptr, limbs, n_robots, actions, attention);
}

ActStatus Session::act_batch(const float* tokens, const int* parents, const int* limbs,
                             int n_robots, float* actions,
                             float* attention) noexcept AMORPH_NONBLOCKING {
  if (!parents) return ActStatus::kNullArgument;
  return run(tokens, parents, limbs, n_robots, actions, attention);
}

ActStatus Session::run(const float* tokens, const int* parents, const int* limbs, int n_robots,
                       float* actions, float* attention) noexcept AMORPH_NONBLOCKING {
  if (!tokens || !limbs || !actions) return ActStatus::kNullArgument;
  if (n_robots < 1) return ActStatus::kNoLimbs;
  if (n_robots > max_robots_) return ActStatus::kTooManyRobots;
  int T = 0;
  for (int r = 0; r < n_robots; ++r) {
    if (limbs[r] < 1) return ActStatus::kNoLimbs;
    if (limbs[r] > max_limbs_) return ActStatus::kTooManyLimbs;
    T += limbs[r];
  }
  const NetworkConfig& c = policy_->config();
  if (parents) {
    for (int r = 0, at = 0; r < n_robots; at += limbs[r], ++r)
      if (!is_preorder_tree(parents + at, limbs[r])) return ActStatus::kBadGraph;
  } else if (c.needs_graph()) {
    return ActStatus::kMissingGraph;
  }
  const size_t token_floats = static_cast<size_t>(T) * c.features_per_token;
  for (size_t i = 0; i < token_floats; ++i)
    if (!std::isfinite(tokens[i])) return ActStatus::kNonFiniteInput;

  detail::Batch batch;
  batch.tokens = tokens;
  batch.parents = parents;
  batch.limbs = limbs;
  batch.n_robots = n_robots;
  batch.total_limbs = T;
  detail::Workspace ws;
  ws.floats = arena_;
  ws.ints = ints_;
  ws.max_limbs = max_limbs_;
  ws.max_robots = max_robots_;
  if (ActStatus status = policy_->network().run(batch, ws, out_, attention);
      status != ActStatus::kOk)
    return status;

  const size_t out_floats = static_cast<size_t>(T) * c.outputs_per_token;
  const bool squash = c.output_squash == OutputSquash::kTanh;
  for (size_t i = 0; i < out_floats; ++i) {
    float y = squash ? std::tanh(out_[i]) : out_[i];
    y *= c.output_scale;
    if (!std::isfinite(y)) return ActStatus::kNonFiniteOutput;
    out_[i] = y;
  }
  std::memcpy(actions, out_, sizeof(float) * out_floats);
  return ActStatus::kOk;
}

}  // namespace amorph
