#include "amorph/trainer/metrics.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

#include "binary_io.h"

namespace amorph::trainer {

namespace {

std::string quote(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) {
    if (c == '"') q += '"';
    q += c;
  }
  return q + "\"";
}

std::string num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

bool to_int(const std::string& s, int64_t* v) {
  if (s.empty()) return false;
  char* end;
  errno = 0;
  *v = std::strtoll(s.c_str(), &end, 10);
  return !*end && !errno;
}

bool to_real(const std::string& s, double* v) {
  if (s.empty()) return false;
  char* end;
  *v = std::strtod(s.c_str(), &end);
  return !*end;
}

}  // namespace

bool split_csv(const std::string& line, std::vector<std::string>* fields) {
  fields->clear();
  std::string cur;
  bool in_quotes = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (in_quotes) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cur += '"';
        ++i;
      } else if (c == '"') {
        in_quotes = false;
      } else {
        cur += c;
      }
    } else if (c == '"') {
      in_quotes = true;
    } else if (c == ',') {
      fields->push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  fields->push_back(cur);
  return !in_quotes;
}

std::string csv_header(const MetricsRow*) {
  return "round,total_steps,env,episode_return,episode_length,counted_length,transitions,"
         "critic_loss,actor_loss,updates,random_phase,wall_time";
}
std::string csv_header(const EvalRow*) {
  return "round,total_steps,env,episodes,mean_return,stderr_return,mean_length";
}

std::string csv_line(const MetricsRow& r) {
  return std::to_string(r.round) + "," + std::to_string(r.total_steps) + "," + quote(r.env) +
         "," + num(r.episode_return) + "," + std::to_string(r.episode_length) + "," +
         std::to_string(r.counted_length) + "," + std::to_string(r.transitions) + "," +
         num(r.critic_loss) + "," + num(r.actor_loss) + "," + std::to_string(r.updates) + "," +
         (r.random_phase ? "1" : "0") + "," + num(r.wall_time);
}

std::string csv_line(const EvalRow& r) {
  return std::to_string(r.round) + "," + std::to_string(r.total_steps) + "," + quote(r.env) +
         "," + std::to_string(r.episodes) + "," + num(r.mean_return) + "," +
         num(r.stderr_return) + "," + num(r.mean_length);
}

bool parse_csv_line(const std::string& line, MetricsRow* r) {
  std::vector<std::string> f;
  if (!split_csv(line, &f) || f.size() != 12) return false;
  int64_t len, counted, rp;
  const bool ok = to_int(f[0], &r->round) && to_int(f[1], &r->total_steps) &&
                  to_real(f[3], &r->episode_return) && to_int(f[4], &len) &&
                  to_int(f[5], &counted) && to_int(f[6], &r->transitions) &&
                  to_real(f[7], &r->critic_loss) && to_real(f[8], &r->actor_loss) &&
                  to_int(f[9], &r->updates) && to_int(f[10], &rp) && to_real(f[11], &r->wall_time);
  r->env = f[2];
  r->episode_length = static_cast<int>(len);
  r->counted_length = static_cast<int>(counted);
  r->random_phase = rp != 0;
  return ok;
}

bool parse_csv_line(const std::string& line, EvalRow* r) {
  std::vector<std::string> f;
  if (!split_csv(line, &f) || f.size() != 7) return false;
  int64_t episodes;
  const bool ok = to_int(f[0], &r->round) && to_int(f[1], &r->total_steps) &&
                  to_int(f[3], &episodes) && to_real(f[4], &r->mean_return) &&
                  to_real(f[5], &r->stderr_return) && to_real(f[6], &r->mean_length);
  r->env = f[2];
  r->episodes = static_cast<int>(episodes);
  return ok;
}

template <typename Row>
bool CsvLog<Row>::open(const std::string& path, bool resume, int64_t keep_rounds,
                       std::string* error) {
  path_ = path;
  rows_.clear();
  const std::string header = csv_header(static_cast<const Row*>(nullptr));
  if (resume) {
    std::ifstream in(path);
    if (in) {
      std::string line;
      if (!std::getline(in, line) || line != header) {
        *error = path + " is not this run's CSV (its header differs); move it away to resume";
        return false;
      }
      int number = 1;
      while (std::getline(in, line)) {
        ++number;
        if (line.empty()) continue;
        Row row;
        if (!parse_csv_line(line, &row)) {
          // A line cut short by a crash can only be the last one; anything else is damage.
          if (in.peek() == EOF) break;
          *error = path + ":" + std::to_string(number) + ": not a row of this CSV";
          return false;
        }
        if (row.round <= keep_rounds) rows_.push_back(row);
      }
    }
  }
  std::string text = header + "\n";
  for (const Row& r : rows_) text += csv_line(r) + "\n";
  return io::write_file_atomic(path, text.data(), text.size(), error);
}

template <typename Row>
bool CsvLog<Row>::append(const std::vector<Row>& rows, std::string* error) {
  std::string text;
  for (const Row& r : rows) text += csv_line(r) + "\n";
  FILE* f = std::fopen(path_.c_str(), "ab");
  if (!f || std::fwrite(text.data(), 1, text.size(), f) != text.size() || std::fflush(f) != 0) {
    *error = "cannot append to " + path_ + ": " + std::strerror(errno);
    if (f) std::fclose(f);
    return false;
  }
  std::fclose(f);
  rows_.insert(rows_.end(), rows.begin(), rows.end());
  return true;
}

template class CsvLog<MetricsRow>;
template class CsvLog<EvalRow>;

std::vector<double> hann_smooth(const std::vector<double>& ys, int half_width) {
  const int n = static_cast<int>(ys.size());
  std::vector<double> out(n);
  const double pi = 3.14159265358979323846;
  for (int i = 0; i < n; ++i) {
    double s = 0, w = 0;
    for (int k = -half_width; k <= half_width; ++k) {
      const int j = i + k;
      if (j < 0 || j >= n) continue;
      const double c = std::cos(pi * k / (2.0 * (half_width + 1)));
      s += c * c * ys[j];
      w += c * c;
    }
    out[i] = s / w;
  }
  return out;
}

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
  if (a >= 1e6 && step >= 1e5) std::snprintf(buf, sizeof buf, "%gM", v / 1e6);
  else if (a >= 1e3 && step >= 100) std::snprintf(buf, sizeof buf, "%gk", v / 1e3);
  else std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

std::string xml_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '&': o += "&amp;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

// Tableau 10: distinct colours that stay readable on white.
const char* const kPalette[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
                                "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};

}  // namespace

std::string learning_curve_svg(const std::vector<MetricsRow>& rows,
                               const std::vector<EvalRow>* evals, const std::string& title) {
  // Series per env, in order of first appearance.
  std::vector<std::string> names;
  std::map<std::string, std::pair<std::vector<double>, std::vector<double>>> series;
  for (const MetricsRow& r : rows) {
    if (!series.count(r.env)) names.push_back(r.env);
    auto& s = series[r.env];
    s.first.push_back(static_cast<double>(r.total_steps));
    s.second.push_back(r.episode_return);
  }
  double x_max = 1, y_min = 0, y_max = 1;
  bool any = false;
  auto extend = [&](double x, double y) {
    x_max = std::max(x_max, x);
    if (!any) y_min = y_max = y;
    y_min = std::min(y_min, y);
    y_max = std::max(y_max, y);
    any = true;
  };
  for (const MetricsRow& r : rows) extend(static_cast<double>(r.total_steps), r.episode_return);
  if (evals)
    for (const EvalRow& e : *evals) {
      extend(static_cast<double>(e.total_steps), e.mean_return - e.stderr_return);
      extend(static_cast<double>(e.total_steps), e.mean_return + e.stderr_return);
    }
  if (y_max - y_min < 1e-9) {
    y_min -= 1;
    y_max += 1;
  }
  const double y_step = nice_step(y_max - y_min, 6);
  y_min = std::floor(y_min / y_step) * y_step;
  y_max = std::ceil(y_max / y_step) * y_step;
  const double x_step = nice_step(x_max, 6);
  x_max = std::ceil(x_max / x_step) * x_step;

  const double W = 960, H = 560, left = 80, right = 240, top = 50, bottom = 60;
  const double pw = W - left - right, ph = H - top - bottom;
  auto px = [&](double x) { return left + pw * x / x_max; };
  auto py = [&](double y) { return top + ph * (1 - (y - y_min) / (y_max - y_min)); };
  char buf[256];
  std::ostringstream o;
  o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H
    << "\" viewBox=\"0 0 " << W << " " << H << "\" font-family=\"sans-serif\" font-size=\"12\">\n"
    << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    << "<text x=\"" << left + pw / 2 << "\" y=\"28\" text-anchor=\"middle\" font-size=\"15\">"
    << xml_escape(title) << "</text>\n";
  // Grid and ticks.
  for (double y = y_min; y <= y_max + y_step / 2; y += y_step) {
    std::snprintf(buf, sizeof buf,
                  "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#e5e5e5\"/>"
                  "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"end\">%s</text>\n",
                  left, py(y), left + pw, py(y), left - 6, py(y) + 4,
                  tick_label(std::abs(y) < y_step * 1e-6 ? 0 : y, y_step).c_str());
    o << buf;
  }
  for (double x = 0; x <= x_max + x_step / 2; x += x_step) {
    std::snprintf(buf, sizeof buf,
                  "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#e5e5e5\"/>"
                  "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\">%s</text>\n",
                  px(x), top, px(x), top + ph, px(x), top + ph + 18,
                  tick_label(x, x_step).c_str());
    o << buf;
  }
  std::snprintf(buf, sizeof buf,
                "<rect x=\"%.1f\" y=\"%.1f\" width=\"%.1f\" height=\"%.1f\" fill=\"none\" "
                "stroke=\"black\"/>\n"
                "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\">total env steps</text>\n"
                "<text x=\"20\" y=\"%.1f\" text-anchor=\"middle\" transform=\"rotate(-90 20 %.1f)\">"
                "episode return</text>\n",
                left, top, pw, ph, left + pw / 2, H - 18, top + ph / 2, top + ph / 2);
  o << buf;
  // Curves.
  for (size_t k = 0; k < names.size(); ++k) {
    const char* colour = kPalette[k % (sizeof kPalette / sizeof kPalette[0])];
    const auto& [xs, ys] = series[names[k]];
    const int half = std::max(0, static_cast<int>(xs.size()) / 40);
    const std::vector<double> smooth = hann_smooth(ys, half);
    auto polyline = [&](const std::vector<double>& vs, const char* extra) {
      o << "<polyline fill=\"none\" stroke=\"" << colour << "\" " << extra << " points=\"";
      for (size_t i = 0; i < xs.size(); ++i) {
        std::snprintf(buf, sizeof buf, "%.1f,%.1f ", px(xs[i]), py(vs[i]));
        o << buf;
      }
      o << "\"/>\n";
    };
    if (half > 0) polyline(ys, "stroke-opacity=\"0.25\" stroke-width=\"1\"");
    polyline(smooth, "stroke-width=\"2\"");
    if (evals)
      for (const EvalRow& e : *evals) {
        if (e.env != names[k]) continue;
        const double x = px(static_cast<double>(e.total_steps));
        std::snprintf(buf, sizeof buf,
                      "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"%s\"/>"
                      "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"3.5\" fill=\"white\" stroke=\"%s\" "
                      "stroke-width=\"1.5\"/>\n",
                      x, py(e.mean_return - e.stderr_return), x,
                      py(e.mean_return + e.stderr_return), colour, x, py(e.mean_return), colour);
        o << buf;
      }
    // Legend entry.
    const double ly = top + 14 + 20 * k;
    std::snprintf(buf, sizeof buf,
                  "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"%s\" "
                  "stroke-width=\"3\"/><text x=\"%.1f\" y=\"%.1f\">",
                  left + pw + 16, ly, left + pw + 40, ly, colour, left + pw + 46, ly + 4);
    o << buf << xml_escape(names[k]) << "</text>\n";
  }
  const double note_y = top + 14 + 20 * names.size() + 10;
  std::snprintf(buf, sizeof buf,
                "<text x=\"%.1f\" y=\"%.1f\" fill=\"#555\" font-size=\"11\">line: first-episode "
                "return per round</text>\n",
                left + pw + 16, note_y);
  o << buf;
  if (evals && !evals->empty()) {
    std::snprintf(buf, sizeof buf,
                  "<text x=\"%.1f\" y=\"%.1f\" fill=\"#555\" font-size=\"11\">dots: deterministic "
                  "eval, mean +- s.e.</text>\n",
                  left + pw + 16, note_y + 16);
    o << buf;
  }
  if (rows.empty()) {
    std::snprintf(buf, sizeof buf,
                  "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\" fill=\"#555\">no rounds "
                  "yet</text>\n",
                  left + pw / 2, top + ph / 2);
    o << buf;
  }
  o << "</svg>\n";
  return o.str();
}

}  // namespace amorph::trainer
