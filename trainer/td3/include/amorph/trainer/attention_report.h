// The files of the attention analysis (`amorph attention`, docs/attention.md) as text: the CSV
// rows of one rollout's statistics (attention.h) and of several checkpoints side by side, and the
// SVG pictures, drawn with the trainer's shared plot pieces so that they look like its other
// pictures.
//
// Files, each a table with one definition of its columns (the columns() visitors below; header,
// lines and parse all come from it; RFC 4180 quoting):
//   attention_masks.csv     layer, head, query, key, mean, std: the mean mask over the rollout
//                           and each entry's population standard deviation
//   attention_columns.csv   step, episode, layer, head, limb, column_sum, joint_angle: per step
//                           how much all limbs attend to the limb (sum over the queries), and
//                           the limb's normalised joint angle at that step
//   attention_change.csv    step, episode, layer, change, cumulative: AttentionStats::change and
//                           C_l(t)
//   attention_layers.csv    per checkpoint and layer: steps, mean normalised row entropy, change
//   (attention_evolution.csv with several checkpoints)  per step, and the mean absolute difference
//                           of the head-averaged mean mask from the previous checkpoint's (empty
//                           for the first)
//   attention_evolution_masks.csv  checkpoint, training_steps, layer, query, key, mean: the
//                           head-averaged mean masks of each checkpoint
// Layers and heads are numbered from 1 in the files and pictures (the paper's "first layer");
// steps from 0; query and key are limb names.
//
// Ownership: values. Cost: linear in the rows (a rollout of T steps has T L H n column rows).
// Thread safety: no shared state. Errors: parse_table_csv returns false and a message naming the
// line; the rest cannot fail.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "amorph/trainer/attention.h"

namespace amorph::trainer {

// One policy's rollout and what the pictures call it by. Invariant: limbs.size() ==
// stats.shape().limbs.
struct AttentionRollout {
  std::string policy;              // as the user named it (a path, or "-")
  uint64_t training_steps = 0;     // from the policy's metadata
  std::string env;                 // the body's name
  std::vector<std::string> limbs;  // its limb names, torso first
  uint64_t seed = 0;               // of the env's reset noise
  AttentionStats stats;
};

struct AttentionMaskRow {
  int layer = 0, head = 0;      // from 1
  std::string query, key;       // limb names: the attending limb (row), the attended one (column)
  double mean = 0, stddev = 0;  // over the steps (population standard deviation)

  template <typename Self, typename Visit>
  static void columns(Self& r, Visit&& visit) {
    visit("layer", r.layer);
    visit("head", r.head);
    visit("query", r.query);
    visit("key", r.key);
    visit("mean", r.mean);
    visit("std", r.stddev);
  }
};

struct AttentionColumnRow {
  int64_t step = 0;
  int episode = 0;          // from 0; a new one after each reset
  int layer = 0, head = 0;  // from 1
  std::string limb;
  double column_sum = 0;   // sum over the queries of A[query][limb]
  double joint_angle = 0;  // the limb's token angle (q - lo) / (hi - lo) at this step (torso: 0)

  template <typename Self, typename Visit>
  static void columns(Self& r, Visit&& visit) {
    visit("step", r.step);
    visit("episode", r.episode);
    visit("layer", r.layer);
    visit("head", r.head);
    visit("limb", r.limb);
    visit("column_sum", r.column_sum);
    visit("joint_angle", r.joint_angle);
  }
};

struct AttentionChangeRow {
  int64_t step = 0;
  int episode = 0;
  int layer = 0;          // from 1
  double change = 0;      // sum over heads, queries, keys of |A_s - A_{s-1}| / heads
  double cumulative = 0;  // C_l(step)

  template <typename Self, typename Visit>
  static void columns(Self& r, Visit&& visit) {
    visit("step", r.step);
    visit("episode", r.episode);
    visit("layer", r.layer);
    visit("change", r.change);
    visit("cumulative", r.cumulative);
  }
};

struct AttentionLayerRow {
  int checkpoint = 0;  // from 1, in the order given
  std::string policy;
  uint64_t training_steps = 0;
  int layer = 0;                             // from 1
  int64_t steps = 0;                         // of the rollout
  double entropy = 0;                        // AttentionStats::mean_entropy
  double change_per_step = 0;                // AttentionStats::change_per_step
  std::optional<double> diff_from_previous;  // mean |head-mean mask - the previous checkpoint's|

  template <typename Self, typename Visit>
  static void columns(Self& r, Visit&& visit) {
    visit("checkpoint", r.checkpoint);
    visit("policy", r.policy);
    visit("training_steps", r.training_steps);
    visit("layer", r.layer);
    visit("steps", r.steps);
    visit("entropy", r.entropy);
    visit("change_per_step", r.change_per_step);
    visit("diff_from_previous", r.diff_from_previous);
  }
};

struct AttentionHeadMeanRow {
  int checkpoint = 0;
  uint64_t training_steps = 0;
  int layer = 0;
  std::string query, key;
  double mean = 0;  // the mean mask averaged over the heads

  template <typename Self, typename Visit>
  static void columns(Self& r, Visit&& visit) {
    visit("checkpoint", r.checkpoint);
    visit("training_steps", r.training_steps);
    visit("layer", r.layer);
    visit("query", r.query);
    visit("key", r.key);
    visit("mean", r.mean);
  }
};

// The rows of one rollout, in the order layer, head, query, key (masks), step, layer, head, limb
// (columns) and step, layer (change).
std::vector<AttentionMaskRow> mask_rows(const AttentionRollout& rollout);
std::vector<AttentionColumnRow> column_rows(const AttentionRollout& rollout);
std::vector<AttentionChangeRow> change_rows(const AttentionRollout& rollout);
// One row per checkpoint and layer; the differences compare each checkpoint with the one before.
// Checkpoints must share the shape (layers, heads, limbs); throws std::invalid_argument if not.
std::vector<AttentionLayerRow> layer_rows(const std::vector<AttentionRollout>& checkpoints);
std::vector<AttentionHeadMeanRow> head_mean_rows(const std::vector<AttentionRollout>& checkpoints);

// CSV text (header line first) and its parse, for each row kind.
std::string table_csv(const std::vector<AttentionMaskRow>& rows);
std::string table_csv(const std::vector<AttentionColumnRow>& rows);
std::string table_csv(const std::vector<AttentionChangeRow>& rows);
std::string table_csv(const std::vector<AttentionLayerRow>& rows);
std::string table_csv(const std::vector<AttentionHeadMeanRow>& rows);
bool parse_table_csv(const std::string& text, std::vector<AttentionMaskRow>* rows,
                     std::string* error);
bool parse_table_csv(const std::string& text, std::vector<AttentionColumnRow>* rows,
                     std::string* error);
bool parse_table_csv(const std::string& text, std::vector<AttentionChangeRow>* rows,
                     std::string* error);
bool parse_table_csv(const std::string& text, std::vector<AttentionLayerRow>* rows,
                     std::string* error);
bool parse_table_csv(const std::string& text, std::vector<AttentionHeadMeanRow>* rows,
                     std::string* error);

// What the column-sum picture shows: one layer, one head or their mean, all limbs or some, the
// first `steps` steps (0: all).
struct ColumnPlot {
  int layer = 0;           // 0-based
  int head = -1;           // 0-based; -1: the mean over the heads
  std::vector<int> limbs;  // 0-based limb indices; empty: every limb
  int64_t steps = 0;
};

// The mean mask of every layer (rows) and head (columns) as heatmaps, limb names on both axes.
std::string attention_masks_svg(const AttentionRollout& rollout);
// The column sums over time (panel above) and the limbs' normalised joint angles (panel below, the
// same time axis and colours); episode starts marked.
std::string attention_columns_svg(const AttentionRollout& rollout, const ColumnPlot& plot);
// C_l(t), one line per layer.
std::string attention_change_svg(const AttentionRollout& rollout);
// The head-averaged mean masks of checkpoints (rows) and layers (columns); of many checkpoints,
// six: the first, the last and four evenly between.
std::string attention_evolution_svg(const std::vector<AttentionRollout>& checkpoints);
// Entropy, change per step and difference from the previous checkpoint (three panels) against
// training steps, one line per layer.
std::string attention_evolution_curves_svg(const std::vector<AttentionLayerRow>& rows,
                                           const std::string& env);

}  // namespace amorph::trainer
