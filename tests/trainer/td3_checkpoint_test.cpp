// Checkpoints and resume: a run stopped anywhere it can stop (after a round, after the
// collection, after any TD3 iteration), saved, loaded into a new Trainer and continued ends in
// the same state bit for bit as the run that never stopped: networks, targets, Adam moments and
// steps, buffers, counters. The same through run_training's N/2 + resume + N/2. Bad checkpoints
// (missing, truncated, corrupted, another configuration) and bad starts are refused with the
// right typed error and change nothing.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "amorph/trainer/metrics.h"
#include "amorph/trainer/run.h"
#include "trainer/td3_fixtures.h"

namespace amorph::trainer {
namespace {

using testing::expect_same_state;
using testing::fresh_dir;
using testing::make_trainer;
using testing::tiny_config;

TrainConfig two_envs() { return tiny_config({"walker_2_main", "hopper_3"}, 11); }

// Rounds until total_steps >= steps, as run_training does.
void run_to(Trainer& t, int64_t steps) {
  while (t.inside_round() || t.counters().total_steps < steps)
    ASSERT_EQ(t.advance(), Trainer::Outcome::kRoundDone);
}

std::unique_ptr<Trainer> save_and_load(const Trainer& t, const std::string& path, int threads) {
  std::string error;
  EXPECT_TRUE(t.save(path, &error)) << error;
  TrainerResult r = Trainer::load(path, t.config(), threads);
  EXPECT_TRUE(r.ok()) << r.message;
  return std::move(r.trainer);
}

class Td3Resume : public ::testing::TestWithParam<int> {};

// Stops after `stop_after` safe-point questions of the second round (0: right after its
// collection), saves, loads and continues; compares with the uninterrupted run.
TEST_P(Td3Resume, StopAnywhereSaveLoadContinueIsBitIdentical) {
  const int stop_after = GetParam();
  const int threads = 2;
  const std::string dir = fresh_dir("resume" + std::to_string(stop_after));
  auto straight = make_trainer(two_envs(), threads);
  auto stopped = make_trainer(two_envs(), threads);
  ASSERT_TRUE(straight && stopped);
  const int64_t target = 250;  // several rounds, random phase (50) and policy phase
  run_to(*straight, target);

  ASSERT_EQ(stopped->advance(), Trainer::Outcome::kRoundDone);
  int asked = 0;
  ASSERT_EQ(stopped->advance([&] { return asked++ == stop_after; }), Trainer::Outcome::kStopped);
  EXPECT_TRUE(stopped->inside_round());
  EXPECT_EQ(stopped->last_round().round, 2);
  auto resumed = save_and_load(*stopped, dir + "/ckpt", threads);
  ASSERT_TRUE(resumed);
  EXPECT_TRUE(resumed->inside_round());
  // The loaded state is the saved one, before anything continues.
  expect_same_state(*stopped, *resumed);
  run_to(*resumed, target);
  expect_same_state(*straight, *resumed);
  // And they keep agreeing: env streams and noise streams were restored too.
  ASSERT_EQ(straight->advance(), Trainer::Outcome::kRoundDone);
  ASSERT_EQ(resumed->advance(), Trainer::Outcome::kRoundDone);
  expect_same_state(*straight, *resumed);
  for (int i = 0; i < straight->num_envs(); ++i)
    EXPECT_EQ(straight->last_round().envs[i].first_return,
              resumed->last_round().envs[i].first_return);
  std::filesystem::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(SafePoints, Td3Resume, ::testing::Values(0, 1, 7));

TEST(Td3Checkpoint, SmpStopSaveLoadContinueIsBitIdentical) {
  // SMP's networks, its twin critic in one network and its graphs (a flipped walker among
  // them) through the same checkpoint as the transformer's.
  const TrainConfig c = testing::tiny_smp_config({"walker_3_flipped", "hopper_3"}, 5);
  const std::string dir = fresh_dir("smp_resume");
  auto straight = make_trainer(c, 2);
  auto stopped = make_trainer(c, 2);
  ASSERT_TRUE(straight && stopped);
  EXPECT_TRUE(straight->networks().twin_heads);
  EXPECT_EQ(straight->config().actor.as<SmpConfig>()->max_children, 2);  // from the bodies
  run_to(*straight, 200);
  ASSERT_EQ(stopped->advance(), Trainer::Outcome::kRoundDone);
  int asked = 0;
  ASSERT_EQ(stopped->advance([&] { return asked++ == 3; }), Trainer::Outcome::kStopped);
  auto resumed = save_and_load(*stopped, dir + "/ckpt", 2);
  ASSERT_TRUE(resumed);
  EXPECT_EQ(resumed->config().actor.as<SmpConfig>()->max_children, 2);
  run_to(*resumed, 200);
  expect_same_state(*straight, *resumed);
  std::filesystem::remove_all(dir);
}

TEST(Td3Checkpoint, SaveBetweenRoundsAndContinue) {
  const std::string dir = fresh_dir("between");
  auto straight = make_trainer(two_envs());
  auto first = make_trainer(two_envs());
  run_to(*straight, 200);
  run_to(*first, 100);
  auto second = save_and_load(*first, dir + "/ckpt", 1);
  ASSERT_TRUE(second);
  EXPECT_FALSE(second->inside_round());
  run_to(*second, 200);
  expect_same_state(*straight, *second);
  std::filesystem::remove_all(dir);
}

// N steps straight vs N/2, then --resume to N, through run_training and the output directory.
TEST(Td3Checkpoint, RunTrainingHalfAndResumeEqualsStraight) {
  const std::string a = fresh_dir("straight"), b = fresh_dir("halves");
  RunOptions opt;
  opt.steps = 240;
  opt.threads = 2;
  opt.checkpoint_every = 70;
  opt.out_dir = a;
  RunResult ra = run_training(two_envs(), opt);
  ASSERT_EQ(ra.end, RunEnd::kFinished) << ra.message;
  opt.out_dir = b;
  opt.steps = 120;
  RunResult rb = run_training(two_envs(), opt);
  ASSERT_EQ(rb.end, RunEnd::kFinished) << rb.message;
  EXPECT_LT(rb.counters.total_steps, ra.counters.total_steps);
  opt.steps = 240;
  opt.resume = true;
  RunResult rc = run_training(two_envs(), opt);
  ASSERT_EQ(rc.end, RunEnd::kFinished) << rc.message;
  TrainerResult x = Trainer::load(checkpoint_path(a), two_envs(), 2);
  TrainerResult y = Trainer::load(checkpoint_path(b), two_envs(), 2);
  ASSERT_TRUE(x.ok() && y.ok()) << x.message << y.message;
  expect_same_state(*x.trainer, *y.trainer);
  // The metrics are the same rows (wall time aside) and the curve and policy exist.
  MetricsLog ma, mb;
  std::string error;
  ASSERT_TRUE(ma.open(metrics_path(a), true, 1 << 30, &error)) << error;
  ASSERT_TRUE(mb.open(metrics_path(b), true, 1 << 30, &error)) << error;
  ASSERT_EQ(ma.rows().size(), mb.rows().size());
  for (size_t i = 0; i < ma.rows().size(); ++i) {
    EXPECT_EQ(ma.rows()[i].round, mb.rows()[i].round);
    EXPECT_EQ(ma.rows()[i].env, mb.rows()[i].env);
    EXPECT_EQ(ma.rows()[i].episode_return, mb.rows()[i].episode_return);
    EXPECT_EQ(ma.rows()[i].critic_loss, mb.rows()[i].critic_loss);
  }
  EXPECT_TRUE(std::filesystem::exists(policy_path(b)));
  EXPECT_TRUE(std::filesystem::exists(curve_path(b)));
  std::filesystem::remove_all(a);
  std::filesystem::remove_all(b);
}

TEST(Td3Checkpoint, StopFlagEndsAtASafePointWithACheckpoint) {
  const std::string dir = fresh_dir("stopflag");
  std::atomic<int> stop{0};
  RunOptions opt;
  opt.out_dir = dir;
  opt.steps = 100000;
  opt.threads = 1;
  opt.stop = &stop;
  int lines = 0;
  opt.progress = [&](const std::string&) {
    if (++lines == 3) stop = 2;  // during the second round's progress line
  };
  RunResult r = run_training(two_envs(), opt);
  EXPECT_EQ(r.end, RunEnd::kInterrupted) << r.message;
  TrainerResult t = Trainer::load(checkpoint_path(dir), two_envs(), 1);
  ASSERT_TRUE(t.ok()) << t.message;
  EXPECT_EQ(t.trainer->counters().total_steps, r.counters.total_steps);
  EXPECT_TRUE(std::filesystem::exists(policy_path(dir)));
  std::filesystem::remove_all(dir);
}

class Td3BadCheckpoint : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fresh_dir("bad");
    auto t = make_trainer(two_envs());
    run_to(*t, 60);
    std::string error;
    ASSERT_TRUE(t->save(path(), &error)) << error;
    std::ifstream in(path(), std::ios::binary);
    bytes_.assign(std::istreambuf_iterator<char>(in), {});
    ASSERT_GT(bytes_.size(), 1000u);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string path() const { return dir_ + "/ckpt"; }
  void write(const std::vector<char>& b) {
    std::ofstream out(path(), std::ios::binary | std::ios::trunc);
    out.write(b.data(), static_cast<std::streamsize>(b.size()));
  }
  TrainError load_error(const TrainConfig& c, std::string* message = nullptr) {
    TrainerResult r = Trainer::load(path(), c, 1);
    if (message) *message = r.message;
    EXPECT_EQ(r.ok(), r.error == TrainError::kNone);
    return r.error;
  }
  std::string dir_;
  std::vector<char> bytes_;
};

TEST_F(Td3BadCheckpoint, IntactLoads) { EXPECT_EQ(load_error(two_envs()), TrainError::kNone); }

TEST_F(Td3BadCheckpoint, MissingFile) {
  std::filesystem::remove(path());
  EXPECT_EQ(load_error(two_envs()), TrainError::kNoCheckpoint);
}

TEST_F(Td3BadCheckpoint, TruncatedAnywhere) {
  for (size_t cut : {size_t{0}, size_t{5}, size_t{31}, size_t{32}, bytes_.size() / 2,
                     bytes_.size() - 1}) {
    write(std::vector<char>(bytes_.begin(), bytes_.begin() + cut));
    std::string msg;
    EXPECT_EQ(load_error(two_envs(), &msg), TrainError::kCorruptCheckpoint) << cut;
    EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
  }
}

TEST_F(Td3BadCheckpoint, FlippedBytes) {
  // The magic, the version, the size, the CRC, the config text, the networks, the buffers.
  for (size_t at : {size_t{0}, size_t{9}, size_t{17}, size_t{25}, size_t{40}, bytes_.size() / 3,
                    bytes_.size() - 2}) {
    std::vector<char> b = bytes_;
    b[at] ^= 0x10;
    write(b);
    std::string msg;
    EXPECT_EQ(load_error(two_envs(), &msg), TrainError::kCorruptCheckpoint) << at << ": " << msg;
  }
}

TEST_F(Td3BadCheckpoint, NotACheckpoint) {
  write(std::vector<char>(4096, 'x'));
  std::string msg;
  EXPECT_EQ(load_error(two_envs(), &msg), TrainError::kCorruptCheckpoint);
  EXPECT_NE(msg.find("not an amorph checkpoint"), std::string::npos) << msg;
}

TEST_F(Td3BadCheckpoint, AnotherConfigurationIsAMismatchNamingTheField) {
  TrainConfig c = two_envs();
  c.td3.lr = 5e-4;
  std::string msg;
  EXPECT_EQ(load_error(c, &msg), TrainError::kCheckpointMismatch);
  EXPECT_NE(msg.find("lr: "), std::string::npos) << msg;
  c = two_envs();
  c.envs = {"walker_2_main", "hopper_4"};
  EXPECT_EQ(load_error(c, &msg), TrainError::kCheckpointMismatch);
  EXPECT_NE(msg.find("envs: "), std::string::npos) << msg;
  c = two_envs();
  c.collection.post_reset_next_obs = false;
  EXPECT_EQ(load_error(c, &msg), TrainError::kCheckpointMismatch);
  EXPECT_NE(msg.find("post_reset_next_obs"), std::string::npos) << msg;
}

TEST_F(Td3BadCheckpoint, ConfigReadsBackFromTheCheckpoint) {
  TrainConfig c;
  std::string error;
  ASSERT_EQ(read_checkpoint_config(path(), &c, &error), TrainError::kNone) << error;
  TrainConfig expected = two_envs();
  TrainerResult t = Trainer::create(expected, 1);
  ASSERT_TRUE(t.ok());
  // Features and token layout are derived when the envs are built: compare after that.
  TrainerResult u = Trainer::create(c, 1);
  ASSERT_TRUE(u.ok()) << u.message;
  EXPECT_TRUE(config_differences(t.trainer->config(), u.trainer->config()).empty());
}

TEST(Td3Start, RefusesBadStarts) {
  TrainConfig c = tiny_config({"walker_2_main", "no_such_robot"});
  TrainerResult r = Trainer::create(c, 1);
  EXPECT_EQ(r.error, TrainError::kUnknownEnv);
  EXPECT_NE(r.message.find("no_such_robot"), std::string::npos) << r.message;
  r = Trainer::create(tiny_config({"walker_2_main", "nervenet_hopper"}), 1);
  EXPECT_EQ(r.error, TrainError::kIncompatibleEnvs) << r.message;
  r = Trainer::create(tiny_config({"walker_2_main", "walker_2_main"}), 1);
  EXPECT_EQ(r.error, TrainError::kIncompatibleEnvs) << r.message;
  c = tiny_config({"walker_2_main"});
  c.actor.transformer().heads = 3;  // does not divide 16
  r = Trainer::create(c, 1);
  EXPECT_EQ(r.error, TrainError::kBadConfig) << r.message;
  EXPECT_EQ(Trainer::create(tiny_config({"walker_2_main"}), 0).error, TrainError::kBadConfig);
}

TEST(Td3Start, NewRunRefusesADirectoryHoldingARunAndResumeNeedsOne) {
  const std::string dir = fresh_dir("refuse");
  RunOptions opt;
  opt.out_dir = dir;
  opt.steps = 20;
  opt.threads = 1;
  opt.resume = true;
  RunResult r = run_training(two_envs(), opt);
  EXPECT_EQ(r.end, RunEnd::kFailed);
  EXPECT_EQ(r.error, TrainError::kNoCheckpoint) << r.message;
  opt.resume = false;
  r = run_training(two_envs(), opt);
  ASSERT_EQ(r.end, RunEnd::kFinished) << r.message;
  const auto before = std::filesystem::last_write_time(checkpoint_path(dir));
  r = run_training(two_envs(), opt);
  EXPECT_EQ(r.end, RunEnd::kFailed);
  EXPECT_NE(r.message.find("--resume"), std::string::npos) << r.message;
  EXPECT_EQ(std::filesystem::last_write_time(checkpoint_path(dir)), before);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace amorph::trainer
