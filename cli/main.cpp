// amorph: one command-line program for the whole project; `amorph help` lists the subcommands.
#include <cstdio>
#include <cstring>
#include <iterator>

#include "commands.h"
#include "version.h"

namespace amorph::cli {
namespace {

const Command kCommands[] = {
    {"inspect", "print a policy file's configuration, tensors and metadata", run_inspect},
    {"act", "run a policy on tokens from a file or stdin, one action per limb out", run_act},
    {"bench", "measure act() latency (p50/p99/p99.9/max) and GFLOP/s on a pinned thread",
     run_bench},
    {"upgrade", "check a policy file of an older format and write it in the current one",
     run_upgrade},
#ifdef AMORPH_HAVE_LCM
    {"serve", "the policy node: answer robots' observations with actions over LCM", run_serve},
    {"keygen", "write a new key for authenticated LCM control (serve/sim --auth-key)",
     run_keygen},
    {"replay", "run a recorded LCM log's observations through a policy, compare the actions",
     run_replay},
#endif
#ifdef AMORPH_HAVE_BRIDGE
    {"sim", "run MuJoCo robots in real time against a policy node over LCM", run_sim},
#endif
#ifdef AMORPH_HAVE_MORPHOLOGY
    {"morphologies", "list the named robot bodies, or a suite's train/test split",
     run_morphologies},
    {"xml", "print a morphology's MJCF (or --summary: limbs, limb types, task rules)", run_xml},
#endif
#ifdef AMORPH_HAVE_SIM_ENV
    {"rollout", "run a robot in MuJoCo (policy or random actions), dump steps as JSON lines",
     run_rollout},
    {"render", "draw a rollout as an SVG filmstrip (side view) to see the gait", run_render},
#endif
#ifdef AMORPH_HAVE_TRAINER
    {"train", "train one policy on many morphologies with TD3 (AMORPHEUS)", run_train},
    {"eval", "a policy's mean return and standard error per morphology (deterministic)",
     run_eval},
    {"curves", "several training runs in one picture, against wall-clock minutes", run_curves},
    {"experiment", "a grid of training runs (suites x methods x seeds), resumable; curves and zero-shot table",
     run_experiment},
    {"attention", "a transformer's attention masks on a rollout, as the paper analyses them",
     run_attention},
#endif
};

// The commands of the parts this build left out, and the option that builds them: so that a
// robot's build answers "not in this build" rather than "unknown command".
struct AbsentCommand {
  const char* name;
  const char* part;
};
const AbsentCommand kAbsentCommands[] = {
#ifndef AMORPH_HAVE_LCM
    {"serve", "the LCM policy node (-DAMORPH_BUILD_LCM=ON)"},
    {"keygen", "the LCM policy node (-DAMORPH_BUILD_LCM=ON)"},
    {"replay", "the LCM policy node (-DAMORPH_BUILD_LCM=ON)"},
#endif
#ifndef AMORPH_HAVE_BRIDGE
    {"sim", "the sim bridge (-DAMORPH_BUILD_SIM=ON -DAMORPH_BUILD_LCM=ON)"},
#endif
#ifndef AMORPH_HAVE_MORPHOLOGY
    {"morphologies", "sim_bridge (-DAMORPH_BUILD_SIM=ON)"},
    {"xml", "sim_bridge (-DAMORPH_BUILD_SIM=ON)"},
#endif
#ifndef AMORPH_HAVE_SIM_ENV
    {"rollout", "sim_bridge (-DAMORPH_BUILD_SIM=ON)"},
    {"render", "sim_bridge (-DAMORPH_BUILD_SIM=ON)"},
#endif
#ifndef AMORPH_HAVE_TRAINER
    {"train", "the trainer (-DAMORPH_BUILD_SIM=ON -DAMORPH_BUILD_TRAINER=ON)"},
    {"eval", "the trainer (-DAMORPH_BUILD_SIM=ON -DAMORPH_BUILD_TRAINER=ON)"},
    {"curves", "the trainer (-DAMORPH_BUILD_SIM=ON -DAMORPH_BUILD_TRAINER=ON)"},
    {"experiment", "the trainer (-DAMORPH_BUILD_SIM=ON -DAMORPH_BUILD_TRAINER=ON)"},
    {"attention", "the trainer (-DAMORPH_BUILD_SIM=ON -DAMORPH_BUILD_TRAINER=ON)"},
#endif
    {nullptr, nullptr},
};

void print_usage(FILE* out) {
  std::fprintf(out,
               "amorph %s: one transformer policy for robots of any body.\n\n"
               "usage: amorph COMMAND [OPTIONS]   (amorph COMMAND --help for each)\n\ncommands:\n",
               kVersion);
  for (const Command& c : kCommands) std::fprintf(out, "  %-14s %s\n", c.name, c.summary);
}

}  // namespace
}  // namespace amorph::cli

int main(int argc, char** argv) {
  using namespace amorph::cli;
  // `amorph help CMD` is `amorph CMD --help`.
  char help_flag[] = "--help";
  char* help_argv[] = {argv[0], argc >= 3 ? argv[2] : nullptr, help_flag, nullptr};
  if (argc >= 3 && !std::strcmp(argv[1], "help")) {
    argv = help_argv;
    argc = 3;
  }
  if (argc < 2 || !std::strcmp(argv[1], "help") || !std::strcmp(argv[1], "--help") ||
      !std::strcmp(argv[1], "-h")) {
    print_usage(stdout);
    return argc < 2 ? 2 : 0;
  }
  if (!std::strcmp(argv[1], "--version")) {
    std::printf("amorph %s\n", amorph::cli::kVersion);
    return 0;
  }
  for (const Command& c : kCommands)
    if (!std::strcmp(argv[1], c.name)) return c.run(argc - 1, argv + 1);
  for (const AbsentCommand* a = kAbsentCommands; a->name; ++a)
    if (!std::strcmp(argv[1], a->name)) {
      std::fprintf(stderr, "amorph: '%s' is not in this build: it needs %s\n", a->name, a->part);
      return 2;
    }
  std::fprintf(stderr, "amorph: unknown command '%s'\n\n", argv[1]);
  print_usage(stderr);
  return 2;
}
