#include "amorph/trainer/run.h"

#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <limits>

#include "amorph/policy.h"
#include "amorph/policy_writer.h"
#include "amorph/trainer/evaluate.h"
#include "amorph/trainer/metrics.h"
#include "binary_io.h"

namespace amorph::trainer {

namespace {

using Clock = std::chrono::steady_clock;

double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string duration_text(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  char buf[32];
  const long t = static_cast<long>(s + 0.5);
  if (t >= 3600) std::snprintf(buf, sizeof buf, "%ldh%02ldm", t / 3600, (t % 3600) / 60);
  else if (t >= 60) std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  else std::snprintf(buf, sizeof buf, "%lds", t);
  return buf;
}

// Seeds of the deterministic evaluations: apart from every training stream.
constexpr uint64_t kEvalStream = 7000;

}  // namespace

const char* to_string(RunEnd e) noexcept {
  switch (e) {
    case RunEnd::kFinished: return "finished";
    case RunEnd::kTimeLimit: return "time_limit";
    case RunEnd::kInterrupted: return "interrupted";
    case RunEnd::kDiverged: return "diverged";
    case RunEnd::kFailed: return "failed";
  }
  return "unknown";
}

std::string checkpoint_path(const std::string& d) { return d + "/checkpoint.ckpt"; }
std::string policy_path(const std::string& d) { return d + "/policy.amorph"; }
std::string metrics_path(const std::string& d) { return d + "/metrics.csv"; }
std::string eval_path(const std::string& d) { return d + "/eval.csv"; }
std::string curve_path(const std::string& d) { return d + "/learning_curve.svg"; }
std::string best_policy_path(const std::string& d) { return d + "/best_policy.amorph"; }
// A kept policy: policies/policy_<total steps, 12 digits>.amorph, so that names sort by steps.
constexpr char kKeptPrefix[] = "policy_";
constexpr char kKeptSuffix[] = ".amorph";
constexpr size_t kKeptDigits = 12;
std::string kept_policies_dir(const std::string& d) { return d + "/policies"; }
std::string kept_policy_path(const std::string& d, int64_t steps) {
  char name[48];
  std::snprintf(name, sizeof name, "%s%0*lld%s", kKeptPrefix, static_cast<int>(kKeptDigits),
                static_cast<long long>(steps), kKeptSuffix);
  return kept_policies_dir(d) + "/" + name;
}
bool is_kept_policy_name(const std::string& name) {
  const std::string prefix = kKeptPrefix, suffix = kKeptSuffix;
  if (name.size() != prefix.size() + kKeptDigits + suffix.size()) return false;
  const std::string digits = name.substr(prefix.size(), kKeptDigits);
  return name.compare(0, prefix.size(), prefix) == 0 &&
         name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0 &&
         digits.find_first_not_of("0123456789") == std::string::npos;
}

bool write_file_atomic(const std::string& path, const std::string& content, std::string* error) {
  return io::write_file_atomic(path, content.data(), content.size(), error);
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

RunResult run_training(const TrainConfig& config, const RunOptions& opt) {
  RunResult res;
  const Clock::time_point t0 = Clock::now();
  auto fail = [&](TrainError e, const std::string& msg) {
    res.end = RunEnd::kFailed;
    res.error = e;
    res.message = msg;
    res.seconds = since(t0);
    return res;
  };
  // Rank 0 writes the run's files, evaluates and speaks; the others compute alongside.
  nn::Collective* group = opt.group;
  const bool writer = !group || group->rank() == 0;
  auto say = [&](const std::string& line) {
    if (opt.progress && writer) opt.progress(line);
  };
  // After a step only the writer could fail at: every rank learns whether it did.
  auto all_ok = [&](bool ok) { return group ? group->max(ok ? 0 : 1) == 0 : ok; };
  const std::string writer_failed = "rank 0 could not write the run's files (its output says why)";
  if (opt.out_dir.empty()) return fail(TrainError::kBadConfig, "no output directory");
  if (opt.steps < 1) return fail(TrainError::kBadConfig, "steps must be >= 1");
  std::error_code ec;
  if (writer) std::filesystem::create_directories(opt.out_dir, ec);
  if (!all_ok(!ec))
    return fail(TrainError::kIo, writer ? "cannot create " + opt.out_dir + ": " + ec.message()
                                        : writer_failed);
  const std::string ckpt = checkpoint_path(opt.out_dir);
  // What an earlier run killed mid-write left (a checkpoint's can be close to a gigabyte).
  std::vector<std::string> run_files;
  for (const std::string& path :
       {ckpt, policy_path(opt.out_dir), best_policy_path(opt.out_dir), metrics_path(opt.out_dir),
        eval_path(opt.out_dir), curve_path(opt.out_dir), opt.out_dir + "/config.json"})
    run_files.push_back(std::filesystem::path(path).filename().string());
  auto is_run_file = [&](const std::string& name) {
    return std::find(run_files.begin(), run_files.end(), name) != run_files.end();
  };
  const int stale = !writer ? 0
                            : io::remove_stale_temporaries(opt.out_dir, is_run_file) +
                                  io::remove_stale_temporaries(kept_policies_dir(opt.out_dir),
                                                               is_kept_policy_name);
  if (stale > 0)
    say("[train] removed " + std::to_string(stale) + " stale temporary file" +
        (stale == 1 ? "" : "s") + " left by a killed run");

  TrainerResult made;
  if (opt.resume) {
    made = Trainer::load(ckpt, config, opt.threads, group);
    if (made.error == TrainError::kNoCheckpoint)
      made.message = "--resume: there is no checkpoint to continue (" + made.message + ")";
  } else {
    const bool taken = writer && std::filesystem::exists(ckpt);
    if (!all_ok(!taken))
      return fail(TrainError::kBadConfig,
                  opt.out_dir + " already holds a run (" + ckpt +
                      "); pass --resume to continue it, or choose another output directory");
    made = Trainer::create(config, opt.threads, group);
  }
  if (!made.ok()) return fail(made.error, made.message);
  Trainer& trainer = *made.trainer;

  std::string error;
  MetricsLog metrics;
  EvalLog evals;
  const bool opened =
      !writer ||
      (metrics.open(metrics_path(opt.out_dir), opt.resume, trainer.counters().rounds, &error) &&
       evals.open(eval_path(opt.out_dir), opt.resume, trainer.counters().rounds, &error) &&
       (!opt.on_start || opt.on_start(trainer, &error)));
  if (!all_ok(opened)) return fail(TrainError::kIo, writer ? error : writer_failed);

  const Counters start = trainer.counters();
  const int n = trainer.num_envs();
  std::string title = "amorph train (" + trainer.config().preset + ", seed " +
                      std::to_string(trainer.config().seed) + ")";

  // keep_policies: the actor as policies/policy_<total steps>.amorph (the untrained one at 0).
  auto keep_policy = [&](const std::vector<uint8_t>& policy) -> bool {
    const std::string kept = kept_policy_path(opt.out_dir, trainer.counters().total_steps);
    const std::filesystem::path folder = std::filesystem::path(kept).parent_path();
    std::error_code made_ec;
    std::filesystem::create_directories(folder, made_ec);
    if (made_ec) {
      error = "cannot create " + folder.string() + ": " + made_ec.message();
      return false;
    }
    return write_policy_file(kept, policy, &error);
  };
  // A fresh run keeps its untrained actor too: where the attention masks start from.
  const bool kept_start =
      !writer || opt.resume || !opt.keep_policies ||
      keep_policy(trainer.export_actor(utc_now(), opt.program_version));
  if (!all_ok(kept_start)) return fail(TrainError::kIo, writer ? error : writer_failed);

  // The files a checkpoint writes, in the order that keeps them consistent: the policy and the
  // picture first, then the state (a crash between them leaves the previous state, which the
  // metrics rows after it are trimmed back to on resume).
  auto write_outputs = [&](bool with_state) -> bool {
    if (with_state) trainer.gather_for_save();  // every rank: the optimiser's moments
    if (!writer) return true;
    const std::vector<uint8_t> policy = trainer.export_actor(utc_now(), opt.program_version);
    const std::string svg = learning_curve_svg(metrics.rows(), &evals.rows(), title);
    if (!write_policy_file(policy_path(opt.out_dir), policy, &error) ||
        !io::write_file_atomic(curve_path(opt.out_dir), svg.data(), svg.size(), &error))
      return false;
    if (with_state && opt.keep_policies && !keep_policy(policy)) return false;
    return !with_state || trainer.save(ckpt, &error);
  };

  auto progress_line = [&](const char* what) {
    const Counters& c = trainer.counters();
    const double el = since(t0);
    const double sps = (c.total_steps - start.total_steps) / std::max(el, 1e-9);
    const double ups = (c.updates - start.updates) / std::max(el, 1e-9);
    // No rate before the first steps of this process (a resumed run's first line): "ETA ?",
    // unless the time limit bounds it.
    double eta = sps > 0 ? std::max(0.0, (opt.steps - c.total_steps) / sps) : NAN;
    const bool time_bound = opt.max_minutes > 0 && !(eta < opt.max_minutes * 60 - el);
    if (time_bound) eta = std::max(0.0, opt.max_minutes * 60 - el);
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "[train] %s round %lld | steps %lld/%lld (%.1f%%)%s | %.1f updates/s | %.1f "
                  "env steps/s | ETA %s%s |",
                  what, static_cast<long long>(trainer.last_round().round),
                  static_cast<long long>(c.total_steps), static_cast<long long>(opt.steps),
                  100.0 * c.total_steps / opt.steps, trainer.random_phase() ? " random" : "", ups,
                  sps, duration_text(eta).c_str(), time_bound ? " (time limit)" : "");
    std::string line = buf;
    if (c.skipped_updates > 0) line += " " + std::to_string(c.skipped_updates) + " skipped |";
    // The last round's mean losses over all its TD3 iterations (every env's), once it had any.
    double critic_sum = 0, actor_sum = 0;
    int64_t updates = 0, actor_updates = 0;
    for (const EnvRoundStats& e : trainer.last_round().envs) {
      critic_sum += e.critic_loss_sum;
      actor_sum += e.actor_loss_sum;
      updates += e.updates;
      actor_updates += e.actor_updates;
    }
    if (updates > 0) {
      std::snprintf(buf, sizeof buf, " loss critic %.4g actor %.4g |", critic_sum / updates,
                    actor_updates > 0 ? actor_sum / actor_updates : 0.0);
      line += buf;
    }
    for (int i = 0; i < n && i < static_cast<int>(trainer.last_round().envs.size()); ++i) {
      std::snprintf(buf, sizeof buf, " %s %.1f", trainer.env_names()[i].c_str(),
                    trainer.last_round().envs[i].first_return);
      line += buf;
    }
    say(line);
  };

  // Asked at every safe point; also prints a progress line now and then inside long updates.
  RunEnd stop_reason = RunEnd::kFinished;
  Clock::time_point last_progress = Clock::now();
  auto should_stop = [&]() {
    if (opt.stop && opt.stop->load() != 0) {
      stop_reason = RunEnd::kInterrupted;
      return true;
    }
    if (opt.max_minutes > 0 && since(t0) > opt.max_minutes * 60) {
      stop_reason = RunEnd::kTimeLimit;
      return true;
    }
    if (opt.progress_seconds > 0 && since(last_progress) > opt.progress_seconds) {
      last_progress = Clock::now();
      progress_line("updating");
    }
    return false;
  };

  // The best evaluation so far (mean over the envs); a resumed run picks up from its rows.
  double best_eval = -std::numeric_limits<double>::infinity();
  if (std::filesystem::exists(best_policy_path(opt.out_dir)))
    for (const RunCurvePoint& p : run_eval_curve(RunLogs{"", {}, evals.rows()}))
      best_eval = std::max(best_eval, p.mean_return);

  auto evaluate_all = [&]() -> bool {
    if (!writer) return true;
    const std::vector<uint8_t> bytes = trainer.export_actor(utc_now(), opt.program_version);
    LoadResult loaded = Policy::load_buffer(bytes.data(), bytes.size());
    if (!loaded.ok()) {
      error = "the exported actor does not load: " + loaded.message;
      return false;
    }
    std::vector<EvalRow> rows;
    std::string line = "[eval]";
    double sum = 0;
    for (int i = 0; i < n; ++i) {
      EvalStats st;
      if (!evaluate_policy(loaded.policy, trainer.morphology(i), opt.eval_episodes,
                           derive_seed(trainer.config().seed, kEvalStream + i),
                           trainer.config().env_options, &st, &error))
        return false;
      rows.push_back(EvalRow{trainer.counters().rounds, trainer.counters().total_steps,
                             trainer.env_names()[i], opt.eval_episodes, st.mean_return(),
                             st.stderr_return(), st.mean_length()});
      char buf[160];
      std::snprintf(buf, sizeof buf, " %s %.1f+-%.1f (len %.0f)", trainer.env_names()[i].c_str(),
                    st.mean_return(), st.stderr_return(), st.mean_length());
      line += buf;
      sum += st.mean_return();
    }
    if (sum / n > best_eval) {
      if (!write_policy_file(best_policy_path(opt.out_dir), bytes, &error)) return false;
      best_eval = sum / n;
      char buf[96];
      std::snprintf(buf, sizeof buf, " | best so far (mean %.1f): best_policy.amorph", best_eval);
      line += buf;
    }
    say(line);
    return evals.append(rows, &error);
  };

  int64_t last_checkpoint = trainer.counters().total_steps;
  int64_t last_eval = opt.eval_every > 0 ? trainer.counters().total_steps / opt.eval_every : 0;
  say(std::string("[train] ") + (opt.resume ? "resumed" : "started") + ": " +
      std::to_string(n) + " envs, " + std::to_string(trainer.counters().total_steps) +
      " steps done, target " + std::to_string(opt.steps) + ", " +
      std::to_string(trainer.threads()) + " threads" +
      (group ? " x " + std::to_string(group->size()) + " ranks (" +
                   std::to_string(trainer.learner().chunks()) + " chunks)"
             : ""));

  for (;;) {
    if (!trainer.inside_round() && trainer.counters().total_steps >= opt.steps) {
      stop_reason = RunEnd::kFinished;
      break;
    }
    const Trainer::Outcome out = trainer.advance(should_stop);
    if (out == Trainer::Outcome::kDiverged) {
      res.end = RunEnd::kDiverged;
      res.message = "training diverged in round " + std::to_string(trainer.last_round().round) +
                    " (" + trainer.divergence() + "); the last checkpoint (step " +
                    std::to_string(last_checkpoint) + ") is kept";
      res.counters = trainer.counters();
      res.seconds = since(t0);
      return res;
    }
    if (out == Trainer::Outcome::kStopped) {
      // Stopped because some rank asked: every rank reports the same reason (an interrupt
      // over a time limit).
      if (group)
        stop_reason = static_cast<RunEnd>(group->max(static_cast<int>(stop_reason)));
      break;
    }
    // A round is done: its metrics, then whatever is due.
    const RoundStats& r = trainer.last_round();
    std::vector<MetricsRow> rows;
    for (int i = 0; i < n; ++i) {
      const EnvRoundStats& e = r.envs[i];
      rows.push_back(MetricsRow{r.round, trainer.counters().total_steps, trainer.env_names()[i],
                                e.first_return, e.first_length, e.counted_length, e.transitions,
                                e.critic_loss(), e.actor_loss(), e.updates, r.random_phase,
                                trainer.train_seconds()});
    }
    if (!all_ok(!writer || metrics.append(rows, &error)))
      return fail(TrainError::kIo, writer ? error : writer_failed);
    last_progress = Clock::now();
    progress_line("done");
    const int64_t total = trainer.counters().total_steps;
    if (opt.eval_every > 0 && total / opt.eval_every > last_eval) {
      last_eval = total / opt.eval_every;
      if (!all_ok(evaluate_all())) return fail(TrainError::kIo, writer ? error : writer_failed);
    }
    if (opt.checkpoint_every > 0 && total - last_checkpoint >= opt.checkpoint_every) {
      if (!all_ok(write_outputs(true)))
        return fail(TrainError::kIo, writer ? error : writer_failed);
      last_checkpoint = total;
      say("[train] checkpoint at step " + std::to_string(total) + " in " + opt.out_dir);
    }
  }
  if (!all_ok(write_outputs(true))) return fail(TrainError::kIo, writer ? error : writer_failed);
  res.end = stop_reason;
  res.counters = trainer.counters();
  res.seconds = since(t0);
  res.steps_this_run = res.counters.total_steps - start.total_steps;
  res.updates_this_run = res.counters.updates - start.updates;
  res.collect_seconds = trainer.collect_seconds();
  say("[train] " + std::string(to_string(stop_reason)) + " at step " +
      std::to_string(res.counters.total_steps) + (trainer.inside_round() ? " (inside round " +
      std::to_string(trainer.last_round().round) + ")" : "") + "; checkpoint " + ckpt);
  return res;
}

}  // namespace amorph::trainer
