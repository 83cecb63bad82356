// amorph experiment --suites S,... --methods M,... --seeds 1,2,3 --steps N --out DIR [--jobs J]
// [--minutes M] [train options]: every suite x arch x seed as an `amorph train` child process
// under DIR, resumable, spread over MPI ranks under mpirun; then DIR/summary/ (learning curves
// across seeds, the zero-shot table). `--summary-only --out DIR` rebuilds the summary.
// The grid, run states, rank assignment and summary are trainer/td3's experiment.h; this file
// starts, watches and stops the children.
#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iterator>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "amorph/mpi/launcher.h"
#include "amorph/trainer/experiment.h"
#include "amorph/trainer/metrics.h"
#include "amorph/trainer/run.h"
#include "amorph/trainer/train_config.h"
#ifdef AMORPH_HAVE_MPI
#include "amorph/mpi/world.h"
#endif
#include "args.h"
#include "child_process.h"
#include "commands.h"
#include "text.h"

namespace amorph::cli {
namespace {

using Clock = std::chrono::steady_clock;

// ---- signals --------------------------------------------------------------------------------

std::atomic<int> g_signals{0};      // SIGINT/SIGTERM received so far
std::atomic<int> g_last_signal{0};  // the latest of them, passed on to the children

// Each signal is passed on to every running trainer once (by the main loop). A trainer stops at
// its next safe point with a checkpoint on its first signal and at once on its second, so the
// user's first Ctrl-C stops the grid cleanly and a second one aborts the trainers; after that
// the default action returns, and a third ends this process too.
constexpr int kSignalsBeforeDefault = 2;

void on_signal(int sig) {
  g_last_signal.store(sig);
  const int n = g_signals.fetch_add(1) + 1;
  const char first[] =
      "\namorph experiment: stopping: every running train stops at its next safe point with a "
      "checkpoint (signal again to abort them without one)\n";
  const char second[] = "\namorph experiment: aborting the running trainers\n";
  [[maybe_unused]] const ssize_t w = n == 1 ? ::write(STDERR_FILENO, first, sizeof first - 1)
                                            : ::write(STDERR_FILENO, second, sizeof second - 1);
  if (n >= kSignalsBeforeDefault) ::signal(sig, SIG_DFL);
}

// ---- small helpers --------------------------------------------------------------------------

// The cores this process may run on (its affinity mask: under mpirun or taskset, its share).
int usable_cores() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (::sched_getaffinity(0, sizeof set, &set) == 0) return std::max(1, CPU_COUNT(&set));
  return std::max(1u, std::thread::hardware_concurrency());
}

std::string duration_text(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  char buf[32];
  const long t = static_cast<long>(s + 0.5);
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", t / 3600, (t % 3600) / 60);
  else if (t >= 60)
    std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  else
    std::snprintf(buf, sizeof buf, "%lds", t);
  return buf;
}

// The last `bytes` bytes of a file (all of it when shorter); "" when it cannot be read.
std::string file_tail(const std::string& path, long bytes) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return "";
  std::string out;
  if (std::fseek(f, 0, SEEK_END) == 0) {
    const long size = std::ftell(f);
    const long from = std::max(0L, size - bytes);
    if (size > 0 && std::fseek(f, from, SEEK_SET) == 0) {
      out.resize(static_cast<size_t>(size - from));
      out.resize(std::fread(out.data(), 1, out.size(), f));
    }
  }
  std::fclose(f);
  return out;
}

// How much of a file's end the progress and failure reports read: a few rows of metrics.csv, the
// last lines of a trainer's log.
constexpr long kTailBytes = 4096;

// total_steps of the last complete row of a run's metrics.csv (how far a running trainer is);
// `fallback` when it has none yet.
int64_t latest_steps(const std::string& run_dir, int64_t fallback) {
  const std::string tail = file_tail(trainer::metrics_path(run_dir), kTailBytes);
  const size_t end = tail.rfind('\n');
  if (end == std::string::npos || end == 0) return fallback;
  const size_t begin = tail.rfind('\n', end - 1);
  trainer::MetricsRow row;
  if (begin == std::string::npos ||
      !trainer::parse_csv_line(tail.substr(begin + 1, end - begin - 1), &row))
    return fallback;
  return std::max(fallback, row.total_steps);
}

// What a failed trainer said last: its "amorph train: ..." line, else its last line.
std::string last_words(const std::string& log) {
  const std::string tail = file_tail(log, kTailBytes);
  std::string last, said;
  size_t at = 0;
  while (at < tail.size()) {
    size_t nl = tail.find('\n', at);
    if (nl == std::string::npos) nl = tail.size();
    const std::string line = tail.substr(at, nl - at);
    if (!line.empty()) last = line;
    if (line.rfind("amorph train: ", 0) == 0) said = line;
    at = nl + 1;
  }
  return said.empty() ? last : said;
}

// ---- the grid driver ------------------------------------------------------------------------

struct DriverOptions {
  trainer::GridSpec grid;
  std::string out;
  int jobs = 1, threads = 1;
  int64_t eval_every = 0;
  double minutes = 0;            // the budget of this invocation; 0: none
  double progress_seconds = 30;  // 0: only events
  std::string rank_tag;          // "" alone; "r/K" under MPI
  bool term_on_parent_death = true;
};

// What became of this process's runs.
struct DriverResult {
  int finished_before = 0, finished_now = 0, failed = 0, left = 0;
  bool interrupted = false;
};

// Runs one process's share of the grid: at most `jobs` trainers at a time, in grid order, each
// started only after its run's lock is taken and its state read again under it; passes every
// SIGINT/SIGTERM on to the running trainers once and then starts nothing new; prints the
// progress lines. Invariant: every run ends in exactly one of finished (before or now), failed,
// or left (stopped by a signal or by the budget, resumable). Cost: the loop sleeps between looks
// (kPollInterval) and reads a few KiB of each running run's metrics.csv per progress line.
// Thread safety: one thread (the one that installed the signal handlers).
class GridDriver {
 public:
  GridDriver(const DriverOptions& opt, std::vector<trainer::GridRun> runs)
      : opt_(opt), runs_(std::move(runs)), steps_(runs_.size(), 0), start_steps_(runs_.size(), 0) {}

  DriverResult run() {
    program_ = self_executable();
    if (program_.empty()) {
      say("cannot find this program (/proc/self/exe): no run started");
      result_.failed = static_cast<int>(runs_.size());
      return result_;
    }
    // The initial states: what is finished already, what resumes, what starts fresh.
    int partial = 0;
    for (size_t i = 0; i < runs_.size(); ++i) {
      trainer::RunStatus st;
      std::string error;
      if (!trainer::read_run_status(runs_[i], opt_.grid.steps, &st, &error)) {
        fail(i, error);
        continue;
      }
      steps_[i] = start_steps_[i] = st.steps;
      if (st.state == trainer::RunState::kFinished) {
        ++result_.finished_before;
      } else {
        partial += st.state == trainer::RunState::kPartial;
        queue_.push_back(i);
      }
    }
    say(std::to_string(runs_.size()) + " runs here, " + std::to_string(opt_.jobs) + " at a time, " +
        std::to_string(opt_.threads) + " learner thread" + (opt_.threads == 1 ? "" : "s") +
        " each: " + std::to_string(result_.finished_before) + " finished already, " +
        std::to_string(partial) + " to resume, " + std::to_string(queue_.size() - partial) +
        " to start; logs in " + opt_.out + "/<suite>/<method>/seed<k>/train.log");

    const Clock::time_point t0 = Clock::now();
    t0_ = t0;
    Clock::time_point last_line = t0;
    int forwarded = 0;  // signals passed on so far
    size_t next = 0;
    while (next < queue_.size() || !active_.empty()) {
      const int signals = g_signals.load();
      if (signals > forwarded) {
        result_.interrupted = true;
        for (const Active& a : active_) ::kill(a.pid, g_last_signal.load());
        forwarded = signals;
      }
      const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
      const bool budget_spent = opt_.minutes > 0 && elapsed >= opt_.minutes * 60;
      while (!result_.interrupted && !budget_spent &&
             active_.size() < static_cast<size_t>(opt_.jobs) && next < queue_.size())
        start(queue_[next++], elapsed);
      bool event = false;
      for (size_t k = 0; k < active_.size();) {
        ChildExit how;
        if (!wait_child(active_[k].pid, &how)) {
          ++k;
          continue;
        }
        const Active a = active_[k];
        active_.erase(active_.begin() + static_cast<long>(k));
        ended(a, how, result_.interrupted);
        event = true;
      }
      if (opt_.progress_seconds > 0 &&
          std::chrono::duration<double>(Clock::now() - last_line).count() >=
              opt_.progress_seconds &&
          !active_.empty()) {
        progress_line(false);
        last_line = Clock::now();
      }
      if (result_.interrupted || budget_spent) {
        // What will not start now stays as it is: resumable by the next invocation.
        while (next < queue_.size()) left(queue_[next++]);
      }
      if (!event) std::this_thread::sleep_for(kPollInterval);
    }
    return result_;
  }

 private:
  struct Active {
    size_t index = 0;
    pid_t pid = -1;
    Clock::time_point started;
  };
  // How often the loop looks at its children, signals and progress: children live for minutes
  // to days, and a tenth of a second is well below anything a person notices.
  static constexpr std::chrono::milliseconds kPollInterval{100};

  void say(const std::string& line) const {
    std::fprintf(stderr, "[experiment%s%s] %s\n", opt_.rank_tag.empty() ? "" : " ",
                 opt_.rank_tag.c_str(), line.c_str());
  }

  void fail(size_t i, const std::string& why) {
    ++result_.failed;
    failed_.push_back(i);
    say("FAILED " + runs_[i].label() + ": " + why);
  }
  void left(size_t i) { ++result_.left; }

  std::string log_path(const trainer::GridRun& r) const { return r.dir + "/train.log"; }

  std::vector<std::string> child_argv(const trainer::GridRun& r, bool resume,
                                      double elapsed) const {
    std::vector<std::string> a = {"amorph", "train", "--suite", r.suite};
    const std::vector<std::string> method = trainer::method_train_args(r.method);
    a.insert(a.end(), method.begin(), method.end());
    a.insert(a.end(), {"--seed",       std::to_string(r.seed),
                                  "--steps",      std::to_string(opt_.grid.steps),
                                  "--out",        r.dir,
                                  "--threads",    std::to_string(opt_.threads),
                       "--eval-every", std::to_string(opt_.eval_every)});
    if (resume) a.push_back("--resume");
    if (opt_.minutes > 0) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.4f", std::max(0.0, opt_.minutes - elapsed / 60));
      a.insert(a.end(), {"--max-minutes", buf});
    }
    a.insert(a.end(), opt_.grid.train_args.begin(), opt_.grid.train_args.end());
    return a;
  }

  void start(size_t i, double elapsed) {
    const trainer::GridRun& r = runs_[i];
    std::error_code ec;
    std::filesystem::create_directories(r.dir, ec);
    if (ec) return fail(i, "cannot create " + r.dir + ": " + ec.message());
    // The run's lock: held by its trainer for as long as it lives (inherited across exec), so
    // that a second experiment on the same directory, or a trainer a killed experiment left
    // running, is never joined by another one.
    const std::string lock_path = r.dir + "/run.lock";
    const int lock = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (lock < 0) return fail(i, "cannot open " + lock_path + ": " + std::strerror(errno));
    if (::flock(lock, LOCK_EX | LOCK_NB) != 0) {
      ::close(lock);
      return fail(i, r.dir +
                         " is in use by another process (a trainer still running from an "
                         "earlier experiment, or another experiment on this directory)");
    }
    // Its state now, under the lock (another process may have moved it on since the first look).
    trainer::RunStatus st;
    std::string error;
    if (!trainer::read_run_status(r, opt_.grid.steps, &st, &error)) {
      ::close(lock);
      return fail(i, error);
    }
    if (st.state == trainer::RunState::kFinished) {
      ::close(lock);
      steps_[i] = st.steps;
      ++result_.finished_now;
      return;
    }
    const bool resume = st.state == trainer::RunState::kPartial;
    SpawnOptions so;
    so.program = program_;
    so.argv = child_argv(r, resume, elapsed);
    so.log_path = log_path(r);
    for (const char* const* p = mpi::kLauncherEnvironmentPrefixes; *p; ++p)
      so.drop_env_prefixes.push_back(*p);
    so.term_on_parent_death = opt_.term_on_parent_death;
    so.inherit_fd = lock;
    // A header in the log per invocation, so that its parts can be told apart.
    if (FILE* f = std::fopen(so.log_path.c_str(), "ab")) {
      std::fprintf(f, "\n== amorph experiment, %s: %s\n", trainer::utc_now().c_str(),
                   join(so.argv, " ").c_str());
      std::fclose(f);
    }
    const pid_t pid = spawn_child(so, &error);
    ::close(lock);  // the child holds it now
    if (pid < 0) return fail(i, error);
    steps_[i] = start_steps_[i] = st.steps;
    active_.push_back(Active{i, pid, Clock::now()});
    say("start " + r.label() +
        (resume ? " (resume at " + std::to_string(st.steps) + " steps)" : " (fresh)") + ": log " +
        so.log_path);
  }

  void ended(const Active& a, const ChildExit& how, bool interrupted) {
    const trainer::GridRun& r = runs_[a.index];
    const double seconds = std::chrono::duration<double>(Clock::now() - a.started).count();
    trainer::RunStatus st;
    std::string error;
    const bool status_ok = trainer::read_run_status(r, opt_.grid.steps, &st, &error);
    if (status_ok) steps_[a.index] = std::max(steps_[a.index], st.steps);
    char took[64];
    std::snprintf(took, sizeof took, " in %.1f s", seconds);
    if (how.exited && how.code == 0 && status_ok && st.state == trainer::RunState::kFinished) {
      ++result_.finished_now;
      say("finished " + r.label() + " at " + std::to_string(st.steps) + " steps" + took);
    } else if (how.exited && status_ok &&
               ((interrupted && how.code == 130) || (opt_.minutes > 0 && how.code == 0))) {
      // Stopped by a signal or by --minutes, with its checkpoint: the next invocation resumes it.
      left(a.index);
      say("stopped " + r.label() + " at " + std::to_string(st.steps) + " of " +
          std::to_string(opt_.grid.steps) + " steps" + took + " (resumes next time)");
    } else {
      fail(a.index, "amorph train ended with " + describe(how) + (status_ok ? "" : "; " + error) +
                        ": " + last_words(log_path(r)) + " (log: " + log_path(r) + ")");
    }
    progress_line(true);
  }

  // runs done/running/left, each running run's steps, the steps per second of this invocation
  // and the ETA at that rate.
  void progress_line(bool after_event) {
    int64_t remaining = 0, progressed = 0;
    std::string running;
    for (const Active& a : active_) {
      steps_[a.index] = latest_steps(runs_[a.index].dir, steps_[a.index]);
      running += " " + runs_[a.index].label() + " " + std::to_string(steps_[a.index]) + "/" +
                 std::to_string(opt_.grid.steps);
    }
    for (size_t i = 0; i < runs_.size(); ++i) {
      progressed += steps_[i] - start_steps_[i];
      if (std::find(failed_.begin(), failed_.end(), i) == failed_.end())
        remaining += std::max<int64_t>(0, opt_.grid.steps - steps_[i]);
    }
    const double el = std::chrono::duration<double>(Clock::now() - t0_).count();
    const double rate = progressed / std::max(el, 1e-9);
    const int done = result_.finished_before + result_.finished_now;
    const int left =
        static_cast<int>(runs_.size()) - done - result_.failed - static_cast<int>(active_.size());
    char buf[160];
    std::snprintf(
        buf, sizeof buf, "runs %d done, %zu running, %d left%s |", done, active_.size(), left,
        result_.failed ? (", " + std::to_string(result_.failed) + " failed").c_str() : "");
    std::string line = buf;
    if (!running.empty()) line += running + " |";
    std::snprintf(buf, sizeof buf, " %.1f env steps/s | ETA %s", rate,
                  active_.empty() && left == 0
                      ? "0s"
                      : duration_text(rate > 0 ? remaining / rate : NAN).c_str());
    line += buf;
    if (after_event && active_.empty() && left == 0) return;  // the final line says it
    say(line);
  }

  DriverOptions opt_;
  std::vector<trainer::GridRun> runs_;
  std::string program_;
  std::vector<int64_t> steps_, start_steps_;  // per run: latest seen, at this invocation's start
  std::vector<size_t> queue_, failed_;        // runs to start (grid order), runs that failed
  std::vector<Active> active_;
  DriverResult result_;
  Clock::time_point t0_ = Clock::now();
};

// The options of `amorph train` an experiment passes on: every settable configuration field but
// the two the grid sets (arch, seed), and the run options that belong to each run.
bool passed_field(const trainer::ConfigField& f) {
  return f.settable && f.key != "arch" && f.key != "seed";
}
constexpr const char* kPassedRunOptions[] = {"--config", "--checkpoint-every", "--eval-episodes",
                                             "--keep-policies"};

std::vector<std::string> grid_option_names() {
  return {"--suites",  "--methods", "--seeds",      "--steps",
          "--minutes", "--threads", "--eval-every", "--no-summary"};
}

}  // namespace

int run_experiment(int argc, char** argv) {
  ArgParser args(
      "amorph experiment",
      "Run a grid of training runs, every suite x method x seed, each an ordinary\n"
      "`amorph train` (a child process of this program) in DIR/<suite>/<method>/seed<k>/ with\n"
      "its output in train.log there, J at a time; then write DIR/summary/: learning curves\n"
      "with standard-error bands across seeds per suite and method (curves_<suite>.svg), and\n"
      "the zero-shot table: each run's final policy.amorph on its suite's held-out test bodies\n"
      "and on its training bodies, deterministic episodes, mean and standard error over the\n"
      "seeds (summary.md, zero_shot.csv, runs.csv).",
      "Resumable: a run whose policy already reached --steps is not run again, one with a\n"
      "checkpoint short of it resumes (train --resume), so the same command continues an\n"
      "interrupted grid, and a larger --steps or more seeds extend it. Ctrl-C (SIGINT/SIGTERM)\n"
      "stops every running train at its next safe point with a checkpoint and exits 130 (a\n"
      "second signal aborts them). A run that fails is reported with its log and the others go\n"
      "on; the exit status is 1 when any failed. --minutes stops the grid after M minutes the\n"
      "same way (exit 0; run again to continue).\n"
      "Under mpirun/srun each rank takes the runs i with i % ranks == rank (DIR must be shared)\n"
      "and rank 0 writes the summary once every rank is done; the trainers themselves run\n"
      "alone (without the launcher's environment).\n"
      "Every other option is passed to each `amorph train` (amorph train --help); settings of\n"
      "one architecture are refused when the grid has another, and so is an option a method\n"
      "sets itself (--graph with smp-star). --summary-only --out DIR\n"
      "rebuilds DIR/summary/ from the runs there (the grid of DIR/grid.txt).\n"
      "docs/training.md, \"Experiment grids\", explains the files and the statistics.");
  args.option("--suites", "S,S,...", "suites to train on (amorph morphologies --suites)");
  std::string methods_help = "methods:";
  for (const trainer::GridMethod& m : trainer::grid_methods())
    methods_help += "\n      " + m.name + std::string(std::max<size_t>(1, 28 - m.name.size()), ' ') +
                    m.description;
  args.option("--methods", "M,M,...", methods_help, "transformer");
  args.option("--seeds", "K,K,...", "training seeds (distinct integers >= 0)", "1,2,3");
  args.option("--steps", "N", "total env steps of every run (train --steps)");
  args.option("--out", "DIR", "the experiment directory", "", true);
  args.option("--jobs", "J", "runs at a time (on this machine, or per MPI rank)", "1");
  args.option("--threads", "T", "learner threads per run (default: max(1, cores / J))");
  args.option("--minutes", "M", "stop the grid after M minutes, resumable (0: no limit)", "0");
  args.option("--eval-every", "K",
              "deterministic evaluations of each run every K steps, for the curves (default: "
              "steps / " +
                  std::to_string(trainer::kEvalPointsPerRun) + "; 0: none)");
  args.option("--progress-seconds", "S",
              "progress line interval (0: only when a run starts or ends)", "30");
  args.flag("--summary-only", "only rebuild DIR/summary/ from the runs in DIR");
  args.flag("--no-summary", "run the grid but do not write the summary");
  args.option("--summary-episodes", "K",
              "deterministic episodes per body and run in the summary (the paper: 100)", "10");
  args.option("--summary-figures", "NAME=M,M;...",
              "extra curve pictures of some methods each, e.g. graphs=smp,smp-star,smp-line");
  args.option("--summary-seed", "S", "reset-noise seed of those episodes (amorph eval --seed)",
              "1");
  args.option("--config", "paper|small", "network and learning-rate preset (train --config)");
  args.option("--checkpoint-every", "K", "steps between each run's checkpoints (train's default)");
  args.option("--eval-episodes", "E", "episodes per env and evaluation (train's default)");
  args.option("--keep-policies", "0|1",
              "keep every checkpoint's policy in each run's policies/ (train --keep-policies)");
  const std::vector<trainer::ConfigField> fields = trainer::all_config_fields();
  for (const trainer::ConfigField& f : fields) {
    if (!passed_field(f)) continue;
    const bool is_bool = f.kind == trainer::ConfigField::Kind::kBool;
    args.option(dashed(f.key), is_bool ? "0|1" : "V", f.help + " (passed to train)");
  }
  if (!args.parse(argc, argv)) return args.exit_code();

  const std::string out = args.str("--out");
  const long long jobs = args.integer("--jobs");
  const long long summary_episodes = args.integer("--summary-episodes");
  const long long summary_seed = args.integer("--summary-seed");
  const double progress_seconds = args.number("--progress-seconds");
  if (args.failed()) return 2;
  if (jobs < 1 || jobs > 1024) return args.usage_error("--jobs must be in 1..1024");
  if (summary_episodes < 1 || summary_episodes > 100000)
    return args.usage_error("--summary-episodes must be in 1..1e5");
  if (summary_seed < 0) return args.usage_error("--summary-seed must be >= 0");
  if (progress_seconds < 0) return args.usage_error("--progress-seconds must be >= 0");
  const bool summary_only = args.set("--summary-only");
  const int cores = usable_cores();

  trainer::SummaryOptions summary;
  summary.episodes = static_cast<int>(summary_episodes);
  summary.seed = static_cast<uint64_t>(summary_seed);
  if (args.has("--summary-figures"))
    if (std::string why = trainer::parse_summary_figures(args.str("--summary-figures"),
                                                         &summary.figures);
        !why.empty())
      return args.usage_error("--summary-figures: " + why);
  summary.threads = cores;  // the grid is done by then: every core is free for the evaluations
  summary.progress = [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); };

  // The process group: the MPI world under mpirun/srun, else this process alone.
  std::unique_ptr<nn::Collective> world;
#ifdef AMORPH_HAVE_MPI
  {
    std::string error;
    world = mpi::join_launched_world(&error);
    if (!world && mpi::launched_by_mpi()) {
      std::fprintf(stderr, "amorph experiment: MPI: %s\n", error.c_str());
      return 1;
    }
  }
#else
  if (mpi::launched_by_mpi()) {
    std::fprintf(stderr,
                 "amorph experiment: started by an MPI launcher, but this build has no MPI "
                 "(configure with -DAMORPH_WITH_MPI=ON); every rank would run the whole grid\n");
    return 2;
  }
#endif
  const int rank = world ? world->rank() : 0;

  if (summary_only) {
    // Everything that shapes the grid or its runs is DIR/grid.txt's and the runs' own.
    std::vector<std::string> grid_options = grid_option_names();
    grid_options.insert(grid_options.end(), std::begin(kPassedRunOptions),
                        std::end(kPassedRunOptions));
    for (const trainer::ConfigField& f : fields)
      if (passed_field(f)) grid_options.push_back(dashed(f.key));
    for (const std::string& name : grid_options)
      if (args.has(name))
        return args.usage_error("--summary-only takes the grid from " +
                                trainer::grid_file_path(out) + "; " + name +
                                " does not go with it");
    trainer::GridSpec grid;
    std::string error;
    if (!trainer::read_grid_file(out, &grid, &error)) {
      std::fprintf(stderr, "amorph experiment: %s\n", error.c_str());
      return 1;
    }
    if (rank != 0) return 0;  // rank 0 writes the summary
    trainer::SummaryResult result;
    if (!trainer::write_summary(grid, out, summary, &result, &error)) {
      std::fprintf(stderr, "amorph experiment: summary: %s\n", error.c_str());
      return 1;
    }
    for (const std::string& e : result.errors)
      std::fprintf(stderr, "amorph experiment: summary: left out %s\n", e.c_str());
    const size_t total = grid.suites.size() * grid.methods.size() * grid.seeds.size();
    std::fprintf(stderr,
                 "amorph experiment: summary of %zu finished runs (%zu not finished) in "
                 "%s/summary\n",
                 total - result.missing.size(), result.missing.size(), out.c_str());
    return result.errors.empty() ? 0 : 1;
  }

  // The grid.
  trainer::GridSpec grid;
  if (!args.has("--suites")) return args.usage_error("give --suites S,... (or --summary-only)");
  if (!args.has("--steps")) return args.usage_error("give --steps N (or --summary-only)");
  grid.suites = args.string_list("--suites");
  grid.methods = args.string_list("--methods");
  const std::vector<long long> seeds = args.integer_list("--seeds");
  const long long steps = args.integer("--steps");
  const double minutes = args.number("--minutes");
  if (args.failed()) return 2;
  for (long long s : seeds) {
    if (s < 0) return args.usage_error("--seeds: " + std::to_string(s) + " is negative");
    grid.seeds.push_back(static_cast<uint64_t>(s));
  }
  grid.steps = steps;
  if (std::string why = trainer::check_grid(grid); !why.empty()) return args.usage_error(why);
  if (minutes < 0) return args.usage_error("--minutes must be >= 0");
  long long threads =
      static_cast<long long>(trainer::threads_per_job(cores, static_cast<int>(jobs)));
  if (args.has("--threads")) threads = args.integer("--threads");
  long long eval_every = trainer::default_eval_every(steps);
  if (args.has("--eval-every")) eval_every = args.integer("--eval-every");
  if (args.failed()) return 2;
  if (threads < 1 || threads > 256) return args.usage_error("--threads must be in 1..256");
  if (eval_every < 0) return args.usage_error("--eval-every must be >= 0");

  // The options passed to every train, checked here against each method's preset so that a bad
  // value or another architecture's setting is refused before any run starts.
  for (const char* name : kPassedRunOptions)
    if (args.has(name)) grid.train_args.insert(grid.train_args.end(), {name, args.str(name)});
  for (const trainer::ConfigField& f : fields)
    if (passed_field(f) && args.has(dashed(f.key)))
      grid.train_args.insert(grid.train_args.end(), {dashed(f.key), args.str(dashed(f.key))});
  const std::string preset_name = args.has("--config") ? args.str("--config") : "paper";
  if (std::string why = trainer::check_grid(grid); !why.empty()) return args.usage_error(why);
  for (const std::string& name : grid.methods) {
    const trainer::GridMethod& method = *trainer::find_grid_method(name);  // checked above
    std::optional<trainer::TrainConfig> preset = trainer::preset_config(preset_name, method.arch);
    if (!preset)
      return args.usage_error("--config '" + preset_name + "' is not one of " +
                              join(trainer::preset_names()));
    for (const auto& [key, value] : method.settings)
      if (std::string why = trainer::set_field(*preset, key, value); !why.empty())
        return args.usage_error("the method " + name + ": " + key + " " + value + ": " + why);
    for (const trainer::ConfigField& f : fields) {
      if (!passed_field(f) || !args.has(dashed(f.key))) continue;
      if (std::string why = trainer::set_field(*preset, f.key, args.str(dashed(f.key)));
          !why.empty())
        return args.usage_error(dashed(f.key) + " (for the method " + name + "): " + why);
    }
  }
  const bool bad_checkpoints =
      args.has("--checkpoint-every") && args.integer("--checkpoint-every") < 0;
  const bool bad_episodes = args.has("--eval-episodes") && args.integer("--eval-episodes") < 1;
  const bool bad_keep = args.has("--keep-policies") && args.integer("--keep-policies") != 0 &&
                        args.integer("--keep-policies") != 1;
  if (args.failed()) return 2;
  if (bad_checkpoints) return args.usage_error("--checkpoint-every must be >= 0");
  if (bad_episodes) return args.usage_error("--eval-episodes must be >= 1");
  if (bad_keep) return args.usage_error("--keep-policies must be 0 or 1");

  // Rank 0 records the grid (for --summary-only, and so that DIR says what it holds).
  if (rank == 0) {
    std::string error;
    if (!trainer::write_grid_file(out, grid, &error)) {
      std::fprintf(stderr, "amorph experiment: %s\n", error.c_str());
      return 1;
    }
  }

  DriverOptions d;
  d.grid = grid;
  d.out = out;
  d.jobs = static_cast<int>(jobs);
  d.threads = static_cast<int>(threads);
  d.eval_every = eval_every;
  d.minutes = minutes;
  d.progress_seconds = progress_seconds;
  if (world && world->size() > 1)
    d.rank_tag = std::to_string(world->rank()) + "/" + std::to_string(world->size());
  // An MPI launcher may kill a rank after signalling it (tearing the job down): its trainers have
  // had their one signal by then, and a second one from the parent's death would abort them
  // without a checkpoint.
  d.term_on_parent_death = !mpi::launched_by_mpi();

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  const std::vector<trainer::GridRun> all = trainer::grid_runs(grid, out);
  GridDriver driver(d, trainer::runs_for_rank(all, world.get()));
  const Clock::time_point t0 = Clock::now();
  const DriverResult r = driver.run();
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  std::fprintf(stderr,
               "[experiment%s%s] %d runs: %d finished (%d before this invocation), %d failed, %d "
               "left, in %s\n",
               d.rank_tag.empty() ? "" : " ", d.rank_tag.c_str(),
               r.finished_before + r.finished_now + r.failed + r.left,
               r.finished_before + r.finished_now, r.finished_before, r.failed, r.left,
               duration_text(seconds).c_str());

  // Every rank's outcome, agreed (max also waits for the slowest rank): interrupted, then failed.
  int code = r.interrupted ? 130 : r.failed > 0 ? 1 : 0;
  if (world) code = world->max(code);
  signal(SIGINT, SIG_DFL);
  signal(SIGTERM, SIG_DFL);
  if (code == 130) {
    if (rank == 0)
      std::fprintf(stderr, "amorph experiment: interrupted; the same command resumes the grid\n");
    return 130;
  }
  if (r.left > 0)  // --minutes ran out before the grid did
    std::fprintf(stderr,
                 "amorph experiment: the time budget is spent with %d runs left; the same "
                 "command continues the grid\n",
                 r.left);
  if (rank != 0 || args.set("--no-summary")) return code;
  trainer::SummaryResult result;
  std::string error;
  if (!trainer::write_summary(grid, out, summary, &result, &error)) {
    std::fprintf(stderr, "amorph experiment: summary: %s\n", error.c_str());
    return 1;
  }
  for (const std::string& e : result.errors)
    std::fprintf(stderr, "amorph experiment: summary: left out %s\n", e.c_str());
  if (!result.errors.empty()) code = 1;
  std::fprintf(stderr,
               "amorph experiment: summary in %s/summary (summary.md, zero_shot.csv, "
               "runs.csv, curves_<suite>[_minutes].svg)%s\n",
               out.c_str(),
               result.missing.empty() ? "" : "; runs not finished are listed in summary.md");
  if (code == 1) std::fprintf(stderr, "amorph experiment: some runs failed (see above)\n");
  return code;
}

}  // namespace amorph::cli
