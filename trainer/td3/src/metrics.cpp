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
#include "svg_plot.h"

namespace amorph::trainer {

namespace {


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

std::string csv_quote(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) {
    if (c == '"') q += '"';
    q += c;
  }
  return q + "\"";
}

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
  return std::to_string(r.round) + "," + std::to_string(r.total_steps) + "," + csv_quote(r.env) +
         "," + num(r.episode_return) + "," + std::to_string(r.episode_length) + "," +
         std::to_string(r.counted_length) + "," + std::to_string(r.transitions) + "," +
         num(r.critic_loss) + "," + num(r.actor_loss) + "," + std::to_string(r.updates) + "," +
         (r.random_phase ? "1" : "0") + "," + num(r.wall_time);
}

std::string csv_line(const EvalRow& r) {
  return std::to_string(r.round) + "," + std::to_string(r.total_steps) + "," + csv_quote(r.env) +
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
bool read_csv(const std::string& path, std::vector<Row>* rows, std::string* error) {
  rows->clear();
  std::ifstream in(path);
  if (!in) {
    *error = "cannot read " + path + ": " + std::strerror(errno);
    return false;
  }
  const std::string header = csv_header(static_cast<const Row*>(nullptr));
  std::string line;
  if (!std::getline(in, line) || line != header) {
    *error = path + " is not this kind of CSV (its header differs)";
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
    rows->push_back(row);
  }
  return true;
}

template bool read_csv(const std::string&, std::vector<MetricsRow>*, std::string*);
template bool read_csv(const std::string&, std::vector<EvalRow>*, std::string*);

template <typename Row>
bool CsvLog<Row>::open(const std::string& path, bool resume, int64_t keep_rounds,
                       std::string* error) {
  path_ = path;
  rows_.clear();
  if (resume && std::ifstream(path)) {
    std::vector<Row> stored;
    if (!read_csv(path, &stored, error)) {
      *error += "; move it away to resume";
      return false;
    }
    for (const Row& row : stored)
      if (row.round <= keep_rounds) rows_.push_back(row);
  }
  std::string text = csv_header(static_cast<const Row*>(nullptr)) + "\n";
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

// The pictures are drawn with svg_plot.h, shared with the experiment summary's curves.
using svg::Bounds;
using svg::fixed;
using svg::palette_colour;
using svg::PlotFrame;

std::string learning_curve_svg(const std::vector<MetricsRow>& rows,
                               const std::vector<EvalRow>* evals, const std::string& title) {
  // Series per env, in order of first appearance.
  std::vector<std::string> names;
  std::map<std::string, std::pair<std::vector<double>, std::vector<double>>> series;
  Bounds b;
  for (const MetricsRow& r : rows) {
    if (!series.count(r.env)) names.push_back(r.env);
    auto& s = series[r.env];
    s.first.push_back(static_cast<double>(r.total_steps));
    s.second.push_back(r.episode_return);
    b.extend(static_cast<double>(r.total_steps), r.episode_return);
  }
  if (evals)
    for (const EvalRow& e : *evals) {
      b.extend(static_cast<double>(e.total_steps), e.mean_return - e.stderr_return);
      b.extend(static_cast<double>(e.total_steps), e.mean_return + e.stderr_return);
    }
  const PlotFrame f(b.x_max, b.y_min, b.y_max);
  std::ostringstream o;
  f.begin(o, title, "total env steps", "episode return");
  for (size_t k = 0; k < names.size(); ++k) {
    const char* colour = palette_colour(k);
    const auto& [xs, ys] = series[names[k]];
    const int half = std::max(0, static_cast<int>(xs.size()) / 40);
    if (half > 0) f.polyline(o, xs, ys, colour, "stroke-opacity=\"0.25\" stroke-width=\"1\"");
    f.polyline(o, xs, hann_smooth(ys, half), colour, "stroke-width=\"2\"");
    if (evals)
      for (const EvalRow& e : *evals)
        if (e.env == names[k])
          f.dot(o, static_cast<double>(e.total_steps), e.mean_return, e.stderr_return, colour,
                e.env + ": " + fixed(e.mean_return, 1) + " +- " + fixed(e.stderr_return, 1) +
                    " at step " + std::to_string(e.total_steps));
    f.legend(o, static_cast<int>(k), colour, names[k]);
  }
  const int lines = static_cast<int>(names.size());
  f.note(o, lines, 0, "line: first-episode return per round");
  if (evals && !evals->empty()) f.note(o, lines, 1, "dots: deterministic eval, mean +- s.e.");
  if (rows.empty()) f.centre_text(o, "no rounds yet");
  o << "</svg>\n";
  return o.str();
}

std::vector<RunCurvePoint> run_eval_curve(const RunLogs& run) {
  // Wall time at the end of each round (the largest over its env rows).
  std::map<int64_t, double> wall;
  for (const MetricsRow& r : run.metrics) wall[r.round] = std::max(wall[r.round], r.wall_time);
  std::map<int64_t, std::vector<const EvalRow*>> by_round;
  for (const EvalRow& e : run.evals) by_round[e.round].push_back(&e);
  std::vector<RunCurvePoint> points;
  for (const auto& [round, rows] : by_round) {
    RunCurvePoint p;
    p.round = round;
    p.total_steps = rows.front()->total_steps;
    const auto w = wall.find(round);
    p.wall_minutes = w == wall.end() ? NAN : w->second / 60;
    double sum = 0, var = 0;
    for (const EvalRow* e : rows) {
      sum += e->mean_return;
      var += e->stderr_return * e->stderr_return;
    }
    const double n = static_cast<double>(rows.size());
    p.mean_return = sum / n;
    p.stderr_return = std::sqrt(var) / n;  // independent envs: s.e. of the mean of means
    p.envs = static_cast<int>(rows.size());
    points.push_back(p);
  }
  return points;
}

std::string runs_comparison_svg(const std::vector<RunLogs>& runs, const std::string& title,
                                CurveAxis axis) {
  const bool by_steps = axis == CurveAxis::kEnvSteps;
  // A point's x, NaN where it has none (an eval row without its metrics row has no minutes).
  auto x_of = [&](const RunCurvePoint& p) {
    return by_steps ? static_cast<double>(p.total_steps) : p.wall_minutes;
  };
  std::vector<std::vector<RunCurvePoint>> curves;
  Bounds b;
  for (const RunLogs& run : runs) {
    curves.push_back(run_eval_curve(run));
    for (const RunCurvePoint& p : curves.back())
      if (std::isfinite(x_of(p))) {
        b.extend(x_of(p), p.mean_return - p.stderr_return);
        b.extend(x_of(p), p.mean_return + p.stderr_return);
      }
  }
  const PlotFrame f(b.x_max, b.y_min, b.y_max);
  std::ostringstream o;
  f.begin(o, title, by_steps ? "env steps" : "training wall-clock minutes",
          "deterministic return, mean over training envs");
  for (size_t k = 0; k < runs.size(); ++k) {
    const char* colour = palette_colour(k);
    std::vector<double> xs, ys;
    for (const RunCurvePoint& p : curves[k]) {
      if (!std::isfinite(x_of(p))) continue;
      xs.push_back(x_of(p));
      ys.push_back(p.mean_return);
      f.dot(o, x_of(p), p.mean_return, p.stderr_return, colour,
            runs[k].label + ": " + fixed(p.mean_return, 1) + " +- " +
                fixed(p.stderr_return, 1) + " at " + fixed(p.wall_minutes, 1) + " min (step " +
                std::to_string(p.total_steps) + ")");
    }
    f.polyline(o, xs, ys, colour, "stroke-width=\"2\"");
    f.legend(o, static_cast<int>(k), colour, runs[k].label);
  }
  const int lines = static_cast<int>(runs.size());
  f.note(o, lines, 0, "dots: eval rows of each run, the mean");
  f.note(o, lines, 1, "over its envs, +- s.e.");
  if (!b.any) f.centre_text(o, "no evaluations in these runs (train with --eval-every)");
  o << "</svg>\n";
  return o.str();
}

}  // namespace amorph::trainer
