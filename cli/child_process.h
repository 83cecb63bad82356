// Child processes for `amorph experiment`: each grid run is `amorph train` started as a child
// (fork and exec of this same program), its output appended to a log file, its environment
// without the MPI launcher's variables, in a process group of its own so that a terminal's
// Ctrl-C reaches only the parent, which passes each signal on exactly once (a trainer stops
// cleanly on its first signal and at once on its second).
//
// Ownership: a ChildProcess is a pid; the caller reaps it (wait_child) and signals it. Cost:
// spawn_child is a fork and an exec (the environment and argv are built before the fork; the
// child runs only async-signal-safe calls until exec). Thread safety: call from one thread.
// Errors: spawn_child returns -1 and a message (cannot open the log, fork failed, exec failed:
// the child reports exec's errno through a close-on-exec pipe).
#pragma once

#include <sys/types.h>

#include <string>
#include <vector>

namespace amorph::cli {

// A path that execs this very program: /proc/self/exe, so that children run the same binary
// whatever PATH says, even if the file was replaced on disk since this process started. Empty
// when there is no /proc.
std::string self_executable();

struct SpawnOptions {
  std::string program;            // absolute path (self_executable())
  std::vector<std::string> argv;  // argv[0] first
  std::string log_path;           // stdout and stderr go here, appended (created 0644)
  // Environment variables whose names start with one of these are not passed on (the MPI
  // launcher's, so that a child is never a member of its parent's MPI job).
  std::vector<std::string> drop_env_prefixes;
  // When the parent dies, the child gets SIGTERM (Linux PR_SET_PDEATHSIG): it stops at its next
  // safe point with a checkpoint instead of running on unattended.
  bool term_on_parent_death = true;
  // A descriptor the child keeps open across exec (e.g. a run directory's lock, so that it is
  // held exactly as long as the child lives); -1: none. Every other descriptor above stderr is
  // closed on exec.
  int inherit_fd = -1;
};

// Starts the child in a new process group (its pid); stdin is /dev/null. -1 and *error on failure.
pid_t spawn_child(const SpawnOptions& options, std::string* error);

// How a child ended.
struct ChildExit {
  bool exited = false;  // exit() or return from main; code holds the status
  int code = 0;
  int signal = 0;  // the signal that killed it, when !exited
};
// Non-blocking: true when the child has ended (reaped; *how says how), false while it runs.
bool wait_child(pid_t pid, ChildExit* how);
// "exit status 1", "killed by signal 9 (Killed)".
std::string describe(const ChildExit& how);

}  // namespace amorph::cli
