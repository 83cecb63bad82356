// Trainer: TD3 over many morphologies at once, the AMORPHEUS way (docs/reference.md §2; AM main.py
// and TD3.train). One transformer actor and twin per-limb critics (amorph_nn's Td3Learner) learn
// from one replay buffer per morphology.
//
// A round:
//   1. reset every env; step them in lockstep until every env has finished one episode (done or
//      the time limit). Actions are U(-1, 1) per limb while total_steps < start_timesteps x
//      num_envs (checked before each lockstep step), else actor(tokens) + N(0, expl_noise²)
//      per limb, clipped to [-1, 1]. Every step is stored in that env's buffer with
//      done = terminated and not the max_episode_steps-th step. CollectionOptions says what
//      happens to envs that finish early and what next_obs is at an episode end.
//   2. log each env's first-episode return;
//   3. per_morph_iter = (sum over envs of this round's counted episode lengths) // num_envs;
//      for each env in sorted name order, per_morph_iter TD3 iterations on batches of that env's
//      buffer only, with `it` restarting at 0 for each env. With morphologies_per_step M > 1,
//      the envs are taken M at a time (sorted order) and each of the per_morph_iter steps takes
//      one batch from each of them (their mean loss; each env is credited the step's losses).
// Step counters (total_steps, episode lengths) stop for an env once its first episode is done
// and, like the reference's, do not count the step that ends it (unless
// count_episode_end_step).
//
// Safe points: a run can stop after the collection of a round and after any TD3 iteration;
// save() there and load() give a Trainer that continues exactly as the original would have,
// bit for bit (same seed and thread count): networks, targets, Adam moments and step counts,
// replay buffers, every random stream, counters, and the position inside the round.
// Envs are restored by re-creating them from their seed and replaying their resets (the env
// exposes no RNG state; a reset is microseconds).
//
// Processes (docs/scale.md): created with a Collective of K ranks, every rank runs the same
// trainer on the same seed: each collects every env (collection is about 1% of the time) and
// samples the same batches, and the learner splits each TD3 step's chunks over the ranks and
// swaps their gradients, so every rank holds the same state at every safe point. Stops are
// agreed: should_stop is asked on every rank and the round stops where any rank said so.
//
// Ownership: a Trainer owns its envs, buffers, learner (networks and worker threads) and random
// streams; not its Collective, which must outlive it. Cost: create() compiles every env and allocates the learner (tens of MiB for the
// paper networks); buffers grow with the data. Thread safety: one caller; the learner's worker
// threads are internal. Errors: create/load return a message (unknown env, mixed token layouts,
// unreadable or mismatched checkpoint) and no Trainer; advance() returns kDiverged when the
// actor emits a non-finite action or the learner refuses a batch (divergence() says which).
// A TD3 step whose gradient overflows is skipped by the learner and counted
// (Counters::skipped_updates), not fatal.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "amorph/nn/td3_update.h"
#include "amorph/sim/env.h"
#include "amorph/sim/rng.h"
#include "amorph/trainer/replay_buffer.h"
#include "amorph/trainer/train_config.h"

namespace amorph::trainer {

// What one env did in one round, and what its updates reported.
struct EnvRoundStats {
  double first_return = 0;       // return of the env's first episode this round
  int first_length = 0;          // steps the first episode really took
  int counted_length = 0;        // the reference's episode_timesteps (see CollectionOptions)
  bool terminated = false;       // the first episode ended by termination (not the time limit)
  int64_t transitions = 0;       // transitions added to its buffer this round
  int episodes = 0;              // episodes started this round (more than 1 when continuing)
  int64_t updates = 0;           // TD3 iterations on its buffer this round
  int64_t actor_updates = 0;
  double critic_loss_sum = 0;    // sums over this round's iterations (means: divide)
  double actor_loss_sum = 0;
  double critic_loss() const { return updates ? critic_loss_sum / updates : 0; }
  double actor_loss() const { return actor_updates ? actor_loss_sum / actor_updates : 0; }
};

struct RoundStats {
  int64_t round = 0;             // 1-based index of this round
  bool random_phase = false;     // the round began in the random-action phase
  int64_t per_morph_iter = 0;
  int lockstep_steps = 0;        // lockstep steps the collection took
  std::vector<EnvRoundStats> envs;  // in the trainer's (sorted) env order
};

struct Counters {
  int64_t total_steps = 0;       // the reference's total_timesteps
  int64_t rounds = 0;            // completed rounds
  int64_t updates = 0;           // TD3 iterations
  int64_t transitions = 0;       // everything stored in any buffer
  int64_t episodes = 0;          // episodes started (resets), all envs
  int64_t skipped_updates = 0;   // iterations the learner skipped (non-finite gradient norm)
};

// Why create() or load() gave no Trainer.
enum class TrainError : int {
  kNone = 0,
  kBadConfig,           // a configuration value out of range or inconsistent
  kUnknownEnv,          // a name that is no morphology, suite member or readable MJCF
  kEnvFailed,           // the morphology's MJCF did not compile or check
  kIncompatibleEnvs,    // envs with different token layouts, or one listed twice
  kNoCheckpoint,        // load(): the file does not exist
  kCorruptCheckpoint,   // wrong magic, other version, truncated, checksum mismatch, bad field
  kCheckpointMismatch,  // the checkpoint belongs to a run with another configuration
  kIo,                  // a read or write failed
};
const char* to_string(TrainError error) noexcept;

class Trainer;
struct TrainerResult {
  std::unique_ptr<Trainer> trainer;  // null on failure
  TrainError error = TrainError::kNone;
  std::string message;               // what is wrong, naming the field, env or file
  bool ok() const { return trainer != nullptr; }
};

class Trainer {
 public:
  // Resolves and compiles the envs (sorted by name), sizes the buffers and builds the learner
  // with `threads` threads.
  static TrainerResult create(const TrainConfig& config, int threads,
                              nn::Collective* group = nullptr);
  // A Trainer continuing the checkpoint at `path`, which must have been written for the same
  // configuration (config_differences lists what differs). `threads` may differ from the
  // original run's; whether the bits then stay the same is the learner's property
  // (td3_update.h: the same for thread counts up to its chunk count, 1 and 2 at batch 100).
  // With a group every rank reads the file (the run directory must be one they all see).
  static TrainerResult load(const std::string& path, const TrainConfig& config, int threads,
                            nn::Collective* group = nullptr);

  // With a group, each rank steps only its share of the optimiser's moments: every rank calls
  // this (collective) before one of them saves. Alone it does nothing.
  void gather_for_save();
  // Writes the complete state atomically (temporary file, fsync, rename). Call at a safe point,
  // i.e. whenever advance() has returned (with a group, after gather_for_save()). False and
  // *error on failure; the previous file stays.
  bool save(const std::string& path, std::string* error) const;

  enum class Outcome {
    kRoundDone,  // the round finished (collection and its updates); last_round() describes it
    kStopped,    // should_stop said stop at a safe point inside the round
    kDiverged,   // non-finite actions or data (divergence()); the state is no longer usable
  };
  // Runs the current round from wherever it stands to its end. should_stop (nullable) is asked
  // before every TD3 iteration, the first time right after the collection; true (on any rank of
  // the group) stops there.
  Outcome advance(const std::function<bool()>& should_stop = nullptr);

  // The round that advance() last finished, or is inside of (while stopped).
  const RoundStats& last_round() const { return round_; }
  bool inside_round() const { return phase_ != Phase::kBetweenRounds; }
  const Counters& counters() const { return counters_; }
  const TrainConfig& config() const { return config_; }  // envs sorted, features from the envs
  const std::vector<std::string>& env_names() const { return config_.envs; }
  const ReplayBuffer& buffer(int env) const { return *buffers_[env]; }
  const sim::Env& env(int env) const { return *envs_[env]; }
  // The env's morphology as trained (max_episode_steps applied): for evaluations.
  const sim::Morphology& morphology(int env) const { return morphologies_[env]; }
  int num_envs() const { return static_cast<int>(envs_.size()); }
  int max_limbs() const { return max_limbs_; }
  const nn::Td3Networks& networks() const { return learner_->networks(); }
  int threads() const { return learner_->threads(); }
  const nn::Td3Learner& learner() const { return *learner_; }
  nn::Collective* group() const { return group_; }  // null: this process alone
  // Wall seconds spent in advance() over the whole run (restored by load, so it spans resumes).
  double train_seconds() const { return train_seconds_; }
  // Of which collecting (stepping the envs and acting), in this process only (not restored).
  double collect_seconds() const { return collect_seconds_; }
  // True while the next lockstep step will take random actions.
  bool random_phase() const;
  // After kDiverged: what went wrong.
  const std::string& divergence() const { return divergence_; }

  // The actor as a policy file (nn::export_policy) with this run's metadata.
  std::vector<uint8_t> export_actor(const std::string& created_utc,
                                    const std::string& program_version) const;

  ~Trainer();

 private:
  enum class Phase { kBetweenRounds, kUpdating };
  Trainer() = default;
  TrainError init(const TrainConfig& config, int threads, nn::Collective* group,
                 std::string* error);
  bool collect();  // false: the actor diverged
  bool act(int env, const float* tokens, float* actions);  // false: non-finite action
  TrainError read_state(const std::string& path, std::string* error);

  TrainConfig config_;
  std::vector<sim::Morphology> morphologies_;
  std::vector<std::unique_ptr<sim::Env>> envs_;
  std::vector<uint64_t> env_seeds_;
  std::vector<int64_t> env_resets_;  // reset() calls since create, per env
  std::vector<std::unique_ptr<ReplayBuffer>> buffers_;
  std::unique_ptr<nn::Td3Learner> learner_;
  nn::Collective* group_ = nullptr;
  int max_limbs_ = 0, features_ = 0;

  // Random streams, each from the seed: actions (random phase and exploration noise), replay
  // sampling, and the target smoothing noise (nn::draw_smoothing_noise takes an mt19937_64).
  sim::Rng action_rng_, sample_rng_;
  std::mt19937_64 smoothing_rng_;

  Counters counters_;
  RoundStats round_;
  Phase phase_ = Phase::kBetweenRounds;
  int update_env_ = 0;      // inside kUpdating: the env being updated
  int64_t update_it_ = 0;   // and the next iteration's `it`
  bool diverged_ = false;
  std::string divergence_;
  double train_seconds_ = 0;
  double collect_seconds_ = 0;

  // Scratch, sized once.
  std::unique_ptr<nn::ModelWorkspace> actor_ws_;  // batch 1, for collection
  std::vector<SampledBatch> batches_;                 // (morphologies_per_step)
  std::vector<std::vector<float>> noise_;             // (morphologies_per_step) x (batch x max_limbs)
  std::vector<nn::Td3Batch> step_batches_;            // (morphologies_per_step)
  std::vector<std::vector<float>> obs_;                           // per env (L x S)
  std::vector<float> next_obs_, final_obs_, actions_;             // (max_limbs x S), (max_limbs)
};

// The configuration a checkpoint was written for (its envs, preset and every settable field), so
// that a resume can start from it. kNoCheckpoint / kCorruptCheckpoint and *error on failure.
TrainError read_checkpoint_config(const std::string& path, TrainConfig* config,
                                  std::string* error);

// The seed each stream of a run derives from its seed (splitmix64 of seed and a stream tag),
// so that streams are independent and a run is defined by one number.
uint64_t derive_seed(uint64_t seed, uint64_t stream);

}  // namespace amorph::trainer
