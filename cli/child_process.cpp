#include "child_process.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

extern char** environ;

namespace amorph::cli {

namespace {

// close_range(2)'s flag that marks the descriptors close-on-exec instead of closing them (Linux
// 5.11; an older kernel refuses it and the child keeps whatever the parent did not mark).
#ifndef CLOSE_RANGE_CLOEXEC
constexpr unsigned kCloseRangeCloexec = 1u << 2;
#else
constexpr unsigned kCloseRangeCloexec = CLOSE_RANGE_CLOEXEC;
#endif

// The child's exit status when exec itself failed (the shell's "command not found" code); the
// parent learns the errno through the pipe and reports that instead.
constexpr int kExecFailedStatus = 127;

bool starts_with_any(const char* entry, const std::vector<std::string>& prefixes) {
  for (const std::string& p : prefixes)
    if (std::strncmp(entry, p.c_str(), p.size()) == 0) return true;
  return false;
}

}  // namespace

std::string self_executable() {
  // The link itself, not the path it names: exec'ing it runs this very binary even after the
  // file was replaced on disk (a rebuild or an upgrade while a grid runs for days), where the
  // path it names would start the new program, or nothing ("... (deleted)").
  constexpr const char* kSelf = "/proc/self/exe";
  return ::access(kSelf, X_OK) == 0 ? kSelf : "";
}

pid_t spawn_child(const SpawnOptions& opt, std::string* error) {
  // Everything the child needs, built before the fork: after it only async-signal-safe calls.
  std::vector<char*> argv;
  for (const std::string& a : opt.argv) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  std::vector<char*> envp;
  for (char** e = environ; *e; ++e)
    if (!starts_with_any(*e, opt.drop_env_prefixes)) envp.push_back(*e);
  envp.push_back(nullptr);

  const int log = ::open(opt.log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (log < 0) {
    *error = "cannot open " + opt.log_path + ": " + std::strerror(errno);
    return -1;
  }
  const int null_in = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
  int report[2];
  if (null_in < 0 || ::pipe2(report, O_CLOEXEC) != 0) {
    *error = std::string("cannot set up a child process: ") + std::strerror(errno);
    ::close(log);
    if (null_in >= 0) ::close(null_in);
    return -1;
  }
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) {
    *error = std::string("fork failed: ") + std::strerror(errno);
    for (int fd : {log, null_in, report[0], report[1]}) ::close(fd);
    return -1;
  }
  if (pid == 0) {
    ::setpgid(0, 0);
    if (opt.term_on_parent_death) {
      ::prctl(PR_SET_PDEATHSIG, SIGTERM);
      if (::getppid() != parent) ::_exit(kExecFailedStatus);  // the parent is already gone
    }
    // Signals: default actions and nothing blocked, whatever the parent had.
    sigset_t none;
    sigemptyset(&none);
    ::sigprocmask(SIG_SETMASK, &none, nullptr);
    ::signal(SIGINT, SIG_DFL);
    ::signal(SIGTERM, SIG_DFL);
    ::signal(SIGPIPE, SIG_DFL);
    ::dup2(null_in, STDIN_FILENO);
    ::dup2(log, STDOUT_FILENO);
    ::dup2(log, STDERR_FILENO);
    // Nothing of the parent's leaks into the trainer (another run's lock, MPI's sockets) but the
    // descriptor it is meant to hold.
    ::syscall(SYS_close_range, 3u, ~0u, kCloseRangeCloexec);
    if (opt.inherit_fd >= 0) ::fcntl(opt.inherit_fd, F_SETFD, 0);
    ::execve(opt.program.c_str(), argv.data(), envp.data());
    const int e = errno;
    [[maybe_unused]] const ssize_t n = ::write(report[1], &e, sizeof e);
    ::_exit(kExecFailedStatus);
  }
  ::setpgid(pid, pid);  // also from here, so that the group exists before any signal is sent
  ::close(report[1]);
  ::close(log);
  ::close(null_in);
  int child_errno = 0;
  ssize_t got;
  do {
    got = ::read(report[0], &child_errno, sizeof child_errno);
  } while (got < 0 && errno == EINTR);
  ::close(report[0]);
  if (got == static_cast<ssize_t>(sizeof child_errno)) {
    ::waitpid(pid, nullptr, 0);
    *error = "cannot run " + opt.program + ": " + std::strerror(child_errno);
    return -1;
  }
  return pid;
}

bool wait_child(pid_t pid, ChildExit* how) {
  int status = 0;
  pid_t r;
  do {
    r = ::waitpid(pid, &status, WNOHANG);
  } while (r < 0 && errno == EINTR);
  if (r == 0) return false;
  *how = ChildExit{};
  if (r < 0) {  // not our child any more (cannot happen for a pid we spawned and did not reap)
    how->exited = true;
    how->code = -1;
    return true;
  }
  if (WIFEXITED(status)) {
    how->exited = true;
    how->code = WEXITSTATUS(status);
  } else {
    how->signal = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
  }
  return true;
}

std::string describe(const ChildExit& how) {
  if (how.exited) return "exit status " + std::to_string(how.code);
  return "killed by signal " + std::to_string(how.signal) + " (" + strsignal(how.signal) + ")";
}

}  // namespace amorph::cli
