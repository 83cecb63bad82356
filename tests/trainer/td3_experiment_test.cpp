// `amorph experiment` end to end through the built binary, on real (tiny) training runs: a grid
// of walker++ x {transformer, smp-star} x seeds {1, 2} with two jobs at a time runs every cell to
// the target with its method's settings, keeps every checkpoint's policy, resumes a half-way
// run, reruns nothing the second time, and writes a summary whose numbers are those of an
// independent `amorph eval` of the same policies; a directory of another method is refused; SIGINT stops the grid
// with clean checkpoints that the next invocation resumes; a failed run is reported with its log
// while the others go on; bad grids are refused before anything starts; and under mpirun the
// ranks share the grid and rank 0 writes the summary.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>

#include "amorph/policy.h"
#include "amorph/trainer/experiment.h"
#include "amorph/trainer/run.h"
#include "amorph/trainer/train_config.h"
#include "support/run_command.h"
#include "trainer/td3_fixtures.h"

namespace amorph::trainer {
namespace {

using amorph::testing::run_command;
namespace fs = std::filesystem;

const std::string kAmorph = AMORPH_BINARY;
// The smallest preset at a tiny batch, a short random phase and 30-step episodes: a run of a
// few hundred steps on the four walkers takes about a second. Options every architecture takes.
const std::string kTinyOptions =
    " --config small --batch-size 8 --start-timesteps 25 --max-episode-steps 30"
    " --eval-episodes 2";
const std::string kSummaryOptions = " --summary-episodes 2 --progress-seconds 0";

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The training steps of a run directory's final policy (0 when it has none).
int64_t policy_steps(const std::string& dir) {
  LoadResult p = Policy::load_file(policy_path(dir));
  return p.ok() ? static_cast<int64_t>(p.policy->metadata().training_steps) : 0;
}

// "mean_return" of one env in `amorph eval --json` output.
double eval_json_mean(const std::string& json, const std::string& env) {
  const std::string key = "\"env\":\"" + env + "\",\"mean_return\":";
  const size_t at = json.find(key);
  EXPECT_NE(at, std::string::npos) << env << " in " << json;
  return at == std::string::npos ? NAN : std::strtod(json.c_str() + at + key.size(), nullptr);
}

TEST(Experiment, GridRunsEveryCellResumesRerunsNothingAndSummarizes) {
  const std::string out = testing::fresh_dir("experiment_grid");
  const std::string grid = kAmorph +
                           " experiment --suites walker++ --methods transformer,smp-star"
                           " --seeds 1,2 --steps 150 --jobs 2 --keep-policies 1"
                           " --checkpoint-every 60 --out " +
                           out + kTinyOptions + kSummaryOptions;
  // A run interrupted half-way before: the same cell's train, to fewer steps.
  const std::string half = out + "/walker++/transformer/seed1";
  auto r = run_command(kAmorph +
                       " train --suite walker++ --arch transformer --seed 1 --steps 40"
                       " --out " +
                       half + kTinyOptions + " --quiet --threads 1");
  ASSERT_EQ(r.status, 0) << r.output;
  ASSERT_LT(policy_steps(half), 150) << "the half-way run must stop short of the grid's steps";

  r = run_command(grid);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("0 finished already, 1 to resume, 3 to start"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("[experiment] runs "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("4 finished (0 before this invocation), 0 failed, 0 left"),
            std::string::npos)
      << r.output;
  const std::vector<GridRun> runs =
      grid_runs(GridSpec{{"walker++"}, {"transformer", "smp-star"}, {1, 2}, 150, {}}, out);
  ASSERT_EQ(runs.size(), 4u);
  std::map<std::string, fs::file_time_type> checkpoint_times;
  std::map<std::string, uintmax_t> log_sizes;
  for (const GridRun& run : runs) {
    EXPECT_GE(policy_steps(run.dir), 150) << run.label();
    EXPECT_TRUE(fs::exists(checkpoint_path(run.dir))) << run.label();
    EXPECT_TRUE(fs::exists(eval_path(run.dir))) << run.label() << ": --eval-every's default";
    const std::string log = slurp(run.dir + "/train.log");
    EXPECT_NE(log.find("amorph train: finished at step"), std::string::npos) << log;
    EXPECT_NE(log.find("--seed " + std::to_string(run.seed) + " "), std::string::npos) << log;
    EXPECT_NE(log.find("--threads 1 "), std::string::npos) << "2 jobs share 2 cores: " << log;
    // The method's settings: SMP on the star graph, as its policy file says.
    LoadResult policy = Policy::load_file(policy_path(run.dir));
    ASSERT_TRUE(policy.ok()) << policy.message;
    EXPECT_STREQ(policy.policy->config().architecture_name(),
                 run.method == "transformer" ? "transformer" : "smp");
    if (run.method == "smp-star") {
      EXPECT_NE(log.find("--arch smp --graph star "), std::string::npos) << log;
      ASSERT_NE(policy.policy->config().graph(), nullptr);
      EXPECT_EQ(*policy.policy->config().graph(), GraphKind::kStar);
    }
    // --keep-policies: each checkpoint's policy, named by its steps, in training order.
    std::vector<std::string> kept;
    for (const auto& e : fs::directory_iterator(run.dir + "/policies")) kept.push_back(e.path());
    std::sort(kept.begin(), kept.end());
    // Rounds of the four walkers are about 100 steps here: the untrained actor, a checkpoint
    // after the first round and one at the end (the half-way run kept only those of its resumed
    // part).
    ASSERT_GE(kept.size(), run.dir == half ? 1u : 3u) << run.label();
    if (run.dir != half) {
      EXPECT_EQ(kept.front(), kept_policy_path(run.dir, 0));
    }
    int64_t previous = -1;
    for (const std::string& path : kept) {
      LoadResult k = Policy::load_file(path);
      ASSERT_TRUE(k.ok()) << path << ": " << k.message;
      const int64_t steps = static_cast<int64_t>(k.policy->metadata().training_steps);
      EXPECT_EQ(path, kept_policy_path(run.dir, steps));
      EXPECT_GT(steps, previous) << path;
      previous = steps;
    }
    EXPECT_EQ(previous, policy_steps(run.dir)) << "the last kept is the final policy";
    checkpoint_times[run.dir] = fs::last_write_time(checkpoint_path(run.dir));
    log_sizes[run.dir] = fs::file_size(run.dir + "/train.log");
  }
  EXPECT_NE(slurp(half + "/train.log").find("[train] resumed"), std::string::npos)
      << slurp(half + "/train.log");

  // The second time nothing runs: checkpoints and logs as they were; the summary's evaluations
  // come from each run's final_eval.csv.
  const std::string zero_shot = slurp(out + "/summary/zero_shot.csv");
  r = run_command(grid);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("4 finished already, 0 to resume, 0 to start"), std::string::npos)
      << r.output;
  EXPECT_EQ(r.output.find("start walker++"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("4 of 4 runs from their final_eval.csv"), std::string::npos) << r.output;
  for (const GridRun& run : runs) {
    EXPECT_EQ(fs::last_write_time(checkpoint_path(run.dir)), checkpoint_times[run.dir])
        << run.label();
    EXPECT_EQ(fs::file_size(run.dir + "/train.log"), log_sizes[run.dir]) << run.label();
  }
  EXPECT_EQ(slurp(out + "/summary/zero_shot.csv"), zero_shot);

  // The summary: per method, the two held-out walkers and the four training ones, over 2 seeds.
  std::vector<SummaryRow> rows;
  std::string error;
  ASSERT_TRUE(parse_table_csv(zero_shot, &rows, &error)) << error << "\n" << zero_shot;
  ASSERT_EQ(rows.size(), 12u) << zero_shot;
  std::vector<RunEvalRow> per_run;
  ASSERT_TRUE(parse_table_csv(slurp(out + "/summary/runs.csv"), &per_run, &error)) << error;
  ASSERT_EQ(per_run.size(), 24u);
  int test_rows = 0;
  for (const SummaryRow& row : rows) {
    EXPECT_EQ(row.seeds, 2);
    EXPECT_EQ(row.episodes, 2);
    EXPECT_GE(row.training_steps, 150);
    if (row.split != "test") continue;
    ++test_rows;
    EXPECT_TRUE(row.env == "walker_3_main" || row.env == "walker_6_main") << row.env;
    // The same numbers from an independent `amorph eval` of each seed's policy.
    std::vector<double> means;
    for (const GridRun& run : runs) {
      if (run.method != row.method) continue;
      auto e = run_command(kAmorph + " eval --policy " + policy_path(run.dir) + " --envs " +
                           row.env + " --episodes 2 --seed 1 --max-episode-steps 30 --json");
      ASSERT_EQ(e.status, 0) << e.output;
      means.push_back(eval_json_mean(e.output, row.env));
      for (const RunEvalRow& pr : per_run) {
        if (pr.method == run.method && pr.seed == run.seed && pr.env == row.env) {
          // Both print the same double with 9 significant digits.
          EXPECT_EQ(pr.mean_return, means.back()) << run.label() << " " << row.env;
        }
      }
    }
    double mean = 0, se = 0;
    mean_and_stderr(means, &mean, &se);
    // zero_shot.csv prints them with 9 significant digits.
    EXPECT_NEAR(row.mean_return, mean, 1e-8 * std::abs(mean)) << row.method << row.env;
    EXPECT_NEAR(row.stderr_return, se, 1e-8 * std::abs(se) + 1e-12) << row.method << row.env;
  }
  EXPECT_EQ(test_rows, 4);
  const std::string md = slurp(out + "/summary/summary.md");
  EXPECT_NE(md.find("| walker_3_main | zero-shot |"), std::string::npos) << md;
  EXPECT_NE(md.find("transformer (2 seeds)"), std::string::npos) << md;
  EXPECT_NE(md.find("smp-star (2 seeds)"), std::string::npos) << md;
  const std::string svg = slurp(out + "/summary/curves_walker++.svg");
  EXPECT_NE(svg.find("<polygon"), std::string::npos) << "a standard-error band";
  EXPECT_NE(svg.find("AMORPHEUS (2 seeds)"), std::string::npos);
  EXPECT_NE(svg.find("SMP, star (2 seeds)"), std::string::npos);
  const std::string by_time = slurp(out + "/summary/curves_walker++_minutes.svg");
  EXPECT_NE(by_time.find("training wall-clock minutes"), std::string::npos);
  EXPECT_NE(by_time.find("AMORPHEUS (2 seeds)"), std::string::npos);
  // The mean over the training bodies: each seed's mean over its four bodies, then across seeds.
  {
    std::vector<double> seed_means;
    for (uint64_t seed : {1, 2}) {
      double sum = 0;
      int bodies = 0;
      for (const RunEvalRow& pr : per_run)
        if (pr.method == "transformer" && pr.seed == seed && pr.split == "train") {
          sum += pr.mean_return;
          ++bodies;
        }
      ASSERT_EQ(bodies, 4);
      seed_means.push_back(sum / bodies);
    }
    double mean = 0, se = 0;
    mean_and_stderr(seed_means, &mean, &se);
    char cell[64];
    std::snprintf(cell, sizeof cell, "**%.1f ± %.1f**", mean, se);
    EXPECT_NE(md.find("| **mean, training bodies** | train | " + std::string(cell)),
              std::string::npos)
        << cell << "\n" << md;
  }

  // A directory that holds another method's run (SMP on the body's own graph where the grid
  // wants the star) is refused, saying what differs.
  RunStatus status;
  GridRun other = runs[2];  // walker++/smp-star/seed1
  other.method = "smp-line";
  ASSERT_FALSE(read_run_status(other, 150, &status, &error));
  EXPECT_NE(error.find("is not SMP on a line graph (graph: star vs line)"), std::string::npos)
      << error;
  other.method = "transformer";
  ASSERT_FALSE(read_run_status(other, 150, &status, &error));
  EXPECT_NE(error.find("holds a smp run, not a transformer one"), std::string::npos) << error;

  // --summary-only rebuilds the same tables from the runs (and DIR/grid.txt), here with a
  // picture of one method only.
  fs::remove_all(out + "/summary");
  r = run_command(kAmorph + " experiment --summary-only --out " + out + kSummaryOptions +
                  " --summary-figures 'star=smp-star'");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(slurp(out + "/summary/zero_shot.csv"), zero_shot);
  const std::string star = slurp(out + "/summary/curves_walker++_star.svg");
  EXPECT_NE(star.find("SMP, star (2 seeds)"), std::string::npos) << star;
  EXPECT_EQ(star.find("AMORPHEUS"), std::string::npos) << "only the figure's methods";
  EXPECT_NE(slurp(out + "/summary/summary.md").find("star: [curves_walker++_star.svg]"),
            std::string::npos);
  r = run_command(kAmorph + " experiment --summary-only --out " + out + kSummaryOptions +
                  " --summary-figures 'lines=smp-line'");
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("figure lines: the grid has no method smp-line"), std::string::npos)
      << r.output;
  fs::remove_all(out);
}

TEST(Experiment, SigintStopsEveryRunCleanlyAndTheNextInvocationResumesThem) {
  const std::string out = testing::fresh_dir("experiment_sigint");
  const std::string grid = kAmorph + " experiment --suites walker++ --seeds 1,2 --jobs 2 --out " +
                           out + kTinyOptions + kSummaryOptions;
  const std::string d1 = out + "/walker++/transformer/seed1",
                    d2 = out + "/walker++/transformer/seed2";
  // Far more steps than it gets: the signal arrives once both runs have logged a round (at the
  // latest after 60 s; a fixed delay is not enough on a loaded machine).
  auto r = run_command("sh -c '" + grid +
                       " --steps 100000000 & pid=$!; for i in $(seq 600); do"
                       " [ \"$(wc -l < " +
                       d1 +
                       "/metrics.csv 2>/dev/null || echo 0)\" -ge 2 ] &&"
                       " [ \"$(wc -l < " +
                       d2 +
                       "/metrics.csv 2>/dev/null || echo 0)\" -ge 2 ] &&"
                       " break; sleep 0.1; done; kill -INT $pid; wait $pid'");
  ASSERT_EQ(r.status, 130) << r.output;
  EXPECT_NE(r.output.find("stopped walker++/transformer/seed1"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("stopped walker++/transformer/seed2"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(out + "/summary")) << "no summary after an interruption";
  int64_t most = 0;
  for (const std::string& d : {d1, d2}) {
    // Each trainer stopped at a safe point and wrote its checkpoint (the clean exit's lines).
    const std::string log = slurp(d + "/train.log");
    EXPECT_NE(log.find("amorph train: interrupted at step"), std::string::npos) << log;
    TrainConfig c;
    std::string error;
    ASSERT_EQ(read_checkpoint_config(checkpoint_path(d), &c, &error), TrainError::kNone) << error;
    most = std::max(most, policy_steps(d));
  }
  ASSERT_GT(most, 0);
  const int64_t target = most + 50;
  r = run_command(grid + " --steps " + std::to_string(target) + " --no-summary");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("2 to resume, 0 to start"), std::string::npos) << r.output;
  for (const std::string& d : {d1, d2}) {
    EXPECT_GE(policy_steps(d), target) << d;
    EXPECT_NE(slurp(d + "/train.log").find("[train] resumed"), std::string::npos) << d;
  }
  fs::remove_all(out);
}

TEST(Experiment, AFailedRunIsReportedWithItsLogAndTheOthersGoOn) {
  const std::string out = testing::fresh_dir("experiment_failed");
  const std::string broken = out + "/walker++/smp/seed2";
  auto r = run_command(kAmorph + " train --suite walker++ --arch smp --seed 2 --steps 40 --out " +
                       broken + kTinyOptions + " --quiet --threads 1");
  ASSERT_EQ(r.status, 0) << r.output;
  // A damaged checkpoint: the run looks half-way, and its resume fails.
  {
    std::fstream f(checkpoint_path(broken), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(100);
    f.write("damage", 6);
  }
  r = run_command(kAmorph +
                  " experiment --suites walker++ --methods smp --seeds 1,2 --steps 300"
                  " --jobs 2 --out " +
                  out + kTinyOptions + kSummaryOptions);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("FAILED walker++/smp/seed2: amorph train ended with exit status 1"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("(log: " + broken + "/train.log)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("corrupted"), std::string::npos)
      << "the trainer's own words: " << r.output;
  EXPECT_NE(r.output.find("finished walker++/smp/seed1"), std::string::npos) << r.output;
  EXPECT_GE(policy_steps(out + "/walker++/smp/seed1"), 300);
  // The summary holds the run that finished and names the one that did not.
  const std::string md = slurp(out + "/summary/summary.md");
  EXPECT_NE(md.find("smp (1 seed)"), std::string::npos) << md;
  EXPECT_NE(md.find("walker++/smp/seed2 (partial"), std::string::npos) << md;
  fs::remove_all(out);
}

TEST(Experiment, RefusesBadGridsBeforeStartingAnything) {
  const std::string out = testing::fresh_dir("experiment_refused");
  const std::string base = kAmorph + " experiment --out " + out + " --steps 100";
  struct Case {
    std::string args, says;
  };
  const Case cases[] = {
      {" --suites walker+++", "unknown suite 'walker+++'; suites: "},
      {" --suites walker++ --methods transformer,gnn", "unknown method 'gnn'; methods: "},
      {" --suites walker++ --methods smp,smp", "method 'smp' is given twice"},
      {" --suites walker++ --methods smp-star --graph line",
       "--graph is set by the method 'smp-star' (SMP on a star graph)"},
      {" --suites walker++ --methods transformer-no-conditioning --condition-decoder 1",
       "--condition-decoder is set by the method 'transformer-no-conditioning'"},
      {" --suites walker++ --keep-policies 2", "--keep-policies must be 0 or 1"},
      {" --suites walker++ --summary-figures 'a b=smp'", "--summary-figures: 'a b=smp' is not"},
      {" --suites walker++ --summary-figures 'x=smp,gnn'", "figure x: unknown method 'gnn'"},
      {" --suites walker++ --seeds 1,x", "--seeds expects comma-separated integers"},
      {" --suites walker++ --seeds 1,-2", "--seeds: -2 is negative"},
      {" --suites walker++ --seeds 1,2,1", "seed 1 is given twice"},
      {" --suites walker++,walker++", "suite 'walker++' is given twice"},
      {" --suites walker++ --methods transformer,smp --d-model 32",
       "--d-model (for the method smp): "},
      {" --suites walker++ --config huge", "--config 'huge' is not one of"},
      {" --suites walker++ --jobs 0", "--jobs must be in 1..1024"},
      {" --methods smp", "give --suites S,..."},
  };
  for (const Case& c : cases) {
    auto r = run_command(base + c.args);
    EXPECT_EQ(r.status, 2) << c.args << ": " << r.output;
    EXPECT_NE(r.output.find(c.says), std::string::npos) << c.args << ": " << r.output;
  }
  EXPECT_FALSE(fs::exists(out + "/walker++")) << "nothing started";
  auto r = run_command(kAmorph + " experiment --summary-only --out " + out);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("not an experiment directory"), std::string::npos) << r.output;
  r = run_command(kAmorph + " experiment --summary-only --suites walker++ --out " + out);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--suites does not go with it"), std::string::npos) << r.output;
  fs::remove_all(out);
}

TEST(Experiment, EveryMethodIsItsArchitectureWithNetworkSettingsOnly) {
  // The paper's comparisons, each once.
  for (const char* name : {"transformer", "transformer-no-conditioning", "smp", "smp-star",
                           "smp-line", "nervenet", "nervenet-star", "nervenet-line",
                           "nervenet-full"})
    EXPECT_NE(find_grid_method(name), nullptr) << name;
  EXPECT_EQ(find_grid_method("gnn"), nullptr);
  EXPECT_EQ(method_train_args("smp-star"),
            (std::vector<std::string>{"--arch", "smp", "--graph", "star"}));
  EXPECT_EQ(method_train_args("transformer-no-conditioning"),
            (std::vector<std::string>{"--arch", "transformer", "--condition-decoder", "0"}));
  EXPECT_EQ(method_train_args("transformer"), (std::vector<std::string>{"--arch", "transformer"}));
  for (const GridMethod& m : grid_methods()) {
    // Each setting changes the network and nothing else: what read_run_status can check against
    // a policy file, which holds the network only.
    std::optional<TrainConfig> base = preset_config("paper", m.arch);
    ASSERT_TRUE(base) << m.name;
    TrainConfig with = *base;
    for (const auto& [key, value] : m.settings) {
      ASSERT_EQ(set_field(with, key, value), "") << m.name << " " << key;
      TrainConfig network_only = *base;
      network_only.actor = with.actor;
      EXPECT_TRUE(config_differences(network_only, with).empty()) << m.name << " " << key;
    }
    EXPECT_EQ(config_differences(*base, with).size(), m.settings.size()) << m.name;
    EXPECT_FALSE(m.title.empty()) << m.name;
    // The legend column of the pictures holds about 32 characters: the title and " (3 seeds)".
    EXPECT_LE(m.title.size(), 20u) << m.name;
  }
}

TEST(Experiment, GridAssignmentIsFixedPerRank) {
  // Three processes: run i goes to rank i % 3, every run to exactly one.
  const std::vector<GridRun> runs =
      grid_runs(GridSpec{{"walker++", "hopper++"}, {"transformer", "smp"}, {1, 2, 3}, 10, {}}, "D");
  ASSERT_EQ(runs.size(), 12u);
  EXPECT_EQ(runs[4].dir, "D/walker++/smp/seed2");
  EXPECT_EQ(runs[11].label(), "hopper++/smp/seed3");
  std::vector<int> taken(runs.size(), 0);
  for (int rank = 0; rank < 3; ++rank)
    for (const GridRun& run : runs_for_rank(runs, rank, 3)) {
      EXPECT_EQ(run.index % 3, rank);
      ++taken[run.index];
    }
  for (int t : taken) EXPECT_EQ(t, 1);
  EXPECT_EQ(runs_for_rank(runs, nullptr).size(), runs.size());
  EXPECT_EQ(threads_per_job(16, 3), 5);
  EXPECT_EQ(threads_per_job(2, 4), 1);
}

#ifdef MPIRUN_BINARY
TEST(Experiment, MpiRanksShareTheGridAndRankZeroSummarizes) {
  const std::string out = testing::fresh_dir("experiment_mpi");
  const std::string mpirun = std::string(MPIRUN_BINARY) + " -n 2 --oversubscribe" +
                             (geteuid() == 0 ? " --allow-run-as-root" : "") +
                             " --mca btl self,vader --mca oob_tcp_if_include lo ";
  auto r = run_command(mpirun + kAmorph +
                       " experiment --suites walker++ --seeds 1,2,3 --steps 100"
                       " --out " +
                       out + kTinyOptions + kSummaryOptions);
  ASSERT_EQ(r.status, 0) << r.output;
  // Runs 0 and 2 on rank 0, run 1 on rank 1; each trainer alone (not a member of the job).
  EXPECT_NE(r.output.find("[experiment 0/2] start walker++/transformer/seed1"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("[experiment 1/2] start walker++/transformer/seed2"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("[experiment 0/2] start walker++/transformer/seed3"), std::string::npos)
      << r.output;
  for (int seed : {1, 2, 3})
    EXPECT_GE(policy_steps(out + "/walker++/transformer/seed" + std::to_string(seed)), 100);
  std::vector<SummaryRow> rows;
  std::string error;
  ASSERT_TRUE(parse_table_csv(slurp(out + "/summary/zero_shot.csv"), &rows, &error)) << error;
  ASSERT_EQ(rows.size(), 6u);
  for (const SummaryRow& row : rows) EXPECT_EQ(row.seeds, 3);
  fs::remove_all(out);
}
#endif

}  // namespace
}  // namespace amorph::trainer
