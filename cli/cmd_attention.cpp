// amorph attention (--policy FILE|- | --policies A,B,...) --env NAME [--steps K] --out DIR: the
// attention analysis of the AMORPHEUS paper (section 5.2 and its appendix) on one body. Rolls the
// transformer out deterministically (the rollout loop of `amorph rollout`, sim_driver.h),
// records Session::act's attention and each limb's normalised joint angle at every step, and
// writes the statistics of attention.h as CSV and SVG (attention_report.h; docs/attention.md).
// Everything is computed before anything is written, and the files are written all or none.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "amorph/sim/token_layout.h"
#include "amorph/trainer/attention.h"
#include "amorph/trainer/attention_report.h"
#include "args.h"
#include "commands.h"
#include "sim_driver.h"
#include "stdio_paths.h"
#include "text.h"

namespace amorph::cli {
namespace {

using trainer::AttentionRollout;
using trainer::AttentionShape;
using trainer::AttentionStats;

// Option ranges (ArgParser::range: in the help, checked by the parser). A step keeps
// layers x heads x limbs column sums and writes as many CSV rows, so 1e5 steps of a 20-limb,
// 3-layer policy are 12M rows: far enough for any analysis, near what a file should hold.
constexpr double kMinSteps = 2, kMaxSteps = 1e5, kMaxSeed = 1e18, kMaxIndex = 1024;
constexpr long long kDefaultSteps = 1000, kDefaultPlotSteps = 400;
// Progress on standard error at most this often.
constexpr auto kProgressEvery = std::chrono::seconds(1);

// Every file under `dir`, or none: each is written to a temporary name first, and only when all
// of them are on disk are they renamed into place.
bool write_all(const std::string& dir,
               const std::vector<std::pair<std::string, std::string>>& files,
               std::vector<std::string>* written, std::string* error) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir)) {
    *error = "cannot make the directory " + dir + (ec ? ": " + ec.message() : "");
    return false;
  }
  const std::string suffix = ".tmp." + std::to_string(::getpid());
  std::vector<std::string> temporaries;
  auto remove_temporaries = [&] {
    for (const std::string& t : temporaries) std::filesystem::remove(t, ec);
  };
  for (const auto& [name, text] : files) {
    const std::string path = dir + "/" + name;
    temporaries.push_back(path + suffix);
    std::ofstream out(temporaries.back(), std::ios::binary);
    out << text;
    out.close();
    if (!out) {
      *error = "cannot write " + path;
      remove_temporaries();
      return false;
    }
  }
  for (size_t k = 0; k < files.size(); ++k) {
    const std::string path = dir + "/" + files[k].first;
    std::filesystem::rename(temporaries[k], path, ec);
    if (ec) {
      *error = "cannot write " + path + ": " + ec.message();
      remove_temporaries();
      return false;
    }
    written->push_back(path);
  }
  return true;
}

// The limb named `name`, or its index as a number; -1 when the body has no such limb.
int find_limb(const std::vector<std::string>& names, const std::string& name) {
  for (size_t j = 0; j < names.size(); ++j)
    if (names[j] == name) return static_cast<int>(j);
  char* end = nullptr;
  const long index = std::strtol(name.c_str(), &end, 10);
  if (!name.empty() && *end == '\0' && index >= 0 && index < static_cast<long>(names.size()))
    return static_cast<int>(index);
  return -1;
}

std::string number_text(double v, int decimals) {
  if (!std::isfinite(v)) return "-";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

// A policy's rollout, ready to run: its driver (env, session) and what it will record.
struct Recording {
  std::string path;
  std::unique_ptr<SimDriver> driver;
  std::unique_ptr<AttentionRollout> rollout;
  int angle = 0;  // the angle feature's offset in a token
};

// Makes the env and session for `policy` and the empty statistics; false and *error on failure.
bool prepare(ArgParser& args, const std::shared_ptr<const Policy>& policy, const std::string& path,
             Recording* rec, std::string* error) {
  rec->path = path;
  rec->driver = SimDriver::create(args, policy, path, error);
  if (!rec->driver) return false;
  if (!rec->driver->record_attention(error)) {
    *error = path + ": " + *error;
    return false;
  }
  const sim::Env& env = rec->driver->env();
  // The angle's place in a token: the env's layout names its fields (the policy reads the same
  // layout, or SimDriver has warned).
  const std::optional<sim::TokenFields> fields = sim::token_fields(env.token_layout());
  if (!fields || fields->features() != env.features_per_limb()) {
    *error = std::string("the body's token layout '") + env.token_layout() +
             "' has no joint angle that amorph knows of";
    return false;
  }
  rec->angle = fields->angle();
  const TransformerConfig& t = policy->config().transformer();
  const AttentionShape shape{t.layers, t.heads, env.limbs()};
  if (rec->driver->attention().size() != shape.floats()) {
    *error = path + ": the runtime gives " + std::to_string(rec->driver->attention().size()) +
             " attention weights per step, not layers x heads x limbs^2 = " +
             std::to_string(shape.floats());
    return false;
  }
  rec->rollout = std::make_unique<AttentionRollout>(
      AttentionRollout{path, policy->metadata().training_steps, env.morphology().name,
                       env.limb_names(), rec->driver->seed(), AttentionStats(shape)});
  return true;
}

// Rolls the policy out for `steps` steps, adding every step's attention and joint angles to the
// statistics; false and *error on failure.
bool record(Recording* rec, long long steps, std::string* error) {
  SimDriver& driver = *rec->driver;
  AttentionStats& stats = rec->rollout->stats;
  const int n = driver.env().limbs(), features = driver.env().features_per_limb();
  std::vector<float> angles(n);
  auto last_report = std::chrono::steady_clock::now();
  auto on_step = [&](long step, int episode, const sim::StepResult&, const float*) {
    // The tokens the policy saw at this step (observed before it), and the attention it gave.
    const std::vector<float>& tokens = driver.tokens();
    for (int j = 0; j < n; ++j) angles[j] = tokens[static_cast<size_t>(j) * features + rec->angle];
    stats.add(driver.attention().data(), angles.data(), episode);
    const auto now = std::chrono::steady_clock::now();
    if (now - last_report >= kProgressEvery) {
      last_report = now;
      std::fprintf(stderr, "amorph attention: %s: step %ld of %lld\n",
                   input_name(rec->path).c_str(), step + 1, steps);
    }
  };
  EpisodeStats episodes;
  if (!driver.run(steps, nullptr, on_step, &episodes, error)) {
    *error = rec->path + ": " + *error;
    return false;
  }
  return true;
}

// The first way two checkpoints' networks differ, or "" when they are one network's shape.
std::string shape_difference(const NetworkConfig& a, const NetworkConfig& b) {
  const TransformerConfig &x = a.transformer(), &y = b.transformer();
  if (x.layers != y.layers)
    return std::to_string(x.layers) + " layers against " + std::to_string(y.layers);
  if (x.heads != y.heads)
    return std::to_string(x.heads) + " heads against " + std::to_string(y.heads);
  if (x.d_model != y.d_model)
    return "d_model " + std::to_string(x.d_model) + " against " + std::to_string(y.d_model);
  if (x.ff_dim != y.ff_dim)
    return "ff_dim " + std::to_string(x.ff_dim) + " against " + std::to_string(y.ff_dim);
  if (a.features_per_token != b.features_per_token)
    return std::to_string(a.features_per_token) + " features per token against " +
           std::to_string(b.features_per_token);
  return "";
}

}  // namespace

int run_attention(int argc, char** argv) {
  ArgParser args(
      "amorph attention",
      "The attention analysis of the AMORPHEUS paper on one body: roll a transformer policy out\n"
      "deterministically (no exploration noise) for K steps, record its attention masks and the\n"
      "limbs' normalised joint angles at every step, and write the statistics as CSV and SVG\n"
      "under DIR: the mean mask per layer and head, the column sums over time beside the joint\n"
      "angles, and the cumulative change of the masks per layer. With --policies (checkpoints of\n"
      "one run, in training order) each is rolled out with the same seed and the masks are\n"
      "compared across training: entropy, change per step, difference from the previous one.",
      "An episode that ends before K steps is reset and the rollout goes on (as amorph rollout\n"
      "does); the change from a terminal state to the next episode's first is not counted.\n"
      "Layers and heads count from 1. Files (docs/attention.md gives the definitions):\n"
      "  --policy:   attention_masks.csv/.svg, attention_columns.csv/.svg,\n"
      "              attention_change.csv/.svg, attention_layers.csv\n"
      "  --policies: attention_evolution.csv, attention_evolution_masks.csv,\n"
      "              attention_evolution.svg, attention_evolution_curves.svg\n"
      "Nothing is written unless every file can be.");
  add_sim_options(args, /*random_flag=*/false, /*stdin_policy=*/true);
  args.option("--policies", "A,B,...",
              "checkpoints of one training run, in training order ('-': one of them from "
              "standard input)");
  args.option("--steps", "K", "control steps to roll out (per policy)",
              std::to_string(kDefaultSteps));
  args.option("--out", "DIR", "directory for the files (made if missing)", "", true);
  args.option("--layer", "L", "the layer whose column sums the time-series picture shows", "1");
  args.option("--head", "H", "the head it shows (0: the mean over the heads)", "0");
  args.option("--limbs", "A,B,...",
              "show only these limbs (names, or indices from 0) in the time-series picture");
  args.option("--plot-steps", "N", "steps the time-series picture shows (the CSV has all)",
              std::to_string(kDefaultPlotSteps));
  args.range("--steps", kMinSteps, kMaxSteps);
  args.range("--plot-steps", kMinSteps, kMaxSteps);
  args.range("--seed", 0, kMaxSeed);
  args.range("--layer", 1, kMaxIndex);
  args.range("--head", 0, kMaxIndex);
  if (!args.parse(argc, argv)) return args.exit_code();
  const long long steps = args.integer("--steps");
  const long long plot_steps = args.integer("--plot-steps");
  const long long layer = args.integer("--layer");
  const long long head = args.integer("--head");
  args.integer("--seed");  // read by SimDriver; checked here so a bad one is a usage error first
  if (args.failed()) return 2;
  if (args.has("--policy") == args.has("--policies"))
    return args.usage_error("give exactly one of --policy FILE and --policies A,B,...");
  const bool evolution = args.has("--policies");
  for (const char* option : {"--layer", "--head", "--limbs", "--plot-steps"})
    if (evolution && args.has(option))
      return args.usage_error(std::string(option) +
                              " chooses what the --policy time-series picture shows; --policies "
                              "draws every layer's head-averaged masks");
  std::vector<std::string> paths =
      evolution ? args.string_list("--policies") : std::vector<std::string>{args.str("--policy")};
  if (args.failed()) return 2;
  if (paths.empty()) return args.usage_error("--policies names no policy");
  int from_stdin = 0;
  for (const std::string& p : paths) from_stdin += is_stdio(p);
  if (from_stdin > 1)
    return args.usage_error("--policies: only one may be '-' (standard input holds one input)");

  // Load and check every policy before rolling anything out.
  std::vector<std::shared_ptr<const Policy>> policies;
  for (const std::string& p : paths) {
    LoadResult loaded = load_policy_path(p);
    if (!loaded.ok()) {
      std::fprintf(stderr, "amorph attention: %s [%s]\n", loaded.message.c_str(),
                   to_string(loaded.error));
      return 1;
    }
    const NetworkConfig& c = loaded.policy->config();
    if (!c.as<TransformerConfig>()) {
      // "an smp policy" (the letters are spoken), "a nervenet policy".
      const std::string name = c.architecture_name();
      std::fprintf(stderr,
                   "amorph attention: attention masks exist for the transformer only; %s is %s %s "
                   "policy\n",
                   input_name(p).c_str(), name == "smp" ? "an" : "a", name.c_str());
      return 1;
    }
    if (!policies.empty()) {
      const std::string differs = shape_difference(policies.front()->config(), c);
      if (!differs.empty()) {
        std::fprintf(stderr,
                     "amorph attention: --policies must be checkpoints of one network, but %s and "
                     "%s differ: %s\n",
                     input_name(paths.front()).c_str(), input_name(p).c_str(), differs.c_str());
        return 1;
      }
      const uint64_t before = policies.back()->metadata().training_steps;
      if (loaded.policy->metadata().training_steps < before) {
        std::fprintf(stderr,
                     "amorph attention: --policies must be in training order, but %s was trained "
                     "%llu steps, fewer than the %llu of the one before it\n",
                     input_name(p).c_str(),
                     static_cast<unsigned long long>(loaded.policy->metadata().training_steps),
                     static_cast<unsigned long long>(before));
        return 1;
      }
    }
    policies.push_back(loaded.policy);
  }
  const TransformerConfig& net = policies.front()->config().transformer();
  if (layer > net.layers)
    return args.usage_error("--layer " + std::to_string(layer) + ": the policy has " +
                            std::to_string(net.layers) + " layers");
  if (head > net.heads)
    return args.usage_error("--head " + std::to_string(head) + ": the policy has " +
                            std::to_string(net.heads) + " heads");

  // Every env and session first (cheap), so that a body that does not fit fails before any
  // rollout runs; then the rollouts.
  std::vector<Recording> recordings(policies.size());
  std::string error;
  for (size_t k = 0; k < policies.size(); ++k)
    if (!prepare(args, policies[k], paths[k], &recordings[k], &error)) {
      if (args.failed()) return 2;
      std::fprintf(stderr, "amorph attention: %s\n", error.c_str());
      return 1;
    }
  const std::vector<std::string>& limb_names = recordings.front().rollout->limbs;
  std::vector<int> limbs;
  if (args.has("--limbs")) {
    for (const std::string& name : args.string_list("--limbs")) {
      const int limb = find_limb(limb_names, name);
      if (limb < 0)
        return args.usage_error("--limbs: " + recordings.front().rollout->env + " has no limb '" +
                                name + "'; its limbs: " + join(limb_names));
      limbs.push_back(limb);
    }
    if (limbs.empty()) return args.usage_error("--limbs names no limb");
  }
  std::vector<AttentionRollout> rollouts;
  for (Recording& rec : recordings) {
    if (!record(&rec, steps, &error)) {
      std::fprintf(stderr, "amorph attention: %s\n", error.c_str());
      return 1;
    }
    rollouts.push_back(std::move(*rec.rollout));
    rec.driver.reset();  // its env and session are done with
  }
  const AttentionRollout& first = rollouts.front();

  std::vector<std::pair<std::string, std::string>> files;
  const std::vector<trainer::AttentionLayerRow> layer_rows = trainer::layer_rows(rollouts);
  if (evolution) {
    files = {
        {"attention_evolution.csv", trainer::table_csv(layer_rows)},
        {"attention_evolution_masks.csv", trainer::table_csv(trainer::head_mean_rows(rollouts))},
        {"attention_evolution.svg", trainer::attention_evolution_svg(rollouts)},
        {"attention_evolution_curves.svg",
         trainer::attention_evolution_curves_svg(layer_rows, first.env)}};
  } else {
    trainer::ColumnPlot plot;
    plot.layer = static_cast<int>(layer) - 1;
    plot.head = static_cast<int>(head) - 1;
    plot.limbs = limbs;
    plot.steps = plot_steps;
    files = {{"attention_masks.csv", trainer::table_csv(trainer::mask_rows(first))},
             {"attention_masks.svg", trainer::attention_masks_svg(first)},
             {"attention_columns.csv", trainer::table_csv(trainer::column_rows(first))},
             {"attention_columns.svg", trainer::attention_columns_svg(first, plot)},
             {"attention_change.csv", trainer::table_csv(trainer::change_rows(first))},
             {"attention_change.svg", trainer::attention_change_svg(first)},
             {"attention_layers.csv", trainer::table_csv(layer_rows)}};
  }
  std::vector<std::string> written;
  if (!write_all(args.str("--out"), files, &written, &error)) {
    std::fprintf(stderr, "amorph attention: %s\n", error.c_str());
    return 1;
  }

  std::printf(
      "attention on %s: %lld steps per policy, seed %llu; transformer of %d layers x %d "
      "heads, %d limbs\n",
      first.env.c_str(), steps, static_cast<unsigned long long>(first.seed), net.layers, net.heads,
      first.stats.shape().limbs);
  std::printf("%-10s %-40s %14s %6s %12s %8s %10s\n", "checkpoint", "policy", "training steps",
              "layer", "change/step", "entropy", "diff prev");
  for (const trainer::AttentionLayerRow& r : layer_rows) {
    const AttentionRollout& ro = rollouts[r.checkpoint - 1];
    std::printf("%-10d %-40s %14llu %6d %12s %8s %10s\n", r.checkpoint,
                input_name(r.policy).c_str(), static_cast<unsigned long long>(r.training_steps),
                r.layer, number_text(r.change_per_step, 4).c_str(),
                number_text(r.entropy, 3).c_str(),
                r.diff_from_previous ? number_text(*r.diff_from_previous, 4).c_str() : "-");
    if (r.layer == ro.stats.shape().layers && ro.stats.transitions() + 1 < ro.stats.steps())
      std::printf("%-10s (%lld resets: their jumps not counted in the change)\n", "",
                  static_cast<long long>(ro.stats.steps() - 1 - ro.stats.transitions()));
  }
  std::vector<std::string> names;
  for (const auto& [name, text] : files) names.push_back(name);
  std::printf("wrote %zu files to %s: %s\n", written.size(), args.str("--out").c_str(),
              join(names).c_str());
  return 0;
}

}  // namespace amorph::cli
