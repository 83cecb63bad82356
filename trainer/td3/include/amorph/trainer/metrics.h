// Training metrics: one CSV row per round and env (DIR/metrics.csv), evaluation rows
// (DIR/eval.csv), and the learning-curve picture drawn from them (DIR/learning_curve.svg).
//
// metrics.csv columns (header line first; a field with a comma or quote is quoted, RFC 4180):
//   round            1-based round index
//   total_steps      the run's total_timesteps after the round's collection
//   env              morphology name
//   episode_return   return of the env's first episode of the round (with exploration noise or
//                    random actions: what the reference logs as episode_reward)
//   episode_length   steps that episode took
//   counted_length   the reference's episode_timesteps for it (one less unless
//                    count_episode_end_step), which sets per_morph_iter
//   transitions      transitions stored for this env in the round
//   critic_loss      mean critic loss over this env's TD3 iterations of the round
//   actor_loss       mean actor loss over its actor updates
//   updates          TD3 iterations on this env's buffer (per_morph_iter)
//   random_phase     1 when the round began with random actions
//   wall_time        seconds of training so far (all resumes together)
// eval.csv: round, total_steps, env, episodes, mean_return, stderr_return, mean_length.
//
// Ownership: values. Cost: file writes per round (small). Thread safety: one writer per file.
// Errors: false and a message naming the file; a metrics file that cannot be parsed on resume is
// reported, not silently replaced.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace amorph::trainer {

struct MetricsRow {
  int64_t round = 0;
  int64_t total_steps = 0;
  std::string env;
  double episode_return = 0;
  int episode_length = 0;
  int counted_length = 0;
  int64_t transitions = 0;
  double critic_loss = 0;
  double actor_loss = 0;
  int64_t updates = 0;
  bool random_phase = false;
  double wall_time = 0;
};

struct EvalRow {
  int64_t round = 0;
  int64_t total_steps = 0;
  std::string env;
  int episodes = 0;
  double mean_return = 0;
  double stderr_return = 0;
  double mean_length = 0;
};

// A CSV file of rows of one kind, appended to after every round.
template <typename Row>
class CsvLog {
 public:
  // Opens `path`. Fresh: writes the header (replacing any file). Resume: reads the file back
  // and keeps the rows of rounds <= keep_rounds (rows after the checkpoint a resumed run will
  // write again), rewriting it atomically; a missing file starts empty. False and *error when
  // the file cannot be written, or exists but is not this kind of CSV.
  bool open(const std::string& path, bool resume, int64_t keep_rounds, std::string* error);
  // Appends rows and flushes them to disk.
  bool append(const std::vector<Row>& rows, std::string* error);
  const std::vector<Row>& rows() const { return rows_; }  // everything the file holds
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::vector<Row> rows_;
};

using MetricsLog = CsvLog<MetricsRow>;
using EvalLog = CsvLog<EvalRow>;

// One CSV line per row kind (no newline), and its parse; false when the line does not fit.
std::string csv_header(const MetricsRow*);
std::string csv_header(const EvalRow*);
std::string csv_line(const MetricsRow& row);
std::string csv_line(const EvalRow& row);
bool parse_csv_line(const std::string& line, MetricsRow* row);
bool parse_csv_line(const std::string& line, EvalRow* row);
// Splits one CSV line into fields (quotes as RFC 4180); false on an unterminated quote.
bool split_csv(const std::string& line, std::vector<std::string>* fields);
// One CSV field as split_csv reads it back: in quotes (inner quotes doubled) when it holds a
// comma, a quote or a newline, else as it is.
std::string csv_quote(const std::string& field);

// An SVG picture of the learning curves: per env, its first-episode return against total env
// steps (faint), smoothed with a Hann window over neighbouring rounds (solid), one colour per
// env; deterministic evaluations (eval rows, nullable) as dots with error bars in the env's
// colour. Axes with ticks, a legend and a title. Written by our code: plain SVG 1.1 text.
std::string learning_curve_svg(const std::vector<MetricsRow>& rows,
                               const std::vector<EvalRow>* evals, const std::string& title);

// A run's logs as read back from its directory, with a label for pictures.
struct RunLogs {
  std::string label;
  std::vector<MetricsRow> metrics;
  std::vector<EvalRow> evals;
};

// One evaluation round of a run: the mean over its envs of the deterministic returns, the
// standard error of that mean (envs independent), and when it happened.
struct RunCurvePoint {
  int64_t round = 0;
  int64_t total_steps = 0;
  double wall_minutes = 0;  // training wall time at the end of the round (NaN: no metrics row)
  double mean_return = 0;
  double stderr_return = 0;
  int envs = 0;
};
std::vector<RunCurvePoint> run_eval_curve(const RunLogs& run);

// What a comparison's x axis counts.
enum class CurveAxis {
  kWallMinutes,  // training wall-clock minutes: which learns faster per hour on this machine
  kEnvSteps,     // env steps: which learns more from the same data
};
// Several runs in one picture, one colour each. Each run's points are run_eval_curve's; a dot's
// <title> gives its numbers.
std::string runs_comparison_svg(const std::vector<RunLogs>& runs, const std::string& title,
                                CurveAxis axis = CurveAxis::kWallMinutes);

// Reads a whole metrics.csv or eval.csv (header checked; a last line cut short is skipped).
// False and *error naming the file and line when it cannot be read or parsed.
template <typename Row>
bool read_csv(const std::string& path, std::vector<Row>* rows, std::string* error);

// The Hann-window moving average of ys: each point averages its neighbours within
// half_width points, weighted by a Hann window (w(k) = cos²(pi k / (2 (half_width + 1)))).
std::vector<double> hann_smooth(const std::vector<double>& ys, int half_width);

}  // namespace amorph::trainer
