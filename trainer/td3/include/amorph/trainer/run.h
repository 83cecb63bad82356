// run_training: a whole `amorph train` run in an output directory, around a Trainer.
//
// DIR holds:
//   checkpoint.ckpt     the complete training state (Trainer::save), every checkpoint_every
//                       steps (at the end of the round that crosses the mark) and at exit
//   policy.amorph       the actor in the runtime's format (what it was trained on, the steps and
//                       the date in its metadata), written with every checkpoint
//   metrics.csv         one row per round and env (metrics.h)
//   eval.csv            deterministic evaluations every eval_every steps (when enabled)
//   best_policy.amorph  the actor of the evaluation with the highest mean return over the envs
//                       so far (when evaluating): returns swing between evaluations, and this
//                       is the one to deploy
//   learning_curve.svg  the curves of metrics.csv (and eval.csv), redrawn with every checkpoint
//   policies/policy_<steps>.amorph
//                       with keep_policies: every checkpoint's actor, kept, and a fresh run's
//                       untrained one at 0 (steps: total env steps, 12 digits, so that names
//                       sort in training order)
//   config.json         written by the caller (on_start), e.g. `amorph train`
// Every file is replaced atomically (temporary file, fsync, rename); metrics rows are appended.
//
// Stopping: the run ends at the end of the first round whose total_steps reaches `steps`, when
// max_minutes of wall time have passed, or when *stop becomes nonzero (SIGINT/SIGTERM in the
// CLI); the last two stop at the next safe point (after the collection of the round under way,
// or after the current TD3 iteration) and write a clean checkpoint there. resume continues
// from DIR/checkpoint.ckpt; N steps straight and N/2 + resume + N/2 give the same state bit for
// bit (same seed and threads).
//
// Errors: the result names what failed (a new run into a DIR that already holds a checkpoint, a
// resume without one or with another configuration, a corrupted file, a write error). A
// diverged actor ends the run without overwriting the last checkpoint.
// Processes: with RunOptions::group (mpirun -n K amorph train; docs/scale.md) every rank runs
// the same run and only rank 0 writes DIR's files and evaluates; the ranks agree after every
// write, so a failed write ends every rank's run. DIR must be a directory all ranks see for a
// resume (each reads the checkpoint). A checkpoint does not depend on K: it resumes with any K.
// Thread safety: one run per directory; the caller's thread runs everything but the learner's
// worker threads.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>

#include "amorph/trainer/trainer.h"

namespace amorph::trainer {

struct RunOptions {
  std::string out_dir;
  int64_t steps = 0;              // total_steps to reach
  int threads = 2;                // learner threads
  bool resume = false;
  int64_t checkpoint_every = 50000;  // steps; 0: only at exit
  int64_t eval_every = 0;            // steps; 0: no evaluations during training
  int eval_episodes = 5;
  bool keep_policies = false;        // keep every checkpoint's policy under DIR/policies/
  double max_minutes = 0;            // wall-clock budget of this invocation; 0: none
  double progress_seconds = 30;      // progress line interval inside long update phases
  std::string program_version = "";  // for the policy metadata
  const std::atomic<int>* stop = nullptr;           // nonzero: stop at the next safe point
  nn::Collective* group = nullptr;                  // the ranks of this run; null: alone
  std::function<void(const std::string&)> progress;  // receives progress lines (nullable)
  // Called once the Trainer exists (fresh or resumed), before the first round: e.g. to write
  // config.json from trainer.config(). Returning false aborts the run with that message.
  std::function<bool(const Trainer&, std::string* error)> on_start;
};

// Ordered: ranks that stopped together report the largest of their reasons.
enum class RunEnd {
  kFinished,     // total_steps reached `steps`
  kTimeLimit,    // max_minutes passed
  kInterrupted,  // *stop became nonzero
  kDiverged,     // the actor emitted a non-finite action
  kFailed,       // could not start or could not write
};
const char* to_string(RunEnd end) noexcept;

struct RunResult {
  RunEnd end = RunEnd::kFailed;
  TrainError error = TrainError::kNone;  // why it could not start, when it could not
  std::string message;
  Counters counters;                     // at the end
  double seconds = 0;                    // wall time of this invocation
  int64_t steps_this_run = 0, updates_this_run = 0;
  double collect_seconds = 0;            // of `seconds`, collecting (every rank collects all)
  bool ok() const { return end != RunEnd::kFailed && end != RunEnd::kDiverged; }
};

RunResult run_training(const TrainConfig& config, const RunOptions& options);

// The files of a run directory.
std::string checkpoint_path(const std::string& dir);
std::string policy_path(const std::string& dir);
std::string metrics_path(const std::string& dir);
std::string eval_path(const std::string& dir);
std::string curve_path(const std::string& dir);
std::string best_policy_path(const std::string& dir);
// DIR/policies/policy_<steps>.amorph: the policy a checkpoint at `steps` kept (keep_policies).
std::string kept_policy_path(const std::string& dir, int64_t steps);
// DIR/policies, the folder of the kept policies.
std::string kept_policies_dir(const std::string& dir);
// Whether a file name is a kept policy's ("policy_000000025000.amorph").
bool is_kept_policy_name(const std::string& name);

// Writes `content` to `path` atomically and durably (temporary file, fsync, rename).
bool write_file_atomic(const std::string& path, const std::string& content, std::string* error);

// "2024-05-01T12:34:56Z", now.
std::string utc_now();

}  // namespace amorph::trainer
