#include "svg_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace amorph::trainer::svg {

namespace {

// A round step from {1, 2, 5} x 10^k giving about `target` intervals over span.
double nice_step(double span, int target) {
  if (!(span > 0)) return 1;
  const double raw = span / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * mag >= raw) return m * mag;
  return 10 * mag;
}

std::string tick_label(double v, double step) {
  char buf[32];
  const double a = std::abs(v);
  if (a >= 1e6 && step >= 1e5)
    std::snprintf(buf, sizeof buf, "%gM", v / 1e6);
  else if (a >= 1e3 && step >= 100)
    std::snprintf(buf, sizeof buf, "%gk", v / 1e3);
  else
    std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// Tableau 10: distinct colours that stay readable on white.
const char* const kPalette[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
                                "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};

// Ticks the frame aims for on each axis (nice_step rounds to 1, 2, 5 x 10^k).
constexpr int kTargetTicks = 6;

}  // namespace

std::string xml_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '&':
        o += "&amp;";
        break;
      case '"':
        o += "&quot;";
        break;
      default:
        o += c;
    }
  }
  return o;
}

const char* palette_colour(size_t k) {
  return kPalette[k % (sizeof kPalette / sizeof kPalette[0])];
}

std::string fixed(double v, int decimals) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

void Bounds::extend(double x, double y) {
  x_max = std::max(x_max, x);
  if (!any) y_min = y_max = y;
  y_min = std::min(y_min, y);
  y_max = std::max(y_max, y);
  any = true;
}

void begin_svg(std::ostringstream& o, double width, double height) {
  o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\"" << height
    << "\" viewBox=\"0 0 " << width << " " << height
    << "\" font-family=\"sans-serif\" font-size=\"12\">\n"
    << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
}

PlotFrame::PlotFrame(double x_max, double y_min, double y_max)
    : PlotFrame(x_max, y_min, y_max,
                Area{kLeft, kTop, kWidth - kLeft - kRight, kHeight - kTop - kBottom}) {}

PlotFrame::PlotFrame(double x_max, double y_min, double y_max, const Area& area) : area_(area) {
  if (y_max - y_min < 1e-9) {
    y_min -= 1;
    y_max += 1;
  }
  y_step_ = nice_step(y_max - y_min, kTargetTicks);
  y_min_ = std::floor(y_min / y_step_) * y_step_;
  y_max_ = std::ceil(y_max / y_step_) * y_step_;
  x_step_ = nice_step(std::max(x_max, 1e-9), kTargetTicks);
  x_max_ = std::ceil(std::max(x_max, 1e-9) / x_step_) * x_step_;
}

double PlotFrame::px(double x) const { return area_.left + width() * x / x_max_; }
double PlotFrame::py(double y) const {
  return area_.top + height() * (1 - (y - y_min_) / (y_max_ - y_min_));
}

void PlotFrame::begin(std::ostringstream& o, const std::string& title, const std::string& x_label,
                      const std::string& y_label) const {
  begin_svg(o, kWidth, kHeight);
  axes(o, title, x_label, y_label);
}

void PlotFrame::axes(std::ostringstream& o, const std::string& title, const std::string& x_label,
                     const std::string& y_label) const {
  // Offsets from the area's box [px]: the title's baseline above it, the tick labels, the axis
  // labels below and left of it.
  constexpr double kTitleAbove = 22, kTickGap = 6, kTickBelow = 18, kXLabelBelow = 42,
                   kYLabelLeft = 60;
  const double left = area_.left, top = area_.top;
  char buf[320];
  o << "<text x=\"" << left + width() / 2 << "\" y=\"" << top - kTitleAbove
    << "\" text-anchor=\"middle\" "
    << "font-size=\"15\">" << xml_escape(title) << "</text>\n";
  for (double y = y_min_; y <= y_max_ + y_step_ / 2; y += y_step_) {
    std::snprintf(buf, sizeof buf,
                  "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#e5e5e5\"/>"
                  "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"end\">%s</text>\n",
                  left, py(y), left + width(), py(y), left - kTickGap, py(y) + 4,
                  tick_label(std::abs(y) < y_step_ * 1e-6 ? 0 : y, y_step_).c_str());
    o << buf;
  }
  for (double x = 0; x <= x_max_ + x_step_ / 2; x += x_step_) {
    std::snprintf(buf, sizeof buf,
                  "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#e5e5e5\"/>"
                  "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\">%s</text>\n",
                  px(x), top, px(x), top + height(), px(x), top + height() + kTickBelow,
                  tick_label(x, x_step_).c_str());
    o << buf;
  }
  std::snprintf(buf, sizeof buf,
                "<rect x=\"%.1f\" y=\"%.1f\" width=\"%.1f\" height=\"%.1f\" fill=\"none\" "
                "stroke=\"black\"/>\n",
                left, top, width(), height());
  o << buf;
  std::snprintf(buf, sizeof buf, "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\">",
                left + width() / 2, top + height() + kXLabelBelow);
  o << buf << xml_escape(x_label) << "</text>\n";
  const double label_x = left - kYLabelLeft;
  std::snprintf(buf, sizeof buf,
                "<text x=\"%g\" y=\"%.1f\" text-anchor=\"middle\" "
                "transform=\"rotate(-90 %g %.1f)\">",
                label_x, top + height() / 2, label_x, top + height() / 2);
  o << buf << xml_escape(y_label) << "</text>\n";
}

void PlotFrame::polyline(std::ostringstream& o, const std::vector<double>& xs,
                         const std::vector<double>& ys, const char* colour,
                         const char* extra) const {
  char buf[48];
  o << "<polyline fill=\"none\" stroke=\"" << colour << "\" " << extra << " points=\"";
  for (size_t i = 0; i < xs.size() && i < ys.size(); ++i) {
    std::snprintf(buf, sizeof buf, "%.1f,%.1f ", px(xs[i]), py(ys[i]));
    o << buf;
  }
  o << "\"/>\n";
}

void PlotFrame::band(std::ostringstream& o, const std::vector<double>& xs,
                     const std::vector<double>& lo, const std::vector<double>& hi,
                     const char* colour, double opacity) const {
  const size_t n = std::min({xs.size(), lo.size(), hi.size()});
  if (n < 2) return;
  char buf[64];
  std::snprintf(buf, sizeof buf, "\" fill-opacity=\"%.2f\" points=\"", opacity);
  o << "<polygon stroke=\"none\" fill=\"" << colour << buf;
  // Along the upper edge, then back along the lower one: one closed outline.
  for (size_t i = 0; i < n; ++i) {
    std::snprintf(buf, sizeof buf, "%.1f,%.1f ", px(xs[i]), py(hi[i]));
    o << buf;
  }
  for (size_t i = n; i-- > 0;) {
    std::snprintf(buf, sizeof buf, "%.1f,%.1f ", px(xs[i]), py(lo[i]));
    o << buf;
  }
  o << "\"/>\n";
}

void PlotFrame::vline(std::ostringstream& o, double x, const char* colour,
                      const char* extra) const {
  char buf[160];
  std::snprintf(buf, sizeof buf,
                "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"%s\" ", px(x),
                area_.top, px(x), area_.top + height(), colour);
  o << buf << extra << "/>\n";
}

void PlotFrame::dot(std::ostringstream& o, double x, double y, double err, const char* colour,
                    const std::string& tooltip) const {
  char buf[320];
  std::snprintf(buf, sizeof buf,
                "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"%s\"/>"
                "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"3.5\" fill=\"white\" stroke=\"%s\" "
                "stroke-width=\"1.5\"><title>",
                px(x), py(y - err), px(x), py(y + err), colour, px(x), py(y), colour);
  o << buf << xml_escape(tooltip) << "</title></circle>\n";
}

void PlotFrame::legend(std::ostringstream& o, int index, const char* colour,
                       const std::string& name) const {
  char buf[256];
  const double ly = area_.top + 14 + 20 * index;
  const double lx = area_.left + width() + 16;
  std::snprintf(buf, sizeof buf,
                "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"%s\" "
                "stroke-width=\"3\"/><text x=\"%.1f\" y=\"%.1f\">",
                lx, ly, lx + 24, ly, colour, lx + 30, ly + 4);
  o << buf << xml_escape(name) << "</text>\n";
}

void PlotFrame::note(std::ostringstream& o, int lines, int index, const std::string& text) const {
  char buf[128];
  std::snprintf(buf, sizeof buf, "<text x=\"%.1f\" y=\"%.1f\" fill=\"#555\" font-size=\"11\">",
                area_.left + width() + 16, area_.top + 14 + 20 * lines + 10 + 16 * index);
  o << buf << xml_escape(text) << "</text>\n";
}

void PlotFrame::centre_text(std::ostringstream& o, const std::string& text) const {
  char buf[128];
  std::snprintf(buf, sizeof buf,
                "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\" fill=\"#555\">",
                area_.left + width() / 2, area_.top + height() / 2);
  o << buf << xml_escape(text) << "</text>\n";
}

namespace {

// Heatmap text metrics [px]: the label font, an estimate of its character width (sans-serif
// averages about 0.6 em), and the gaps between labels and cells.
constexpr double kLabelFont = 11, kValueFont = 10, kCharWidth = 0.6 * kLabelFont, kLabelGap = 6,
                 kTitleLine = 18;
// The shade's ends: white and the palette's first colour (#1f77b4), and the shade above which
// a cell's value is printed in white.
constexpr int kShadeLow[3] = {255, 255, 255}, kShadeHigh[3] = {0x1f, 0x77, 0xb4};
constexpr double kWhiteTextAbove = 0.55;
constexpr int kScaleSegments = 20;

double text_width(const std::string& s) { return kCharWidth * static_cast<double>(s.size()); }

double widest(const std::vector<std::string>& labels) {
  double w = 0;
  for (const std::string& l : labels) w = std::max(w, text_width(l));
  return w;
}

}  // namespace

std::string shade(double t) {
  t = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, 1.0);
  char buf[8];
  int c[3];
  for (int k = 0; k < 3; ++k)
    c[k] = static_cast<int>(std::lround(kShadeLow[k] + t * (kShadeHigh[k] - kShadeLow[k])));
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", c[0], c[1], c[2]);
  return buf;
}

double Heatmap::label_width() const { return widest(row_labels) + 2 * kLabelGap; }
double Heatmap::label_height() const { return kTitleLine + widest(col_labels) + 2 * kLabelGap; }

void Heatmap::draw(std::ostringstream& o, double x, double y) const {
  char buf[320];
  const double cells_x = x + label_width(), cells_y = y + label_height();
  std::snprintf(buf, sizeof buf, "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\">",
                cells_x + cols * cell / 2, y + kTitleLine - kLabelGap);
  o << buf << xml_escape(title) << "</text>\n";
  for (int c = 0; c < cols && c < static_cast<int>(col_labels.size()); ++c) {
    // Upright: turned a quarter left about its start just above the column, centred on it.
    const double cx = cells_x + (c + 0.5) * cell + kLabelFont / 3, cy = cells_y - kLabelGap;
    std::snprintf(
        buf, sizeof buf,
        "<text x=\"%.1f\" y=\"%.1f\" font-size=\"%g\" transform=\"rotate(-90 %.1f %.1f)\">", cx, cy,
        kLabelFont, cx, cy);
    o << buf << xml_escape(col_labels[c]) << "</text>\n";
  }
  for (int r = 0; r < rows; ++r) {
    if (r < static_cast<int>(row_labels.size())) {
      std::snprintf(buf, sizeof buf,
                    "<text x=\"%.1f\" y=\"%.1f\" font-size=\"%g\" text-anchor=\"end\">",
                    cells_x - kLabelGap, cells_y + (r + 0.5) * cell + kLabelFont / 3, kLabelFont);
      o << buf << xml_escape(row_labels[r]) << "</text>\n";
    }
    for (int c = 0; c < cols; ++c) {
      const double v = values[static_cast<size_t>(r) * cols + c];
      const double t = v_max > 0 ? v / v_max : 0;
      const double cx = cells_x + c * cell, cy = cells_y + r * cell;
      std::snprintf(buf, sizeof buf,
                    "<rect x=\"%.1f\" y=\"%.1f\" width=\"%g\" height=\"%g\" fill=\"%s\" "
                    "stroke=\"white\"><title>",
                    cx, cy, cell, cell, shade(t).c_str());
      const std::string tip = (r < static_cast<int>(row_labels.size()) ? row_labels[r] : "") +
                              " -> " +
                              (c < static_cast<int>(col_labels.size()) ? col_labels[c] : "") +
                              ": " + fixed(v, std::max(decimals, 0) + 2);
      o << buf << xml_escape(tip) << "</title></rect>\n";
      if (decimals < 0) continue;
      std::snprintf(buf, sizeof buf,
                    "<text x=\"%.1f\" y=\"%.1f\" font-size=\"%g\" text-anchor=\"middle\" "
                    "fill=\"%s\">%s</text>\n",
                    cx + cell / 2, cy + cell / 2 + kValueFont / 3, kValueFont,
                    t > kWhiteTextAbove ? "white" : "#222", fixed(v, decimals).c_str());
      o << buf;
    }
  }
}

void shade_scale(std::ostringstream& o, double x, double y, double width, double v_max,
                 const std::string& label) {
  constexpr double kBarHeight = 10;
  char buf[256];
  std::snprintf(buf, sizeof buf, "<text x=\"%.1f\" y=\"%.1f\" fill=\"#555\" font-size=\"11\">", x,
                y - 4);
  o << buf << xml_escape(label) << "</text>\n";
  const double w = width / kScaleSegments;
  for (int k = 0; k < kScaleSegments; ++k) {
    std::snprintf(buf, sizeof buf,
                  "<rect x=\"%.1f\" y=\"%.1f\" width=\"%.2f\" height=\"%g\" fill=\"%s\"/>",
                  x + k * w, y, w + 0.5, kBarHeight, shade((k + 0.5) / kScaleSegments).c_str());
    o << buf;
  }
  std::snprintf(buf, sizeof buf,
                "<rect x=\"%.1f\" y=\"%.1f\" width=\"%.1f\" height=\"%g\" fill=\"none\" "
                "stroke=\"#999\"/>\n<text x=\"%.1f\" y=\"%.1f\" font-size=\"11\">0</text>"
                "<text x=\"%.1f\" y=\"%.1f\" font-size=\"11\" text-anchor=\"end\">%s</text>\n",
                x, y, width, kBarHeight, x, y + kBarHeight + 13, x + width, y + kBarHeight + 13,
                fixed(v_max, 2).c_str());
  o << buf;
}

}  // namespace amorph::trainer::svg
