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

PlotFrame::PlotFrame(double x_max, double y_min, double y_max) {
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

double PlotFrame::px(double x) const { return kLeft + width() * x / x_max_; }
double PlotFrame::py(double y) const {
  return kTop + height() * (1 - (y - y_min_) / (y_max_ - y_min_));
}

void PlotFrame::begin(std::ostringstream& o, const std::string& title, const std::string& x_label,
                      const std::string& y_label) const {
  char buf[320];
  o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << kWidth << "\" height=\"" << kHeight
    << "\" viewBox=\"0 0 " << kWidth << " " << kHeight
    << "\" font-family=\"sans-serif\" font-size=\"12\">\n"
    << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    << "<text x=\"" << kLeft + width() / 2 << "\" y=\"28\" text-anchor=\"middle\" "
    << "font-size=\"15\">" << xml_escape(title) << "</text>\n";
  for (double y = y_min_; y <= y_max_ + y_step_ / 2; y += y_step_) {
    std::snprintf(buf, sizeof buf,
                  "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#e5e5e5\"/>"
                  "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"end\">%s</text>\n",
                  kLeft, py(y), kLeft + width(), py(y), kLeft - 6, py(y) + 4,
                  tick_label(std::abs(y) < y_step_ * 1e-6 ? 0 : y, y_step_).c_str());
    o << buf;
  }
  for (double x = 0; x <= x_max_ + x_step_ / 2; x += x_step_) {
    std::snprintf(buf, sizeof buf,
                  "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#e5e5e5\"/>"
                  "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\">%s</text>\n",
                  px(x), kTop, px(x), kTop + height(), px(x), kTop + height() + 18,
                  tick_label(x, x_step_).c_str());
    o << buf;
  }
  std::snprintf(buf, sizeof buf,
                "<rect x=\"%.1f\" y=\"%.1f\" width=\"%.1f\" height=\"%.1f\" fill=\"none\" "
                "stroke=\"black\"/>\n",
                kLeft, kTop, width(), height());
  o << buf;
  std::snprintf(buf, sizeof buf, "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\">",
                kLeft + width() / 2, kHeight - 18);
  o << buf << xml_escape(x_label) << "</text>\n";
  std::snprintf(buf, sizeof buf,
                "<text x=\"20\" y=\"%.1f\" text-anchor=\"middle\" "
                "transform=\"rotate(-90 20 %.1f)\">",
                kTop + height() / 2, kTop + height() / 2);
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
  const double ly = kTop + 14 + 20 * index;
  const double lx = kLeft + width() + 16;
  std::snprintf(buf, sizeof buf,
                "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"%s\" "
                "stroke-width=\"3\"/><text x=\"%.1f\" y=\"%.1f\">",
                lx, ly, lx + 24, ly, colour, lx + 30, ly + 4);
  o << buf << xml_escape(name) << "</text>\n";
}

void PlotFrame::note(std::ostringstream& o, int lines, int index, const std::string& text) const {
  char buf[128];
  std::snprintf(buf, sizeof buf, "<text x=\"%.1f\" y=\"%.1f\" fill=\"#555\" font-size=\"11\">",
                kLeft + width() + 16, kTop + 14 + 20 * lines + 10 + 16 * index);
  o << buf << xml_escape(text) << "</text>\n";
}

void PlotFrame::centre_text(std::ostringstream& o, const std::string& text) const {
  char buf[128];
  std::snprintf(buf, sizeof buf,
                "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\" fill=\"#555\">",
                kLeft + width() / 2, kTop + height() / 2);
  o << buf << xml_escape(text) << "</text>\n";
}

}  // namespace amorph::trainer::svg
