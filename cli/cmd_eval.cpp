// amorph eval --policy FILE (--suite S [--split train|test|all] | --envs A,B,...) --episodes K
// [--seed S] [--json]: the deterministic policy, through the runtime, on whole episodes. The
// policy may come from standard input (--policy -).
#include <algorithm>
#include <cstdio>

#include "amorph/policy.h"
#include "amorph/sim/morphology.h"
#include "amorph/trainer/evaluate.h"
#include "amorph/trainer/train_config.h"
#include "args.h"
#include "commands.h"
#include "text.h"
#include "json.h"
#include "precision_option.h"
#include "stdio_paths.h"

namespace amorph::cli {
namespace {

// The options' ranges (declared with ArgParser::range: in the help, checked by the parser), far
// beyond any real evaluation: they catch typos and overflows (the episode counts are ints, the
// seed an int64), not choices.
constexpr double kMaxEpisodes = 1e5, kMaxEpisodeSteps = 1e8, kMaxSeed = 1e18;


}  // namespace

int run_eval(int argc, char** argv) {
  ArgParser args(
      "amorph eval",
      "Run a policy file deterministically (no exploration noise) through the runtime, exactly\n"
      "as a robot would, for K whole episodes per morphology, and report the mean return with\n"
      "its standard error and the mean episode length.",
      "--suite with --split test gives the zero-shot (held-out) morphologies of the paper's\n"
      "table. Episode k of every env starts from the env's reset noise drawn from --seed, so\n"
      "two policies evaluated with one seed see the same initial states. --random evaluates\n"
      "U(-1, 1) actions instead (the random baseline).");
  args.option("--policy", "FILE|-",
              "the actor's policy file (amorph train writes DIR/policy.amorph; '-': standard "
              "input)");
  args.flag("--random", "evaluate random actions U(-1, 1) instead of a policy");
  args.option("--suite", "NAME", "evaluate on a suite's morphologies");
  args.option("--split", "train|test|all", "which of the suite's lists", "train");
  args.option("--envs", "A,B,...", "evaluate on these morphologies (';' apart if names hold commas)");
  args.option("--episodes", "K", "episodes per morphology", "10");
  args.option("--seed", "S", "seed of the envs' reset noise (and of --random)", "1");
  args.option("--max-episode-steps", "N", "time limit (the paper's 1000)", "1000");
  args.flag("--fixed-limb-types", "humanoid and NerveNet cheetah limb types as intended");
  args.flag("--recompute-kinematics", "tokens from the state after each step");
  args.flag("--xpos-aliasing", "the reference code's absolute limb x (mujoco-py aliasing)");
  declare_precision_option(args);
  args.flag("--json", "print the results as one JSON object");
  args.range("--episodes", 1, kMaxEpisodes);
  args.range("--seed", 0, kMaxSeed);
  args.range("--max-episode-steps", 1, kMaxEpisodeSteps);
  if (!args.parse(argc, argv)) return args.exit_code();
  LoadOptions load_options;
  if (!read_precision(args, args.str("--precision"), &load_options.precision)) return 2;
  const long long episodes = args.integer("--episodes");
  const long long seed = args.integer("--seed");
  const long long max_steps = args.integer("--max-episode-steps");
  if (args.failed()) return 2;
  if (args.has("--policy") == args.set("--random"))
    return args.usage_error("give exactly one of --policy FILE and --random");
  if (args.has("--suite") == args.has("--envs"))
    return args.usage_error("give exactly one of --suite NAME and --envs A,B,...");

  std::vector<std::string> names;
  if (args.has("--suite")) {
    const std::string split_name = args.str("--split");
    sim::Split split;
    if (split_name == "train") split = sim::Split::kTrain;
    else if (split_name == "test") split = sim::Split::kTest;
    else if (split_name == "all") split = sim::Split::kAll;
    else return args.usage_error("--split must be train, test or all, not '" + split_name + "'");
    std::optional<std::vector<std::string>> listed =
        sim::suite_morphologies(args.str("--suite"), split);
    if (!listed)
      return args.usage_error("unknown suite '" + args.str("--suite") + "'; suites: " +
                              join(sim::suite_names()));
    if (listed->empty()) {
      std::fprintf(stderr, "amorph eval: suite %s has no %s morphologies\n",
                   args.str("--suite").c_str(), split_name.c_str());
      return 1;
    }
    names = *listed;
  } else {
    names = trainer::parse_env_list(args.str("--envs"));
    if (names.empty()) return args.usage_error("--envs names no morphology");
  }

  std::shared_ptr<const Policy> policy;
  if (args.has("--policy")) {
    LoadResult loaded = load_policy_path(args.str("--policy"), load_options);
    if (!loaded.ok()) {
      std::fprintf(stderr, "amorph eval: %s [%s]\n", loaded.message.c_str(),
                   to_string(loaded.error));
      return 1;
    }
    policy = loaded.policy;
  }
  sim::EnvOptions options;
  options.fixed_humanoid_limb_types = args.set("--fixed-limb-types");
  options.fixed_nervenet_cheetah_limb_types = args.set("--fixed-limb-types");
  options.recompute_kinematics_after_step = args.set("--recompute-kinematics");
  options.mujoco_py_xpos_aliasing = args.set("--xpos-aliasing");

  std::vector<trainer::EvalStats> results;
  for (const std::string& name : names) {
    std::string error;
    std::optional<sim::Morphology> m = sim::resolve_morphology(name, &error);
    if (!m) {
      std::fprintf(stderr, "amorph eval: unknown env '%s': %s\n", name.c_str(), error.c_str());
      return 1;
    }
    std::fputs(sim::loading_report(*m).c_str(), stderr);
    m->rules.max_episode_steps = static_cast<int>(max_steps);
    trainer::EvalStats st;
    const bool ok =
        policy ? trainer::evaluate_policy(policy, *m, static_cast<int>(episodes), seed, options,
                                          &st, &error)
               : trainer::evaluate(*m, static_cast<int>(episodes), seed, options,
                                   trainer::random_actor(static_cast<uint64_t>(seed) + 1), &st,
                                   &error);
    if (!ok) {
      std::fprintf(stderr, "amorph eval: %s\n", error.c_str());
      return 1;
    }
    st.env = name;
    results.push_back(std::move(st));
  }

  if (args.set("--json")) {
    Json j;
    j.begin_object();
    j.field("policy", policy ? args.str("--policy") : std::string("random"));
    if (policy) {
      j.key("trained_on").begin_array();
      for (const std::string& t : policy->metadata().trained_on) j.value(t);
      j.end_array();
      j.field("training_steps", static_cast<unsigned long long>(policy->metadata().training_steps));
    }
    j.field("episodes", episodes).field("seed", seed).field("max_episode_steps", max_steps);
    j.key("envs").begin_array();
    for (const trainer::EvalStats& st : results) {
      j.begin_object();
      j.field("env", st.env);
      j.field("mean_return", st.mean_return());
      j.field("stderr_return", st.stderr_return());
      j.field("mean_length", st.mean_length());
      j.field("terminated", st.terminated);
      j.key("returns").array(st.returns);
      j.key("lengths").array(st.lengths);
      j.end_object();
    }
    j.end_array();
    j.end_object();
    std::printf("%s\n", j.str().c_str());
    return 0;
  }
  std::printf("%s, %lld episodes per env, seed %lld%s\n",
              policy ? input_name(args.str("--policy")).c_str() : "random actions U(-1, 1)",
              episodes, seed,
              policy ? (", trained " + std::to_string(policy->metadata().training_steps) +
                        " steps on " + join(policy->metadata().trained_on))
                           .c_str()
                     : "");
  int width = 28;  // the env column fits the longest name (a path can be long)
  for (const trainer::EvalStats& st : results)
    width = std::max(width, static_cast<int>(st.env.size()));
  std::printf("%-*s %12s %10s %10s %10s\n", width, "env", "mean return", "s.e.", "mean len",
              "terminated");
  for (const trainer::EvalStats& st : results)
    std::printf("%-*s %12.2f %10.2f %10.1f %10d\n", width, st.env.c_str(), st.mean_return(),
                st.stderr_return(), st.mean_length(), st.terminated);
  return 0;
}

}  // namespace amorph::cli
