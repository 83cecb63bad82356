// One TD3 iteration split across a WorkerTeam (td3_update.h). Shapes: B samples, L limbs,
// S state features, a thread's slice of Bt samples has Nt = Bt * L tokens.
#include "amorph/nn/td3_update.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

namespace amorph::nn {

namespace {

void zero(float* p, size_t n) { std::memset(p, 0, n * sizeof(float)); }

// [begin, end) of thread t's equal share of n items.
std::pair<size_t, size_t> share(size_t n, int t, int threads) {
  return {n * t / threads, n * (t + 1) / threads};
}

}  // namespace

void draw_smoothing_noise(float* noise, int n, double std, double clip, std::mt19937_64& rng) {
  std::normal_distribution<double> gauss(0.0, std);
  for (int i = 0; i < n; ++i)
    noise[i] = static_cast<float>(std::clamp(gauss(rng), -clip, clip));
}

Td3Networks::Td3Networks(const NetworkConfig& actor_config, uint64_t seed)
    : actor_model(make_model(actor_config)),
      critic_model(make_model(critic_config(actor_config))),
      actor(actor_model.param_floats),
      actor_target(actor_model.param_floats),
      critic(2 * critic_model.param_floats),
      critic_target(2 * critic_model.param_floats),
      actor_adam(actor_model.param_floats),
      critic_adam(2 * critic_model.param_floats) {
  if (actor_config.output_squash != OutputSquash::kTanh || actor_config.outputs_per_token != 1)
    throw std::invalid_argument("Td3Networks: the actor must output one tanh action per limb");
  std::mt19937_64 rng(seed);
  init_reference(actor.data(), actor_model, rng);
  const size_t pc = critic_model.param_floats;
  init_reference(critic.data(), critic_model, rng);
  init_reference(critic.data() + pc, critic_model, rng);
  std::copy_n(actor.data(), actor.size(), actor_target.data());
  std::copy_n(critic.data(), critic.size(), critic_target.data());
  actor_params = bind_params(actor_model, actor.data());
  actor_target_params = bind_params(actor_model, actor_target.data());
  for (int k = 0; k < 2; ++k) {
    critic_params[k] = bind_params(critic_model, critic.data() + k * pc);
    critic_target_params[k] = bind_params(critic_model, critic_target.data() + k * pc);
  }
}

// Everything one thread needs for its slice of a batch.
struct Td3Learner::ThreadState {
  ThreadState(const Td3Networks& nets, int max_batch, int max_limbs, bool owns_grads)
      : actor_ws(nets.actor_model, max_batch, max_limbs),
        critic_ws{TransformerWorkspace<float>(nets.critic_model, max_batch, max_limbs),
                  TransformerWorkspace<float>(nets.critic_model, max_batch, max_limbs)},
        actor_grad_memory(owns_grads ? nets.actor.size() : 0),
        critic_grad_memory(owns_grads ? nets.critic.size() : 0),
        next_action(static_cast<size_t>(max_batch) * max_limbs),
        target(static_cast<size_t>(max_batch) * max_limbs),
        dq(static_cast<size_t>(max_batch) * max_limbs),
        daction(static_cast<size_t>(max_batch) * max_limbs) {}

  // Binds the gradient views, to this thread's arrays or (thread 0) to the shared ones.
  void bind(const Td3Networks& nets, float* actor_base, float* critic_base) {
    actor_grad = actor_base;
    critic_grad = critic_base;
    actor_grads = bind_params(nets.actor_model, actor_base);
    const size_t pc = nets.critic_model.param_floats;
    for (int k = 0; k < 2; ++k) critic_grads[k] = bind_params(nets.critic_model, critic_base + k * pc);
  }

  TransformerWorkspace<float> actor_ws;
  TransformerWorkspace<float> critic_ws[2];
  AlignedBuffer<float> actor_grad_memory, critic_grad_memory;
  float* actor_grad = nullptr;   // (actor param_floats)
  float* critic_grad = nullptr;  // (2 x critic param_floats)
  TransformerParams<float> actor_grads, critic_grads[2];
  AlignedBuffer<float> next_action, target, dq, daction;  // (Nt) each
  double critic_loss = 0, actor_loss = 0;
  double sum_sq = 0;  // this thread's share of the gradient norm
};

Td3Learner::Td3Learner(const NetworkConfig& actor_config, const Td3Config& config, uint64_t seed,
                       int max_batch, int max_limbs, int threads, std::vector<int> cpus)
    : config_(config),
      max_batch_(max_batch),
      max_limbs_(max_limbs),
      nets_(actor_config, seed),
      team_(threads, std::move(cpus)) {
  if (config.policy_freq < 1)
    throw std::invalid_argument("Td3Config: policy_freq = " + std::to_string(config.policy_freq) +
                                ", must be >= 1");
  if (max_batch < threads)
    throw std::invalid_argument("Td3Learner: max_batch " + std::to_string(max_batch) +
                                " is smaller than the thread count " + std::to_string(threads));
  const int per_thread = (max_batch + threads - 1) / threads;
  for (int t = 0; t < threads; ++t)
    threads_.push_back(std::make_unique<ThreadState>(nets_, per_thread, max_limbs, true));
  for (auto& ts : threads_) ts->bind(nets_, ts->actor_grad_memory.data(), ts->critic_grad_memory.data());
}

Td3Learner::~Td3Learner() = default;

void Td3Learner::critic_slice(ThreadState& ts, const Td3Batch& b, int begin, int end,
                              int n_total) {
  const int L = b.limbs, Bt = end - begin, Nt = Bt * L;
  const int S = nets_.actor_model.config.features_per_token;
  const size_t tok = static_cast<size_t>(begin) * L, st = tok * S;
  const float max_action = nets_.actor_model.config.output_scale;
  // Target: a' from the target actor with smoothing noise, then the twin target critics.
  transformer_forward(ts.actor_ws, nets_.actor_model, nets_.actor_target_params,
                      b.next_state + st, Bt, L);
  for (int i = 0; i < Nt; ++i)
    ts.next_action[i] =
        std::clamp(ts.actor_ws.output[i] + b.noise[tok + i], -max_action, max_action);
  for (int k = 0; k < 2; ++k)
    critic_forward(ts.critic_ws[k], nets_.critic_model, nets_.critic_target_params[k],
                   b.next_state + st, ts.next_action.data(), Bt, L);
  const float discount = static_cast<float>(config_.discount);
  for (int i = 0; i < Nt; ++i) {
    const int s = begin + i / L;
    const float q = std::min(ts.critic_ws[0].output[i], ts.critic_ws[1].output[i]);
    ts.target[i] = b.reward[s] + b.not_done[s] * discount * q;
  }
  // Both critics on (s, a), regressed on y.
  ts.critic_loss = 0;
  for (int k = 0; k < 2; ++k) {
    critic_forward(ts.critic_ws[k], nets_.critic_model, nets_.critic_params[k], b.state + st,
                   b.action + tok, Bt, L);
    const float* q = ts.critic_ws[k].output;
    ts.critic_loss += mse_loss_forward(q, ts.target.data(), Nt, n_total);
    zero(ts.dq.data(), Nt);
    mse_loss_backward(ts.dq.data(), q, ts.target.data(), Nt, n_total);
    critic_backward<float>(nullptr, &ts.critic_grads[k], ts.critic_ws[k], ts.dq.data(),
                           nets_.critic_model, nets_.critic_params[k]);
  }
}

void Td3Learner::actor_slice(ThreadState& ts, const Td3Batch& b, int begin, int end,
                             int n_total) {
  const int L = b.limbs, Bt = end - begin, Nt = Bt * L;
  const int S = nets_.actor_model.config.features_per_token;
  const size_t tok = static_cast<size_t>(begin) * L, st = tok * S;
  transformer_forward(ts.actor_ws, nets_.actor_model, nets_.actor_params, b.state + st, Bt, L);
  critic_forward(ts.critic_ws[0], nets_.critic_model, nets_.critic_params[0], b.state + st,
                 ts.actor_ws.output, Bt, L);
  ts.actor_loss = negative_mean_forward(ts.critic_ws[0].output, Nt, n_total);
  zero(ts.dq.data(), Nt);
  negative_mean_backward(ts.dq.data(), Nt, n_total);
  // The critic is only differentiated for its action input: no critic parameter gradients
  // (PyTorch computes them and the next critic step zeroes them; the result is the same).
  zero(ts.daction.data(), Nt);
  critic_backward<float>(ts.daction.data(), nullptr, ts.critic_ws[0], ts.dq.data(),
                         nets_.critic_model, nets_.critic_params[0]);
  transformer_backward<float>(nullptr, &ts.actor_grads, ts.actor_ws, ts.daction.data(),
                              nets_.actor_model, nets_.actor_params);
}

Td3Report Td3Learner::iteration(const Td3Batch& b, int64_t it) {
  if (!b.state || !b.action || !b.reward || !b.not_done || !b.next_state || !b.noise)
    throw std::invalid_argument("Td3Learner::iteration: a batch array is null");
  if (b.batch < 1 || b.batch > max_batch_ || b.limbs < 1 || b.limbs > max_limbs_)
    throw std::invalid_argument("Td3Learner::iteration: batch " + std::to_string(b.batch) +
                                " x limbs " + std::to_string(b.limbs) + " is outside 1.." +
                                std::to_string(max_batch_) + " x 1.." +
                                std::to_string(max_limbs_));
  const int n_total = b.batch * b.limbs;
  const size_t S = static_cast<size_t>(nets_.actor_model.config.features_per_token);
  const struct {
    const char* name;
    const float* data;
    size_t n;
  } arrays[] = {{"state", b.state, n_total * S},       {"action", b.action, size_t(n_total)},
                {"reward", b.reward, size_t(b.batch)},  {"not_done", b.not_done, size_t(b.batch)},
                {"next_state", b.next_state, n_total * S}, {"noise", b.noise, size_t(n_total)}};
  for (const auto& a : arrays)
    for (size_t i = 0; i < a.n; ++i)
      if (!std::isfinite(a.data[i]))
        throw std::invalid_argument("Td3Learner::iteration: batch." + std::string(a.name) + "[" +
                                    std::to_string(i) + "] is " + std::to_string(a.data[i]) +
                                    "; nothing was changed");
  const int T = team_.size();
  const bool update_actor = it % config_.policy_freq == 0;
  const AdamConfig adam{config_.lr};
  const AdamStep critic_step = adam_begin_step(nets_.critic_adam, adam);
  const AdamStep actor_step = update_actor ? adam_begin_step(nets_.actor_adam, adam) : AdamStep{};
  const size_t critic_n = nets_.critic.size(), actor_n = nets_.actor.size();
  const bool clip = config_.grad_clip > 0;

  // Sums every thread's gradient over this thread's parameter range into thread 0's array,
  // clips by the norm of the total and applies Adam. Every gradient array is left zeroed (the
  // next iteration's zero_grad, fused into these passes). Returns the norm before clipping; a
  // non-finite norm (every thread sees the same) skips Adam, leaving the parameters as they were.
  auto reduce_clip_adam = [&](int t, float* (ThreadState::*grad), size_t n, float* params,
                              AdamState& adam_state, const AdamStep& step) {
    const auto [lo, hi] = share(n, t, T);
    float* total = threads_[0].get()->*grad;
    for (int u = 1; u < T; ++u) {
      float* __restrict g = threads_[u].get()->*grad;
      float* __restrict sum = total;
      for (size_t i = lo; i < hi; ++i) {
        sum[i] += g[i];
        g[i] = 0.0f;
      }
    }
    threads_[t]->sum_sq = sum_of_squares(total, lo, hi);
    team_.barrier();
    double sq = 0;
    for (int u = 0; u < T; ++u) sq += threads_[u]->sum_sq;
    const double norm = std::sqrt(sq);
    if (!std::isfinite(norm)) {
      zero(total + lo, hi - lo);
      return norm;
    }
    const float scale = clip ? clip_coefficient(norm, config_.grad_clip) : 1.0f;
    adam_update(params, total, adam_state, step, lo, hi, scale, /*zero_grads=*/true);
    return norm;
  };

  Td3Report report;
  team_.run([&](int t) {
    ThreadState& ts = *threads_[t];
    const auto [begin, end] = share(b.batch, t, T);
    // Gradient arrays are zero here: the constructor zeroes them, reduce_clip_adam re-zeroes.
    if (end > begin) critic_slice(ts, b, static_cast<int>(begin), static_cast<int>(end), n_total);
    else ts.critic_loss = 0;
    team_.barrier();
    const double critic_norm = reduce_clip_adam(t, &ThreadState::critic_grad, critic_n,
                                                nets_.critic.data(), nets_.critic_adam,
                                                critic_step);
    if (t == 0) report.critic_grad_norm = critic_norm;
    if (!update_actor || !std::isfinite(critic_norm)) return;
    // The actor step reads the updated critic: every range must be written first.
    team_.barrier();
    if (end > begin) actor_slice(ts, b, static_cast<int>(begin), static_cast<int>(end), n_total);
    else ts.actor_loss = 0;
    team_.barrier();
    const double actor_norm = reduce_clip_adam(t, &ThreadState::actor_grad, actor_n,
                                               nets_.actor.data(), nets_.actor_adam, actor_step);
    if (t == 0) report.actor_grad_norm = actor_norm;
    if (!std::isfinite(actor_norm)) return;
    {
      const auto [lo, hi] = share(actor_n, t, T);
      polyak_update(nets_.actor_target.data(), nets_.actor.data(), config_.tau, lo, hi);
    }
    {
      const auto [lo, hi] = share(critic_n, t, T);
      polyak_update(nets_.critic_target.data(), nets_.critic.data(), config_.tau, lo, hi);
    }
  });
  for (const auto& ts : threads_) report.critic_loss += ts->critic_loss;
  if (!std::isfinite(report.critic_grad_norm)) {
    // Nothing changed: undo the step counts Adam would have used.
    nets_.critic_adam.step -= 1;
    if (update_actor) nets_.actor_adam.step -= 1;
    report.status = Td3Status::kNonFiniteCriticGradient;
    return report;
  }
  if (update_actor) {
    for (const auto& ts : threads_) report.actor_loss += ts->actor_loss;
    if (!std::isfinite(report.actor_grad_norm)) {
      nets_.actor_adam.step -= 1;
      report.status = Td3Status::kNonFiniteActorGradient;
      return report;
    }
    report.actor_updated = true;
  }
  return report;
}

}  // namespace amorph::nn
