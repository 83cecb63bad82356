// The drawing pieces every SVG chart of the trainer shares: a plot frame with nice ticks, a grid,
// axis labels, a title and a legend column, and the marks drawn inside it (polylines, dots with
// error bars, shaded bands). learning_curve_svg and runs_comparison_svg (metrics.cpp) and the
// experiment summary's curves across seeds (experiment_summary.cpp) are drawn with it, so every
// picture has the same size, fonts, palette and axes. Private to amorph_trainer.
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

// The frame: a plot area with nice ticks and a grid, axis labels, a title and a legend column on
// the right. The x range is [0, x_max] and both ranges are rounded out to whole ticks.
class PlotFrame {
 public:
  PlotFrame(double x_max, double y_min, double y_max);
  double px(double x) const;  // data x to picture x
  double py(double y) const;  // data y to picture y

  // The SVG header, title, grid, ticks, box and axis labels; the caller ends with "</svg>".
  void begin(std::ostringstream& o, const std::string& title, const std::string& x_label,
             const std::string& y_label) const;
  // A polyline through (xs[i], ys[i]); `extra` adds attributes (opacity, width).
  void polyline(std::ostringstream& o, const std::vector<double>& xs, const std::vector<double>& ys,
                const char* colour, const char* extra) const;
  // The area between lo and hi over xs, filled with `colour` at `opacity`, no outline: a
  // standard-error band. Nothing for fewer than two points.
  void band(std::ostringstream& o, const std::vector<double>& xs, const std::vector<double>& lo,
            const std::vector<double>& hi, const char* colour, double opacity) const;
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
  static constexpr double kWidth = 960, kHeight = 560, kLeft = 80, kRight = 240, kTop = 50,
                          kBottom = 60;
  static double width() { return kWidth - kLeft - kRight; }
  static double height() { return kHeight - kTop - kBottom; }
  double x_max_ = 1, x_step_ = 1, y_min_ = 0, y_max_ = 1, y_step_ = 1;
};

}  // namespace amorph::trainer::svg
