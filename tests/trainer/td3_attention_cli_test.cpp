// `amorph attention` through the built binary on the shipped walker policy: the files it writes
// parse, and its mean masks, column sums and joint angles equal an independent recomputation
// (the same rollout recorded by `amorph rollout --dump`, its tokens replayed through a fresh
// runtime Session whose attention the test averages itself); --policies on checkpoints; and
// the refusals (an SMP policy, a body whose tokens do not fit, bad options), which write nothing.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "amorph/policy.h"
#include "amorph/session.h"
#include "amorph/trainer/attention_report.h"
#include "support/run_command.h"
#include "support/temp_dir.h"

namespace amorph::trainer {
namespace {

using amorph::testing::run_command;
using amorph::testing::TempDir;

const std::string kAmorph = AMORPH_BINARY;
const std::string kPolicy = AMORPH_WALKER_POLICY;
const std::string kSmpPolicy = AMORPH_SMP_WALKER_POLICY;
const std::string kNerveNetPolicy = AMORPH_NERVENET_WALKER_POLICY;
constexpr int kSteps = 250;
constexpr int kLimbs = 7, kFeatures = 19;
// Where env.h's token layout puts the normalised joint angle for 4 limb-type slots: xpos,
// xvelp, xvelr, expmap (3 each), then the slots. Written out here, not taken from
// token_layout.h, so that the command's use of the layout is checked against the layout itself.
constexpr int kAngleFeature = 3 + 3 + 3 + 3 + 4;
constexpr double kCsvDigits = 1e-7;  // "%.9g" of numbers in [0, 7]

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

template <typename Row>
std::vector<Row> read_rows(const std::string& path) {
  std::vector<Row> rows;
  std::string error;
  EXPECT_TRUE(std::filesystem::exists(path)) << path;
  EXPECT_TRUE(parse_table_csv(slurp(path), &rows, &error)) << path << ": " << error;
  return rows;
}

std::vector<float> json_floats(const std::string& line, const std::string& key) {
  std::vector<float> v;
  size_t at = line.find("\"" + key + "\":[");
  if (at == std::string::npos) return v;
  const char* p = line.c_str() + at + key.size() + 4;
  while (*p && *p != ']') {
    char* end = nullptr;
    v.push_back(std::strtof(p, &end));
    p = *end == ',' ? end + 1 : end;
  }
  return v;
}

// The tokens the policy saw at each step of `amorph rollout --dump` (the line before each step
// line: the reset state or the previous step's), and the actions it answered.
struct Recorded {
  std::vector<std::vector<float>> tokens, actions;
  std::vector<int> episodes;
};
Recorded read_dump(const std::string& path) {
  Recorded r;
  std::ifstream in(path);
  std::string line;
  std::vector<float> seen;
  const std::string episode_key = "\"episode\":";
  while (std::getline(in, line)) {
    if (line.find("\"step\":") != std::string::npos) {
      r.tokens.push_back(seen);
      r.actions.push_back(json_floats(line, "action"));
      r.episodes.push_back(std::atoi(line.c_str() + line.find(episode_key) + episode_key.size()));
    }
    seen = json_floats(line, "tokens");
  }
  return r;
}

class AttentionCli : public ::testing::Test {
 protected:
  TempDir dir_{"amorph_attention"};
  std::string out(const std::string& name) const { return dir_.path() + "/" + name; }
  std::string attention(const std::string& args) const {
    return kAmorph + " attention --env walker_7_main --steps " + std::to_string(kSteps) + " " +
           args;
  }
};

TEST_F(AttentionCli, FilesParseAndEqualAReplayOfTheRecordedTokens) {
  const std::string d = out("one");
  auto r = run_command(attention("--policy " + kPolicy + " --seed 2 --out " + d));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("change/step"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("wrote 7 files to " + d), std::string::npos) << r.output;
  for (const char* svg : {"attention_masks.svg", "attention_columns.svg", "attention_change.svg"}) {
    const std::string text = slurp(d + "/" + svg);
    EXPECT_EQ(text.rfind("<?xml", 0), 0u) << svg;
    EXPECT_NE(text.find("</svg>"), std::string::npos) << svg;
  }
  const auto masks = read_rows<AttentionMaskRow>(d + "/attention_masks.csv");
  const auto columns = read_rows<AttentionColumnRow>(d + "/attention_columns.csv");
  const auto change = read_rows<AttentionChangeRow>(d + "/attention_change.csv");
  const auto layers = read_rows<AttentionLayerRow>(d + "/attention_layers.csv");

  LoadResult loaded = Policy::load_file(kPolicy);
  ASSERT_TRUE(loaded.ok()) << loaded.message;
  const TransformerConfig& t = loaded.policy->config().transformer();
  const int L = t.layers, H = t.heads, n = kLimbs;
  ASSERT_EQ(masks.size(), static_cast<size_t>(L * H * n * n));
  ASSERT_EQ(columns.size(), static_cast<size_t>(kSteps * L * H * n));
  ASSERT_EQ(change.size(), static_cast<size_t>(kSteps * L));
  ASSERT_EQ(layers.size(), static_cast<size_t>(L));

  // The same rollout, recorded by amorph rollout, replayed through a fresh Session.
  const std::string dump = out("rollout.jsonl");
  auto rr = run_command(kAmorph + " rollout --env walker_7_main --policy " + kPolicy +
                        " --seed 2 --steps " + std::to_string(kSteps) + " --dump " + dump);
  ASSERT_EQ(rr.status, 0) << rr.output;
  const Recorded rec = read_dump(dump);
  ASSERT_EQ(rec.tokens.size(), static_cast<size_t>(kSteps));
  SessionResult session = Session::create(loaded.policy, n);
  ASSERT_TRUE(session.ok()) << session.message;
  const size_t per_step = static_cast<size_t>(L) * H * n * n;
  std::vector<double> sum(per_step, 0.0);
  std::vector<float> weights(per_step), actions(n);
  std::map<std::string, int> limb_index;
  for (int j = 0; j < n; ++j) limb_index[masks[j].key] = j;  // row j: layer 1, head 1, torso, key j
  ASSERT_EQ(limb_index.size(), static_cast<size_t>(n));
  double max_column_error = 0, max_angle_error = 0;
  for (int s = 0; s < kSteps; ++s) {
    ASSERT_EQ(rec.tokens[s].size(), static_cast<size_t>(n * kFeatures));
    ASSERT_EQ(session.session->act(rec.tokens[s].data(), n, actions.data(), weights.data()),
              ActStatus::kOk);
    for (int j = 0; j < n; ++j) ASSERT_EQ(actions[j], rec.actions[s][j]) << "step " << s;
    for (size_t k = 0; k < per_step; ++k) sum[k] += weights[k];
    for (int l = 0; l < L; ++l)
      for (int h = 0; h < H; ++h)
        for (int j = 0; j < n; ++j) {
          const AttentionColumnRow& c = columns[((static_cast<size_t>(s) * L + l) * H + h) * n + j];
          ASSERT_EQ(c.step, s);
          ASSERT_EQ(c.episode, rec.episodes[s]);
          ASSERT_EQ(limb_index.at(c.limb), j);
          double column = 0;
          for (int i = 0; i < n; ++i) column += weights[((l * H + h) * n + i) * n + j];
          max_column_error = std::max(max_column_error, std::abs(c.column_sum - column));
          max_angle_error =
              std::max(max_angle_error,
                       std::abs(c.joint_angle -
                                rec.tokens[s][static_cast<size_t>(j) * kFeatures + kAngleFeature]));
        }
  }
  EXPECT_LT(max_column_error, 1e-5);
  EXPECT_LT(max_angle_error, kCsvDigits);
  double max_mean_error = 0;
  for (const AttentionMaskRow& m : masks) {
    const size_t k =
        ((static_cast<size_t>(m.layer - 1) * H + (m.head - 1)) * n + limb_index.at(m.query)) * n +
        limb_index.at(m.key);
    max_mean_error = std::max(max_mean_error, std::abs(m.mean - sum[k] / kSteps));
  }
  EXPECT_LT(max_mean_error, kCsvDigits);

  // The column sums of each step, layer and head total n; the cumulative change adds up.
  std::map<std::tuple<int64_t, int, int>, double> totals;
  for (const AttentionColumnRow& c : columns) totals[{c.step, c.layer, c.head}] += c.column_sum;
  for (const auto& [key, total] : totals) ASSERT_NEAR(total, n, 1e-5);
  for (int l = 1; l <= L; ++l) {
    double c = 0;
    for (const AttentionChangeRow& row : change)
      if (row.layer == l) {
        c += row.change;
        ASSERT_NEAR(row.cumulative, c, 1e-6 * (1 + c));
      }
    EXPECT_GT(c, 0.0);
    EXPECT_GE(layers[l - 1].entropy, 0.0);
    EXPECT_LE(layers[l - 1].entropy, 1.0);
    EXPECT_EQ(layers[l - 1].steps, kSteps);
    EXPECT_FALSE(layers[l - 1].diff_from_previous.has_value());
  }

  // From standard input: the same numbers.
  const std::string d2 = out("stdin");
  auto piped = run_command(attention("--policy - --seed 2 --out " + d2 + " < " + kPolicy));
  ASSERT_EQ(piped.status, 0) << piped.output;
  EXPECT_EQ(slurp(d2 + "/attention_masks.csv"), slurp(d + "/attention_masks.csv"));
  EXPECT_EQ(read_rows<AttentionLayerRow>(d2 + "/attention_layers.csv")[0].policy, "-");
}

TEST_F(AttentionCli, TheTimeSeriesPictureShowsTheChosenLayerHeadAndLimbs) {
  const std::string d = out("pick");
  auto r = run_command(attention("--policy " + kPolicy + " --layer 2 --head 1 --limbs left1,4 " +
                                 "--plot-steps 50 --out " + d));
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string svg = slurp(d + "/attention_columns.svg");
  EXPECT_NE(svg.find("layer 2, head 1"), std::string::npos);
  EXPECT_NE(svg.find(">left1<"), std::string::npos);
  EXPECT_NE(svg.find(">right1<"), std::string::npos);  // limb 4 of walker_7_main
  EXPECT_EQ(svg.find(">left2<"), std::string::npos);
  EXPECT_NE(svg.find("steps 0..49 of 250"), std::string::npos);
}

TEST_F(AttentionCli, PoliciesCompareCheckpointsInTrainingOrder) {
  // A checkpoint of the same network early in training: amorph train for one round.
  const std::string start = out("start");
  auto t = run_command(kAmorph + " train --envs walker_7_main --config small --steps 1 --seed 1 " +
                       "--threads 1 --quiet --out " + start);
  ASSERT_EQ(t.status, 0) << t.output;
  const std::string early = start + "/policy.amorph";
  const std::string d = out("evolution");
  auto r = run_command(attention("--policies " + early + "," + kPolicy + " --out " + d));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("wrote 4 files"), std::string::npos) << r.output;
  const auto rows = read_rows<AttentionLayerRow>(d + "/attention_evolution.csv");
  const auto masks = read_rows<AttentionHeadMeanRow>(d + "/attention_evolution_masks.csv");
  for (const char* svg : {"attention_evolution.svg", "attention_evolution_curves.svg"})
    EXPECT_NE(slurp(d + "/" + svg).find("</svg>"), std::string::npos) << svg;
  ASSERT_EQ(rows.size(), 4u);  // 2 checkpoints x 2 layers
  EXPECT_EQ(rows[0].checkpoint, 1);
  EXPECT_EQ(rows[0].policy, early);
  EXPECT_EQ(rows[3].checkpoint, 2);
  EXPECT_LT(rows[0].training_steps, rows[3].training_steps);
  EXPECT_FALSE(rows[0].diff_from_previous.has_value());
  ASSERT_TRUE(rows[3].diff_from_previous.has_value());
  EXPECT_GT(*rows[3].diff_from_previous, 0.0);
  ASSERT_EQ(masks.size(), 2u * 2 * kLimbs * kLimbs);
  // The difference is that of the head-averaged mean masks in the masks file.
  for (int layer = 1; layer <= 2; ++layer) {
    double diff = 0;
    for (size_t k = 0; k < masks.size() / 2; ++k)
      if (masks[k].layer == layer)
        diff += std::abs(masks[k + masks.size() / 2].mean - masks[k].mean);
    EXPECT_NEAR(*rows[layer + 1].diff_from_previous, diff / (kLimbs * kLimbs), 1e-6);
  }
  // The same policy twice: the same rollout, nothing differs.
  auto same = run_command(attention("--policies " + kPolicy + "," + kPolicy + " --out " + d + "2"));
  ASSERT_EQ(same.status, 0) << same.output;
  for (const AttentionLayerRow& row : read_rows<AttentionLayerRow>(d + "2/attention_evolution.csv"))
    if (row.checkpoint == 2) {
      EXPECT_EQ(*row.diff_from_previous, 0.0);
    }

  // Out of training order, or checkpoints of different networks: refused, nothing written.
  auto reversed =
      run_command(attention("--policies " + kPolicy + "," + early + " --out " + out("reversed")));
  EXPECT_EQ(reversed.status, 1) << reversed.output;
  EXPECT_NE(reversed.output.find("must be in training order"), std::string::npos)
      << reversed.output;
  const std::string other = out("other");
  auto t2 = run_command(kAmorph + " train --envs walker_7_main --config small --d-model 16 " +
                        "--layers 1 --ff-dim 16 --steps 1 --threads 1 --quiet --out " + other);
  ASSERT_EQ(t2.status, 0) << t2.output;
  auto mixed = run_command(
      attention("--policies " + other + "/policy.amorph," + kPolicy + " --out " + out("mixed")));
  EXPECT_EQ(mixed.status, 1) << mixed.output;
  EXPECT_NE(mixed.output.find("1 layers against 2"), std::string::npos) << mixed.output;
  auto with_smp = run_command(
      attention("--policies " + kPolicy + "," + kSmpPolicy + " --out " + out("with_smp")));
  EXPECT_EQ(with_smp.status, 1) << with_smp.output;
  for (const char* name : {"reversed", "mixed", "with_smp"})
    EXPECT_FALSE(std::filesystem::exists(out(name))) << name;
}

TEST_F(AttentionCli, RefusalsSayWhyAndWriteNothing) {
  struct Case {
    std::string args, message;
    int status;
  };
  const std::string p = " --policy " + kPolicy;
  const std::vector<Case> cases = {
      {"--policy " + kSmpPolicy,
       "attention masks exist for the transformer only; " + kSmpPolicy + " is an smp policy", 1},
      {"--policy " + kNerveNetPolicy, kNerveNetPolicy + " is a nervenet policy", 1},
      {p + " --env nervenet_hopper", "this policy was not trained for this body", 1},
      {"--policy /nonexistent/policy.amorph", "/nonexistent/policy.amorph", 1},
      {p + " --steps 1", "--steps: must be in 2..100000, got '1'", 2},
      {p + " --steps 100001", "--steps: must be in 2..100000, got '100001'", 2},
      {p + " --layer 3", "--layer 3: the policy has 2 layers", 2},
      {p + " --head 3", "--head 3: the policy has 2 heads", 2},
      {p + " --layer 0", "--layer: must be in 1..1024, got '0'", 2},
      {p + " --limbs left1,nose", "has no limb 'nose'; its limbs: torso, left1", 2},
      {p + " --policies " + kPolicy, "give exactly one of --policy FILE and --policies", 2},
      {"", "give exactly one of --policy FILE and --policies", 2},
      {"--policies -,-", "only one may be '-'", 2},
      {"--policies " + kPolicy + " --layer 2", "--layer chooses what the --policy", 2},
  };
  for (const Case& c : cases) {
    const std::string d = out("refused");
    // --env comes last so that a case's own --env overrides the default body.
    auto r = run_command(kAmorph + " attention --steps 20 " + c.args + " --out " + d +
                         (c.args.find("--env") == std::string::npos ? " --env walker_7_main" : ""));
    EXPECT_EQ(r.status, c.status) << c.args << ": " << r.output;
    EXPECT_NE(r.output.find(c.message), std::string::npos) << c.args << ": " << r.output;
    EXPECT_FALSE(std::filesystem::exists(d)) << c.args;
  }
  // An --out that is a file: nothing replaces it.
  const std::string file = dir_.write("a_file", "keep");
  auto r = run_command(attention("--policy " + kPolicy + " --out " + file));
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("cannot make the directory"), std::string::npos) << r.output;
  EXPECT_EQ(slurp(file), "keep");
  // --help gives the ranges.
  auto help = run_command(kAmorph + " attention --help");
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.output.find("(2..100000; default: 1000)"), std::string::npos) << help.output;
}

}  // namespace
}  // namespace amorph::trainer
