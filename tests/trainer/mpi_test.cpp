// `mpirun -n 2 amorph train` against one process (docs/scale.md): the same bits for the same
// chunk count, a checkpoint that resumes with another rank count, the large-batch mode equal on
// one and two ranks, and stops: SIGINT to mpirun ends every rank at one safe point with a clean
// checkpoint, and a rank killed outright ends the job without a half-written file.
//
// Open MPI is kept on this machine: shared memory between the ranks, and its own out-of-band
// messages on the loopback interface only.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <string>

#include "amorph/trainer/run.h"
#include "support/run_command.h"
#include "trainer/td3_fixtures.h"

namespace amorph::trainer {
namespace {

using amorph::testing::run_command;

const std::string kAmorph = AMORPH_BINARY;
const std::string kMpirun = MPIRUN_BINARY;

std::string mpirun(int ranks) {
  return kMpirun + " -n " + std::to_string(ranks) + " --oversubscribe" +
         (geteuid() == 0 ? " --allow-run-as-root" : "") +
         " --mca btl self,vader --mca oob_tcp_if_include lo ";
}

// A toy network at the paper's batch of 100, which is cut into 2 chunks for 1 and 2 workers:
// one process with 1 or 2 threads and 2 ranks of 1 thread compute the same sums.
const std::string kRun =
    " train --envs walker_2_main,hopper_3 --config small --d-model 16 --layers 1 --ff-dim 16"
    " --batch-size 100 --start-timesteps 25 --max-episode-steps 30 --quiet";

// The complete state of a run directory's checkpoint, loaded.
std::unique_ptr<Trainer> load_run(const std::string& dir) {
  TrainConfig c;
  std::string error;
  EXPECT_EQ(read_checkpoint_config(checkpoint_path(dir), &c, &error), TrainError::kNone) << error;
  TrainerResult t = Trainer::load(checkpoint_path(dir), c, 1);
  EXPECT_TRUE(t.ok()) << t.message;
  return std::move(t.trainer);
}

bool same_floats(const nn::AlignedBuffer<float>& a, const nn::AlignedBuffer<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

// Bit for bit: networks, targets, Adam, counters and every replay buffer.
void expect_same_state(const std::string& dir_a, const std::string& dir_b) {
  std::unique_ptr<Trainer> a = load_run(dir_a), b = load_run(dir_b);
  ASSERT_TRUE(a && b);
  const nn::Td3Networks &na = a->networks(), &nb = b->networks();
  EXPECT_TRUE(same_floats(na.actor, nb.actor)) << dir_a << " vs " << dir_b;
  EXPECT_TRUE(same_floats(na.actor_target, nb.actor_target));
  EXPECT_TRUE(same_floats(na.critic, nb.critic));
  EXPECT_TRUE(same_floats(na.critic_target, nb.critic_target));
  EXPECT_TRUE(same_floats(na.actor_adam.v, nb.actor_adam.v));
  EXPECT_TRUE(same_floats(na.critic_adam.m, nb.critic_adam.m));
  EXPECT_EQ(na.critic_adam.step, nb.critic_adam.step);
  EXPECT_EQ(a->counters().total_steps, b->counters().total_steps);
  EXPECT_EQ(a->counters().updates, b->counters().updates);
  ASSERT_EQ(a->num_envs(), b->num_envs());
  for (int e = 0; e < a->num_envs(); ++e) {
    const ReplayBuffer &ba = a->buffer(e), &bb = b->buffer(e);
    ASSERT_EQ(ba.size(), bb.size());
    for (int64_t r = 0; r < ba.runs(); ++r)
      EXPECT_EQ(std::memcmp(ba.run(r), bb.run(r),
                            ba.run_records(r) * ba.floats_per_transition() * sizeof(float)),
                0);
  }
}

TEST(Mpi, TwoRanksTrainTheBitsOfOneProcess) {
  const std::string two = testing::fresh_dir("mpi_two"), one = testing::fresh_dir("mpi_one"),
                    threads = testing::fresh_dir("mpi_threads");
  auto r = run_command(mpirun(2) + kAmorph + kRun + " --steps 400 --threads 1 --out " + two);
  ASSERT_EQ(r.status, 0) << r.output;
  r = run_command(kAmorph + kRun + " --steps 400 --threads 1 --out " + one);
  ASSERT_EQ(r.status, 0) << r.output;
  r = run_command(kAmorph + kRun + " --steps 400 --threads 2 --out " + threads);
  ASSERT_EQ(r.status, 0) << r.output;
  expect_same_state(two, one);
  expect_same_state(two, threads);
  // Only rank 0 writes: one config.json, one metrics header.
  EXPECT_TRUE(std::filesystem::exists(two + "/config.json"));
  for (const std::string& d : {two, one, threads}) std::filesystem::remove_all(d);
}

// Three workers cut the batch into 3 chunks and the 64 pieces of every array unevenly (22,
// 21, 21): three ranks of one thread against one process of three threads.
TEST(Mpi, ThreeRanksTrainTheBitsOfThreeThreads) {
  const std::string ranks = testing::fresh_dir("mpi_three"), threads = testing::fresh_dir("mpi_3t");
  auto r = run_command(mpirun(3) + kAmorph + kRun + " --steps 300 --threads 1 --out " + ranks);
  ASSERT_EQ(r.status, 0) << r.output;
  r = run_command(kAmorph + kRun + " --steps 300 --threads 3 --out " + threads);
  ASSERT_EQ(r.status, 0) << r.output;
  expect_same_state(ranks, threads);
  for (const std::string& d : {ranks, threads}) std::filesystem::remove_all(d);
}

TEST(Mpi, ACheckpointResumesWithAnotherRankCount) {
  const std::string split = testing::fresh_dir("mpi_split"),
                    straight = testing::fresh_dir("mpi_straight");
  auto r = run_command(mpirun(2) + kAmorph + kRun + " --steps 200 --threads 1 --out " + split);
  ASSERT_EQ(r.status, 0) << r.output;
  // Resumed alone, then on two ranks again.
  r = run_command(kAmorph + " train --resume --quiet --threads 1 --steps 300 --out " + split);
  ASSERT_EQ(r.status, 0) << r.output;
  r = run_command(mpirun(2) + kAmorph + " train --resume --quiet --threads 1 --steps 400 --out " +
                  split);
  ASSERT_EQ(r.status, 0) << r.output;
  r = run_command(kAmorph + kRun + " --steps 400 --threads 2 --out " + straight);
  ASSERT_EQ(r.status, 0) << r.output;
  expect_same_state(split, straight);
  for (const std::string& d : {split, straight}) std::filesystem::remove_all(d);
}

TEST(Mpi, LargeBatchModeGivesTheSameBitsOnOneAndTwoRanks) {
  const std::string two = testing::fresh_dir("mpi_wide2"), one = testing::fresh_dir("mpi_wide1");
  const std::string wide = kRun + " --morphologies-per-step 2 --steps 400 --threads 1 --out ";
  auto r = run_command(mpirun(2) + kAmorph + wide + two);
  ASSERT_EQ(r.status, 0) << r.output;
  r = run_command(kAmorph + wide + one);
  ASSERT_EQ(r.status, 0) << r.output;
  expect_same_state(two, one);
  std::unique_ptr<Trainer> t = load_run(two);
  ASSERT_TRUE(t);
  EXPECT_EQ(t->config().morphologies_per_step, 2);
  for (const std::string& d : {two, one}) std::filesystem::remove_all(d);
}

// mpirun passes SIGINT on to the ranks as SIGTERM; they agree to stop at one safe point, rank 0
// writes the checkpoint, and --resume continues it.
TEST(Mpi, SigintStopsEveryRankAtOneSafePoint) {
  const std::string dir = testing::fresh_dir("mpi_sigint");
  auto r = run_command("sh -c '" + mpirun(2) + kAmorph + kRun +
                       " --steps 100000000 --threads 1 --out " + dir +
                       " & pid=$!; for i in $(seq 600); do"
                       " [ \"$(wc -l < " + dir + "/metrics.csv 2>/dev/null || echo 0)\" -ge 3 ] && break;"
                       " sleep 0.1; done; kill -INT $pid; wait $pid'");
  EXPECT_NE(r.status, 0) << r.output;
  std::unique_ptr<Trainer> t = load_run(dir);
  ASSERT_TRUE(t);
  const int64_t steps = t->counters().total_steps;
  EXPECT_GT(steps, 0);
  r = run_command(kAmorph + " train --resume --quiet --threads 1 --out " + dir + " --steps " +
                  std::to_string(steps + 50));
  ASSERT_EQ(r.status, 0) << r.output;
  std::filesystem::remove_all(dir);
}

// A rank killed outright (SIGKILL: no handler runs) takes the job down; what rank 0 had
// written stays whole, and --resume continues it.
TEST(Mpi, AKilledRankLeavesTheLastCheckpointWhole) {
  const std::string dir = testing::fresh_dir("mpi_kill");
  auto r = run_command(
      "sh -c '" + mpirun(2) + kAmorph + kRun + " --checkpoint-every 50 --steps 100000000"
      " --threads 1 --out " + dir + " & pid=$!; for i in $(seq 600); do"
      " [ -f " + dir + "/checkpoint.ckpt ] && [ \"$(wc -l < " + dir +
      "/metrics.csv)\" -ge 5 ] && break; sleep 0.1; done;"
      " kill -KILL $(pgrep -P $pid | tail -1); wait $pid'");
  EXPECT_NE(r.status, 0) << r.output;
  std::unique_ptr<Trainer> t = load_run(dir);
  ASSERT_TRUE(t);
  const int64_t steps = t->counters().total_steps;
  r = run_command(kAmorph + " train --resume --quiet --threads 1 --out " + dir + " --steps " +
                  std::to_string(steps + 50));
  ASSERT_EQ(r.status, 0) << r.output;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace amorph::trainer
