// Experiment grids: every combination of suite x method x seed, each an ordinary
// `amorph train` run in a directory of its own, and the summary across seeds: learning curves
// with standard-error bands and the zero-shot table (docs/training.md, "Experiment grids").
// `amorph experiment` (cli/cmd_experiment.cpp) starts the runs as child processes; this part
// knows the grid, where each run lives, what state it is in, which process of a group takes it,
// and how the summary is computed and written.
//
// An experiment directory OUT:
//   OUT/grid.txt                    the grid of the last invocation (suites, methods, seeds,
//                                   steps, the train options); --summary-only reads it
//   OUT/<suite>/<method>/seed<k>/   one `amorph train` run (run.h's files), plus train.log (the
//                                   child's output, appended per invocation), run.lock (held
//                                   while a trainer works there) and final_eval.csv (the
//                                   summary's evaluations of its final policy, kept as a cache)
//   OUT/summary/                    summary.md, zero_shot.csv, runs.csv, curves_<suite>.svg
//                                   (against env steps), curves_<suite>_minutes.svg (against
//                                   training wall-clock minutes), curves_<suite>_<figure>.svg
//                                   (SummaryOptions::figures: some methods only)
//
// Resumption: a run whose policy.amorph says training_steps >= the grid's steps (and which has a
// checkpoint) is finished and never started again; one with a checkpoint short of it resumes
// (`amorph train --resume`); one without a checkpoint starts fresh. The trainer writes the
// policy with every checkpoint, just before the state, so the small verified policy file tells
// what the (possibly gigabyte) checkpoint would.
//
// Ownership: values. Cost: grid_runs and runs_for_rank are cheap; read_run_status loads one
// policy file (verified, ~0.3-2 MB); write_summary evaluates every finished run's policy on its
// suite's bodies (episodes x bodies x max_episode_steps steps per run, spread over
// SummaryOptions::threads) unless final_eval.csv already holds those numbers.
// Thread safety: no shared state; write_summary runs its own worker threads.
// Errors: false / "" conventions below, with a message naming the run, file or value.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "amorph/nn/collective.h"
#include "amorph/trainer/metrics.h"

namespace amorph::trainer {

// A method of the paper's comparisons: an architecture with the network settings that make the
// variant (the graph an SMP or NerveNet policy passes messages along, the transformer without
// its conditional decoder). The one table of them is grid_methods(); every setting is a field
// of the network (config_fields' keys), so that a run's policy file shows which method made it.
struct GridMethod {
  std::string name;   // the directory and the tables' name: "transformer", "smp-star", ...
  std::string arch;   // the trainer's --arch
  std::vector<std::pair<std::string, std::string>> settings;  // config key, value (train --key)
  std::string title;        // the pictures' legend, short: "AMORPHEUS", "SMP, star", ...
  std::string description;  // a sentence's worth for --help and errors
};

// Every method a grid may name, in the order --help lists them.
const std::vector<GridMethod>& grid_methods();
// The method of that name; null when there is none.
const GridMethod* find_grid_method(const std::string& name);
std::vector<std::string> grid_method_names();

// What an experiment runs: every suite x method x seed, each to `steps` total env steps.
struct GridSpec {
  std::vector<std::string> suites;      // sim::suite_names() entries
  std::vector<std::string> methods;     // grid_methods() names
  std::vector<uint64_t> seeds;          // distinct
  int64_t steps = 0;                    // each run's target total_steps (train --steps)
  std::vector<std::string> train_args;  // passed to every `amorph train` as given
};

// "" when the grid can run, else what is wrong: an unknown suite or method (with the known
// ones), a name given twice, no seeds or a repeated seed, steps < 1, a train option that a
// method sets itself (--graph with smp-star).
std::string check_grid(const GridSpec& grid);

// One cell of the grid.
struct GridRun {
  int index = 0;  // position in grid order: suites outermost, then methods, then seeds
  std::string suite, method;
  uint64_t seed = 0;
  std::string dir;            // OUT/<suite>/<method>/seed<k>
  std::string label() const;  // "<suite>/<method>/seed<k>"
};
// The `amorph train` options that make `method` (--arch and its settings), to go before the
// grid's own train_args. Empty for an unknown method.
std::vector<std::string> method_train_args(const std::string& method);

// Every run of the grid under out_dir, in grid order.
std::vector<GridRun> grid_runs(const GridSpec& grid, const std::string& out_dir);
// The runs one process of `group` takes: those whose index % size() == rank(), a fixed
// assignment every rank computes alike (deterministic, and the same on every resume). A null
// group is one process: all of them.
std::vector<GridRun> runs_for_rank(const std::vector<GridRun>& runs, nn::Collective* group);
// The same for rank `rank` of `size` processes.
std::vector<GridRun> runs_for_rank(const std::vector<GridRun>& runs, int rank, int size);

enum class RunState { kFresh, kPartial, kFinished };
const char* to_string(RunState state) noexcept;  // "fresh", "partial", "finished"

struct RunStatus {
  RunState state = RunState::kFresh;
  int64_t steps = 0;  // training_steps of the run's policy.amorph (0 when fresh)
};
// The state of `run` against `target_steps` (see Resumption above). False and *error when the
// directory holds a checkpoint but no loadable policy, or a run of another cell (trained on other
// bodies, or with another architecture or method settings than the policy file records).
bool read_run_status(const GridRun& run, int64_t target_steps, RunStatus* status,
                     std::string* error);

// The learner threads each of `jobs` concurrent runs gets on `cores` cores: max(1, cores / jobs).
int threads_per_job(int cores, int jobs);
// The default --eval-every of a grid's runs: about kEvalPointsPerRun evaluations per run.
inline constexpr int64_t kEvalPointsPerRun = 20;
int64_t default_eval_every(int64_t steps);

// OUT/grid.txt: one "key=value" per line (suites, methods, seeds comma-separated; steps; one
// train_arg line per argument, so values with spaces or commas survive). A file of an earlier
// version names the methods "archs": read the same way.
std::string grid_file_path(const std::string& out_dir);
bool write_grid_file(const std::string& out_dir, const GridSpec& grid, std::string* error);
bool read_grid_file(const std::string& out_dir, GridSpec* grid, std::string* error);

// ---- the summary -------------------------------------------------------------------------

// One body evaluated with one run's final policy (runs.csv and each run's final_eval.csv).
struct RunEvalRow {
  std::string suite, method;  // method: a grid_methods() name
  uint64_t seed = 0;          // the run's training seed
  std::string split;          // "test" (zero-shot: held out) or "train"
  std::string env;            // the body
  int episodes = 0;           // deterministic episodes
  uint64_t eval_seed = 0;     // their reset-noise seed (amorph eval --seed)
  int max_episode_steps = 0;  // the time limit the run trained with
  double mean_return = 0;     // over the episodes
  double stderr_return = 0;   // sample std / sqrt(episodes)
  double mean_length = 0;
  int64_t training_steps = 0;  // of the policy evaluated
  std::string policy_utc;      // its created_utc (with training_steps: which file it was)

  // The columns, in order: visit(name, field) for each. The one definition of the CSV: header,
  // lines and parsing all come from it. Self is RunEvalRow or const RunEvalRow.
  template <typename Self, typename Visit>
  static void columns(Self& r, Visit&& visit) {
    visit("suite", r.suite);
    visit("method", r.method);
    visit("seed", r.seed);
    visit("split", r.split);
    visit("env", r.env);
    visit("episodes", r.episodes);
    visit("eval_seed", r.eval_seed);
    visit("max_episode_steps", r.max_episode_steps);
    visit("mean_return", r.mean_return);
    visit("stderr_return", r.stderr_return);
    visit("mean_length", r.mean_length);
    visit("training_steps", r.training_steps);
    visit("policy_utc", r.policy_utc);
  }
};

// One body and method of a suite over the seeds (zero_shot.csv): the paper's Table 3 protocol,
// each seed's mean return over its episodes, then their mean and standard error across seeds.
struct SummaryRow {
  std::string suite, method, split, env;
  int seeds = 0;               // finished runs averaged
  double mean_return = 0;      // mean over the seeds of each seed's mean return
  double stderr_return = 0;    // sample std over the seeds / sqrt(seeds); 0 for one seed
  int episodes = 0;            // per seed
  int64_t training_steps = 0;  // the fewest any of those policies was trained for

  template <typename Self, typename Visit>
  static void columns(Self& r, Visit&& visit) {
    visit("suite", r.suite);
    visit("method", r.method);
    visit("split", r.split);
    visit("env", r.env);
    visit("seeds", r.seeds);
    visit("mean_return", r.mean_return);
    visit("stderr_return", r.stderr_return);
    visit("episodes", r.episodes);
    visit("training_steps", r.training_steps);
  }
};

// CSV text of rows with a columns() table (header line first; RFC 4180 quoting), and its parse.
std::string table_csv(const std::vector<RunEvalRow>& rows);
std::string table_csv(const std::vector<SummaryRow>& rows);
bool parse_table_csv(const std::string& text, std::vector<RunEvalRow>* rows, std::string* error);
bool parse_table_csv(const std::string& text, std::vector<SummaryRow>* rows, std::string* error);

// The mean over seeds of each seed's value, and its standard error (sample std / sqrt(n)).
void mean_and_stderr(const std::vector<double>& values, double* mean, double* stderr_value);
// SummaryRows from per-run rows: one per (suite, method, split, env), in the order first seen.
std::vector<SummaryRow> summarize(const std::vector<RunEvalRow>& rows);

// One method's curve across seeds: at each x, the mean of the seeds whose curve covers x
// (linear interpolation between a seed's own points) and its standard error.
struct SeedCurve {
  std::string label;
  CurveAxis axis = CurveAxis::kEnvSteps;  // what x counts
  std::vector<double> x, mean, stderr_return;
  std::vector<int> seeds;  // how many seeds each point averages
  bool from_evals = true;  // deterministic evaluations (eval.csv), else training episodes
};
// A run's own curve against `axis` (total env steps, or training wall-clock minutes, all resumes
// together): its evaluations' mean over the training envs (run_eval_curve), or, without
// evaluations, each round's mean first-episode return over the envs (metrics.csv).
void run_curve(const RunLogs& run, CurveAxis axis, std::vector<double>* x,
               std::vector<double>* returns, bool* from_evals);
// Several seeds of one method on a common grid of as many points as the longest seed's curve.
SeedCurve seed_curve(const std::vector<RunLogs>& seeds, const std::string& label,
                     CurveAxis axis = CurveAxis::kEnvSteps);
// The methods of one suite in one picture: the mean line and a +-s.e. band per method, against
// the curves' axis; drawn with the same frame as learning_curve_svg.
std::string seed_curves_svg(const std::vector<SeedCurve>& curves, const std::string& title);

// A picture of some of the grid's methods only (curves_<suite>_<name>.svg), e.g. one finding's.
struct SummaryFigure {
  std::string name;                  // letters, digits, '-' and '_'
  std::vector<std::string> methods;  // the grid's, in legend order
};
// "name=m1,m2;name=m3,m4" (methods comma-separated, figures ';'-separated) into figures; "" or
// what is wrong (a bad name, an unknown or repeated method, an empty figure).
std::string parse_summary_figures(const std::string& text, std::vector<SummaryFigure>* figures);

struct SummaryOptions {
  int episodes = 10;  // deterministic episodes per body and run (the paper: 100)
  uint64_t seed = 1;  // their reset-noise seed, the same for every policy
  int threads = 1;    // runs evaluated at once
  std::vector<SummaryFigure> figures;  // extra pictures beside the one of every method
  std::function<void(const std::string&)> progress;  // progress lines (nullable)
};

struct SummaryResult {
  std::vector<RunEvalRow> runs;      // every finished run's bodies
  std::vector<SummaryRow> rows;      // over the seeds
  std::vector<std::string> missing;  // runs not in the tables: label (why)
  std::vector<std::string> errors;   // runs that should be there but could not be read or scored
  std::vector<std::string> files;    // what was written
};

// Evaluates every finished run of the grid under out_dir (final policy.amorph, each suite's test
// and training bodies, deterministic; reusing a run's final_eval.csv when it holds exactly these
// evaluations of this policy) and writes OUT/summary/. A run whose files cannot be read or
// scored is left out, listed in missing and errors; the others still make the summary. False and
// *error only when the summary cannot be written (or a run's logs cannot be parsed).
bool write_summary(const GridSpec& grid, const std::string& out_dir, const SummaryOptions& options,
                   SummaryResult* result, std::string* error);

}  // namespace amorph::trainer
