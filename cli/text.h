// Small text helpers the subcommands share: option names from configuration keys, and lists
// joined for messages. Header-only; allocates (strings); no state.
#pragma once

#include <string>
#include <vector>

namespace amorph::cli {

// "--" + key with '_' as '-': how the command line spells a configuration field ("expl_noise"
// is --expl-noise).
inline std::string dashed(const std::string& key) {
  std::string s = "--" + key;
  for (char& c : s)
    if (c == '_') c = '-';
  return s;
}

// "a, b, c" (or with another separator), for messages and help.
inline std::string join(const std::vector<std::string>& v, const char* sep = ", ") {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? sep : "") + v[i];
  return s;
}

}  // namespace amorph::cli
