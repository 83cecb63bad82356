// The transformer forward pass over preallocated scratch memory.
//
// Shapes: T = tokens in the call (sum of limbs), n = one robot's limbs, F = features per token,
// D = d_model, FF = ff_dim, O = outputs per token, dh = D / heads.
#include "amorph/session.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>

#include "amorph/body_graph.h"
#include "kernels.h"

namespace amorph {

using detail::Epilogue;
using detail::LinearLayer;

struct Session::Scratch {
  float* h = nullptr;       // (T x D) the residual stream
  float* normed = nullptr;  // (T x D) pre-norm: LayerNorm of h
  float* qkv = nullptr;     // (T x 3D) queries, keys, values
  float* ctx = nullptr;     // (T x D) attention output before out_proj
  float* ff = nullptr;      // (T x FF) feed-forward hidden layer
  float* dec_in = nullptr;  // (T x (D [+ F])) decoder input
  float* out = nullptr;     // (T x O) result, copied to the caller only when all is well
  float* probs = nullptr;   // (max_limbs x max_limbs) one head's attention weights
};

namespace {

constexpr size_t round_up16(size_t n) { return (n + 15) / 16 * 16; }  // keep blocks 64-byte aligned

}  // namespace

namespace {

// The scratch blocks in arena order: h, normed, qkv, ctx, ff, dec_in, out, probs [floats].
std::array<size_t, 8> scratch_sizes(const NetworkConfig& c, int max_limbs, int max_robots) {
  const size_t T = static_cast<size_t>(max_limbs) * static_cast<size_t>(max_robots);
  const size_t D = c.d_model;
  return {T * D,          T * D,          T * 3 * D,
          T * D,          T * c.ff_dim,   T * c.decoder_inputs(),
          T * c.outputs_per_token,        static_cast<size_t>(max_limbs) * max_limbs};
}

}  // namespace

size_t Session::scratch_floats(const NetworkConfig& c, int max_limbs, int max_robots) {
  size_t total = 0;
  for (size_t s : scratch_sizes(c, max_limbs, max_robots)) total += round_up16(s);
  return total;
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
  const size_t total = scratch_floats(policy->config(), max_limbs, max_robots);
  if (max_limbs > 65536 || max_robots > 65536 || total * sizeof(float) > kMaxScratchBytes) {
    r.error = LoadError::kBadArgument;
    r.message = "a session for " + std::to_string(max_robots) + " robots of " +
                std::to_string(max_limbs) + " limbs would need more than 1 GiB of scratch";
    return r;
  }
  std::unique_ptr<Session> s(new Session());
  s->policy_ = std::move(policy);
  s->max_limbs_ = max_limbs;
  s->max_robots_ = max_robots;
  s->scratch_floats_ = total;
  s->arena_ = detail::aligned_alloc_floats(total);
  std::memset(s->arena_, 0, total * sizeof(float));  // touch every page now, not in act()
  s->scratch_ = std::make_unique<Scratch>();
  float* cursor = s->arena_;
  float** slots[] = {&s->scratch_->h,   &s->scratch_->normed, &s->scratch_->qkv,
                     &s->scratch_->ctx, &s->scratch_->ff,     &s->scratch_->dec_in,
                     &s->scratch_->out, &s->scratch_->probs};
  const std::array<size_t, 8> sizes = scratch_sizes(s->policy_->config(), max_limbs, max_robots);
  for (size_t i = 0; i < sizes.size(); ++i) {
    *slots[i] = cursor;
    cursor += round_up16(sizes[i]);
  }
  r.session = std::move(s);
  return r;
}

Session::~Session() { detail::aligned_free_floats(arena_); }

size_t Session::attention_floats(const int* limbs, int n_robots) const noexcept {
  size_t per_layer_head = 0;
  for (int r = 0; r < n_robots; ++r) per_layer_head += static_cast<size_t>(limbs[r]) * limbs[r];
  const NetworkConfig& c = policy_->config();
  return per_layer_head * c.layers * c.heads;
}

ActStatus Session::act(const float* tokens, int n_limbs, float* actions,
                       float* attention) noexcept AMORPH_NONBLOCKING {
  return act_batch(tokens, &n_limbs, 1, actions, attention);
}

ActStatus Session::act(const float* tokens, const int* parents, int n_limbs, float* actions,
                       float* attention) noexcept AMORPH_NONBLOCKING {
  return act_batch(tokens, parents, &n_limbs, 1, actions, attention);
}

ActStatus Session::act_batch(const float* tokens, const int* parents, const int* limbs,
                             int n_robots, float* actions,
                             float* attention) noexcept AMORPH_NONBLOCKING {
  if (!parents || !limbs) return ActStatus::kNullArgument;
  const int robots = std::min(std::max(n_robots, 0), max_robots_);
  size_t at = 0;
  for (int r = 0; r < robots; ++r) {
    if (limbs[r] < 1 || limbs[r] > max_limbs_) break;  // act_batch says which
    if (!is_preorder_tree(parents + at, limbs[r])) return ActStatus::kBadGraph;
    at += static_cast<size_t>(limbs[r]);
  }
  // The transformer attends every limb to every limb: the graph changes nothing.
  return act_batch(tokens, limbs, n_robots, actions, attention);
}

ActStatus Session::act_batch(const float* tokens, const int* limbs, int n_robots, float* actions,
                             float* attention) noexcept AMORPH_NONBLOCKING {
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
  const PackedWeights& w = policy_->packed();
  const detail::KernelSet& k = *w.kernels;
  const int F = c.features_per_token, D = c.d_model, FF = c.ff_dim, O = c.outputs_per_token;
  const size_t token_floats = static_cast<size_t>(T) * F;
  for (size_t i = 0; i < token_floats; ++i)
    if (!std::isfinite(tokens[i])) return ActStatus::kNonFiniteInput;

  Scratch& s = *scratch_;
  const float eps = c.layer_norm_eps;
  const bool pre_norm = c.norm_placement == NormPlacement::kPreNorm;

  k.linear(w.encoder, tokens, F, T, s.h, D, Epilogue::kStore);  // scaled by sqrt(D) in the kernel

  for (int l = 0; l < c.layers; ++l) {
    const detail::EncoderLayerWeights& lw = w.layers[l];
    // Attention block.
    const float* attn_in = s.h;
    if (pre_norm) {
      k.layer_norm(s.h, D, T, D, lw.norm1_weight, lw.norm1_bias, eps, s.normed, D);
      attn_in = s.normed;
    }
    k.linear(lw.in_proj, attn_in, D, T, s.qkv, 3 * D, Epilogue::kStore);
    int row = 0;
    for (int r = 0; r < n_robots; ++r) {
      float* robot_attention = nullptr;
      if (attention) {
        // Robots before r own (layers x heads x n_j x n_j) each; layer l of robot r follows.
        size_t before = 0;
        for (int j = 0; j < r; ++j) before += static_cast<size_t>(limbs[j]) * limbs[j];
        robot_attention = attention + before * c.layers * c.heads +
                          static_cast<size_t>(l) * c.heads * limbs[r] * limbs[r];
      }
      k.attention(s.qkv + static_cast<size_t>(row) * 3 * D, 3 * D, limbs[r], D, c.heads, s.probs,
                  s.ctx + static_cast<size_t>(row) * D, D, robot_attention);
      row += limbs[r];
    }
    k.linear(lw.out_proj, s.ctx, D, T, s.h, D, Epilogue::kAccumulate);
    if (!pre_norm) k.layer_norm(s.h, D, T, D, lw.norm1_weight, lw.norm1_bias, eps, s.h, D);
    // Feed-forward block.
    const float* ff_in = s.h;
    if (pre_norm) {
      k.layer_norm(s.h, D, T, D, lw.norm2_weight, lw.norm2_bias, eps, s.normed, D);
      ff_in = s.normed;
    }
    k.linear(lw.linear1, ff_in, D, T, s.ff, FF, Epilogue::kRelu);
    k.linear(lw.linear2, s.ff, FF, T, s.h, D, Epilogue::kAccumulate);
    if (!pre_norm) k.layer_norm(s.h, D, T, D, lw.norm2_weight, lw.norm2_bias, eps, s.h, D);
  }

  const int dec_in = c.decoder_inputs();
  if (c.final_norm)
    k.layer_norm(s.h, D, T, D, w.final_norm_weight, w.final_norm_bias, eps, s.dec_in, dec_in);
  for (int i = 0; i < T; ++i) {
    float* di = s.dec_in + static_cast<size_t>(i) * dec_in;
    if (!c.final_norm) std::memcpy(di, s.h + static_cast<size_t>(i) * D, sizeof(float) * D);
    if (c.condition_decoder)
      std::memcpy(di + D, tokens + static_cast<size_t>(i) * F, sizeof(float) * F);
  }
  k.linear(w.decoder, s.dec_in, dec_in, T, s.out, O, Epilogue::kStore);

  const size_t out_floats = static_cast<size_t>(T) * O;
  const bool squash = c.output_squash == OutputSquash::kTanh;
  for (size_t i = 0; i < out_floats; ++i) {
    float y = squash ? std::tanh(s.out[i]) : s.out[i];
    y *= c.output_scale;
    if (!std::isfinite(y)) return ActStatus::kNonFiniteOutput;
    s.out[i] = y;
  }
  std::memcpy(actions, s.out, sizeof(float) * out_floats);
  return ActStatus::kOk;
}

}  // namespace amorph
