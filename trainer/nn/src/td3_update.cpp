// One TD3 iteration split across a WorkerTeam (td3_update.h). Shapes: B samples, L limbs,
// S state features, a thread's slice of Bt samples has Nt = Bt * L tokens.
#include "amorph/nn/td3_update.h"

#include <algorithm>
#include <atomic>
#include <chrono>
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
    : actor_model(make_train_model(actor_config)),
      critic_model(make_train_model(critic_config(actor_config))),
      twin_heads(critic_model->config().outputs_per_token == 2),
      actor(actor_model->layout().param_floats),
      actor_target(actor_model->layout().param_floats),
      critic(critic_networks() * critic_model->layout().param_floats),
      critic_target(critic_networks() * critic_model->layout().param_floats),
      actor_adam(actor_model->layout().param_floats),
      critic_adam(critic_networks() * critic_model->layout().param_floats) {
  if (actor_config.output_squash != OutputSquash::kTanh || actor_config.outputs_per_token != 1)
    throw std::invalid_argument("Td3Networks: the actor must output one tanh action per limb");
  std::mt19937_64 rng(seed);
  actor_model->init_reference(actor.data(), rng);
  const size_t pc = critic_model->layout().param_floats;
  for (int k = 0; k < critic_networks(); ++k) critic_model->init_reference(critic.data() + k * pc, rng);
  std::copy_n(actor.data(), actor.size(), actor_target.data());
  std::copy_n(critic.data(), critic.size(), critic_target.data());
  actor_params = actor_model->bind(actor.data());
  actor_target_params = actor_model->bind(actor_target.data());
  for (int k = 0; k < critic_networks(); ++k) {
    critic_params[k] = critic_model->bind(critic.data() + k * pc);
    critic_target_params[k] = critic_model->bind(critic_target.data() + k * pc);
  }
}

// What one thread needs to run a chunk: workspaces and small buffers, sized for one chunk.
struct Td3Learner::ThreadState {
  ThreadState(const Td3Networks& nets, int max_samples, int max_limbs)
      : actor_ws(nets.actor_model->workspace(max_samples, max_limbs)),
        critic_ws{nets.critic_model->workspace(max_samples, max_limbs),
                  nets.critic_model->workspace(max_samples, max_limbs)},
        next_action(static_cast<size_t>(max_samples) * max_limbs),
        target(static_cast<size_t>(max_samples) * max_limbs),
        dq(2 * static_cast<size_t>(max_samples) * max_limbs),
        daction(static_cast<size_t>(max_samples) * max_limbs),
        q_head(static_cast<size_t>(max_samples) * max_limbs),
        dq_head(static_cast<size_t>(max_samples) * max_limbs) {}

  std::unique_ptr<ModelWorkspace> actor_ws;
  std::unique_ptr<ModelWorkspace> critic_ws[2];
  // (Nt) each; dq (Nt x critic outputs) for the twin heads.
  AlignedBuffer<float> next_action, target, dq, daction;
  AlignedBuffer<float> q_head, dq_head;  // (Nt) one twin head's Q and its gradient
};

// One unit (a chunk of one batch): views of its gradients in the learner's unit arrays (zero
// between iterations) and where its loss goes.
struct Td3Learner::ChunkState {
  ChunkState(const Td3Networks& nets, float* actor_grad, float* critic_grad, double* critic_loss,
             double* actor_loss)
      : actor_grad(actor_grad), critic_grad(critic_grad), critic_loss(*critic_loss),
        actor_loss(*actor_loss) {
    actor_grads = nets.actor_model->bind(actor_grad);
    const size_t pc = nets.critic_model->layout().param_floats;
    for (int k = 0; k < nets.critic_networks(); ++k)
      critic_grads[k] = nets.critic_model->bind(critic_grad + k * pc);
  }

  float* actor_grad;   // (actor param_floats)
  float* critic_grad;  // (critic_networks() x critic param_floats)
  std::unique_ptr<ModelParams> actor_grads, critic_grads[2];
  double& critic_loss;
  double& actor_loss;
};

namespace {
// Chunks of about this many samples (the paper batch of 100 makes 2); at most kMaxChunks.
constexpr int kChunkSamples = 50;
constexpr int kMaxChunks = 8;
// Each parameter array is reduced, clipped and updated in this many pieces.
constexpr int kPieces = 64;
// Units per step: each has its own message tag in an exchange (MPI guarantees tags to 32767).
constexpr int kMaxUnits = 32767;
// A unit's gradients start on a cache line of their own.
constexpr size_t kStrideFloats = 16;

size_t padded(size_t n) { return (n + kStrideFloats - 1) / kStrideFloats * kStrideFloats; }
}  // namespace

Td3Learner::Td3Learner(const NetworkConfig& actor_config, const Td3Config& config, uint64_t seed,
                       int max_batch, int max_limbs, int threads, std::vector<int> cpus,
                       Td3Parallel parallel)
    : config_(config),
      max_batch_(max_batch),
      max_limbs_(max_limbs),
      batches_per_step_(parallel.batches_per_step),
      group_(parallel.group && parallel.group->size() > 1 ? parallel.group : nullptr),
      nets_(actor_config, seed),
      team_(threads, std::move(cpus)) {
  if (config.policy_freq < 1)
    throw std::invalid_argument("Td3Config: policy_freq = " + std::to_string(config.policy_freq) +
                                ", must be >= 1");
  if (max_batch < threads)
    throw std::invalid_argument("Td3Learner: max_batch " + std::to_string(max_batch) +
                                " is smaller than the thread count " + std::to_string(threads));
  if (max_limbs < 1)
    throw std::invalid_argument("Td3Learner: max_limbs " + std::to_string(max_limbs) +
                                " must be >= 1");
  if (batches_per_step_ < 1 || batches_per_step_ > kMaxBatchesPerStep)
    throw std::invalid_argument("Td3Learner: batches_per_step " +
                                std::to_string(batches_per_step_) + " is outside 1.." +
                                std::to_string(kMaxBatchesPerStep));
  const int ranks = group_ ? group_->size() : 1;
  const int workers = ranks * threads;
  const int by_size = std::min(kMaxChunks, (max_batch + kChunkSamples - 1) / kChunkSamples);
  const int by_workers = (workers + batches_per_step_ - 1) / batches_per_step_;
  chunk_count_ = std::min(max_batch, std::max(by_workers, by_size));
  const int per_chunk = (max_batch + chunk_count_ - 1) / chunk_count_;
  for (int t = 0; t < threads; ++t)
    threads_.push_back(std::make_unique<ThreadState>(nets_, per_chunk, max_limbs));
  const int units = batches_per_step_ * chunk_count_;
  critic_stride_ = padded(nets_.critic.size());
  actor_stride_ = padded(nets_.actor.size());
  critic_grads_ = AlignedBuffer<float>(units * critic_stride_);
  actor_grads_ = AlignedBuffer<float>(units * actor_stride_);
  critic_losses_.assign(units, 0.0);
  actor_losses_.assign(units, 0.0);
  for (int u = 0; u < units; ++u)
    units_.push_back(std::make_unique<ChunkState>(nets_, actor_grads_.data() + u * actor_stride_,
                                                  critic_grads_.data() + u * critic_stride_,
                                                  &critic_losses_[u], &actor_losses_[u]));
  if (units > kMaxUnits)
    throw std::invalid_argument("Td3Learner: " + std::to_string(units) +
                                " chunks per step are more than " + std::to_string(kMaxUnits));
  offsets_.assign(ranks + 1, 0);
  sends_.resize(static_cast<size_t>(units) * ranks);
  receives_.resize(units);
  piece_sum_sq_.assign(kPieces, 0.0);
}

Td3Learner::~Td3Learner() = default;

int Td3Learner::unit_owner(int unit, int units) const {
  const int ranks = group_->size();
  for (int r = 0; r + 1 < ranks; ++r)
    if (static_cast<size_t>(unit) < share(units, r, ranks).second) return r;
  return ranks - 1;
}

std::pair<size_t, size_t> Td3Learner::owned_range(size_t n, int rank) const {
  const auto [first, end] = share(kPieces, rank, group_->size());
  return {n * first / kPieces, n * end / kPieces};  // the pieces' bounds, as share() cuts them
}

const size_t* Td3Learner::piece_offsets(size_t n, size_t element_bytes) {
  const int ranks = group_->size();
  for (int r = 0; r < ranks; ++r) offsets_[r] = owned_range(n, r).first * element_bytes;
  offsets_[ranks] = n * element_bytes;
  return offsets_.data();
}

const size_t* Td3Learner::unit_offsets(int units, size_t element_bytes) {
  const int ranks = group_->size();
  for (int r = 0; r <= ranks; ++r) offsets_[r] = share(units, r, ranks).first * element_bytes;
  return offsets_.data();
}

void Td3Learner::scatter_to_owners(float* grads, size_t stride, size_t n, int units) {
  const int ranks = group_->size(), me = group_->rank();
  const auto [my_lo, my_hi] = owned_range(n, me);
  int sends = 0, receives = 0;
  for (int u = 0; u < units; ++u) {
    const int owner = unit_owner(u, units);
    if (owner == me) {
      for (int r = 0; r < ranks; ++r) {
        const auto [lo, hi] = owned_range(n, r);
        if (r != me && hi > lo)
          sends_[sends++] = {r, grads + u * stride + lo, (hi - lo) * sizeof(float), u};
      }
    } else if (my_hi > my_lo) {
      receives_[receives++] = {owner, grads + u * stride + my_lo,
                               (my_hi - my_lo) * sizeof(float), u};
    }
  }
  group_->exchange(sends_.data(), sends, receives_.data(), receives);
  // This rank's units keep only its own pieces: the rest went to their owners, and the arrays
  // must be zero again by the next iteration.
  const auto [first, end] = share(units, me, ranks);
  for (size_t u = first; u < end; ++u) {
    zero(grads + u * stride, my_lo);
    zero(grads + u * stride + my_hi, n - my_hi);
  }
}

void Td3Learner::share_optimizer_state() {
  if (!group_) return;
  for (AdamState* a : {&nets_.critic_adam, &nets_.actor_adam}) {
    group_->allgather_blocks(a->m.data(), piece_offsets(a->m.size(), sizeof(float)));
    group_->allgather_blocks(a->v.data(), piece_offsets(a->v.size(), sizeof(float)));
  }
}

size_t Td3Learner::exchanged_bytes(int count, bool actor_step) const {
  if (!group_) return 0;
  const int units = count * chunk_count_, me = group_->rank();
  const auto [first, end] = share(units, me, group_->size());
  const size_t others = units - (end - first);  // units whose slices this rank receives
  size_t bytes = 0;
  for (size_t n : {nets_.critic.size(), actor_step ? nets_.actor.size() : size_t{0}}) {
    if (n == 0) continue;
    const auto [lo, hi] = owned_range(n, me);
    // Its pieces of the other ranks' units, then the other ranks' stepped pieces; their losses
    // and sums of squares.
    bytes += (others * (hi - lo) + (n - (hi - lo))) * sizeof(float) +
             (others + kPieces) * sizeof(double);
  }
  return bytes;
}

void Td3Learner::critic_chunk(ThreadState& ts, ChunkState& cs, const Td3Batch& b, int begin,
                              int end, int n_total) {
  const int L = b.limbs, Bt = end - begin, Nt = Bt * L;
  const Model& actor = *nets_.actor_model;
  const Model& critic = *nets_.critic_model;
  const int S = actor.config().features_per_token;
  const size_t tok = static_cast<size_t>(begin) * L, st = tok * S;
  const float max_action = actor.config().output_scale;
  // Target: a' from the target actor with smoothing noise, then the twin target critics.
  actor.forward(*ts.actor_ws, *nets_.actor_target_params, b.next_state + st, b.parents, Bt, L);
  const float* next = ts.actor_ws->output();
  for (int i = 0; i < Nt; ++i)
    ts.next_action[i] = std::clamp(next[i] + b.noise[tok + i], -max_action, max_action);
  const int nets = nets_.critic_networks();
  const int critic_outputs = critic.config().outputs_per_token;
  for (int k = 0; k < nets; ++k)
    critic_forward(*ts.critic_ws[k], critic, *nets_.critic_target_params[k], b.next_state + st,
                   ts.next_action.data(), b.parents, Bt, L, critic_outputs);
  // Q_k of token i: network k's output, or output k of the one network with twin heads.
  auto q_of = [&](int k, int i) {
    return nets_.twin_heads ? ts.critic_ws[0]->output()[2 * i + k] : ts.critic_ws[k]->output()[i];
  };
  const float discount = static_cast<float>(config_.discount);
  for (int i = 0; i < Nt; ++i) {
    const int s = begin + i / L;
    const float q = std::min(q_of(0, i), q_of(1, i));
    ts.target[i] = b.reward[s] + b.not_done[s] * discount * q;
  }
  // Both critics on (s, a), regressed on y: two networks, or one whose two outputs are Q1 and
  // Q2 (their gradients interleaved as the outputs are).
  cs.critic_loss = 0;
  for (int k = 0; k < nets; ++k) {
    critic_forward(*ts.critic_ws[k], critic, *nets_.critic_params[k], b.state + st,
                   b.action + tok, b.parents, Bt, L, critic_outputs);
    const float* q = ts.critic_ws[k]->output();
    const int heads = nets_.twin_heads ? 2 : 1;
    for (int h = 0; h < heads; ++h) {
      // One head's Q, contiguous (the output itself when the network has one).
      const float* qh = q;
      float* dqh = ts.dq.data();
      if (heads > 1) {
        for (int i = 0; i < Nt; ++i) ts.q_head[i] = q[i * heads + h];
        qh = ts.q_head.data();
        dqh = ts.dq_head.data();
      }
      cs.critic_loss += mse_loss_forward(qh, ts.target.data(), Nt, n_total);
      zero(dqh, Nt);
      mse_loss_backward(dqh, qh, ts.target.data(), Nt, n_total);
      if (heads > 1)
        for (int i = 0; i < Nt; ++i) ts.dq[static_cast<size_t>(i) * heads + h] = dqh[i];
    }
    critic_backward(nullptr, cs.critic_grads[k].get(), *ts.critic_ws[k], ts.dq.data(), critic,
                    *nets_.critic_params[k]);
  }
}

void Td3Learner::actor_chunk(ThreadState& ts, ChunkState& cs, const Td3Batch& b, int begin,
                             int end, int n_total) {
  const int L = b.limbs, Bt = end - begin, Nt = Bt * L;
  const Model& actor = *nets_.actor_model;
  const Model& critic = *nets_.critic_model;
  const int S = actor.config().features_per_token;
  const size_t tok = static_cast<size_t>(begin) * L, st = tok * S;
  actor.forward(*ts.actor_ws, *nets_.actor_params, b.state + st, b.parents, Bt, L);
  // -mean Q1: with twin heads, Q1 is the first of each limb's two outputs; Q2 is neither
  // computed nor back-propagated (the reference's Q1()).
  critic_forward(*ts.critic_ws[0], critic, *nets_.critic_params[0], b.state + st,
                 ts.actor_ws->output(), b.parents, Bt, L, 1);
  const int heads = nets_.twin_heads ? 2 : 1;
  const float* q1 = ts.critic_ws[0]->output();
  if (heads > 1) {
    for (int i = 0; i < Nt; ++i) ts.q_head[i] = q1[i * heads];
    q1 = ts.q_head.data();
  }
  cs.actor_loss = negative_mean_forward(q1, Nt, n_total);
  zero(ts.dq.data(), static_cast<size_t>(Nt) * heads);
  if (heads > 1) {
    zero(ts.dq_head.data(), Nt);
    negative_mean_backward(ts.dq_head.data(), Nt, n_total);
    for (int i = 0; i < Nt; ++i) ts.dq[static_cast<size_t>(i) * heads] = ts.dq_head[i];
  } else {
    negative_mean_backward(ts.dq.data(), Nt, n_total);
  }
  // The critic is only differentiated for its action input: no critic parameter gradients
  // (PyTorch computes them and the next critic step zeroes them; the result is the same).
  zero(ts.daction.data(), Nt);
  critic_backward(ts.daction.data(), nullptr, *ts.critic_ws[0], ts.dq.data(), critic,
                  *nets_.critic_params[0]);
  actor.backward(nullptr, cs.actor_grads.get(), *ts.actor_ws, ts.daction.data(),
                 *nets_.actor_params);
}

Td3Report Td3Learner::iteration(const Td3Batch* batches, int count, int64_t it) {
  if (count < 1 || count > batches_per_step_)
    throw std::invalid_argument("Td3Learner::iteration: " + std::to_string(count) +
                                " batches, this learner takes 1.." +
                                std::to_string(batches_per_step_));
  const size_t S = static_cast<size_t>(nets_.actor_model->config().features_per_token);
  for (int m = 0; m < count; ++m) {
    const Td3Batch& b = batches[m];
    // Which batch, when there are several.
    const std::string which = count > 1 ? "batches[" + std::to_string(m) + "]." : "batch.";
    if (!b.state || !b.action || !b.reward || !b.not_done || !b.next_state || !b.noise)
      throw std::invalid_argument("Td3Learner::iteration: a batch array is null");
    if (b.batch < 1 || b.batch > max_batch_ || b.limbs < 1 || b.limbs > max_limbs_)
      throw std::invalid_argument("Td3Learner::iteration: batch " + std::to_string(b.batch) +
                                  " x limbs " + std::to_string(b.limbs) + " is outside 1.." +
                                  std::to_string(max_batch_) + " x 1.." +
                                  std::to_string(max_limbs_));
    const size_t n = static_cast<size_t>(b.batch) * b.limbs;
    const struct {
      const char* name;
      const float* data;
      size_t n;
    } arrays[] = {{"state", b.state, n * S},         {"action", b.action, n},
                  {"reward", b.reward, size_t(b.batch)}, {"not_done", b.not_done, size_t(b.batch)},
                  {"next_state", b.next_state, n * S}, {"noise", b.noise, n}};
    for (const auto& a : arrays)
      for (size_t i = 0; i < a.n; ++i)
        if (!std::isfinite(a.data[i]))
          throw std::invalid_argument("Td3Learner::iteration: " + which + a.name + "[" +
                                      std::to_string(i) + "] is " + std::to_string(a.data[i]) +
                                      "; nothing was changed");
  }
  const int C = chunk_count_;
  const int U = count * C;  // units: chunk c of batch m is m * C + c
  const int ranks = group_ ? group_->size() : 1, rank = group_ ? group_->rank() : 0;
  const auto [first_unit, end_unit] = share(U, rank, ranks);  // this rank's units
  const int local_units = static_cast<int>(end_unit - first_unit);
  const bool update_actor = it % config_.policy_freq == 0;
  const AdamConfig adam{config_.lr};
  const AdamStep critic_step = adam_begin_step(nets_.critic_adam, adam);
  const AdamStep actor_step = update_actor ? adam_begin_step(nets_.actor_adam, adam) : AdamStep{};
  const size_t critic_n = nets_.critic.size(), actor_n = nets_.actor.size();
  const bool clip = config_.grad_clip > 0;

  // Work is handed out in numbered units (chunks of the batch, pieces of a parameter array)
  // that each thread takes from a shared counter: a thread the scheduler stops holds up only
  // the unit it has. A unit's result does not depend on which thread ran it, and sums over
  // units run in unit order, so the result is the same for every thread count.
  enum Counter { kCriticChunks, kCriticReduce, kCriticAdam, kActorChunks, kActorReduce,
                 kActorAdam, kPolyak, kCounters };
  std::atomic<int> next[kCounters];
  for (auto& n : next) n.store(0, std::memory_order_relaxed);
  auto for_each_unit = [&](Counter c, int count, auto&& fn) {
    for (int u; (u = next[c].fetch_add(1, std::memory_order_relaxed)) < count;) fn(u);
  };
  // Unit u's batch, its samples [begin, end) and its loss's divisor: the batch's B x L times the
  // batch count (the mean over the batches of each batch's mean).
  struct UnitWork {
    const Td3Batch* b;
    int begin, end, n_total;
  };
  auto unit_work = [&](int u) {
    const Td3Batch& b = batches[u / C];
    const auto [begin, end] = share(b.batch, u % C, C);
    return UnitWork{&b, static_cast<int>(begin), static_cast<int>(end), b.batch * b.limbs * count};
  };
  // This rank's pieces of every parameter array: it sums, clips and steps those (all of them
  // alone); the others' arrive by the exchange.
  const auto [first_piece, end_piece] = share(kPieces, rank, ranks);
  const int local_pieces = static_cast<int>(end_piece - first_piece);
  // Sums the units' gradients of one piece into unit 0's array, zeroing the others (the next
  // iteration's zero_grad), and keeps the piece's sum of squares.
  auto reduce_piece = [&](float* grads, size_t stride, size_t n, int p) {
    const auto [lo, hi] = share(n, p, kPieces);
    float* __restrict total = grads;
    for (int c = 1; c < U; ++c) {
      float* __restrict g = grads + c * stride;
      for (size_t i = lo; i < hi; ++i) {
        total[i] += g[i];
        g[i] = 0.0f;
      }
    }
    piece_sum_sq_[p] = sum_of_squares(total, lo, hi);
  };
  auto total_norm = [&] {
    double sq = 0;
    for (int p = 0; p < kPieces; ++p) sq += piece_sum_sq_[p];
    return std::sqrt(sq);
  };
  // Clip and Adam on one piece, leaving the summed gradient zeroed; a non-finite norm only
  // zeroes it (the parameters stay as they were).
  auto adam_piece = [&](float* total, size_t n, float* params, AdamState& state,
                        const AdamStep& step, double norm, int p) {
    const auto [lo, hi] = share(n, p, kPieces);
    if (!std::isfinite(norm)) {
      zero(total + lo, hi - lo);
      return;
    }
    const float scale = clip ? clip_coefficient(norm, config_.grad_clip) : 1.0f;
    adam_update(params, total, state, step, lo, hi, scale, /*zero_grads=*/true);
  };

  Td3Report report;
  // Thread 0 times the phases at its barriers (a barrier ends a phase for every thread).
  using Clock = std::chrono::steady_clock;
  const Clock::time_point start = Clock::now();
  Clock::time_point mark = start;
  auto lap = [&](int t, double& phase) {
    if (t != 0) return;
    const Clock::time_point now = Clock::now();
    phase += std::chrono::duration<double>(now - mark).count();
    mark = now;
  };
  Td3Timing& timing = report.timing;

  // One network's step, from its units' gradients to its new parameters on every rank:
  //   exchange   each unit's slice of a piece goes to the rank owning the piece;
  //   reduce     the owner sums its pieces over all units in unit order, with sums of squares;
  //   norm       the pieces' sums of squares to every rank, added in piece order;
  //   Adam       the owner clips and steps its pieces;
  //   share      every rank's stepped pieces to every rank.
  // Alone, the exchanges drop out and this is the reduction and Adam over all pieces.
  struct Network {
    float* grads;  // unit 0's gradients; unit u at grads + u * stride
    size_t stride, n;
    double* losses;  // (units)
    float* params;
    AdamState& adam;
    const AdamStep& step;
    Counter reduce, update;
  };
  auto step_network = [&](int t, const Network& net) -> double {
    if (group_) {
      if (t == 0) {
        scatter_to_owners(net.grads, net.stride, net.n, U);
        group_->allgather_blocks(net.losses, unit_offsets(U, sizeof(double)));
      }
      team_.barrier();
      lap(t, timing.exchange);
    }
    for_each_unit(net.reduce, local_pieces, [&](int i) {
      reduce_piece(net.grads, net.stride, net.n, static_cast<int>(first_piece) + i);
    });
    team_.barrier();
    if (group_) {
      if (t == 0) group_->allgather_blocks(piece_sum_sq_.data(), piece_offsets(kPieces, sizeof(double)));
      team_.barrier();
    }
    const double norm = total_norm();
    for_each_unit(net.update, local_pieces, [&](int i) {
      adam_piece(net.grads, net.n, net.params, net.adam, net.step, norm,
                 static_cast<int>(first_piece) + i);
    });
    if (group_ && std::isfinite(norm)) {
      team_.barrier();
      lap(t, timing.update);
      if (t == 0) group_->allgather_blocks(net.params, piece_offsets(net.n, sizeof(float)));
      lap(t, timing.exchange);
    }
    return norm;
  };
  const Network critic{critic_grads_.data(), critic_stride_, critic_n, critic_losses_.data(),
                       nets_.critic.data(), nets_.critic_adam, critic_step, kCriticReduce,
                       kCriticAdam};
  const Network actor{actor_grads_.data(), actor_stride_, actor_n, actor_losses_.data(),
                      nets_.actor.data(), nets_.actor_adam, actor_step, kActorReduce,
                      kActorAdam};

  team_.run([&](int t) {
    ThreadState& ts = *threads_[t];
    // Gradient arrays are zero here: the constructor zeroes them, the reduction and Adam re-zero.
    for_each_unit(kCriticChunks, local_units, [&](int i) {
      const int u = static_cast<int>(first_unit) + i;
      const UnitWork w = unit_work(u);
      units_[u]->critic_loss = 0;
      if (w.end > w.begin) critic_chunk(ts, *units_[u], *w.b, w.begin, w.end, w.n_total);
    });
    team_.barrier();
    lap(t, timing.chunks);
    const double critic_norm = step_network(t, critic);
    if (t == 0) report.critic_grad_norm = critic_norm;
    if (!update_actor || !std::isfinite(critic_norm)) return;
    // The actor step reads the updated critic: every piece must be written first.
    team_.barrier();
    lap(t, timing.update);
    for_each_unit(kActorChunks, local_units, [&](int i) {
      const int u = static_cast<int>(first_unit) + i;
      const UnitWork w = unit_work(u);
      units_[u]->actor_loss = 0;
      if (w.end > w.begin) actor_chunk(ts, *units_[u], *w.b, w.begin, w.end, w.n_total);
    });
    team_.barrier();
    lap(t, timing.chunks);
    const double actor_norm = step_network(t, actor);
    if (t == 0) report.actor_grad_norm = actor_norm;
    if (!std::isfinite(actor_norm)) return;
    // Polyak reads the updated online networks (every rank has all of them): on every rank, for
    // the whole networks, so that the targets need no exchange.
    team_.barrier();
    for_each_unit(kPolyak, 2 * kPieces, [&](int u) {
      if (u < kPieces) {
        const auto [lo, hi] = share(actor_n, u, kPieces);
        polyak_update(nets_.actor_target.data(), nets_.actor.data(), config_.tau, lo, hi);
      } else {
        const auto [lo, hi] = share(critic_n, u - kPieces, kPieces);
        polyak_update(nets_.critic_target.data(), nets_.critic.data(), config_.tau, lo, hi);
      }
    });
  });
  timing.total = std::chrono::duration<double>(Clock::now() - start).count();
  timing.update = timing.total - timing.chunks - timing.exchange;
  for (int u = 0; u < U; ++u) report.critic_loss += critic_losses_[u];
  if (!std::isfinite(report.critic_grad_norm)) {
    // Nothing changed: undo the step counts Adam would have used.
    nets_.critic_adam.step -= 1;
    if (update_actor) nets_.actor_adam.step -= 1;
    report.status = Td3Status::kNonFiniteCriticGradient;
    return report;
  }
  if (update_actor) {
    for (int u = 0; u < U; ++u) report.actor_loss += actor_losses_[u];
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
