// Runs a shell command and captures its exit status and output (stdout and stderr together):
// the one way tests drive the CLI and the Python tools.
#pragma once

#include <sys/wait.h>

#include <cstdio>
#include <string>

namespace amorph::testing {

struct CommandResult {
  int status = -1;     // exit status; -1 when it did not exit normally
  std::string output;  // stdout and stderr
};

inline CommandResult run_command(const std::string& command) {
  CommandResult r;
  FILE* p = popen((command + " 2>&1").c_str(), "r");
  if (!p) return r;
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof buf, p)) r.output.append(buf, n);
  const int st = pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

}  // namespace amorph::testing
