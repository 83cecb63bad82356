// One TD3 iteration on one sampled batch (AM TD3.train_single's loop body, docs/reference.md §2):
// the learning half of the trainer. Replay buffers, environments and the multi-morphology schedule
// are the loop's (a later phase); they hand batches to Td3Learner::iteration.
//
// Every iteration:
//   a' = clamp(actor_target(s') + noise, -max_action, max_action)      noise drawn by the caller
//   y  = r + not_done * discount * min(Q1_target(s', a'), Q2_target(s', a'))   per limb
//   critic loss = mse(Q1(s, a), y) + mse(Q2(s, a), y), means over B x L; clip_grad_norm_ over
//   both critics together; Adam.
// When it % policy_freq == 0 (after the critic step):
//   actor loss = -mean Q1(s, actor(s)) over B x L; clip over the actor; Adam;
//   Polyak (tau) on the actor target and both critic targets.
//
// Threads: the batch is cut into a fixed number of chunks of samples (about 50 samples each, at
// most 8 chunks, at least one per thread: 2 for the paper batch of 100). Each chunk's forward
// and backward runs on whichever thread takes it next, into the chunk's own gradient arrays;
// then the chunks' gradients are summed in chunk order, piece by piece of the parameter arrays,
// and clipped and stepped by Adam piece by piece, the pieces again taken by whichever thread is
// free. A thread the scheduler stops (the machine is shared) thus holds up only the unit it has.
//
// Processes (Td3Parallel, docs/scale.md): with a Collective of K ranks the chunks are shared out
// as well: rank r computes the r-th of K consecutive runs of chunks. Each parameter array's 64
// pieces are shared out the same way: the ranks swap the chunks' slices so that the owner of a
// piece has every chunk's gradient of it, the owner sums them in chunk order and steps Adam on
// its pieces (keeping their moments; share_optimizer_state() gathers all for a checkpoint), and
// the stepped pieces go to every rank. Each rank thus receives about (chunks / K + 1) x the
// network per step, whatever K, and every rank holds the same networks after each step.
// Several batches per step (batches_per_step M > 1: the large-batch mode) cut each batch into
// chunks the same way; the loss is the mean over the batches of each batch's TD3 loss, so one
// step moves as the average of the batches' gradients.
//
// Determinism: the chunk count C is fixed at construction: max(about batch / 50 (at most 8),
// ceil(ranks x threads / M)), at most the batch. No result depends on which thread or rank ran
// a chunk and sums run in chunk order, so an iteration's bits depend on C and the batches only:
// the same for every (ranks, threads) with the same C, run after run (1 and 2 workers at batch
// 100, up to 8 at batch 400; tests/trainer/td3_update_test.cpp, tests/trainer/mpi_test.cpp).
//
// Ownership: a Td3Learner owns all networks, optimiser states, per-thread workspaces and its
// WorkerTeam. Batch arrays are only read during the call.
// Cost: the constructor allocates everything (for the paper networks at 100 x 7: about 23 MiB of
// workspaces per thread and 4.8 MiB of gradients per chunk); iteration() allocates nothing
// (tests/trainer/no_alloc_test.cpp), beyond what the MPI library may do inside a transfer.
// Errors: a bad configuration, a batch over the capacity or a non-finite value in a batch throws
// std::invalid_argument naming it, before anything changes. A gradient that overflows to a
// non-finite norm skips that step and says so in Td3Report::status.
// Thread safety: one caller at a time; with a Collective, every rank calls with the same
// arguments in the same order (the trainer runs the same program on identical state).
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <utility>
#include <vector>

#include "amorph/nn/actor_critic.h"
#include "amorph/nn/collective.h"
#include "amorph/nn/model.h"
#include "amorph/nn/optim.h"
#include "amorph/nn/team.h"
#include "amorph/nn/transformer.h"

namespace amorph::nn {

// TD3's hyperparameters; the defaults are the AMORPHEUS scripts' values
// (docs/reference.md §1.4, 2.1).
struct Td3Config {
  double discount = 0.99;
  double tau = 0.046;          // Polyak weight of the online network
  double policy_noise = 0.2;   // std of the target-policy smoothing noise
  double noise_clip = 0.5;
  int policy_freq = 2;         // actor and targets every policy_freq iterations
  double lr = 1e-4;            // Adam, actor and critics
  double grad_clip = 0.1;      // clip_grad_norm_ max-norm; <= 0 turns clipping off
};

// One batch of one morphology (B samples of L limbs), row-major, as the replay buffer samples it.
struct Td3Batch {
  const float* state = nullptr;       // (B x L x S)
  const float* action = nullptr;      // (B x L)
  const float* reward = nullptr;      // (B)
  const float* not_done = nullptr;    // (B) 1 - done
  const float* next_state = nullptr;  // (B x L x S)
  const float* noise = nullptr;       // (B x L) smoothing noise, already clipped
  int batch = 0;                      // B
  int limbs = 0;                      // L
  const int* parents = nullptr;       // (L) the body's graph (amorph/body_graph.h); graph
                                      // architectures need it, the transformer ignores it
};

// Fills noise (n) with N(0, std²) clipped to [-clip, clip] (TD3's target-policy smoothing).
void draw_smoothing_noise(float* noise /*(n)*/, int n, double std, double clip,
                          std::mt19937_64& rng);

// Data-dependent failures of an iteration (finite inputs can still overflow: huge rewards).
enum class Td3Status {
  kOk = 0,
  kNonFiniteCriticGradient,  // nothing was changed
  kNonFiniteActorGradient,   // the critic step was applied; the actor and targets were not
};

// Where one iteration's wall time went, in seconds (thread 0's view, phases end at barriers).
struct Td3Timing {
  double chunks = 0;    // forward and backward of the chunks (this rank's)
  double exchange = 0;  // the ranks swapping gradients (0 without a group)
  double update = 0;    // summing, clipping, Adam, Polyak: on every rank, for the whole network
  double total = 0;
};

// What one iteration did.
struct Td3Report {
  Td3Status status = Td3Status::kOk;
  double critic_loss = 0;       // mse(Q1, y) + mse(Q2, y)
  double critic_grad_norm = 0;  // before clipping, over both critics
  bool actor_updated = false;   // the actor step and the target updates were applied
  double actor_loss = 0;        // -mean Q1(s, actor(s)); 0 when not computed
  double actor_grad_norm = 0;
  Td3Timing timing;
};

// The networks and two optimisers: everything a checkpoint holds. The networks are of the
// actor configuration's architecture (model.h); the critic is critic_config(actor). The twin
// critics are either two networks of one output (the transformer: the reference's critic1 and
// critic2) or one network of two outputs, Q1 and Q2 per limb, sharing everything but their heads
// (SMP: the reference's CriticGraphPolicy with baseQ1 and baseQ2).
struct Td3Networks {
  Td3Networks(const NetworkConfig& actor_config, uint64_t seed);

  // 2 separate critic networks, or 1 holding both Q heads.
  int critic_networks() const { return twin_heads ? 1 : 2; }

  std::unique_ptr<Model> actor_model;
  std::unique_ptr<Model> critic_model;    // one critic network
  bool twin_heads = false;                // critic_model outputs Q1 and Q2
  AlignedBuffer<float> actor;             // (actor_model->layout().param_floats)
  AlignedBuffer<float> actor_target;      // (actor_model->layout().param_floats)
  AlignedBuffer<float> critic;            // (critic_networks() x critic param_floats)
  AlignedBuffer<float> critic_target;     // (critic_networks() x critic param_floats)
  AdamState actor_adam;
  AdamState critic_adam;
  // Views of the arrays above (critic_params[1] null with twin heads).
  std::unique_ptr<ModelParams> actor_params, actor_target_params;
  std::unique_ptr<ModelParams> critic_params[2], critic_target_params[2];
};

// The most batches one step takes (Td3Parallel::batches_per_step).
constexpr int kMaxBatchesPerStep = 64;

// How a learner shares its work beyond its own threads (see the file comment).
struct Td3Parallel {
  Collective* group = nullptr;  // the processes that step together; null: this one alone.
                                // Not owned; must outlive the learner.
  int batches_per_step = 1;     // M: the most batches iteration() takes, 1..kMaxBatchesPerStep
};

class Td3Learner {
 public:
  // Networks initialised as the reference does (init_reference; targets copies of the online
  // networks), room for batches up to max_batch x max_limbs, `threads` threads (cpus: see
  // WorkerTeam), shared with `parallel.group`'s ranks. Every rank initialises the same networks
  // from the same seed.
  Td3Learner(const NetworkConfig& actor_config, const Td3Config& config, uint64_t seed,
             int max_batch, int max_limbs, int threads, std::vector<int> cpus = {},
             Td3Parallel parallel = {});
  ~Td3Learner();

  // One TD3 iteration; `it` is the iteration index within the current morphology's loop (the
  // actor and targets update when it % policy_freq == 0).
  Td3Report iteration(const Td3Batch& batch, int64_t it) { return iteration(&batch, 1, it); }
  // One step on `count` batches at once (1..batches_per_step; each of its own morphology): the
  // loss is the mean of their TD3 losses.
  Td3Report iteration(const Td3Batch* batches, int count, int64_t it);

  Td3Networks& networks() { return nets_; }
  const Td3Networks& networks() const { return nets_; }
  const Td3Config& config() const { return config_; }
  int threads() const { return team_.size(); }
  // How many chunks a batch is cut into (fixed at construction; see the file comment).
  int chunks() const { return chunk_count_; }
  int batches_per_step() const { return batches_per_step_; }
  // Bytes of gradients (and losses) this rank receives from the others in one iteration of
  // `count` batches, with or without the actor step; 0 without a group (docs/scale.md).
  size_t exchanged_bytes(int count, bool actor_step) const;
  // With a group each rank keeps only its own pieces' Adam moments up to date (it alone steps
  // them); this gives every rank all of them, as a checkpoint needs. Collective: every rank calls
  // it at the same point. Allocates nothing.
  void share_optimizer_state();

 private:
  struct ThreadState;
  struct ChunkState;
  void critic_chunk(ThreadState& ts, ChunkState& cs, const Td3Batch& b, int begin, int end,
                    int n_total);
  void actor_chunk(ThreadState& ts, ChunkState& cs, const Td3Batch& b, int begin, int end,
                   int n_total);
  // With a group (see the file comment): the rank that owns unit u (of `units`), the floats
  // [lo, hi) of an n-float array whose pieces `rank` sums and steps, and both as byte offsets
  // of each rank's block for Collective::allgather_blocks (in offsets_).
  int unit_owner(int unit, int units) const;
  std::pair<size_t, size_t> owned_range(size_t n, int rank) const;
  const size_t* piece_offsets(size_t n, size_t element_bytes);
  const size_t* unit_offsets(int units, size_t element_bytes);
  // Sends this rank's units' slices to the pieces' owners and receives its own pieces of the
  // others' units; then zeroes what it sent. Thread 0 only, the others waiting.
  void scatter_to_owners(float* grads, size_t stride, size_t n, int units);

  Td3Config config_;
  int max_batch_, max_limbs_;
  int chunk_count_ = 1;
  int batches_per_step_ = 1;
  Collective* group_ = nullptr;
  Td3Networks nets_;
  WorkerTeam team_;
  std::vector<std::unique_ptr<ThreadState>> threads_;  // workspaces, one per thread
  // Units: chunk c of batch m is unit m x chunks + c. Their gradients lie in one array per
  // network (unit u at u x stride), so that the ranks' runs of units are contiguous blocks.
  size_t critic_stride_ = 0, actor_stride_ = 0;
  AlignedBuffer<float> critic_grads_, actor_grads_;    // (units x stride)
  std::vector<double> critic_losses_, actor_losses_;   // (units)
  std::vector<std::unique_ptr<ChunkState>> units_;     // views of the unit's gradients
  std::vector<size_t> offsets_;                        // (ranks + 1) scratch for the blocks
  std::vector<Collective::Transfer> sends_, receives_;  // scratch for scatter_to_owners()
  std::vector<double> piece_sum_sq_;                   // (pieces) for the gradient norm
};

}  // namespace amorph::nn
