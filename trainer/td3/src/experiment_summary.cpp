// The experiment summary (experiment.h): the final policies on their suites' bodies, the
// statistics across seeds, the curves with standard-error bands, and OUT/summary/'s files.
#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "amorph/policy.h"
#include "amorph/sim/morphology.h"
#include "amorph/trainer/evaluate.h"
#include "amorph/trainer/experiment.h"
#include "amorph/trainer/run.h"
#include "amorph/trainer/trainer.h"
#include "csv_table.h"
#include "svg_plot.h"

namespace amorph::trainer {

namespace {

std::string read_text(const std::string& path, bool* ok) {
  std::ifstream in(path);
  *ok = static_cast<bool>(in);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// ---- evaluation of one run's final policy --------------------------------------------------

using Clock = std::chrono::steady_clock;

std::string final_eval_path(const GridRun& run) { return run.dir + "/final_eval.csv"; }

// The bodies a run's final policy is scored on: its suite's held-out ones, then its training ones.
std::vector<std::pair<std::string, std::string>> summary_bodies(const std::string& suite) {
  std::vector<std::pair<std::string, std::string>> bodies;
  const std::vector<std::string> test = sim::suite_morphologies(suite, sim::Split::kTest).value();
  const std::vector<std::string> train = sim::suite_morphologies(suite, sim::Split::kTrain).value();
  for (const std::string& env : test) bodies.emplace_back("test", env);
  for (const std::string& env : train) bodies.emplace_back("train", env);
  return bodies;
}

// The rows of final_eval.csv when they are exactly these evaluations of this policy file.
bool cached_rows(const GridRun& run, const PolicyMetadata& meta, const SummaryOptions& opt,
                 std::vector<RunEvalRow>* rows) {
  bool ok = false;
  const std::string text = read_text(final_eval_path(run), &ok);
  std::string error;
  if (!ok || !parse_table_csv(text, rows, &error)) return false;
  const auto bodies = summary_bodies(run.suite);
  if (rows->size() != bodies.size()) return false;
  for (size_t i = 0; i < rows->size(); ++i) {
    const RunEvalRow& r = (*rows)[i];
    if (r.suite != run.suite || r.method != run.method || r.seed != run.seed ||
        r.split != bodies[i].first || r.env != bodies[i].second || r.episodes != opt.episodes ||
        r.eval_seed != opt.seed || r.training_steps != static_cast<int64_t>(meta.training_steps) ||
        r.policy_utc != meta.created_utc)
      return false;
  }
  return true;
}

// Every body of the run's suite under its final policy; *cached says final_eval.csv had them.
bool evaluate_run(const GridRun& run, const SummaryOptions& opt, std::vector<RunEvalRow>* rows,
                  bool* cached, std::string* error) {
  LoadResult loaded = Policy::load_file(policy_path(run.dir));
  if (!loaded.ok()) {
    *error = run.label() + ": " + policy_path(run.dir) + ": " + loaded.message;
    return false;
  }
  const PolicyMetadata& meta = loaded.policy->metadata();
  *cached = cached_rows(run, meta, opt, rows);
  if (*cached) return true;
  // The run's own time limit and env options (the checkpoint holds its configuration), so the
  // policy is scored on the task it learned, as `amorph eval` with the run's flags would.
  TrainConfig config;
  if (read_checkpoint_config(checkpoint_path(run.dir), &config, error) != TrainError::kNone) {
    *error = run.label() + ": " + *error;
    return false;
  }
  rows->clear();
  for (const auto& [split, env] : summary_bodies(run.suite)) {
    std::optional<sim::Morphology> m = sim::resolve_morphology(env, error);
    if (!m) {
      *error = run.label() + ": " + env + ": " + *error;
      return false;
    }
    m->rules.max_episode_steps = config.max_episode_steps;
    EvalStats st;
    if (!evaluate_policy(loaded.policy, *m, opt.episodes, opt.seed, config.env_options, &st,
                         error)) {
      *error = run.label() + ": " + *error;
      return false;
    }
    RunEvalRow r;
    r.suite = run.suite;
    r.method = run.method;
    r.seed = run.seed;
    r.split = split;
    r.env = env;
    r.episodes = opt.episodes;
    r.eval_seed = opt.seed;
    r.max_episode_steps = config.max_episode_steps;
    r.mean_return = st.mean_return();
    r.stderr_return = st.stderr_return();
    r.mean_length = st.mean_length();
    r.training_steps = static_cast<int64_t>(meta.training_steps);
    r.policy_utc = meta.created_utc;
    rows->push_back(r);
  }
  // The rows as final_eval.csv holds them (9 significant digits, as amorph eval prints), so
  // that a summary from fresh evaluations and one from the cache are the same numbers.
  const std::string text = table_csv(*rows);
  if (!parse_table_csv(text, rows, error)) {
    *error = run.label() + ": " + *error;
    return false;
  }
  return write_file_atomic(final_eval_path(run), text, error);
}

// ---- the Markdown ---------------------------------------------------------------------------

std::string join(const std::vector<std::string>& v, const char* sep) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? sep : "") + v[i];
  return s;
}

// The curves' pictures: against env steps (what the paper plots) and against wall-clock minutes.
std::string curve_file(const std::string& suite, CurveAxis axis = CurveAxis::kEnvSteps,
                       const std::string& figure = "") {
  return "curves_" + suite + (figure.empty() ? "" : "_" + figure) +
         (axis == CurveAxis::kWallMinutes ? "_minutes" : "") + ".svg";
}

// Per method, the mean over seeds of each seed's mean over the bodies of one split (the paper's
// "average multi-task return" for the training split), and its standard error across seeds.
bool split_mean(const std::vector<RunEvalRow>& runs, const std::string& suite,
                const std::string& method, const std::string& split, SummaryRow* out) {
  std::map<uint64_t, std::pair<double, int>> per_seed;  // seed -> sum, bodies
  for (const RunEvalRow& r : runs)
    if (r.suite == suite && r.method == method && r.split == split) {
      per_seed[r.seed].first += r.mean_return;
      ++per_seed[r.seed].second;
    }
  if (per_seed.empty()) return false;
  std::vector<double> means;
  for (const auto& [seed, sum] : per_seed) means.push_back(sum.first / sum.second);
  out->seeds = static_cast<int>(means.size());
  mean_and_stderr(means, &out->mean_return, &out->stderr_return);
  return true;
}

// Mean +- s.e. with a precision that suits returns (hundreds to thousands).
std::string cell(const SummaryRow& r) {
  char buf[64];
  if (r.seeds > 1)
    std::snprintf(buf, sizeof buf, "%.1f ± %.1f", r.mean_return, r.stderr_return);
  else
    std::snprintf(buf, sizeof buf, "%.1f", r.mean_return);
  return buf;
}

std::string summary_markdown(const GridSpec& grid, const SummaryOptions& opt,
                             const SummaryResult& res) {
  std::vector<std::string> seeds;
  for (uint64_t s : grid.seeds) seeds.push_back(std::to_string(s));
  std::ostringstream md;
  md << "# Experiment summary\n\n"
     << "Grid: suites " << join(grid.suites, ", ") << "; methods " << join(grid.methods, ", ")
     << "; seeds " << join(seeds, ", ") << "; " << grid.steps << " env steps per run. Written "
     << utc_now() << " by `amorph experiment`.\n\n"
     << "Each finished run's final policy (`policy.amorph`, the actor at the end of training, "
        "as the paper scores its trained models) runs "
     << opt.episodes << " deterministic episodes per body (reset-noise seed " << opt.seed
     << ", the same for every policy); a cell is the mean over seeds of each seed's mean "
        "return, ± the standard error across seeds (no ± with one seed). "
        "`zero-shot` bodies are the suite's held-out test split, never trained on. Numbers: "
        "`zero_shot.csv` (per body and method) and `runs.csv` (per run).\n";
  for (const std::string& suite : grid.suites) {
    md << "\n## " << suite << "\n\n![" << suite << ": learning curves across seeds]("
       << curve_file(suite) << ")\n\nAgainst wall-clock minutes: ["
       << curve_file(suite, CurveAxis::kWallMinutes) << "]("
       << curve_file(suite, CurveAxis::kWallMinutes) << ").";
    for (const SummaryFigure& f : opt.figures)
      md << " " << f.name << ": [" << curve_file(suite, CurveAxis::kEnvSteps, f.name) << "]("
         << curve_file(suite, CurveAxis::kEnvSteps, f.name) << ").";
    md << "\n\n";
    // Seeds per method, from any of its rows (every body of a run is scored together).
    std::map<std::string, int> seeds_of;
    for (const SummaryRow& r : res.rows)
      if (r.suite == suite) seeds_of[r.method] = r.seeds;
    md << "| body | split |";
    for (const std::string& a : grid.methods)
      md << " " << a << " (" << seeds_of[a] << (seeds_of[a] == 1 ? " seed" : " seeds") << ") |";
    md << "\n|---|---|";
    for (size_t i = 0; i < grid.methods.size(); ++i) md << "---:|";
    md << "\n";
    for (const auto& [split, env] : summary_bodies(suite)) {
      md << "| " << env << " | " << (split == "test" ? "zero-shot" : "train") << " |";
      for (const std::string& a : grid.methods) {
        const SummaryRow* found = nullptr;
        for (const SummaryRow& r : res.rows)
          if (r.suite == suite && r.method == a && r.env == env && r.split == split) found = &r;
        md << " " << (found ? cell(*found) : "-") << " |";
      }
      md << "\n";
    }
    for (const char* split : {"train", "test"}) {
      if (std::string(split) == "test" &&
          sim::suite_morphologies(suite, sim::Split::kTest)->empty())
        continue;
      md << "| **mean, " << (std::string(split) == "test" ? "zero-shot" : "training")
         << " bodies** | " << (std::string(split) == "test" ? "zero-shot" : "train") << " |";
      for (const std::string& a : grid.methods) {
        SummaryRow mean;
        md << " " << (split_mean(res.runs, suite, a, split, &mean) ? "**" + cell(mean) + "**" : "-")
           << " |";
      }
      md << "\n";
    }
    if (sim::suite_morphologies(suite, sim::Split::kTest)->empty())
      md << "\n" << suite << " holds out no bodies: training bodies only.\n";
  }
  if (!res.missing.empty()) {
    md << "\n## Not in the tables\n\nRuns that have not reached " << grid.steps
       << " steps (their curves are drawn as far as they got):\n\n";
    for (const std::string& m : res.missing) md << "- " << m << "\n";
  }
  return md.str();
}

}  // namespace

std::string parse_summary_figures(const std::string& text, std::vector<SummaryFigure>* figures) {
  figures->clear();
  std::stringstream all(text);
  for (std::string item; std::getline(all, item, ';');) {
    if (item.empty()) continue;
    const size_t eq = item.find('=');
    SummaryFigure f;
    f.name = item.substr(0, eq);
    if (eq == std::string::npos || f.name.empty() ||
        f.name.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_") !=
            std::string::npos)
      return "'" + item + "' is not name=method,method,... (a name of letters, digits, - and _)";
    std::stringstream methods(item.substr(eq + 1));
    for (std::string m; std::getline(methods, m, ',');) {
      if (m.empty()) continue;
      if (!find_grid_method(m))
        return "figure " + f.name + ": unknown method '" + m + "'; methods: " +
               join(grid_method_names(), ", ");
      if (std::find(f.methods.begin(), f.methods.end(), m) != f.methods.end())
        return "figure " + f.name + ": method '" + m + "' is given twice";
      f.methods.push_back(m);
    }
    if (f.methods.empty()) return "figure " + f.name + " names no methods";
    for (const SummaryFigure& g : *figures)
      if (g.name == f.name) return "figure " + f.name + " is given twice";
    figures->push_back(std::move(f));
  }
  return "";
}

std::string table_csv(const std::vector<RunEvalRow>& rows) { return csv::table(rows); }
std::string table_csv(const std::vector<SummaryRow>& rows) { return csv::table(rows); }
bool parse_table_csv(const std::string& text, std::vector<RunEvalRow>* rows, std::string* error) {
  return csv::parse_table(text, rows, error);
}
bool parse_table_csv(const std::string& text, std::vector<SummaryRow>* rows, std::string* error) {
  return csv::parse_table(text, rows, error);
}

void mean_and_stderr(const std::vector<double>& values, double* mean, double* stderr_value) {
  const double n = static_cast<double>(values.size());
  *mean = 0;
  *stderr_value = 0;
  if (values.empty()) return;
  for (double v : values) *mean += v;
  *mean /= n;
  if (values.size() < 2) return;
  double ss = 0;
  for (double v : values) ss += (v - *mean) * (v - *mean);
  *stderr_value = std::sqrt(ss / (n - 1)) / std::sqrt(n);
}

std::vector<SummaryRow> summarize(const std::vector<RunEvalRow>& rows) {
  std::vector<SummaryRow> out;
  std::vector<std::vector<double>> values;
  for (const RunEvalRow& r : rows) {
    size_t k = 0;
    while (k < out.size() && !(out[k].suite == r.suite && out[k].method == r.method &&
                               out[k].split == r.split && out[k].env == r.env))
      ++k;
    if (k == out.size()) {
      SummaryRow s;
      s.suite = r.suite;
      s.method = r.method;
      s.split = r.split;
      s.env = r.env;
      s.episodes = r.episodes;
      s.training_steps = r.training_steps;
      out.push_back(s);
      values.emplace_back();
    }
    values[k].push_back(r.mean_return);
    out[k].training_steps = std::min(out[k].training_steps, r.training_steps);
  }
  for (size_t k = 0; k < out.size(); ++k) {
    out[k].seeds = static_cast<int>(values[k].size());
    mean_and_stderr(values[k], &out[k].mean_return, &out[k].stderr_return);
  }
  return out;
}

void run_curve(const RunLogs& run, CurveAxis axis, std::vector<double>* x,
               std::vector<double>* returns, bool* from_evals) {
  x->clear();
  returns->clear();
  *from_evals = !run.evals.empty();
  constexpr double kSecondsPerMinute = 60;
  if (*from_evals) {
    for (const RunCurvePoint& p : run_eval_curve(run)) {
      const double at =
          axis == CurveAxis::kEnvSteps ? static_cast<double>(p.total_steps) : p.wall_minutes;
      if (!std::isfinite(at)) continue;  // an evaluation without its round's metrics row
      x->push_back(at);
      returns->push_back(p.mean_return);
    }
    return;
  }
  struct Round {
    int64_t steps = 0;
    double seconds = 0;
    std::vector<double> returns;
  };
  std::map<int64_t, Round> rounds;
  for (const MetricsRow& r : run.metrics) {
    Round& round = rounds[r.round];
    round.steps = r.total_steps;
    round.seconds = std::max(round.seconds, r.wall_time);
    round.returns.push_back(r.episode_return);
  }
  for (const auto& [number, round] : rounds) {
    double sum = 0;
    for (double v : round.returns) sum += v;
    x->push_back(axis == CurveAxis::kEnvSteps ? static_cast<double>(round.steps)
                                              : round.seconds / kSecondsPerMinute);
    returns->push_back(sum / static_cast<double>(round.returns.size()));
  }
}

SeedCurve seed_curve(const std::vector<RunLogs>& seeds, const std::string& label,
                     CurveAxis axis) {
  SeedCurve c;
  c.label = label;
  c.axis = axis;
  std::vector<std::vector<double>> xs, ys;
  size_t points = 0;
  double lo = 0, hi = 0;
  for (const RunLogs& run : seeds) {
    std::vector<double> x, y;
    bool evals = true;
    run_curve(run, axis, &x, &y, &evals);
    if (x.empty()) continue;
    c.from_evals = c.from_evals && evals;
    lo = xs.empty() ? x.front() : std::min(lo, x.front());
    hi = xs.empty() ? x.back() : std::max(hi, x.back());
    points = std::max(points, x.size());
    xs.push_back(std::move(x));
    ys.push_back(std::move(y));
  }
  if (xs.empty()) return c;
  // A seed counts at x when x is within half a grid step of its own range: rounds end at
  // slightly different steps in each seed, so their last points do not line up exactly, but a
  // run that stopped early does not stand in for the steps it never reached.
  const double slack =
      points == 1 ? std::numeric_limits<double>::infinity() : (hi - lo) / (points - 1) / 2;
  for (size_t k = 0; k < points; ++k) {
    const double x = points == 1 ? lo : lo + (hi - lo) * static_cast<double>(k) / (points - 1);
    std::vector<double> at;
    for (size_t s = 0; s < xs.size(); ++s) {
      const std::vector<double>& sx = xs[s];
      const std::vector<double>& sy = ys[s];
      if (x < sx.front() - slack || x > sx.back() + slack) continue;
      // The segment of this seed's curve that holds x.
      const size_t j = static_cast<size_t>(std::upper_bound(sx.begin(), sx.end(), x) - sx.begin());
      if (j == 0 || j >= sx.size()) {
        at.push_back(j == 0 ? sy.front() : sy.back());
        continue;
      }
      const double t = sx[j] > sx[j - 1] ? (x - sx[j - 1]) / (sx[j] - sx[j - 1]) : 0;
      at.push_back(sy[j - 1] + t * (sy[j] - sy[j - 1]));
    }
    double mean = 0, se = 0;
    mean_and_stderr(at, &mean, &se);
    c.x.push_back(x);
    c.mean.push_back(mean);
    c.stderr_return.push_back(se);
    c.seeds.push_back(static_cast<int>(at.size()));
  }
  return c;
}

std::string seed_curves_svg(const std::vector<SeedCurve>& curves, const std::string& title) {
  // The band's opacity: light enough that overlapping bands of two methods stay readable.
  constexpr double kBandOpacity = 0.2;
  svg::Bounds b;
  bool all_evals = true;
  for (const SeedCurve& c : curves) {
    if (!c.x.empty()) all_evals = all_evals && c.from_evals;
    for (size_t i = 0; i < c.x.size(); ++i) {
      b.extend(c.x[i], c.mean[i] - c.stderr_return[i]);
      b.extend(c.x[i], c.mean[i] + c.stderr_return[i]);
    }
  }
  const bool minutes = !curves.empty() && curves.front().axis == CurveAxis::kWallMinutes;
  const svg::PlotFrame f(b.x_max, b.y_min, b.y_max);
  std::ostringstream o;
  f.begin(o, title, minutes ? "training wall-clock minutes (all resumes together)" : "total env steps",
          all_evals ? "deterministic return, mean over training bodies"
                    : "return, mean over training bodies");
  for (size_t k = 0; k < curves.size(); ++k) {
    const SeedCurve& c = curves[k];
    const char* colour = svg::palette_colour(k);
    std::vector<double> lo(c.mean.size()), hi(c.mean.size());
    for (size_t i = 0; i < c.mean.size(); ++i) {
      lo[i] = c.mean[i] - c.stderr_return[i];
      hi[i] = c.mean[i] + c.stderr_return[i];
    }
    f.band(o, c.x, lo, hi, colour, kBandOpacity);
    f.polyline(o, c.x, c.mean, colour, "stroke-width=\"2\"");
    int most = 0;
    for (int n : c.seeds) most = std::max(most, n);
    std::string name =
        c.label + " (" + std::to_string(most) + (most == 1 ? " seed" : " seeds") + ")";
    if (!c.from_evals && !c.x.empty()) name += ", training episodes";
    f.legend(o, static_cast<int>(k), colour, name);
  }
  const int lines = static_cast<int>(curves.size());
  f.note(o, lines, 0, "line: mean over seeds");
  f.note(o, lines, 1, "band: +- standard error across seeds");
  f.note(o, lines, 2,
         all_evals ? "(eval.csv: deterministic episodes)" : "(no eval.csv: first-episode returns)");
  if (!b.any) f.centre_text(o, "no rounds yet");
  o << "</svg>\n";
  return o.str();
}

bool write_summary(const GridSpec& grid, const std::string& out_dir, const SummaryOptions& opt,
                   SummaryResult* result, std::string* error) {
  *result = SummaryResult{};
  auto say = [&](const std::string& line) {
    if (opt.progress) opt.progress(line);
  };
  for (const SummaryFigure& f : opt.figures)
    for (const std::string& m : f.methods)
      if (std::find(grid.methods.begin(), grid.methods.end(), m) == grid.methods.end()) {
        *error = "figure " + f.name + ": the grid has no method " + m + " (it has " +
                 join(grid.methods, ", ") + ")";
        return false;
      }
  const std::vector<GridRun> runs = grid_runs(grid, out_dir);
  std::vector<const GridRun*> finished;
  std::set<std::string> unreadable;  // dirs whose run is not this grid's cell: no curve either
  for (const GridRun& run : runs) {
    RunStatus st;
    std::string why;
    if (!read_run_status(run, grid.steps, &st, &why)) {
      result->missing.push_back(run.label() + " (" + why + ")");
      result->errors.push_back(why);
      unreadable.insert(run.dir);
      continue;
    }
    if (st.state == RunState::kFinished)
      finished.push_back(&run);
    else
      result->missing.push_back(run.label() + " (" + to_string(st.state) +
                                (st.state == RunState::kPartial
                                     ? ", " + std::to_string(st.steps) + " steps"
                                     : std::string()) +
                                ")");
  }

  // The evaluations, `threads` runs at a time (evaluate_policy is reentrant; each worker takes
  // the next run). Results land in their run's slot, so the order is the grid's whatever the
  // timing.
  std::vector<std::vector<RunEvalRow>> per_run(finished.size());
  std::vector<std::string> errors(finished.size());
  std::atomic<size_t> next{0};
  std::atomic<int> done{0}, cached{0};
  std::mutex say_mutex;
  const Clock::time_point t0 = Clock::now();
  say("[summary] " + std::to_string(finished.size()) + " finished runs of " +
      std::to_string(runs.size()) + ": their final policies on every body of their suite, " +
      std::to_string(opt.episodes) + " episodes each");
  auto worker = [&]() {
    for (size_t i; (i = next.fetch_add(1)) < finished.size();) {
      const Clock::time_point t = Clock::now();
      bool was_cached = false;
      if (!evaluate_run(*finished[i], opt, &per_run[i], &was_cached, &errors[i])) {
        if (errors[i].empty()) errors[i] = "evaluation failed";
        continue;
      }
      if (was_cached) ++cached;
      const int d = ++done;
      const double el = std::chrono::duration<double>(Clock::now() - t0).count();
      char buf[256];
      std::snprintf(buf, sizeof buf, "[summary] %d/%zu runs | %s: %zu bodies %s (%.1f s)", d,
                    finished.size(), finished[i]->label().c_str(), per_run[i].size(),
                    was_cached ? "from final_eval.csv" : "evaluated",
                    std::chrono::duration<double>(Clock::now() - t).count());
      std::string line = buf;
      if (d < static_cast<int>(finished.size())) {
        const double eta = el / d * (finished.size() - d);
        std::snprintf(buf, sizeof buf, " | ETA %.0f s", eta);
        line += buf;
      }
      std::lock_guard<std::mutex> lock(say_mutex);
      say(line);
    }
  };
  const int threads = std::max(1, std::min<int>(opt.threads, static_cast<int>(finished.size())));
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  // A run that cannot be scored is left out and reported; the others still make the summary.
  for (size_t i = 0; i < finished.size(); ++i) {
    if (errors[i].empty()) {
      result->runs.insert(result->runs.end(), per_run[i].begin(), per_run[i].end());
      continue;
    }
    result->errors.push_back(errors[i]);
    result->missing.push_back(finished[i]->label() + " (cannot be evaluated: " + errors[i] + ")");
  }
  result->rows = summarize(result->runs);

  const std::string dir = out_dir + "/summary";
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    *error = "cannot create " + dir + ": " + ec.message();
    return false;
  }
  auto write = [&](const std::string& name, const std::string& text) {
    if (!write_file_atomic(dir + "/" + name, text, error)) return false;
    result->files.push_back(dir + "/" + name);
    return true;
  };
  // The curves: every run with rounds, finished or not.
  for (const std::string& suite : grid.suites) {
    std::vector<SeedCurve> curves, curves_minutes;
    std::map<std::string, size_t> curve_of;  // method -> its place in curves
    for (const std::string& method : grid.methods) {
      curve_of[method] = curves.size();
      std::vector<RunLogs> seeds;
      for (const GridRun& run : runs) {
        if (run.suite != suite || run.method != method || unreadable.count(run.dir)) continue;
        RunLogs logs;
        logs.label = run.label();
        std::string why;
        if (!std::filesystem::exists(metrics_path(run.dir))) continue;
        if (!read_csv(metrics_path(run.dir), &logs.metrics, &why) ||
            (std::filesystem::exists(eval_path(run.dir)) &&
             !read_csv(eval_path(run.dir), &logs.evals, &why))) {
          *error = run.label() + ": " + why;
          return false;
        }
        seeds.push_back(std::move(logs));
      }
      const GridMethod* m = find_grid_method(method);
      curves.push_back(seed_curve(seeds, m ? m->title : method));
      curves_minutes.push_back(seed_curve(seeds, m ? m->title : method, CurveAxis::kWallMinutes));
    }
    if (!write(curve_file(suite),
               seed_curves_svg(curves, suite + ": mean over seeds +- standard error")) ||
        !write(curve_file(suite, CurveAxis::kWallMinutes),
               seed_curves_svg(curves_minutes,
                               suite + ": mean over seeds +- s.e., by training time")))
      return false;
    for (const SummaryFigure& f : opt.figures) {
      std::vector<SeedCurve> some;
      for (const std::string& method : f.methods)
        if (curve_of.count(method)) some.push_back(curves[curve_of[method]]);
      if (!write(curve_file(suite, CurveAxis::kEnvSteps, f.name),
                 seed_curves_svg(some, suite + " (" + f.name + "): mean over seeds +- s.e.")))
        return false;
    }
  }
  if (!write("runs.csv", table_csv(result->runs)) ||
      !write("zero_shot.csv", table_csv(result->rows)) ||
      !write("summary.md", summary_markdown(grid, opt, *result)))
    return false;
  char buf[160];
  std::snprintf(buf, sizeof buf,
                "[summary] wrote %s (%d of %zu runs from their final_eval.csv, %.1f s)",
                dir.c_str(), cached.load(), finished.size(),
                std::chrono::duration<double>(Clock::now() - t0).count());
  say(buf);
  return true;
}

}  // namespace amorph::trainer
