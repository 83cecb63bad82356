#include "stdio_paths.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>

namespace amorph::cli {

LoadResult PolicySource::load(const LoadOptions& options) {
  if (!is_stdio(path_)) return Policy::load_file(path_, options);
  if (!read_) {
    read_ = true;
    char buf[1 << 16];
    size_t n = 0;
    while ((n = std::fread(buf, 1, sizeof buf, stdin)) > 0) {
      if (bytes_.size() + n > kMaxPolicyFileBytes) {
        read_failure_.error = LoadError::kFileUnreadable;
        read_failure_.message = "standard input holds more than the " +
                                std::to_string(kMaxPolicyFileBytes) +
                                "-byte limit of a policy file";
        break;
      }
      bytes_.append(buf, n);
    }
    if (read_failure_.error == LoadError::kNone && std::ferror(stdin)) {
      read_failure_.error = LoadError::kFileUnreadable;
      read_failure_.message = std::string("cannot read standard input: ") + std::strerror(errno);
    }
    if (read_failure_.error != LoadError::kNone) bytes_ = std::string();  // nothing half-read kept
  }
  if (read_failure_.error != LoadError::kNone) return read_failure_;
  LoadResult r = Policy::load_buffer(bytes_.data(), bytes_.size(), options);
  if (!r.ok()) r.message = "standard input: " + r.message;  // as load_file names its path
  return r;
}

LoadResult load_policy_path(const std::string& path, const LoadOptions& options) {
  return PolicySource(path).load(options);
}

std::string stdin_conflict(const std::vector<std::pair<std::string, std::string>>& inputs) {
  std::vector<std::string> dashed;
  for (const auto& [option, value] : inputs)
    if (is_stdio(value)) dashed.push_back(option);
  if (dashed.size() < 2) return "";
  std::string names;
  for (size_t i = 0; i < dashed.size(); ++i)
    names += (i == 0 ? "" : i + 1 == dashed.size() ? " and " : ", ") + dashed[i];
  return "only one of " + names + " may be '-' (standard input holds one input): give " +
         (dashed.size() == 2 ? "the other as a file" : "the others as files");
}

bool write_output(const std::string& path, const std::string& bytes, std::string* error) {
  if (is_stdio(path)) {
    if (std::fwrite(bytes.data(), 1, bytes.size(), stdout) != bytes.size() ||
        std::fflush(stdout) != 0) {
      *error = std::string("cannot write standard output: ") + std::strerror(errno);
      return false;
    }
    return true;
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) {
    *error = "cannot write '" + path + "'";
    return false;
  }
  return true;
}

std::string input_name(const std::string& path) {
  return is_stdio(path) ? "standard input" : path;
}

std::string output_name(const std::string& path) {
  return is_stdio(path) ? "standard output" : path;
}

}  // namespace amorph::cli
