// `amorph train` and `amorph eval` end to end through the built binary: the files a run writes,
// SIGINT ending in a clean checkpoint that --resume continues, the typed refusals (unknown env
// or suite, --resume without a checkpoint or with another configuration), and eval's numbers.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "amorph/policy.h"
#include "amorph/trainer/metrics.h"
#include "amorph/trainer/run.h"
#include "support/run_command.h"
#include "trainer/td3_fixtures.h"

namespace amorph::trainer {
namespace {

using amorph::testing::run_command;

const std::string kAmorph = AMORPH_BINARY;
// A toy network and short episodes: a run of a few hundred steps takes seconds.
const std::string kTiny =
    " --config small --d-model 16 --layers 1 --ff-dim 16 --batch-size 8 --start-timesteps 25"
    " --max-episode-steps 30 --threads 1 --quiet";

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(Td3Cli, TrainWritesEveryOutputAndEvalReadsThePolicy) {
  const std::string dir = testing::fresh_dir("cli");
  auto r = run_command(kAmorph + " train --envs walker_2_main,hopper_3 --steps 200 --out " + dir +
                       kTiny + " --seed 3 --checkpoint-every 100");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("env steps/s"), std::string::npos) << r.output;
  for (const std::string& f : {checkpoint_path(dir), policy_path(dir), metrics_path(dir),
                               curve_path(dir), dir + "/config.json"})
    EXPECT_TRUE(std::filesystem::exists(f)) << f;
  const std::string config = slurp(dir + "/config.json");
  EXPECT_NE(config.find("\"d_model\":16"), std::string::npos) << config;
  EXPECT_NE(config.find("\"envs\":[\"hopper_3\",\"walker_2_main\"]"), std::string::npos);
  EXPECT_NE(config.find("\"seed\":3"), std::string::npos);
  const std::string csv = slurp(metrics_path(dir));
  EXPECT_EQ(csv.rfind("round,total_steps,env,episode_return", 0), 0u);
  EXPECT_NE(csv.find(",walker_2_main,"), std::string::npos);

  // The policy file: the runtime loads it; its metadata says what it was trained on.
  LoadResult p = Policy::load_file(policy_path(dir));
  ASSERT_TRUE(p.ok()) << p.message;
  EXPECT_EQ(p.policy->metadata().role, "actor");
  EXPECT_EQ(p.policy->metadata().trained_on,
            (std::vector<std::string>{"hopper_3", "walker_2_main"}));
  EXPECT_GE(p.policy->metadata().training_steps, 200u);
  EXPECT_EQ(p.policy->metadata().created_utc.size(), 20u);
  EXPECT_EQ(p.policy->config().transformer().d_model, 16);

  // Eval: deterministic, so two runs with one seed agree; JSON carries every episode.
  const std::string eval = kAmorph + " eval --policy " + policy_path(dir) +
                           " --envs walker_2_main,hopper_3 --episodes 3 --seed 5 --json"
                           " --max-episode-steps 30";
  auto e1 = run_command(eval), e2 = run_command(eval);
  ASSERT_EQ(e1.status, 0) << e1.output;
  EXPECT_EQ(e1.output, e2.output);
  EXPECT_NE(e1.output.find("\"env\":\"walker_2_main\""), std::string::npos) << e1.output;
  EXPECT_NE(e1.output.find("\"stderr_return\""), std::string::npos);
  EXPECT_NE(e1.output.find("\"training_steps\""), std::string::npos);
  // The table form and the random baseline.
  auto table = run_command(kAmorph + " eval --random --suite walker++ --split test --episodes 2"
                           " --max-episode-steps 30");
  ASSERT_EQ(table.status, 0) << table.output;
  EXPECT_NE(table.output.find("walker_3_main"), std::string::npos) << table.output;
  EXPECT_NE(table.output.find("walker_6_main"), std::string::npos) << table.output;
  std::filesystem::remove_all(dir);
}

TEST(Td3Cli, SigintWritesACleanCheckpointThatResumeContinues) {
  const std::string dir = testing::fresh_dir("sigint");
  // Far more steps than the run gets: the signal arrives mid-run, once the run has written its
  // first metrics row (a fixed delay is not enough on a loaded machine, where start-up alone can
  // take seconds), and at the latest after 60 s.
  auto r = run_command("sh -c '" + kAmorph + " train --envs walker_2_main,hopper_3 --steps 10000000"
                       " --out " + dir + kTiny + " & pid=$!; for i in $(seq 600); do"
                       " [ \"$(wc -l < " + dir + "/metrics.csv 2>/dev/null || echo 0)\" -ge 2 ] && break;"
                       " sleep 0.1; done; kill -INT $pid; wait $pid'");
  ASSERT_EQ(r.status, 130) << r.output;
  TrainConfig c;
  std::string error;
  ASSERT_EQ(read_checkpoint_config(checkpoint_path(dir), &c, &error), TrainError::kNone) << error;
  TrainerResult t = Trainer::load(checkpoint_path(dir), c, 1);
  ASSERT_TRUE(t.ok()) << t.message;
  const int64_t steps = t.trainer->counters().total_steps;
  // --resume alone takes the run's configuration from the checkpoint.
  auto resumed = run_command(kAmorph + " train --resume --out " + dir + " --steps " +
                             std::to_string(steps + 50) + " --quiet --threads 1");
  ASSERT_EQ(resumed.status, 0) << resumed.output;
  TrainerResult u = Trainer::load(checkpoint_path(dir), c, 1);
  ASSERT_TRUE(u.ok()) << u.message;
  EXPECT_GE(u.trainer->counters().total_steps, steps + 50);
  std::filesystem::remove_all(dir);
}

// The progress lines: each round's mean critic loss over all its TD3 iterations, as
// metrics.csv has it per env (weighted by each env's iterations).
TEST(Td3Cli, ProgressLinesShowTheRoundsLosses) {
  const std::string dir = testing::fresh_dir("progress");
  std::string loud = kTiny;
  loud.erase(loud.find(" --quiet"), std::string(" --quiet").size());
  auto r = run_command(kAmorph + " train --envs walker_2_main,hopper_3 --steps 150 --out " + dir +
                       loud + " --seed 4 --checkpoint-every 0 2>&1");
  ASSERT_EQ(r.status, 0) << r.output;
  MetricsLog log;
  std::string error;
  ASSERT_TRUE(log.open(metrics_path(dir), true, 1 << 30, &error)) << error;
  std::map<int64_t, std::array<double, 2>> sums;  // round -> critic loss sum, iterations
  for (const MetricsRow& row : log.rows()) {
    sums[row.round][0] += row.critic_loss * row.updates;
    sums[row.round][1] += row.updates;
  }
  int checked = 0;
  std::istringstream lines(r.output);
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("[train] done round ", 0) != 0) continue;
    const int64_t round = std::stoll(line.substr(std::string("[train] done round ").size()));
    const size_t at = line.find("loss critic ");
    ASSERT_TRUE(sums.count(round)) << line;
    if (sums[round][1] == 0) {
      EXPECT_EQ(at, std::string::npos) << "a round without iterations shows no loss: " << line;
      continue;
    }
    ASSERT_NE(at, std::string::npos) << line;
    double critic = 0, actor = 0;
    ASSERT_EQ(std::sscanf(line.c_str() + at, "loss critic %lf actor %lf", &critic, &actor), 2)
        << line;
    const double want = sums[round][0] / sums[round][1];
    EXPECT_NEAR(critic, want, 1e-3 * std::abs(want) + 1e-12) << line;
    EXPECT_NE(critic, 0.0) << line;
    ++checked;
  }
  EXPECT_GE(checked, 2) << r.output;
  std::filesystem::remove_all(dir);
}

// A resume without the schedule options keeps the run's: evaluations go on at the same
// interval, and config.json says so. Given again, they win.
TEST(Td3Cli, ResumeKeepsTheRunsScheduleUnlessGivenAgain) {
  const std::string dir = testing::fresh_dir("schedule");
  auto r = run_command(kAmorph + " train --envs walker_2_main --steps 60 --out " + dir + kTiny +
                       " --eval-every 30 --eval-episodes 2 --checkpoint-every 40");
  ASSERT_EQ(r.status, 0) << r.output;
  auto eval_rows = [&] {
    const std::string csv = slurp(dir + "/eval.csv");
    return std::count(csv.begin(), csv.end(), '\n');
  };
  const auto rows_before = eval_rows();
  ASSERT_GE(rows_before, 2);  // the header and at least one evaluation
  // Temporary files a killed run left (a process that is gone) are removed on resume; one of a
  // live process is not.
  const pid_t gone = ::fork();
  if (gone == 0) ::_exit(0);
  ::waitpid(gone, nullptr, 0);
  const std::string stale = dir + "/checkpoint.ckpt.tmp." + std::to_string(gone);
  const std::string stale_csv = dir + "/eval.csv.tmp." + std::to_string(gone);
  const std::string live = dir + "/metrics.csv.tmp.1";  // pid 1 is always alive
  // A kept policy's temporary (--keep-policies) is the run's too; a file the run does not
  // write is the user's, whatever its name, and stays.
  std::filesystem::create_directories(dir + "/policies");
  const std::string stale_kept = dir + "/policies/policy_000000000040.amorph.tmp." +
                                 std::to_string(gone);
  const std::string users = dir + "/notes.txt.tmp." + std::to_string(gone);
  const std::string users_kept = dir + "/policies/policy_40.amorph.tmp." + std::to_string(gone);
  for (const std::string& f : {stale, stale_csv, live, stale_kept, users, users_kept})
    std::ofstream(f) << "partial";
  r = run_command(kAmorph + " train --resume --out " + dir + " --steps 150");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("removed 3 stale temporary files"), std::string::npos) << r.output;
  for (const std::string& f : {stale, stale_csv, stale_kept})
    EXPECT_FALSE(std::filesystem::exists(f)) << f;
  for (const std::string& f : {live, users, users_kept}) {
    EXPECT_TRUE(std::filesystem::exists(f)) << f;
    std::filesystem::remove(f);
  }
  EXPECT_GE(eval_rows(), rows_before + 2) << slurp(dir + "/eval.csv");
  std::string config = slurp(dir + "/config.json");
  EXPECT_NE(config.find("\"eval_every\":30,\"eval_episodes\":2"), std::string::npos) << config;
  EXPECT_NE(config.find("\"checkpoint_every\":40"), std::string::npos) << config;
  EXPECT_NE(config.find("\"threads\":1"), std::string::npos) << config;
  r = run_command(kAmorph + " train --resume --out " + dir + " --steps 160 --quiet --eval-every 0");
  ASSERT_EQ(r.status, 0) << r.output;
  config = slurp(dir + "/config.json");
  EXPECT_NE(config.find("\"eval_every\":0"), std::string::npos) << config;

  // best_policy.amorph is the actor of the evaluation round with the highest mean return.
  {
    std::vector<EvalRow> evals;
    std::string error;
    ASSERT_TRUE(read_csv(dir + "/eval.csv", &evals, &error)) << error;
    std::map<int64_t, std::pair<double, int64_t>> sums;  // round -> (sum of means, steps)
    for (const EvalRow& e : evals) {
      sums[e.round].first += e.mean_return;
      sums[e.round].second = e.total_steps;
    }
    double best = -1e300;
    int64_t best_steps = -1;
    for (const auto& [round, v] : sums)
      if (v.first > best) best = v.first, best_steps = v.second;
    LoadResult p = Policy::load_file(best_policy_path(dir));
    ASSERT_TRUE(p.ok()) << p.message;
    EXPECT_EQ(static_cast<int64_t>(p.policy->metadata().training_steps), best_steps);
  }

  // amorph curves draws the run (and reports a missing one by name).
  r = run_command(kAmorph + " curves --runs " + dir + " --labels tiny --out " + dir +
                  "/runs.svg --json");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("\"label\":\"tiny\""), std::string::npos) << r.output;
  EXPECT_NE(slurp(dir + "/runs.svg").find("<title>tiny: "), std::string::npos);
  r = run_command(kAmorph + " curves --runs " + dir + "," + dir + "/gone --out " + dir + "/x.svg");
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("gone/metrics.csv"), std::string::npos) << r.output;
  r = run_command(kAmorph + " curves --runs " + dir + " --labels a,b --out " + dir + "/x.svg");
  EXPECT_EQ(r.status, 2) << r.output;
  // Against env steps: the axis and the default title say so; an unknown axis is refused.
  r = run_command(kAmorph + " curves --runs " + dir + " --x steps --out " + dir + "/steps.svg");
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string by_steps = slurp(dir + "/steps.svg");
  EXPECT_NE(by_steps.find(">env steps<"), std::string::npos);
  EXPECT_NE(by_steps.find("training runs against env steps"), std::string::npos);
  r = run_command(kAmorph + " curves --runs " + dir + " --x hours --out " + dir + "/x.svg");
  EXPECT_EQ(r.status, 2) << r.output;
  std::filesystem::remove_all(dir);
}

TEST(Td3Cli, RefusesBadInputWithClearMessages) {
  const std::string dir = testing::fresh_dir("clibad");
  auto r = run_command(kAmorph + " train --envs walker_2_main,not_a_robot --steps 10 --out " +
                       dir + kTiny);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("not_a_robot"), std::string::npos) << r.output;
  r = run_command(kAmorph + " train --suite nope++ --steps 10 --out " + dir + kTiny);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("walker++"), std::string::npos) << r.output;  // lists the suites
  r = run_command(kAmorph + " train --resume --steps 10 --out " + dir + "/none" + kTiny);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("--resume"), std::string::npos) << r.output;
  r = run_command(kAmorph + " train --envs walker_2_main --steps 10 --out " + dir + kTiny +
                  " --lr banana");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("lr"), std::string::npos) << r.output;
  // A run, then a resume that changes a hyperparameter: refused, naming it; the run is intact.
  r = run_command(kAmorph + " train --envs walker_2_main --steps 40 --out " + dir + kTiny);
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string before = slurp(checkpoint_path(dir));
  r = run_command(kAmorph + " train --resume --steps 80 --out " + dir + kTiny + " --tau 0.005");
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("tau: "), std::string::npos) << r.output;
  EXPECT_EQ(slurp(checkpoint_path(dir)), before);
  // A corrupted checkpoint: refused as such.
  {
    std::string bytes = before;
    bytes[bytes.size() / 2] ^= 1;
    std::ofstream(checkpoint_path(dir), std::ios::binary | std::ios::trunc) << bytes;
  }
  r = run_command(kAmorph + " train --resume --steps 80 --out " + dir + kTiny);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("corrupted"), std::string::npos) << r.output;
  // eval: a missing policy file, a suite without a test list, mismatched token layouts.
  r = run_command(kAmorph + " eval --policy " + dir + "/missing.amorph --envs walker_2_main");
  EXPECT_EQ(r.status, 1) << r.output;
  r = run_command(kAmorph + " eval --random --suite hopper++ --split test");
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("no test"), std::string::npos) << r.output;
  r = run_command(kAmorph + " eval --policy " + policy_path(dir) + " --envs nervenet_hopper");
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("21"), std::string::npos) << r.output;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace amorph::trainer
