// amorph train (--suite NAME | --envs A,B,...) --steps N --out DIR [--config paper|small]
// [--seed S] [--threads T] [--resume] [--<field> VALUE ...]: TD3 over many morphologies
// (trainer/td3, docs/training.md).
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <thread>

#include "amorph/mpi/launcher.h"
#include "amorph/sim/morphology.h"
#include "amorph/trainer/run.h"
#ifdef AMORPH_HAVE_MPI
#include "amorph/mpi/world.h"
#endif
#include "args.h"
#include "commands.h"
#include "text.h"
#include "json.h"
#include "version.h"

namespace amorph::cli {
namespace {

std::atomic<int> g_stop{0};

// First SIGINT/SIGTERM: stop at the next safe point with a checkpoint. The handler then restores
// the default action, so a second one ends the process at once.
void on_signal(int sig) {
  g_stop.store(sig);
  const char msg[] =
      "\namorph train: stopping at the next safe point and writing a checkpoint "
      "(signal again to abort without one)\n";
  [[maybe_unused]] const ssize_t n = ::write(STDERR_FILENO, msg, sizeof msg - 1);
  ::signal(sig, SIG_DFL);
}


void field_json(Json& j, const trainer::ConfigField& f) {
  using Kind = trainer::ConfigField::Kind;
  j.key(f.key);
  switch (f.kind) {
    case Kind::kInteger: j.value(std::stoll(f.value)); break;
    case Kind::kReal: j.value(std::stod(f.value)); break;
    case Kind::kBool: j.value(f.value == "true"); break;
    case Kind::kString: j.value(f.value); break;
    case Kind::kList: {
      j.begin_array();
      std::stringstream ss(f.value);
      for (std::string item; std::getline(ss, item, ';');) j.value(item);
      j.end_array();
      break;
    }
  }
}

// The run section of DIR/config.json, which this command writes when a run starts: flat
// "key":number pairs. A resume reads its schedule back from it, so that `--resume` alone keeps
// the checkpoints and evaluations the run was started with.
std::optional<long long> stored_run_option(const std::string& config_json, const std::string& key) {
  const size_t run = config_json.find("\"run\":{");
  if (run == std::string::npos) return std::nullopt;
  const size_t end = config_json.find('}', run);
  const std::string quoted = "\"" + key + "\":";
  const size_t at = config_json.find(quoted, run);
  if (at == std::string::npos || at > end) return std::nullopt;
  const char* begin = config_json.c_str() + at + quoted.size();
  char* stop = nullptr;
  const long long value = std::strtoll(begin, &stop, 10);
  if (stop == begin) return std::nullopt;
  return value;
}

std::string read_text_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

int run_train(int argc, char** argv) {
  ArgParser args(
      "amorph train",
      "Train one policy on many morphologies at once with TD3: the AMORPHEUS transformer, or\n"
      "SMP (shared modular policies, --arch smp; its twin critic shares its messages), or\n"
      "NerveNet (--arch nervenet):\n"
      "one replay buffer per morphology, lockstep collection rounds, sequential\n"
      "per-morphology updates. Writes DIR/checkpoint.ckpt, DIR/policy.amorph (the actor for\n"
      "the runtime), DIR/metrics.csv, DIR/learning_curve.svg and DIR/config.json.",
      "Every hyperparameter is a --<name> VALUE option below (booleans: 1/0); defaults are the\n"
      "chosen --config's for the chosen --arch (paper: the AMORPHEUS scripts, or for SMP the\n"
      "reference's SMP scripts); settings of the other architecture are refused. A run stops at the end of\n"
      "the round whose total reaches --steps; Ctrl-C (SIGINT/SIGTERM) or --max-minutes stops it\n"
      "at the next safe point with a clean checkpoint (exit status 130 after a signal).\n"
      "--resume continues DIR's run from its checkpoint, with its configuration (options given\n"
      "must agree with it) and its --threads, --checkpoint-every, --eval-every,\n"
      "--eval-episodes and --keep-policies unless given again; N steps straight and\n"
      "N/2 + --resume to N give the same weights bit for bit with the same --threads.\n"
      "docs/training.md explains every option.\n"
      "Under mpirun -n K or srun (a build with MPI) the K processes train one run together, each\n"
      "TD3 step split over them; rank 0 writes DIR. docs/scale.md: what is split, which bits are\n"
      "promised, --morphologies-per-step for more ranks than the batch can feed.");
  args.option("--suite", "NAME", "train on a suite's training morphologies (amorph morphologies)");
  args.option("--envs", "A,B,...", "train on these morphologies (';' apart if names hold commas)");
  args.option("--steps", "N", "total env steps to reach (the reference's max_timesteps)", "", true);
  args.option("--out", "DIR", "output directory", "", true);
  args.option("--config", "paper|small", "network and learning-rate preset", "paper");
  args.option("--threads", "T",
              "learner threads (the batch is split over them; under mpirun: the host's cores "
              "shared by its ranks)",
              "2");
  args.flag("--resume", "continue the run in DIR from its checkpoint");
  args.option("--checkpoint-every", "K", "steps between checkpoints (0: only at exit)", "50000");
  args.option("--eval-every", "K", "deterministic evaluation every K steps (0: never)", "0");
  args.option("--eval-episodes", "E", "episodes per env and evaluation", "5");
  args.option("--keep-policies", "0|1",
              "also keep each checkpoint's actor as DIR/policies/policy_<steps>.amorph", "0");
  args.option("--max-minutes", "M", "stop after M minutes of wall time (0: no limit)", "0");
  args.option("--progress-seconds", "S", "progress line interval inside long update phases",
              "30");
  args.flag("--quiet", "no progress lines");
  // Upper bounds far beyond any real run: they catch typos and overflows, not choices.
  constexpr double kMaxThreads = 256, kMaxCount = 1e15, kMaxEpisodes = 1e5, kDayMinutes = 1440;
  args.range("--steps", 1, kMaxCount);
  args.range("--threads", 1, kMaxThreads);
  args.range("--checkpoint-every", 0, kMaxCount);
  args.range("--eval-every", 0, kMaxCount);
  args.range("--eval-episodes", 1, kMaxEpisodes);
  args.range("--keep-policies", 0, 1);
  args.range("--max-minutes", 0, 1e3 * kDayMinutes);
  args.range("--progress-seconds", 0, kDayMinutes * 60);
  const std::vector<trainer::ConfigField> fields = trainer::all_config_fields();
  for (const trainer::ConfigField& f : fields) {
    if (!f.settable) continue;
    const bool is_bool = f.kind == trainer::ConfigField::Kind::kBool;
    args.option(dashed(f.key), is_bool ? "0|1" : "V", f.help + " (paper: " + f.value + ")");
  }
  if (!args.parse(argc, argv)) return args.exit_code();
  const bool resume = args.set("--resume");
  const std::string out = args.str("--out");
  // A resume keeps the run's own schedule and thread count unless they are given again.
  const std::string stored_json = resume ? read_text_file(out + "/config.json") : std::string();
  auto schedule = [&](const char* option, const char* key) {
    const long long given = args.integer(option);
    if (args.has(option)) return given;
    return stored_run_option(stored_json, key).value_or(given);
  };
  const long long steps = args.integer("--steps");
  long long threads = schedule("--threads", "threads");
  // Several ranks on one host (mpirun -n K): by default they share its cores.
  if (const char* local = std::getenv("OMPI_COMM_WORLD_LOCAL_SIZE");
      local && !args.has("--threads") && !stored_run_option(stored_json, "threads"))
    threads = std::max(1L, static_cast<long>(std::thread::hardware_concurrency()) /
                               std::max(1L, std::strtol(local, nullptr, 10)));
  const long long checkpoint_every = schedule("--checkpoint-every", "checkpoint_every");
  const long long eval_every = schedule("--eval-every", "eval_every");
  const long long eval_episodes = schedule("--eval-episodes", "eval_episodes");
  const long long keep_policies = schedule("--keep-policies", "keep_policies");
  const double max_minutes = args.number("--max-minutes");
  const double progress_seconds = args.number("--progress-seconds");
  if (args.failed()) return 2;
  // The ranges above check what is given; a resumed run's stored values were checked then.
  if (args.has("--suite") && args.has("--envs"))
    return args.usage_error("give one of --suite and --envs, not both");

  // The starting configuration: a resumed run's own (options given may only repeat it), else
  // the preset. With --config on a resume the preset is compared instead, so that a different
  // preset is reported field by field.
  trainer::TrainConfig config, stored;
  std::string error;
  if (resume) {
    const trainer::TrainError e =
        trainer::read_checkpoint_config(trainer::checkpoint_path(out), &stored, &error);
    if (e != trainer::TrainError::kNone) {
      std::fprintf(stderr, "amorph train: --resume: %s\n", error.c_str());
      return 1;
    }
  }
  if (resume && !args.has("--config")) {
    config = stored;
  } else {
    // The architecture picks the preset's family: --arch, else the resumed run's, else the
    // transformer.
    const std::string arch = args.has("--arch") ? args.str("--arch")
                             : resume           ? stored.actor.architecture_name()
                                                : TransformerConfig::kName;
    if (arch != TransformerConfig::kName && arch != SmpConfig::kName &&
        arch != NerveNetConfig::kName)
      return args.usage_error("--arch '" + arch + "' is not one of transformer, smp, nervenet");
    std::optional<trainer::TrainConfig> preset =
        trainer::preset_config(args.str("--config"), arch);
    if (!preset)
      return args.usage_error("--config '" + args.str("--config") + "' is not one of " +
                              join(trainer::preset_names()));
    config = *preset;
    if (resume) config.envs = stored.envs;
  }
  if (args.has("--suite")) {
    std::optional<std::vector<std::string>> names =
        sim::suite_morphologies(args.str("--suite"), sim::Split::kTrain);
    if (!names)
      return args.usage_error("unknown suite '" + args.str("--suite") + "'; suites: " +
                              join(sim::suite_names()));
    config.envs = *names;
  } else if (args.has("--envs")) {
    config.envs = trainer::parse_env_list(args.str("--envs"));
  } else if (!resume) {
    return args.usage_error("give --suite NAME or --envs A,B,...");
  }
  if (config.envs.empty()) return args.usage_error("no training envs");
  for (const trainer::ConfigField& f : fields) {
    if (!f.settable || !args.has(dashed(f.key))) continue;
    if (std::string why = trainer::set_field(config, f.key, args.str(dashed(f.key)));
        !why.empty())
      return args.usage_error(dashed(f.key) + ": " + why);
  }

  trainer::RunOptions opt;
  opt.out_dir = out;
  opt.steps = steps;
  opt.threads = static_cast<int>(threads);
  opt.resume = resume;
  opt.checkpoint_every = checkpoint_every;
  opt.eval_every = eval_every;
  opt.eval_episodes = static_cast<int>(eval_episodes);
  opt.keep_policies = keep_policies != 0;
  opt.max_minutes = max_minutes;
  opt.progress_seconds = progress_seconds;
  opt.program_version = std::string("amorph ") + kVersion;
  opt.stop = &g_stop;
  if (!args.set("--quiet"))
    opt.progress = [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); };
  opt.on_start = [&](const trainer::Trainer& t, std::string* why) {
    Json j;
    j.begin_object();
    j.key("config").begin_object();
    for (const trainer::ConfigField& f : config_fields(t.config())) field_json(j, f);
    j.end_object();
    j.key("derived").begin_object();
    j.field("num_envs", t.num_envs());
    j.field("max_limbs", t.max_limbs());
    j.field("replay_capacity_per_env", static_cast<long long>(t.buffer(0).capacity()));
    j.field("random_phase_steps",
            static_cast<long long>(t.config().start_timesteps * t.num_envs()));
    j.field("actor_parameters", static_cast<long long>(t.networks().actor_model->layout().parameter_count));
    j.field("critic_parameters_each",
            static_cast<long long>(t.networks().critic_model->layout().parameter_count));
    j.key("limbs").begin_object();
    for (int i = 0; i < t.num_envs(); ++i) j.field(t.env_names()[i], t.env(i).limbs());
    j.end_object();
    j.end_object();
    j.key("run").begin_object();
    j.field("steps", steps);
    j.field("threads", threads);
    j.field("resume", resume);
    j.field("checkpoint_every", checkpoint_every);
    j.field("eval_every", eval_every);
    j.field("eval_episodes", eval_episodes);
    j.field("keep_policies", keep_policies);
    j.field("max_minutes", max_minutes);
    j.field("started_utc", trainer::utc_now());
    j.field("program_version", opt.program_version);
    j.end_object();
    j.end_object();
    return trainer::write_file_atomic(out + "/config.json", j.str() + "\n", why);
  };

#ifdef AMORPH_HAVE_MPI
  // Under mpirun or srun: one run over all ranks (docs/scale.md); alone otherwise.
  std::unique_ptr<nn::Collective> world = mpi::join_launched_world(&error);
  if (!world && mpi::launched_by_mpi()) {
    std::fprintf(stderr, "amorph train: MPI: %s\n", error.c_str());
    return 1;
  }
  opt.group = world.get();
  if (world && world->rank() != 0) opt.on_start = nullptr;  // rank 0 writes config.json
#else
  if (mpi::launched_by_mpi()) {
    std::fprintf(stderr,
                 "amorph train: started by an MPI launcher, but this build has no MPI "
                 "(configure with -DAMORPH_WITH_MPI=ON); every rank would train alone\n");
    return 2;
  }
#endif
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  const trainer::RunResult r = trainer::run_training(config, opt);
  signal(SIGINT, SIG_DFL);
  signal(SIGTERM, SIG_DFL);
  // Each rank names itself in its errors; rank 0 alone reports how the run went.
  const std::string who = opt.group ? "amorph train (rank " + std::to_string(opt.group->rank()) +
                                          "/" + std::to_string(opt.group->size()) + ")"
                                    : "amorph train";
  if (r.end == trainer::RunEnd::kFailed || r.end == trainer::RunEnd::kDiverged) {
    std::fprintf(stderr, "%s: %s\n", who.c_str(), r.message.c_str());
    return 1;
  }
  if (!opt.group || opt.group->rank() == 0)
    std::fprintf(stderr,
               "amorph train: %s at step %lld (%lld rounds, %lld updates); this run: %lld steps "
               "and %lld updates in %.1f s (%.1f env steps/s, %.1f updates/s; collection "
               "%.1f%% of the time)\n",
               to_string(r.end), static_cast<long long>(r.counters.total_steps),
               static_cast<long long>(r.counters.rounds),
               static_cast<long long>(r.counters.updates),
               static_cast<long long>(r.steps_this_run),
               static_cast<long long>(r.updates_this_run), r.seconds,
               r.steps_this_run / std::max(r.seconds, 1e-9),
               r.updates_this_run / std::max(r.seconds, 1e-9),
               100.0 * r.collect_seconds / std::max(r.seconds, 1e-9));
  return r.end == trainer::RunEnd::kInterrupted ? 130 : 0;
}

}  // namespace amorph::cli
