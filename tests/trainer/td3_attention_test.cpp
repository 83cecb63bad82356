// The attention statistics (trainer/td3 attention.h, attention_report.h): hand-computed numbers
// on three steps of tiny masks (2 limbs, 2 heads), the CSV tables read back, and the runtime's
// masks on a real rollout of the shipped walker policy (every row sums to 1, the column sums of
// a mask total the limb count).
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "amorph/policy.h"
#include "amorph/session.h"
#include "amorph/sim/env.h"
#include "amorph/sim/morphology.h"
#include "amorph/sim/token_layout.h"
#include "amorph/trainer/attention.h"
#include "amorph/trainer/attention_report.h"

namespace amorph::trainer {
namespace {

constexpr double kTight = 1e-9;  // hand-computed numbers from masks exact in binary
constexpr double kFloat = 1e-5;  // sums of float softmax weights

// Three steps, one layer, two heads, two limbs: masks[step] = {head 0 rows, head 1 rows}.
const float kMasks[3][8] = {
    {0.5f, 0.5f, 1.0f, 0.0f, /**/ 0.25f, 0.75f, 0.75f, 0.25f},
    {1.0f, 0.0f, 0.5f, 0.5f, /**/ 0.25f, 0.75f, 0.25f, 0.75f},
    {0.5f, 0.5f, 0.5f, 0.5f, /**/ 1.0f, 0.0f, 0.25f, 0.75f},
};
const float kAngles[3][2] = {{0.0f, 0.1f}, {0.0f, 0.2f}, {0.0f, 0.3f}};

AttentionStats tiny(const int episodes[3]) {
  AttentionStats st({1, 2, 2});
  for (int s = 0; s < 3; ++s) st.add(kMasks[s], kAngles[s], episodes[s]);
  return st;
}

TEST(AttentionStats, MeanStdAndColumnSumsByHand) {
  const int one_episode[3] = {0, 0, 0};
  const AttentionStats st = tiny(one_episode);
  EXPECT_EQ(st.steps(), 3);
  EXPECT_EQ(st.transitions(), 2);
  // Head 0: [0][0] is 0.5, 1, 0.5: mean 2/3, deviations -1/6, 1/3, -1/6, variance 1/18.
  EXPECT_NEAR(st.mean(0, 0, 0, 0), 2.0 / 3, kTight);
  EXPECT_NEAR(st.mean(0, 0, 0, 1), 1.0 / 3, kTight);
  EXPECT_NEAR(st.mean(0, 0, 1, 0), 2.0 / 3, kTight);
  EXPECT_NEAR(st.stddev(0, 0, 0, 0), std::sqrt(1.0 / 18), kTight);
  // Head 1: [1][0] is 0.75, 0.25, 0.25; [1][1] 0.25, 0.75, 0.75.
  EXPECT_NEAR(st.mean(0, 1, 0, 0), 0.5, kTight);
  EXPECT_NEAR(st.mean(0, 1, 1, 0), 1.25 / 3, kTight);
  EXPECT_NEAR(st.mean(0, 1, 1, 1), 1.75 / 3, kTight);
  EXPECT_NEAR(st.stddev(0, 1, 0, 1), std::sqrt((2 * 0.0625 + 0.25) / 3), kTight);
  const std::vector<double> hm = st.head_mean(0);
  ASSERT_EQ(hm.size(), 4u);
  EXPECT_NEAR(hm[0], (2.0 / 3 + 0.5) / 2, kTight);
  EXPECT_NEAR(hm[2], (2.0 / 3 + 1.25 / 3) / 2, kTight);
  EXPECT_NEAR(hm[3], (1.0 / 3 + 1.75 / 3) / 2, kTight);
  // Column sums: head 0 at step 0 is (0.5 + 1, 0.5 + 0); head 1 at step 1 (0.5, 1.5).
  EXPECT_NEAR(st.column_sum(0, 0, 0, 0), 1.5, kTight);
  EXPECT_NEAR(st.column_sum(0, 0, 0, 1), 0.5, kTight);
  EXPECT_NEAR(st.column_sum(1, 0, 1, 0), 0.5, kTight);
  EXPECT_NEAR(st.column_sum(1, 0, 1, 1), 1.5, kTight);
  EXPECT_NEAR(st.column_sum(2, 0, 1, 0), 1.25, kTight);
  EXPECT_NEAR(st.head_mean_column_sum(0, 0, 0), (1.5 + 1.0) / 2, kTight);
  EXPECT_NEAR(st.head_mean_column_sum(2, 0, 1), (1.0 + 0.75) / 2, kTight);
  EXPECT_EQ(st.angle(2, 1), 0.3f);
  EXPECT_EQ(st.episode(2), 0);
}

TEST(AttentionStats, CumulativeChangeAndEntropyByHand) {
  const int one_episode[3] = {0, 0, 0};
  const AttentionStats st = tiny(one_episode);
  // Step 1: head 0 changes by 0.5 in all four entries (2.0), head 1 in its second row (1.0):
  // 3.0 over 2 heads. Step 2: head 0 by 1.0, head 1 by 1.5: 2.5 / 2.
  EXPECT_NEAR(st.change(0, 0), 0.0, kTight);
  EXPECT_NEAR(st.change(1, 0), 1.5, kTight);
  EXPECT_NEAR(st.change(2, 0), 1.25, kTight);
  EXPECT_NEAR(st.cumulative_change(1, 0), 1.5, kTight);
  EXPECT_NEAR(st.cumulative_change(2, 0), 2.75, kTight);
  EXPECT_NEAR(st.change_per_step(0), 2.75 / 2, kTight);
  // Rows: uniform rows (entropy 1) four times, one-hot rows (0) three times, the (1/4, 3/4) rows
  // (h = -(1/4 ln 1/4 + 3/4 ln 3/4) / ln 2) five times, over 3 steps x 2 heads x 2 rows.
  const double h = -(0.25 * std::log(0.25) + 0.75 * std::log(0.75)) / std::log(2.0);
  EXPECT_NEAR(st.mean_entropy(0), (4 + 5 * h) / 12, kTight);
}

TEST(AttentionStats, AResetIsNotAChange) {
  const int reset_before_last[3] = {0, 0, 1};
  const AttentionStats st = tiny(reset_before_last);
  EXPECT_EQ(st.transitions(), 1);
  EXPECT_NEAR(st.change(2, 0), 0.0, kTight);
  EXPECT_NEAR(st.cumulative_change(2, 0), 1.5, kTight);
  EXPECT_NEAR(st.change_per_step(0), 1.5, kTight);
  EXPECT_EQ(st.episode(2), 1);
  // One step alone has no change to count.
  AttentionStats one({1, 2, 2});
  one.add(kMasks[0], kAngles[0], 0);
  EXPECT_TRUE(std::isnan(one.change_per_step(0)));
}

TEST(AttentionStats, LayersAreKeptApart) {
  // Layer 0 never changes, layer 1 alternates between two one-hot rows.
  const float a[2 * 1 * 2 * 2] = {0.5f, 0.5f, 0.5f, 0.5f, /**/ 1, 0, 0, 1};
  const float b[2 * 1 * 2 * 2] = {0.5f, 0.5f, 0.5f, 0.5f, /**/ 0, 1, 1, 0};
  const float angles[2] = {0, 0};
  AttentionStats st({2, 1, 2});
  st.add(a, angles, 0);
  st.add(b, angles, 0);
  st.add(a, angles, 0);
  EXPECT_NEAR(st.change_per_step(0), 0.0, kTight);
  EXPECT_NEAR(st.change_per_step(1), 4.0, kTight);  // every entry moves by 1, one head
  EXPECT_NEAR(st.mean_entropy(0), 1.0, kTight);
  EXPECT_NEAR(st.mean_entropy(1), 0.0, kTight);
  EXPECT_NEAR(st.column_sum(1, 1, 0, 1), 1.0, kTight);
  EXPECT_NEAR(st.mean(1, 0, 0, 0), 2.0 / 3, kTight);
}

TEST(AttentionStats, EntropyAndDifferenceHelpers) {
  const float uniform[4] = {0.25f, 0.25f, 0.25f, 0.25f}, one_hot[4] = {0, 0, 1, 0};
  EXPECT_NEAR(normalised_entropy(uniform, 4), 1.0, kTight);
  EXPECT_NEAR(normalised_entropy(one_hot, 4), 0.0, kTight);
  EXPECT_NEAR(normalised_entropy(one_hot + 2, 1), 1.0, kTight);
  EXPECT_NEAR(mean_abs_difference({0, 1, 0.5}, {1, 1, 0}), 0.5, kTight);
  EXPECT_THROW(mean_abs_difference({0, 1}, {1}), std::invalid_argument);
  EXPECT_THROW(AttentionStats({1, 0, 2}), std::invalid_argument);
}

TEST(AttentionReport, TablesReadBackAndNameLimbsLayersFromOne) {
  const int episodes[3] = {0, 0, 1};
  AttentionRollout r{"a,\"b\".amorph", 7, "body", {"torso", "leg, left"}, 3, tiny(episodes)};
  const std::vector<AttentionMaskRow> masks = mask_rows(r);
  ASSERT_EQ(masks.size(), 8u);
  EXPECT_EQ(masks[1].layer, 1);
  EXPECT_EQ(masks[1].head, 1);
  EXPECT_EQ(masks[1].query, "torso");
  EXPECT_EQ(masks[1].key, "leg, left");
  EXPECT_NEAR(masks[1].mean, 1.0 / 3, kTight);
  std::vector<AttentionMaskRow> masks_back;
  std::string error;
  const std::string text = table_csv(masks);
  EXPECT_EQ(text.substr(0, text.find('\n')), "layer,head,query,key,mean,std");
  EXPECT_NE(text.find(",\"leg, left\","), std::string::npos) << text;  // RFC 4180 quoting
  ASSERT_TRUE(parse_table_csv(text, &masks_back, &error)) << error;
  ASSERT_EQ(masks_back.size(), masks.size());
  EXPECT_EQ(masks_back[1].key, "leg, left");
  EXPECT_NEAR(masks_back[5].stddev, masks[5].stddev, 1e-8);

  const std::vector<AttentionColumnRow> columns = column_rows(r);
  ASSERT_EQ(columns.size(), 3u * 2 * 2);
  EXPECT_EQ(columns.back().step, 2);
  EXPECT_EQ(columns.back().episode, 1);
  EXPECT_EQ(columns.back().head, 2);
  EXPECT_NEAR(columns.back().column_sum, 0.75, kTight);
  EXPECT_NEAR(columns.back().joint_angle, 0.3, 1e-7);
  std::vector<AttentionColumnRow> columns_back;
  ASSERT_TRUE(parse_table_csv(table_csv(columns), &columns_back, &error)) << error;
  EXPECT_EQ(columns_back.size(), columns.size());

  const std::vector<AttentionChangeRow> change = change_rows(r);
  ASSERT_EQ(change.size(), 3u);
  EXPECT_NEAR(change[2].cumulative, 1.5, kTight);

  // Two checkpoints: the second's difference is from the first, the first has none.
  AttentionRollout later = r;
  later.training_steps = 9;
  std::vector<AttentionLayerRow> layers = layer_rows({r, later});
  ASSERT_EQ(layers.size(), 2u);
  EXPECT_FALSE(layers[0].diff_from_previous.has_value());
  ASSERT_TRUE(layers[1].diff_from_previous.has_value());
  EXPECT_NEAR(*layers[1].diff_from_previous, 0.0, kTight);
  EXPECT_EQ(layers[1].checkpoint, 2);
  EXPECT_EQ(layers[1].training_steps, 9u);
  std::vector<AttentionLayerRow> layers_back;
  const std::string layers_text = table_csv(layers);
  ASSERT_TRUE(parse_table_csv(layers_text, &layers_back, &error)) << error;
  EXPECT_FALSE(layers_back[0].diff_from_previous.has_value()) << layers_text;
  EXPECT_EQ(layers_back[0].policy, r.policy);
  // Another kind of table does not parse as this one.
  EXPECT_FALSE(parse_table_csv(table_csv(masks), &layers_back, &error));

  // The pictures are SVG and name what they show.
  for (const std::string& svg :
       {attention_masks_svg(r), attention_columns_svg(r, {}), attention_change_svg(r),
        attention_evolution_svg({r, later}), attention_evolution_curves_svg(layers, "body")}) {
    EXPECT_EQ(svg.rfind("<?xml", 0), 0u);
    EXPECT_NE(svg.find("</svg>"), std::string::npos);
    EXPECT_NE(svg.find("body"), std::string::npos);
  }
  EXPECT_NE(attention_masks_svg(r).find("leg, left"), std::string::npos);

  // Of many checkpoints the grid shows six, the first and the last among them.
  std::vector<AttentionRollout> many(8, r);
  for (size_t k = 0; k < many.size(); ++k) many[k].training_steps = 1000 + k;
  const std::string grid = attention_evolution_svg(many);
  EXPECT_NE(grid.find("6 of the 8 checkpoints"), std::string::npos);
  EXPECT_NE(grid.find("at 1000 steps"), std::string::npos);
  EXPECT_NE(grid.find("at 1007 steps"), std::string::npos);
  size_t maps = 0;
  for (size_t at = grid.find("layer 1 at "); at != std::string::npos;
       at = grid.find("layer 1 at ", at + 1))
    ++maps;
  EXPECT_EQ(maps, 6u);
}

// The runtime's masks on the shipped walker policy's own rollout: each a softmax per row, so
// the column sums of a layer and head total the limb count.
TEST(AttentionStats, RuntimeMasksOnARealRollout) {
  LoadResult loaded = Policy::load_file(AMORPH_WALKER_POLICY);
  ASSERT_TRUE(loaded.ok()) << loaded.message;
  std::string why;
  std::optional<sim::Morphology> m = sim::resolve_morphology("walker_7_main", &why);
  ASSERT_TRUE(m) << why;
  sim::EnvResult made = sim::Env::create(*m, 1);
  ASSERT_TRUE(made.ok()) << made.error;
  sim::Env& env = *made.env;
  SessionResult session = Session::create(loaded.policy, env.limbs());
  ASSERT_TRUE(session.ok()) << session.message;
  const TransformerConfig& t = loaded.policy->config().transformer();
  const int n = env.limbs(), F = env.features_per_limb();
  const AttentionShape shape{t.layers, t.heads, n};
  const int angle = sim::token_fields(env.token_layout())->angle();
  std::vector<float> tokens(static_cast<size_t>(n) * F), actions(n), masks(shape.floats()),
      angles(n);
  AttentionStats st(shape);
  constexpr int kSteps = 300;
  int episode = 0;
  for (int s = 0; s < kSteps; ++s) {
    env.observe(tokens.data());
    ASSERT_EQ(session.session->act(tokens.data(), n, actions.data(), masks.data()), ActStatus::kOk);
    for (int l = 0; l < t.layers; ++l)
      for (int h = 0; h < t.heads; ++h)
        for (int i = 0; i < n; ++i) {
          double row = 0;
          for (int j = 0; j < n; ++j) {
            const float a = masks[shape.index(l, h, i, j)];
            ASSERT_GE(a, 0.0f);
            row += a;
          }
          ASSERT_NEAR(row, 1.0, kFloat) << "step " << s << " layer " << l << " head " << h;
        }
    for (int j = 0; j < n; ++j) angles[j] = tokens[static_cast<size_t>(j) * F + angle];
    st.add(masks.data(), angles.data(), episode);
    if (env.step(actions.data()).done()) {
      env.reset();
      ++episode;
    }
  }
  for (int64_t s = 0; s < st.steps(); ++s)
    for (int l = 0; l < t.layers; ++l)
      for (int h = 0; h < t.heads; ++h) {
        double total = 0;
        for (int j = 0; j < n; ++j) total += st.column_sum(s, l, h, j);
        ASSERT_NEAR(total, n, n * kFloat);
      }
  for (int l = 0; l < t.layers; ++l) {
    double mean_total = 0;
    for (double v : st.head_mean(l)) mean_total += v;
    EXPECT_NEAR(mean_total, n, n * kFloat);
    EXPECT_GE(st.mean_entropy(l), 0.0);
    EXPECT_LE(st.mean_entropy(l), 1.0 + kFloat);
  }
  // The torso has no joint: its angle is 0 by the layout (and a leg's is not always 0).
  double leg = 0;
  for (int64_t s = 0; s < st.steps(); ++s) {
    EXPECT_EQ(st.angle(s, 0), 0.0);
    leg += std::abs(st.angle(s, 1));
  }
  EXPECT_GT(leg, 0.0);
}

TEST(TokenLayout, NamesAndOffsets) {
  EXPECT_EQ(sim::token_fields("smp-limb-19")->angle(), 16);
  EXPECT_EQ(sim::token_fields("nervenet-limb-21")->angle(), 18);
  EXPECT_EQ(sim::token_fields("limb-20")->type_slots, 5);
  EXPECT_EQ(sim::token_layout_name(5), "limb-20");
  EXPECT_FALSE(sim::token_fields("limb-19"));  // that layout is named smp-limb-19
  EXPECT_FALSE(sim::token_fields("limb-15"));  // no type slot
  EXPECT_FALSE(sim::token_fields("smp-limb-19+action"));
  EXPECT_FALSE(sim::token_fields("limb-2x"));
}

}  // namespace
}  // namespace amorph::trainer
