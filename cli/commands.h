// The amorph subcommands. Each is `int run_<name>(int argc, char** argv)` in cmd_<name>.cpp,
// with argv[0] the subcommand's name; it returns the process exit status:
// 0 success, 1 failure (a message on stderr), 2 usage error.
#pragma once

namespace amorph::cli {

struct Command {
  const char* name;
  const char* summary;
  int (*run)(int argc, char** argv);
};

int run_inspect(int argc, char** argv);
int run_act(int argc, char** argv);
int run_bench(int argc, char** argv);
int run_upgrade(int argc, char** argv);  // cmd_upgrade.cpp: an older policy file in the current format
#ifdef AMORPH_HAVE_LCM
int run_serve(int argc, char** argv);  // cmd_serve.cpp: the LCM policy node
int run_keygen(int argc, char** argv);  // cmd_keygen.cpp: a key for authenticated control
int run_replay(int argc, char** argv);  // cmd_replay.cpp: a recorded LCM run through a policy
#endif
#ifdef AMORPH_HAVE_BRIDGE
int run_sim(int argc, char** argv);    // cmd_sim.cpp: MuJoCo robots over LCM
#endif
#ifdef AMORPH_HAVE_MORPHOLOGY
int run_morphologies(int argc, char** argv);
int run_xml(int argc, char** argv);
#endif
#ifdef AMORPH_HAVE_SIM_ENV
int run_rollout(int argc, char** argv);
int run_render(int argc, char** argv);
#endif
#ifdef AMORPH_HAVE_TRAINER
int run_train(int argc, char** argv);  // cmd_train.cpp: TD3 over many morphologies
int run_eval(int argc, char** argv);   // cmd_eval.cpp: the deterministic policy on episodes
int run_curves(int argc, char** argv);  // cmd_curves.cpp: runs compared against wall-clock time
int run_experiment(int argc, char** argv);  // cmd_experiment.cpp: grids of runs, their summary
int run_attention(int argc, char** argv);  // cmd_attention.cpp: the paper's attention analysis
#endif

}  // namespace amorph::cli
