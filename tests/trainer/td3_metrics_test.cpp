// Metrics files and the learning-curve picture: CSV rows round-trip (names with commas
// quoted), a resumed run trims rows after its checkpoint, the Hann smoothing matches a hand
// computation, the SVG has one curve and legend entry per env and well-formed axes, and the
// runs-against-wall-clock picture averages each run's evaluations over its envs.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "amorph/trainer/metrics.h"
#include "trainer/td3_fixtures.h"

namespace amorph::trainer {
namespace {

MetricsRow row(int64_t round, const std::string& env, double ret) {
  MetricsRow r;
  r.round = round;
  r.total_steps = 100 * round;
  r.env = env;
  r.episode_return = ret;
  r.episode_length = 40;
  r.counted_length = 39;
  r.transitions = 55;
  r.critic_loss = 0.125;
  r.actor_loss = -3.5;
  r.updates = 70;
  r.random_phase = round < 2;
  r.wall_time = 1.5 * round;
  return r;
}

TEST(Td3Metrics, CsvLinesRoundTripAndQuoteCommas) {
  const MetricsRow a = row(3, "walker:left1,right1", 12.25);
  MetricsRow b;
  ASSERT_TRUE(parse_csv_line(csv_line(a), &b)) << csv_line(a);
  EXPECT_EQ(b.env, a.env);
  EXPECT_EQ(b.round, 3);
  EXPECT_EQ(b.total_steps, 300);
  EXPECT_DOUBLE_EQ(b.episode_return, 12.25);
  EXPECT_EQ(b.counted_length, 39);
  EXPECT_TRUE(b.random_phase == false);
  std::vector<std::string> f;
  ASSERT_TRUE(split_csv("a,\"b,\"\"c\"\"\",d", &f));
  EXPECT_EQ(f, (std::vector<std::string>{"a", "b,\"c\"", "d"}));
  EXPECT_FALSE(split_csv("a,\"unterminated", &f));
  EXPECT_FALSE(parse_csv_line("1,2,three", &b));
}

TEST(Td3Metrics, ResumeKeepsRowsUpToTheCheckpointRound) {
  const std::string dir = testing::fresh_dir("csv");
  const std::string path = dir + "/metrics.csv";
  std::string error;
  {
    MetricsLog log;
    ASSERT_TRUE(log.open(path, false, 0, &error)) << error;
    for (int r = 1; r <= 5; ++r) ASSERT_TRUE(log.append({row(r, "a", r), row(r, "b", -r)}, &error));
  }
  MetricsLog resumed;
  ASSERT_TRUE(resumed.open(path, true, 3, &error)) << error;
  ASSERT_EQ(resumed.rows().size(), 6u);
  EXPECT_EQ(resumed.rows().back().round, 3);
  ASSERT_TRUE(resumed.append({row(4, "a", 40)}, &error));
  MetricsLog again;
  ASSERT_TRUE(again.open(path, true, 100, &error)) << error;
  ASSERT_EQ(again.rows().size(), 7u);
  EXPECT_DOUBLE_EQ(again.rows().back().episode_return, 40);
  // A file that is not ours is reported, not overwritten.
  { std::ofstream(path) << "something,else\n1,2\n"; }
  MetricsLog foreign;
  EXPECT_FALSE(foreign.open(path, true, 3, &error));
  EXPECT_NE(error.find("header"), std::string::npos) << error;
  std::filesystem::remove_all(dir);
}

TEST(Td3Metrics, HannSmoothingByHand) {
  // half_width 1: weights cos²(pi k / 4) for k = -1, 0, 1 = 0.5, 1, 0.5.
  const std::vector<double> s = hann_smooth({0, 4, 8, 0}, 1);
  ASSERT_EQ(s.size(), 4u);
  EXPECT_NEAR(s[0], (1 * 0 + 0.5 * 4) / 1.5, 1e-12);
  EXPECT_NEAR(s[1], (0.5 * 0 + 4 + 0.5 * 8) / 2, 1e-12);
  EXPECT_NEAR(s[2], (0.5 * 4 + 8 + 0.5 * 0) / 2, 1e-12);
  EXPECT_NEAR(s[3], (0.5 * 8 + 0) / 1.5, 1e-12);
  EXPECT_EQ(hann_smooth({1, 2, 3}, 0), (std::vector<double>{1, 2, 3}));
}

TEST(Td3Metrics, LearningCurveHasACurveAndLegendPerEnv) {
  std::vector<MetricsRow> rows;
  for (int r = 1; r <= 100; ++r) {
    rows.push_back(row(r, "walker_2_main", 10.0 * r));
    rows.push_back(row(r, "hopper<3>", 500 - 2.0 * r));
  }
  std::vector<EvalRow> evals = {{50, 5000, "walker_2_main", 5, 480, 12, 300}};
  const std::string svg = learning_curve_svg(rows, &evals, "test & title");
  EXPECT_EQ(svg.rfind("<?xml", 0), 0u);
  EXPECT_NE(svg.find("</svg>"), std::string::npos);
  auto count = [&](const std::string& what) {
    size_t n = 0;
    for (size_t p = svg.find(what); p != std::string::npos; p = svg.find(what, p + 1)) ++n;
    return n;
  };
  // Raw and smoothed polyline per env (100 rounds: smoothing on).
  EXPECT_EQ(count("<polyline"), 4u);
  EXPECT_EQ(count(">walker_2_main</text>"), 1u);
  EXPECT_EQ(count(">hopper&lt;3&gt;</text>"), 1u);  // names are escaped
  EXPECT_NE(svg.find("test &amp; title"), std::string::npos);
  EXPECT_EQ(count("<circle"), 1u);
  EXPECT_NE(svg.find("total env steps"), std::string::npos);
  EXPECT_NE(svg.find("episode return"), std::string::npos);
  // Two distinct colours.
  EXPECT_NE(svg.find("#1f77b4"), std::string::npos);
  EXPECT_NE(svg.find("#ff7f0e"), std::string::npos);
  // An empty run still draws valid axes.
  const std::string empty = learning_curve_svg({}, nullptr, "empty");
  EXPECT_NE(empty.find("no rounds yet"), std::string::npos);
  EXPECT_EQ(empty.find("nan"), std::string::npos);
}

TEST(Td3Metrics, ReadCsvReadsWhatTheLogWroteAndNamesBadLines) {
  const std::string dir = testing::fresh_dir("readcsv");
  const std::string path = dir + "/eval.csv";
  std::string error;
  {
    EvalLog log;
    ASSERT_TRUE(log.open(path, false, 0, &error)) << error;
    ASSERT_TRUE(log.append({{7, 700, "a", 5, 12.5, 0.5, 100}}, &error)) << error;
  }
  std::vector<EvalRow> rows;
  ASSERT_TRUE(read_csv(path, &rows, &error)) << error;
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].round, 7);
  EXPECT_DOUBLE_EQ(rows[0].mean_return, 12.5);
  // A damaged line in the middle is named; a missing file too.
  { std::ofstream(path, std::ios::app) << "8,800,a,5,zz,1,1\n9,900,a,5,1,1,1\n"; }
  EXPECT_FALSE(read_csv(path, &rows, &error));
  EXPECT_NE(error.find(":3:"), std::string::npos) << error;
  EXPECT_FALSE(read_csv(dir + "/none.csv", &rows, &error));
  EXPECT_NE(error.find("none.csv"), std::string::npos) << error;
  std::filesystem::remove_all(dir);
}

TEST(Td3Metrics, RunsComparisonAveragesEvalsOverEnvsAgainstWallMinutes) {
  // Run "fast": round 2 ends at 120 s, its two envs evaluate to 100 +- 3 and 300 +- 4.
  RunLogs fast{"fast", {row(1, "a", 0), row(1, "b", 0), row(2, "a", 0), row(2, "b", 0)}, {}};
  fast.metrics[2].wall_time = fast.metrics[3].wall_time = 120;
  fast.evals = {{2, 200, "a", 5, 100, 3, 10}, {2, 200, "b", 5, 300, 4, 10}};
  RunLogs slow{"slow", {row(1, "a", 0)}, {{1, 100, "a", 5, 50, 1, 10}}};
  slow.metrics[0].wall_time = 30;
  const std::vector<RunCurvePoint> p = run_eval_curve(fast);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0].round, 2);
  EXPECT_DOUBLE_EQ(p[0].wall_minutes, 2.0);
  EXPECT_DOUBLE_EQ(p[0].mean_return, 200.0);
  EXPECT_DOUBLE_EQ(p[0].stderr_return, 2.5);  // sqrt(3² + 4²) / 2
  EXPECT_EQ(p[0].envs, 2);
  const std::string svg = runs_comparison_svg({fast, slow}, "configs");
  auto count = [&](const std::string& what) {
    size_t n = 0;
    for (size_t q = svg.find(what); q != std::string::npos; q = svg.find(what, q + 1)) ++n;
    return n;
  };
  EXPECT_EQ(count("<polyline"), 2u);
  EXPECT_EQ(count("<circle"), 2u);
  EXPECT_NE(svg.find("<title>fast: 200.0 +- 2.5 at 2.0 min (step 200)</title>"),
            std::string::npos) << svg;
  EXPECT_NE(svg.find("<title>slow: 50.0 +- 1.0 at 0.5 min (step 100)</title>"),
            std::string::npos);
  EXPECT_NE(svg.find("training wall-clock minutes"), std::string::npos);
  EXPECT_EQ(svg.find("nan"), std::string::npos);
  // Runs without evaluations still give a valid picture that says why it is empty.
  const std::string empty = runs_comparison_svg({RunLogs{"none", {row(1, "a", 0)}, {}}}, "e");
  EXPECT_NE(empty.find("--eval-every"), std::string::npos);
}

}  // namespace
}  // namespace amorph::trainer
