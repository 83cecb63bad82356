// The drawing pieces every SVG chart of the trainer shares: a plot frame with nice ticks, a grid,
// axis labels, a title and a legend column, and the marks drawn inside it (polylines, dots with
// error bars, shaded bands), and heatmaps of matrices. learning_curve_svg and runs_comparison_svg
// (metrics.cpp), the experiment summary's curves across seeds (experiment_summary.cpp) and the
// attention pictures (attention_report.cpp) are drawn with it, so every picture has the same
// size, fonts, palette and axes. Private to amorph_trainer.
//
// Ownership: values; each call appends plain SVG 1.1 text to a caller's stream. Cost: a few
// string formats per mark. Thread safety: no shared state (const methods; the palette is a
// constant table).
#pragma once

#include <cstddef>
#include <sstream>
#include <string>
#include <vector>

namespace amorph::trainer::svg {

// "&lt;" etc.: text safe inside an SVG element or attribute.
std::string xml_escape(const std::string& s);
// The k-th colour of the palette (Tableau 10), cycling.
const char* palette_colour(size_t k);
// v with `decimals` digits after the point ("%.*f").
std::string fixed(double v, int decimals);

// Running bounds of the values a picture shows (x from 0 up, y both ways).
struct Bounds {
  double x_max = 1, y_min = 0, y_max = 1;
  bool any = false;  // false until the first extend(): the picture has no data
  void extend(double x, double y);
};

// The SVG header of a picture of width x height pixels on a white background, in the fonts
// every picture uses; the caller ends with "</svg>".
void begin_svg(std::ostringstream& o, double width, double height);

// Where a plot area sits in a picture [px]: its box, with the axis labels left of and below it,
// the title above it and the legend column right of it.
struct Area {
  double left = 0, top = 0, width = 0, height = 0;
};

// The frame: a plot area with nice ticks and a grid, axis labels, a title and a legend column on
// the right. The x range is [0, x_max] and both ranges are rounded out to whole ticks.
class PlotFrame {
 public:
  // One picture's size and the margins of its one plot area, for pictures of several panels.
  static constexpr double kWidth = 960, kHeight = 560, kLeft = 80, kRight = 240, kTop = 50,
                          kBottom = 60;

  // The one plot area of a kWidth x kHeight picture.
  PlotFrame(double x_max, double y_min, double y_max);
  // A panel at `area`, for pictures of several (begin_svg, then axes() for each).
  PlotFrame(double x_max, double y_min, double y_max, const Area& area);
  double px(double x) const;  // data x to picture x
  double py(double y) const;  // data y to picture y

  // The SVG header (begin_svg at kWidth x kHeight), then axes(); the caller ends with "</svg>".
  void begin(std::ostringstream& o, const std::string& title, const std::string& x_label,
             const std::string& y_label) const;
  // The title, grid, ticks, box and axis labels of this frame's area.
  void axes(std::ostringstream& o, const std::string& title, const std::string& x_label,
            const std::string& y_label) const;
  // A polyline through (xs[i], ys[i]); `extra` adds attributes (opacity, width).
  void polyline(std::ostringstream& o, const std::vector<double>& xs, const std::vector<double>& ys,
                const char* colour, const char* extra) const;
  // The area between lo and hi over xs, filled with `colour` at `opacity`, no outline: a
  // standard-error band. Nothing for fewer than two points.
  void band(std::ostringstream& o, const std::vector<double>& xs, const std::vector<double>& lo,
            const std::vector<double>& hi, const char* colour, double opacity) const;
  // A vertical line across the plot area at x (a marker: an episode's start).
  void vline(std::ostringstream& o, double x, const char* colour, const char* extra) const;
  // A dot with an error bar of +-err; `tooltip` becomes its <title> (shown on hover).
  void dot(std::ostringstream& o, double x, double y, double err, const char* colour,
           const std::string& tooltip) const;
  // Legend entry `index` (0 first) in the right column.
  void legend(std::ostringstream& o, int index, const char* colour, const std::string& name) const;
  // A grey note line `index` below `lines` legend entries.
  void note(std::ostringstream& o, int lines, int index, const std::string& text) const;
  // Grey text in the middle of the plot area (e.g. "no data").
  void centre_text(std::ostringstream& o, const std::string& text) const;

 private:
  double width() const { return area_.width; }
  double height() const { return area_.height; }
  Area area_;
  double x_max_ = 1, x_step_ = 1, y_min_ = 0, y_max_ = 1, y_step_ = 1;
};

// A matrix (rows x cols, row-major) as square cells shaded from white (0) to the palette's first
// colour (v_max and above), each with its value printed with `decimals` digits; row labels left of
// the rows, column labels above the columns (turned upright), a title above those. draw()
// places it with its top-left corner at (x, y); width() and height() say how much room it takes,
// so that several fit one picture. A cell's <title> gives its labels and value.
struct Heatmap {
  int rows = 0, cols = 0;
  std::vector<double> values;                       // (rows x cols)
  std::vector<std::string> row_labels, col_labels;  // rows and cols of them
  std::string title;
  double cell = 40;  // a cell's side [px]
  double v_max = 1;  // the value shaded darkest
  int decimals = 2;  // digits of the value printed in a cell; < 0: none printed (small cells)

  double label_width() const;   // room for the row labels [px]
  double label_height() const;  // room for the column labels and the title [px]
  double width() const { return label_width() + cols * cell; }
  double height() const { return label_height() + rows * cell; }
  void draw(std::ostringstream& o, double x, double y) const;
};
// The cell shade of t in [0, 1] (clamped): "#rrggbb" from white to the palette's first colour.
std::string shade(double t);
// A horizontal bar of that shading from 0 to v_max, `width` wide at (x, y), labelled.
void shade_scale(std::ostringstream& o, double x, double y, double width, double v_max,
                 const std::string& label);

}  // namespace amorph::trainer::svg
