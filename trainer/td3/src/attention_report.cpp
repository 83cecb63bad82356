// The attention analysis's CSV rows and pictures (attention_report.h).
#include "amorph/trainer/attention_report.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "csv_table.h"
#include "svg_plot.h"

namespace amorph::trainer {
namespace {

using svg::Area;
using svg::Bounds;
using svg::Heatmap;
using svg::palette_colour;
using svg::PlotFrame;

// ---- layout [px] -----------------------------------------------------------------------------

// Heatmap grids: the margin around them, the gap between two, the header (title and subtitle
// lines) above them and the shade scale below.
constexpr double kMargin = 24, kGridGap = 28, kTitleBaseline = 28, kSubtitleLine = 16,
                 kScaleGap = 34, kScaleWidth = 200, kScaleRoom = 40, kMinGridWidth = 640;
// A heatmap's cells take about this much room whatever the limb count, within these sides;
// values are printed with two decimals in cells this wide, one in narrower ones, none below.
constexpr double kCellsSpan = 300, kMaxCell = 44, kMinCell = 14, kTwoDecimalsCell = 34,
                 kOneDecimalCell = 24;
// Stacked panels share the one-panel picture's margins (PlotFrame::kLeft ...); between two the
// lower one's title and the upper one's tick and axis labels.
constexpr double kPanelGap = 90, kColumnPanel = 300, kAnglePanel = 220, kCurvePanel = 180;
// The evolution grid shows this many checkpoints at most (the first, the last and evenly between;
// the CSV files have all of them).
constexpr size_t kMaxEvolutionRows = 6;
// The cumulative change's lines have at most about this many points (a picture is 640 px wide).
constexpr int64_t kMaxLinePoints = 2000;
// Episode starts, drawn across the time-series panels.
constexpr const char* kResetColour = "#999";
constexpr const char* kResetStyle = "stroke-dasharray=\"4 3\"";
constexpr const char* kLine = "stroke-width=\"1.5\"";
constexpr size_t kFewLimbs = 2;  // this many lines or fewer are drawn thicker
constexpr const char* kFewLimbsLine = "stroke-width=\"2\"";

double cell_for(int n) { return std::clamp(kCellsSpan / n, kMinCell, kMaxCell); }
int decimals_for(double cell) {
  return cell >= kTwoDecimalsCell ? 2 : cell >= kOneDecimalCell ? 1 : -1;
}

std::string count_text(uint64_t v) { return std::to_string(v); }

double panel_width() { return PlotFrame::kWidth - PlotFrame::kLeft - PlotFrame::kRight; }

// The grey centred subtitle lines under a picture's title.
void subtitles(std::ostringstream& o, double width, const std::vector<std::string>& lines) {
  for (size_t k = 0; k < lines.size(); ++k)
    o << "<text x=\"" << width / 2 << "\" y=\"" << kTitleBaseline + kSubtitleLine * (k + 1) + 4
      << "\" text-anchor=\"middle\" fill=\"#555\" font-size=\"11\">" << svg::xml_escape(lines[k])
      << "</text>\n";
}

// Heatmaps of one size in a grid of `cols` columns, under a title and subtitle lines, the shade
// scale (0 to the largest value of them all, which every map shades to) below.
std::string heatmap_grid_svg(std::vector<Heatmap> maps, int cols, const std::string& title,
                             const std::vector<std::string>& lines) {
  double v_max = 0;
  for (const Heatmap& m : maps)
    for (double v : m.values) v_max = std::max(v_max, v);
  if (!(v_max > 0)) v_max = 1;
  for (Heatmap& m : maps) m.v_max = v_max;
  const int rows = static_cast<int>((maps.size() + cols - 1) / cols);
  double w = 0, h = 0;
  for (const Heatmap& m : maps) {
    w = std::max(w, m.width());
    h = std::max(h, m.height());
  }
  const double grid_width = cols * w + (cols - 1) * kGridGap;
  const double width = std::max(kMinGridWidth, 2 * kMargin + grid_width);
  const double top = kTitleBaseline + kSubtitleLine * lines.size() + kMargin;
  const double height = top + rows * h + (rows - 1) * kGridGap + kScaleGap + kScaleRoom;
  std::ostringstream o;
  svg::begin_svg(o, width, height);
  o << "<text x=\"" << width / 2 << "\" y=\"" << kTitleBaseline
    << "\" text-anchor=\"middle\" font-size=\"15\">" << svg::xml_escape(title) << "</text>\n";
  subtitles(o, width, lines);
  const double left = (width - grid_width) / 2;
  for (size_t k = 0; k < maps.size(); ++k) {
    const int r = static_cast<int>(k) / cols, c = static_cast<int>(k) % cols;
    maps[k].draw(o, left + c * (w + kGridGap), top + r * (h + kGridGap));
  }
  svg::shade_scale(o, left, top + rows * h + (rows - 1) * kGridGap + kScaleGap, kScaleWidth, v_max,
                   "shade: 0 to the largest mean shown");
  o << "</svg>\n";
  return o.str();
}

Heatmap limb_heatmap(const std::vector<std::string>& limbs, std::vector<double> values,
                     std::string title) {
  Heatmap m;
  m.rows = m.cols = static_cast<int>(limbs.size());
  m.values = std::move(values);
  m.row_labels = m.col_labels = limbs;
  m.title = std::move(title);
  m.cell = cell_for(m.rows);
  m.decimals = decimals_for(m.cell);
  return m;
}

std::vector<int64_t> episode_starts(const AttentionStats& st, int64_t steps) {
  std::vector<int64_t> starts;
  for (int64_t s = 1; s < steps; ++s)
    if (st.episode(s) != st.episode(s - 1)) starts.push_back(s);
  return starts;
}

void check_same_shape(const std::vector<AttentionRollout>& checkpoints) {
  for (const AttentionRollout& c : checkpoints) {
    const AttentionShape& a = c.stats.shape();
    const AttentionShape& b = checkpoints.front().stats.shape();
    if (a.layers != b.layers || a.heads != b.heads || a.limbs != b.limbs)
      throw std::invalid_argument("attention checkpoints of different shapes: " + c.policy +
                                  " against " + checkpoints.front().policy);
  }
}

}  // namespace

// ---- rows ------------------------------------------------------------------------------------

std::vector<AttentionMaskRow> mask_rows(const AttentionRollout& r) {
  const AttentionShape& s = r.stats.shape();
  std::vector<AttentionMaskRow> rows;
  rows.reserve(s.floats());
  for (int l = 0; l < s.layers; ++l)
    for (int h = 0; h < s.heads; ++h)
      for (int i = 0; i < s.limbs; ++i)
        for (int j = 0; j < s.limbs; ++j)
          rows.push_back({l + 1, h + 1, r.limbs[i], r.limbs[j], r.stats.mean(l, h, i, j),
                          r.stats.stddev(l, h, i, j)});
  return rows;
}

std::vector<AttentionColumnRow> column_rows(const AttentionRollout& r) {
  const AttentionShape& s = r.stats.shape();
  std::vector<AttentionColumnRow> rows;
  rows.reserve(static_cast<size_t>(r.stats.steps()) * s.layers * s.heads * s.limbs);
  for (int64_t t = 0; t < r.stats.steps(); ++t)
    for (int l = 0; l < s.layers; ++l)
      for (int h = 0; h < s.heads; ++h)
        for (int j = 0; j < s.limbs; ++j)
          rows.push_back({t, r.stats.episode(t), l + 1, h + 1, r.limbs[j],
                          r.stats.column_sum(t, l, h, j), r.stats.angle(t, j)});
  return rows;
}

std::vector<AttentionChangeRow> change_rows(const AttentionRollout& r) {
  const AttentionShape& s = r.stats.shape();
  std::vector<AttentionChangeRow> rows;
  rows.reserve(static_cast<size_t>(r.stats.steps()) * s.layers);
  for (int64_t t = 0; t < r.stats.steps(); ++t)
    for (int l = 0; l < s.layers; ++l)
      rows.push_back(
          {t, r.stats.episode(t), l + 1, r.stats.change(t, l), r.stats.cumulative_change(t, l)});
  return rows;
}

std::vector<AttentionLayerRow> layer_rows(const std::vector<AttentionRollout>& checkpoints) {
  check_same_shape(checkpoints);
  std::vector<AttentionLayerRow> rows;
  for (size_t c = 0; c < checkpoints.size(); ++c) {
    const AttentionRollout& r = checkpoints[c];
    for (int l = 0; l < r.stats.shape().layers; ++l) {
      AttentionLayerRow row;
      row.checkpoint = static_cast<int>(c) + 1;
      row.policy = r.policy;
      row.training_steps = r.training_steps;
      row.layer = l + 1;
      row.steps = r.stats.steps();
      row.entropy = r.stats.mean_entropy(l);
      row.change_per_step = r.stats.change_per_step(l);
      if (c > 0)
        row.diff_from_previous =
            mean_abs_difference(r.stats.head_mean(l), checkpoints[c - 1].stats.head_mean(l));
      rows.push_back(std::move(row));
    }
  }
  return rows;
}

std::vector<AttentionHeadMeanRow> head_mean_rows(const std::vector<AttentionRollout>& checkpoints) {
  check_same_shape(checkpoints);
  std::vector<AttentionHeadMeanRow> rows;
  for (size_t c = 0; c < checkpoints.size(); ++c) {
    const AttentionRollout& r = checkpoints[c];
    const int n = r.stats.shape().limbs;
    for (int l = 0; l < r.stats.shape().layers; ++l) {
      const std::vector<double> m = r.stats.head_mean(l);
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j)
          rows.push_back({static_cast<int>(c) + 1, r.training_steps, l + 1, r.limbs[i], r.limbs[j],
                          m[static_cast<size_t>(i) * n + j]});
    }
  }
  return rows;
}

std::string table_csv(const std::vector<AttentionMaskRow>& rows) { return csv::table(rows); }
std::string table_csv(const std::vector<AttentionColumnRow>& rows) { return csv::table(rows); }
std::string table_csv(const std::vector<AttentionChangeRow>& rows) { return csv::table(rows); }
std::string table_csv(const std::vector<AttentionLayerRow>& rows) { return csv::table(rows); }
std::string table_csv(const std::vector<AttentionHeadMeanRow>& rows) { return csv::table(rows); }
bool parse_table_csv(const std::string& text, std::vector<AttentionMaskRow>* rows,
                     std::string* error) {
  return csv::parse_table(text, rows, error);
}
bool parse_table_csv(const std::string& text, std::vector<AttentionColumnRow>* rows,
                     std::string* error) {
  return csv::parse_table(text, rows, error);
}
bool parse_table_csv(const std::string& text, std::vector<AttentionChangeRow>* rows,
                     std::string* error) {
  return csv::parse_table(text, rows, error);
}
bool parse_table_csv(const std::string& text, std::vector<AttentionLayerRow>* rows,
                     std::string* error) {
  return csv::parse_table(text, rows, error);
}
bool parse_table_csv(const std::string& text, std::vector<AttentionHeadMeanRow>* rows,
                     std::string* error) {
  return csv::parse_table(text, rows, error);
}

// ---- pictures --------------------------------------------------------------------------------

std::string attention_masks_svg(const AttentionRollout& r) {
  const AttentionShape& s = r.stats.shape();
  std::vector<Heatmap> maps;
  for (int l = 0; l < s.layers; ++l)
    for (int h = 0; h < s.heads; ++h) {
      std::vector<double> m(static_cast<size_t>(s.limbs) * s.limbs);
      for (int i = 0; i < s.limbs; ++i)
        for (int j = 0; j < s.limbs; ++j)
          m[static_cast<size_t>(i) * s.limbs + j] = r.stats.mean(l, h, i, j);
      maps.push_back(
          limb_heatmap(r.limbs, std::move(m),
                       "layer " + std::to_string(l + 1) + ", head " + std::to_string(h + 1)));
    }
  return heatmap_grid_svg(
      std::move(maps), s.heads, r.env + ": mean attention masks of " + r.policy,
      {"mean over " + count_text(r.stats.steps()) + " steps (seed " + count_text(r.seed) +
           "), policy trained " + count_text(r.training_steps) + " steps",
       "rows: the attending limb (query); columns: the attended limb (key); each row sums to 1"});
}

std::string attention_columns_svg(const AttentionRollout& r, const ColumnPlot& plot) {
  const AttentionStats& st = r.stats;
  const AttentionShape& s = st.shape();
  const int64_t steps = plot.steps > 0 ? std::min(plot.steps, st.steps()) : st.steps();
  std::vector<int> limbs = plot.limbs;
  if (limbs.empty())
    for (int j = 0; j < s.limbs; ++j) limbs.push_back(j);
  // The torso (limb 0) has no joint: its angle is 0 by the token layout, and is not drawn.
  std::vector<int> jointed;
  for (int j : limbs)
    if (j > 0) jointed.push_back(j);

  std::vector<double> xs(static_cast<size_t>(steps));
  for (int64_t t = 0; t < steps; ++t) xs[t] = static_cast<double>(t);
  auto column = [&](int64_t t, int j) {
    return plot.head < 0 ? st.head_mean_column_sum(t, plot.layer, j)
                         : st.column_sum(t, plot.layer, plot.head, j);
  };
  Bounds top_bounds, bottom_bounds;
  top_bounds.extend(0, 0);  // a column sum is >= 0: the axis starts at 0
  for (int64_t t = 0; t < steps; ++t) {
    for (int j : limbs) top_bounds.extend(static_cast<double>(t), column(t, j));
    for (int j : jointed) bottom_bounds.extend(static_cast<double>(t), st.angle(t, j));
  }
  if (!bottom_bounds.any) bottom_bounds.extend(0, 0);
  const double x_max = std::max<double>(1, static_cast<double>(steps - 1));
  const Area top_area{PlotFrame::kLeft, PlotFrame::kTop, panel_width(), kColumnPanel};
  const Area bottom_area{PlotFrame::kLeft, top_area.top + top_area.height + kPanelGap,
                         panel_width(), kAnglePanel};
  const PlotFrame top(x_max, top_bounds.y_min, top_bounds.y_max, top_area);
  const PlotFrame bottom(x_max, bottom_bounds.y_min, bottom_bounds.y_max, bottom_area);

  std::ostringstream o;
  svg::begin_svg(o, PlotFrame::kWidth, bottom_area.top + bottom_area.height + PlotFrame::kBottom);
  const std::string which = plot.head < 0 ? "mean over " + std::to_string(s.heads) + " heads"
                                          : "head " + std::to_string(plot.head + 1);
  top.axes(o,
           r.env + ": how much all limbs attend to each limb (layer " +
               std::to_string(plot.layer + 1) + ", " + which + ")",
           "step", "column sum: sum over queries of A[i][j]");
  bottom.axes(o, "each limb's normalised joint angle (q - lo) / (hi - lo)", "step", "joint angle");
  const std::vector<int64_t> starts = episode_starts(st, steps);
  for (int64_t t : starts) {
    top.vline(o, static_cast<double>(t), kResetColour, kResetStyle);
    bottom.vline(o, static_cast<double>(t), kResetColour, kResetStyle);
  }
  const char* width = limbs.size() <= kFewLimbs ? kFewLimbsLine : kLine;
  std::vector<double> ys(xs.size());
  for (size_t k = 0; k < limbs.size(); ++k) {
    const int j = limbs[k];
    for (int64_t t = 0; t < steps; ++t) ys[t] = column(t, j);
    top.polyline(o, xs, ys, palette_colour(j), width);
    if (j > 0) {
      for (int64_t t = 0; t < steps; ++t) ys[t] = st.angle(t, j);
      bottom.polyline(o, xs, ys, palette_colour(j), width);
    }
    top.legend(o, static_cast<int>(k), palette_colour(j), r.limbs[j]);
  }
  if (jointed.empty()) bottom.centre_text(o, "the torso has no joint");
  const int lines = static_cast<int>(limbs.size());
  int note = 0;
  top.note(o, lines, note++,
           "steps 0.." + count_text(steps - 1) + " of " + count_text(st.steps()) + ", seed " +
               count_text(r.seed));
  top.note(o, lines, note++, "the column sums of a mask total " + std::to_string(s.limbs));
  if (!starts.empty()) top.note(o, lines, note++, "dashed: an episode starts (reset)");
  top.note(o, lines, note++, "below: the same colours");
  o << "</svg>\n";
  return o.str();
}

std::string attention_change_svg(const AttentionRollout& r) {
  const AttentionStats& st = r.stats;
  const AttentionShape& s = st.shape();
  Bounds b;
  b.extend(0, 0);
  for (int64_t t = 0; t < st.steps(); ++t)
    for (int l = 0; l < s.layers; ++l) b.extend(static_cast<double>(t), st.cumulative_change(t, l));
  const PlotFrame f(std::max<double>(1, static_cast<double>(st.steps() - 1)), b.y_min, b.y_max);
  std::ostringstream o;
  f.begin(o, r.env + ": cumulative change of the attention masks within the rollout", "step",
          "C(t) = sum over steps of |A_t - A_(t-1)| / heads");
  const std::vector<int64_t> starts = episode_starts(st, st.steps());
  for (int64_t t : starts) f.vline(o, static_cast<double>(t), kResetColour, kResetStyle);
  // C_l(t) never falls, so every k-th step (and the last) draws the same line as every step.
  const int64_t stride = std::max<int64_t>(1, (st.steps() + kMaxLinePoints - 1) / kMaxLinePoints);
  std::vector<int64_t> ts;
  for (int64_t t = 0; t < st.steps(); t += stride) ts.push_back(t);
  if (ts.back() != st.steps() - 1) ts.push_back(st.steps() - 1);
  std::vector<double> xs(ts.size()), ys(ts.size());
  for (size_t k = 0; k < ts.size(); ++k) xs[k] = static_cast<double>(ts[k]);
  for (int l = 0; l < s.layers; ++l) {
    for (size_t k = 0; k < ts.size(); ++k) ys[k] = st.cumulative_change(ts[k], l);
    f.polyline(o, xs, ys, palette_colour(l), "stroke-width=\"2\"");
    f.legend(o, l, palette_colour(l),
             "layer " + std::to_string(l + 1) + ": " + svg::fixed(st.change_per_step(l), 3) +
                 " per step");
  }
  int note = 0;
  f.note(o, s.layers, note++, "change at a step: sum over heads,");
  f.note(o, s.layers, note++, "queries and keys of |A_t - A_(t-1)|,");
  f.note(o, s.layers, note++, "divided by the " + std::to_string(s.heads) + " heads");
  if (!starts.empty()) f.note(o, s.layers, note++, "dashed: a reset (not counted)");
  f.note(o, s.layers, note++, r.policy);
  o << "</svg>\n";
  return o.str();
}

std::string attention_evolution_svg(const std::vector<AttentionRollout>& checkpoints) {
  if (checkpoints.empty()) return heatmap_grid_svg({}, 1, "no checkpoints", {});
  check_same_shape(checkpoints);
  const AttentionShape& s = checkpoints.front().stats.shape();
  // At most kMaxEvolutionRows checkpoints, evenly spread from the first to the last.
  const size_t count = checkpoints.size(), shown = std::min(count, kMaxEvolutionRows);
  std::vector<Heatmap> maps;
  for (size_t k = 0; k < shown; ++k) {
    const size_t c = shown == 1 ? 0 : (k * (count - 1) + (shown - 1) / 2) / (shown - 1);
    for (int l = 0; l < s.layers; ++l)
      maps.push_back(limb_heatmap(checkpoints[c].limbs, checkpoints[c].stats.head_mean(l),
                                  "layer " + std::to_string(l + 1) + " at " +
                                      count_text(checkpoints[c].training_steps) + " steps"));
  }
  const AttentionRollout& first = checkpoints.front();
  const std::string rows =
      shown == count ? std::to_string(count) + " checkpoints"
                     : std::to_string(shown) + " of the " + std::to_string(count) + " checkpoints";
  return heatmap_grid_svg(
      std::move(maps), s.layers, first.env + ": the masks over training (mean over heads)",
      {"rows: " + rows + " in training order; columns: layers; each the mean over " +
           count_text(first.stats.steps()) + " steps (seed " + count_text(first.seed) + ")",
       "in each map rows are the attending limb (query), columns the attended one (key)"});
}

std::string attention_evolution_curves_svg(const std::vector<AttentionLayerRow>& rows,
                                           const std::string& env) {
  int layers = 0;
  for (const AttentionLayerRow& r : rows) layers = std::max(layers, r.layer);
  struct Panel {
    std::string title, y_label;
    double (*value)(const AttentionLayerRow&);  // NaN: no point
  };
  const Panel panels[] = {
      {env + ": mean row entropy / log(n) (1: spread uniformly over the body)", "entropy",
       [](const AttentionLayerRow& r) { return r.entropy; }},
      {"change of the masks per step within the rollout", "change per step",
       [](const AttentionLayerRow& r) { return r.change_per_step; }},
      {"mean |mask - the previous checkpoint's mask| (head-averaged mean masks)", "difference",
       [](const AttentionLayerRow& r) {
         return r.diff_from_previous ? *r.diff_from_previous : std::nan("");
       }},
  };
  constexpr int kPanels = sizeof panels / sizeof panels[0];
  const double height =
      PlotFrame::kTop + kPanels * kCurvePanel + (kPanels - 1) * kPanelGap + PlotFrame::kBottom;
  std::ostringstream o;
  svg::begin_svg(o, PlotFrame::kWidth, height);
  for (int p = 0; p < kPanels; ++p) {
    Bounds b;
    for (const AttentionLayerRow& r : rows) {
      const double v = panels[p].value(r);
      b.x_max = std::max(b.x_max, static_cast<double>(r.training_steps));
      if (std::isfinite(v)) b.extend(static_cast<double>(r.training_steps), v);
    }
    if (p == 0) {  // entropy: the whole range from one limb (0) to uniform (1)
      b.extend(0, 0);
      b.extend(0, 1);
    }
    const Area area{PlotFrame::kLeft, PlotFrame::kTop + p * (kCurvePanel + kPanelGap),
                    panel_width(), kCurvePanel};
    const PlotFrame f(b.x_max, b.any ? b.y_min : 0, b.any ? b.y_max : 1, area);
    f.axes(o, panels[p].title, "training steps of the checkpoint", panels[p].y_label);
    bool any = false;
    for (int l = 1; l <= layers; ++l) {
      std::vector<double> xs, ys;
      std::vector<const AttentionLayerRow*> points;
      for (const AttentionLayerRow& r : rows) {
        const double v = panels[p].value(r);
        if (r.layer != l || !std::isfinite(v)) continue;
        xs.push_back(static_cast<double>(r.training_steps));
        ys.push_back(v);
        points.push_back(&r);
      }
      any = any || !xs.empty();
      f.polyline(o, xs, ys, palette_colour(l - 1), "stroke-width=\"2\"");
      for (size_t k = 0; k < points.size(); ++k)
        f.dot(o, xs[k], ys[k], 0, palette_colour(l - 1),
              "layer " + std::to_string(l) + ", checkpoint " +
                  std::to_string(points[k]->checkpoint) + " (" + points[k]->policy +
                  "): " + svg::fixed(ys[k], 4));
      if (p == 0) f.legend(o, l - 1, palette_colour(l - 1), "layer " + std::to_string(l));
    }
    if (!any) f.centre_text(o, p == 2 ? "one checkpoint: nothing to compare" : "no data");
  }
  o << "</svg>\n";
  return o.str();
}

}  // namespace amorph::trainer
