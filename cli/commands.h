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

}  // namespace amorph::cli
