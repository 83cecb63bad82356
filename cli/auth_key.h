// --auth-key FILE, as `amorph serve` and `amorph sim` read it (docs/lcm.md, "Authenticated
// control"): empty means no key; a file that cannot be used is said on stderr.
#pragma once

#include <cstdio>
#include <memory>
#include <string>

#include "amorph/node/auth.h"

namespace amorph::cli {

// True with *key set (null for an empty path); false after printing "COMMAND: why".
inline bool load_auth_key(const std::string& path, const char* command,
                          std::shared_ptr<const node::MessageKey>* key) {
  if (path.empty()) return true;
  node::KeyResult loaded = node::MessageKey::load_file(path);
  if (!loaded.ok()) {
    std::fprintf(stderr, "%s: %s\n", command, loaded.error.c_str());
    return false;
  }
  *key = loaded.key;
  return true;
}

}  // namespace amorph::cli
