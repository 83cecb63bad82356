// "-" as a path means standard input or output, as in most Unix tools. Every command that reads
// a policy or writes a picture or a file takes "-" through these (the help says FILE|-).
// Standard input is one stream: a command takes at most one of its inputs from it
// (stdin_conflict), and a policy read from it is kept in memory for later loads (PolicySource).
// Allocates; not real-time; errors are returned as text for the command's one-line message.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "amorph/policy.h"

namespace amorph::cli {

inline bool is_stdio(const std::string& path) { return path == "-"; }

// A policy given as a path or "-", loaded as often as the command needs it (bench loads one
// copy per --precision): a file is read and verified by Policy::load_file on every load;
// standard input is read to its end (at most kMaxPolicyFileBytes) on the first load, kept, and
// every load verifies those bytes with Policy::load_buffer. A failure's message starts with the
// path, or with "standard input".
class PolicySource {
 public:
  explicit PolicySource(std::string path) : path_(std::move(path)) {}
  LoadResult load(const LoadOptions& options = {});
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  bool read_ = false;        // standard input read (to its end, or until it failed)
  std::string bytes_;        // what it held
  LoadResult read_failure_;  // why it could not be read, when it could not
};

// One load of a policy from a file, or from standard input for "-"; as PolicySource::load.
LoadResult load_policy_path(const std::string& path, const LoadOptions& options = {});

// The usage error when more than one of a command's inputs, given as {option, value}, is "-"
// ("only one of --policy and --tokens may be '-' ..."); empty when at most one is.
std::string stdin_conflict(const std::vector<std::pair<std::string, std::string>>& inputs);

// `bytes` to a file (replacing it) or to standard output for "-"; false and *error naming the
// path when the write fails.
bool write_output(const std::string& path, const std::string& bytes, std::string* error);

// What a command prints about an input or an output: its path, or "standard input" / "standard
// output" for "-".
std::string input_name(const std::string& path);
std::string output_name(const std::string& path);

}  // namespace amorph::cli
