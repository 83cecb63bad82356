// amorph curves --runs DIR[,DIR...] --out FILE.svg [--labels A,B,...] [--title T] [--json]:
// several training runs in one picture, against wall-clock minutes or env steps (--x).
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "amorph/trainer/metrics.h"
#include "amorph/trainer/run.h"
#include "amorph/trainer/train_config.h"
#include "args.h"
#include "commands.h"
#include "json.h"
#include "stdio_paths.h"

namespace amorph::cli {

int run_curves(int argc, char** argv) {
  ArgParser args(
      "amorph curves",
      "Draw several training runs in one SVG: per run, the deterministic evaluations\n"
      "(DIR/eval.csv, written with --eval-every) averaged over its training envs, against the\n"
      "run's training wall-clock minutes (DIR/metrics.csv; which learns faster per hour) or,\n"
      "with --x steps, its env steps (which learns more from the same data).",
      "Each run's own DIR/learning_curve.svg shows it per env against env steps. --json\n"
      "prints every point (round, total_steps, wall_minutes, mean_return, stderr_return).");
  args.option("--runs", "DIR,DIR,...", "run directories of amorph train", "", true);
  args.option("--labels", "A,B,...", "one legend label per run (default: the directory names)");
  args.option("--out", "FILE.svg|-", "the picture to write ('-': standard output)", "", true);
  args.option("--title", "TEXT",
              "the picture's title (default: training runs against wall-clock time, or env steps)");
  args.option("--x", "minutes|steps",
              "the x axis: training wall-clock minutes (which learns faster per hour) or env "
              "steps (which learns more from the same data)",
              "minutes");
  args.flag("--json", "also print the points as JSON on stdout");
  if (!args.parse(argc, argv)) return args.exit_code();
  const std::string x = args.str("--x");
  if (x != "minutes" && x != "steps")
    return args.usage_error("--x must be minutes or steps, not '" + x + "'");
  const std::vector<std::string> dirs = args.string_list("--runs");
  std::vector<std::string> labels =
      args.has("--labels") ? args.string_list("--labels") : std::vector<std::string>();
  if (args.failed()) return 2;
  if (dirs.empty()) return args.usage_error("--runs needs at least one directory");
  if (!labels.empty() && labels.size() != dirs.size())
    return args.usage_error("--labels has " + std::to_string(labels.size()) + " labels for " +
                            std::to_string(dirs.size()) + " runs");

  std::vector<trainer::RunLogs> runs;
  for (size_t i = 0; i < dirs.size(); ++i) {
    trainer::RunLogs run;
    run.label = labels.empty() ? std::filesystem::path(dirs[i]).filename().string() : labels[i];
    if (run.label.empty()) run.label = dirs[i];
    std::string error;
    if (!trainer::read_csv(trainer::metrics_path(dirs[i]), &run.metrics, &error) ||
        !trainer::read_csv(trainer::eval_path(dirs[i]), &run.evals, &error)) {
      std::fprintf(stderr, "amorph curves: %s\n", error.c_str());
      return 1;
    }
    if (run.evals.empty())
      std::fprintf(stderr, "amorph curves: warning: %s has no evaluations (--eval-every)\n",
                   dirs[i].c_str());
    runs.push_back(std::move(run));
  }
  const std::string svg = trainer::runs_comparison_svg(
      runs,
      args.has("--title") ? args.str("--title")
      : x == "steps"      ? "training runs against env steps"
                          : "training runs against wall-clock time",
      x == "steps" ? trainer::CurveAxis::kEnvSteps : trainer::CurveAxis::kWallMinutes);
  std::string error;
  const std::string out = args.str("--out");
  if (is_stdio(out) ? !write_output(out, svg, &error)
                    : !trainer::write_file_atomic(out, svg, &error)) {
    std::fprintf(stderr, "amorph curves: %s\n", error.c_str());
    return 1;
  }
  if (args.set("--json")) {
    Json j;
    j.begin_object().key("runs").begin_array();
    for (const trainer::RunLogs& run : runs) {
      j.begin_object().field("label", run.label).key("points").begin_array();
      for (const trainer::RunCurvePoint& p : trainer::run_eval_curve(run)) {
        j.begin_object()
            .field("round", static_cast<long long>(p.round))
            .field("total_steps", static_cast<long long>(p.total_steps))
            .field("wall_minutes", p.wall_minutes)
            .field("mean_return", p.mean_return)
            .field("stderr_return", p.stderr_return)
            .field("envs", p.envs)
            .end_object();
      }
      j.end_array().end_object();
    }
    j.end_array().end_object();
    std::printf("%s\n", j.str().c_str());
  }
  std::fprintf(stderr, "amorph curves: %zu runs -> %s\n", runs.size(), output_name(out).c_str());
  return 0;
}

}  // namespace amorph::cli
