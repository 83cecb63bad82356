// The experiment grid: its cells, their directories and states, the rank assignment and
// OUT/grid.txt (experiment.h). The summary is experiment_summary.cpp.
#include "amorph/trainer/experiment.h"

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <optional>
#include <fstream>
#include <set>
#include <sstream>

#include "amorph/arch/nervenet.h"
#include "amorph/arch/smp.h"
#include "amorph/arch/transformer.h"
#include "amorph/policy.h"
#include "amorph/sim/morphology.h"
#include "amorph/trainer/run.h"
#include "amorph/trainer/train_config.h"

namespace amorph::trainer {

namespace {

std::string join(const std::vector<std::string>& v, const char* sep) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? sep : "") + v[i];
  return s;
}

template <typename T>
std::string join_numbers(const std::vector<T>& v) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? "," : "") + std::to_string(v[i]);
  return s;
}

std::vector<std::string> split_commas(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

const char kGridMagicLine[] = "# amorph experiment grid";

}  // namespace

const std::vector<GridMethod>& grid_methods() {
  // The paper's comparisons (section 4's graph ablations, section 5's residual ablation): each
  // architecture as the reference trains it, and the variants with another graph or without the
  // raw token before the decoder (the reference's amorpheus_no_conditioning scripts).
  static const std::vector<GridMethod> methods = {
      {"transformer", TransformerConfig::kName, {}, "AMORPHEUS", "AMORPHEUS"},
      {"transformer-no-conditioning",
       TransformerConfig::kName,
       {{"condition_decoder", "0"}},
       "AMORPHEUS, no cond.",
       "AMORPHEUS without the raw token before the decoder"},
      {"smp", SmpConfig::kName, {}, "SMP", "SMP on the body's tree"},
      {"smp-star", SmpConfig::kName, {{"graph", "star"}}, "SMP, star", "SMP on a star graph"},
      {"smp-line", SmpConfig::kName, {{"graph", "line"}}, "SMP, line", "SMP on a line graph"},
      {"nervenet", NerveNetConfig::kName, {}, "NerveNet", "NerveNet on the body's graph"},
      {"nervenet-star", NerveNetConfig::kName, {{"graph", "star"}}, "NerveNet, star",
       "NerveNet on a star graph"},
      {"nervenet-line", NerveNetConfig::kName, {{"graph", "line"}}, "NerveNet, line",
       "NerveNet on a line graph"},
      {"nervenet-full", NerveNetConfig::kName, {{"graph", "full"}}, "NerveNet, full",
       "NerveNet on the fully connected graph"},
  };
  return methods;
}

const GridMethod* find_grid_method(const std::string& name) {
  for (const GridMethod& m : grid_methods())
    if (m.name == name) return &m;
  return nullptr;
}

std::vector<std::string> grid_method_names() {
  std::vector<std::string> names;
  for (const GridMethod& m : grid_methods()) names.push_back(m.name);
  return names;
}

std::vector<std::string> method_train_args(const std::string& method) {
  const GridMethod* m = find_grid_method(method);
  if (!m) return {};
  std::vector<std::string> args = {"--arch", m->arch};
  for (const auto& [key, value] : m->settings) {
    std::string option = "--" + key;
    std::replace(option.begin(), option.end(), '_', '-');
    args.insert(args.end(), {option, value});
  }
  return args;
}

std::string check_grid(const GridSpec& grid) {
  if (grid.suites.empty()) return "no suites";
  if (grid.methods.empty()) return "no methods";
  if (grid.seeds.empty()) return "no seeds";
  if (grid.steps < 1) return "steps must be >= 1, not " + std::to_string(grid.steps);
  const std::vector<std::string> suites = sim::suite_names();
  std::set<std::string> seen;
  for (const std::string& s : grid.suites) {
    if (std::find(suites.begin(), suites.end(), s) == suites.end())
      return "unknown suite '" + s + "'; suites: " + join(suites, ", ");
    if (!seen.insert(s).second) return "suite '" + s + "' is given twice";
  }
  seen.clear();
  for (const std::string& name : grid.methods) {
    const GridMethod* m = find_grid_method(name);
    if (!m) return "unknown method '" + name + "'; methods: " + join(grid_method_names(), ", ");
    if (!seen.insert(name).second) return "method '" + name + "' is given twice";
    // A method's own settings are what makes it: the same option for every run would undo them.
    const std::vector<std::string> own = method_train_args(name);
    for (size_t i = 0; i < own.size(); i += 2)
      if (std::find(grid.train_args.begin(), grid.train_args.end(), own[i]) !=
          grid.train_args.end())
        return own[i] + " is set by the method '" + name + "' (" + m->description +
               "); choose the method instead of passing it";
  }
  std::set<uint64_t> seeds;
  for (uint64_t s : grid.seeds)
    if (!seeds.insert(s).second) return "seed " + std::to_string(s) + " is given twice";
  return "";
}

std::string GridRun::label() const {
  return suite + "/" + method + "/seed" + std::to_string(seed);
}

std::vector<GridRun> grid_runs(const GridSpec& grid, const std::string& out_dir) {
  std::vector<GridRun> runs;
  for (const std::string& suite : grid.suites)
    for (const std::string& method : grid.methods)
      for (uint64_t seed : grid.seeds) {
        GridRun r;
        r.index = static_cast<int>(runs.size());
        r.suite = suite;
        r.method = method;
        r.seed = seed;
        r.dir = out_dir + "/" + suite + "/" + method + "/seed" + std::to_string(seed);
        runs.push_back(std::move(r));
      }
  return runs;
}

std::vector<GridRun> runs_for_rank(const std::vector<GridRun>& runs, nn::Collective* group) {
  return group ? runs_for_rank(runs, group->rank(), group->size()) : runs;
}

std::vector<GridRun> runs_for_rank(const std::vector<GridRun>& runs, int rank, int size) {
  if (size <= 1) return runs;
  std::vector<GridRun> mine;
  for (const GridRun& r : runs)
    if (r.index % size == rank) mine.push_back(r);
  return mine;
}

const char* to_string(RunState s) noexcept {
  switch (s) {
    case RunState::kFresh:
      return "fresh";
    case RunState::kPartial:
      return "partial";
    case RunState::kFinished:
      return "finished";
  }
  return "?";
}

bool read_run_status(const GridRun& run, int64_t target_steps, RunStatus* status,
                     std::string* error) {
  *status = RunStatus{};
  std::error_code ec;
  if (!std::filesystem::exists(checkpoint_path(run.dir), ec)) return true;  // fresh
  LoadResult loaded = Policy::load_file(policy_path(run.dir));
  if (!loaded.ok()) {
    *error = run.label() + ": " + run.dir + " has a checkpoint but its policy does not load (" +
             loaded.message + ")";
    return false;
  }
  const Policy& p = *loaded.policy;
  // The cell's identity, as far as the policy file records it: the bodies and the architecture
  // (the seed and every other setting are checked by `amorph train --resume` itself).
  std::vector<std::string> want = *sim::suite_morphologies(run.suite, sim::Split::kTrain);
  std::vector<std::string> have = p.metadata().trained_on;
  std::sort(want.begin(), want.end());
  std::sort(have.begin(), have.end());
  if (want != have) {
    *error = run.label() + ": " + run.dir + " holds a run trained on " + join(have, ", ") +
             ", not on " + run.suite + "'s training bodies";
    return false;
  }
  const GridMethod* method = find_grid_method(run.method);
  if (!method) {
    *error = run.label() + ": unknown method '" + run.method + "'";
    return false;
  }
  if (method->arch != p.config().architecture_name()) {
    *error = run.label() + ": " + run.dir + " holds a " + p.config().architecture_name() +
             " run, not a " + method->arch + " one";
    return false;
  }
  // The method's settings are network fields: the policy's network shows them (config_fields of
  // a configuration holding it), compared with the same settings applied to that network.
  std::optional<TrainConfig> have_config = preset_config("paper", method->arch);
  if (!have_config) {
    *error = run.label() + ": no preset for the architecture " + method->arch;
    return false;
  }
  have_config->actor = p.config();
  TrainConfig want_config = *have_config;
  for (const auto& [key, value] : method->settings)
    if (std::string why = set_field(want_config, key, value); !why.empty()) {
      *error = run.label() + ": the method's setting " + key + "=" + value + ": " + why;
      return false;
    }
  if (std::vector<std::string> diff = config_differences(*have_config, want_config);
      !diff.empty()) {
    *error = run.label() + ": " + run.dir + " holds a run that is not " + method->description + " (" +
             join(diff, "; ") + ")";
    return false;
  }
  status->steps = static_cast<int64_t>(p.metadata().training_steps);
  status->state = status->steps >= target_steps ? RunState::kFinished : RunState::kPartial;
  return true;
}

int threads_per_job(int cores, int jobs) { return std::max(1, cores / std::max(1, jobs)); }

int64_t default_eval_every(int64_t steps) {
  return std::max<int64_t>(1, steps / kEvalPointsPerRun);
}

std::string grid_file_path(const std::string& out_dir) { return out_dir + "/grid.txt"; }

bool write_grid_file(const std::string& out_dir, const GridSpec& grid, std::string* error) {
  std::string text =
      std::string(kGridMagicLine) + " (written by amorph experiment; --summary-only reads it)\n";
  text += "suites=" + join(grid.suites, ",") + "\n";
  text += "methods=" + join(grid.methods, ",") + "\n";
  text += "seeds=" + join_numbers(grid.seeds) + "\n";
  text += "steps=" + std::to_string(grid.steps) + "\n";
  for (const std::string& a : grid.train_args) {
    if (a.find('\n') != std::string::npos) {
      *error = "a train option holds a line break: '" + a + "'";
      return false;
    }
    text += "train_arg=" + a + "\n";
  }
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) {
    *error = "cannot create " + out_dir + ": " + ec.message();
    return false;
  }
  return write_file_atomic(grid_file_path(out_dir), text, error);
}

bool read_grid_file(const std::string& out_dir, GridSpec* grid, std::string* error) {
  const std::string path = grid_file_path(out_dir);
  std::ifstream in(path);
  if (!in) {
    *error = "cannot read " + path + " (" + std::strerror(errno) +
             "): not an experiment directory, or no experiment has run there yet";
    return false;
  }
  GridSpec g;
  std::string line;
  if (!std::getline(in, line) || line.rfind(kGridMagicLine, 0) != 0) {
    *error = path + " is not an experiment grid file (its first line differs)";
    return false;
  }
  for (int number = 2; std::getline(in, line); ++number) {
    if (line.empty()) continue;
    const size_t eq = line.find('=');
    const std::string key = line.substr(0, eq),
                      value = eq == std::string::npos ? "" : line.substr(eq + 1);
    bool ok = eq != std::string::npos;
    if (!ok) {
    } else if (key == "suites") {
      g.suites = split_commas(value);
    } else if (key == "methods" || key == "archs") {  // "archs": an earlier version's name
      g.methods = split_commas(value);
    } else if (key == "seeds") {
      for (const std::string& s : split_commas(value)) {
        char* end = nullptr;
        errno = 0;
        const unsigned long long v = std::strtoull(s.c_str(), &end, 10);
        ok = ok && *end == '\0' && errno == 0 && s[0] != '-';
        g.seeds.push_back(v);
      }
    } else if (key == "steps") {
      char* end = nullptr;
      g.steps = std::strtoll(value.c_str(), &end, 10);
      ok = !value.empty() && *end == '\0';
    } else if (key == "train_arg") {
      g.train_args.push_back(value);
    } else {
      ok = false;
    }
    if (!ok) {
      *error = path + ":" + std::to_string(number) + ": not a line of a grid file: '" + line + "'";
      return false;
    }
  }
  if (std::string why = check_grid(g); !why.empty()) {
    *error = path + ": " + why;
    return false;
  }
  *grid = std::move(g);
  return true;
}

}  // namespace amorph::trainer
