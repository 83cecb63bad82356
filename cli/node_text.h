// How the LCM commands (serve, sim, replay) print what the policy node's layer counts: node
// ids as 16 hex digits, and drop counts by reason as text or JSON. One definition for the three.
// Header-only; allocates (strings); no state.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>

#include "amorph/node/messages.h"
#include "json.h"

namespace amorph::cli {

// A node's 64-bit id as the commands print it: "00ab12cd34ef5678".
inline std::string node_id_text(int64_t id) {
  char text[20];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(id));
  return text;
}

// "stale 3, superseded 1" for the non-zero counts; "none" when all are zero.
inline std::string drops_text(const uint64_t (&counts)[node::kDropReasons]) {
  std::string s;
  for (int i = 1; i < node::kDropReasons; ++i) {
    if (!counts[i]) continue;
    if (!s.empty()) s += ", ";
    s += std::string(node::to_string(static_cast<node::Drop>(i))) + " " +
         std::to_string(counts[i]);
  }
  return s.empty() ? "none" : s;
}

// {"stale": 3, "superseded": 1}: the non-zero counts as one JSON object.
inline void drops_json(Json& j, const uint64_t (&counts)[node::kDropReasons]) {
  j.begin_object();
  for (int i = 1; i < node::kDropReasons; ++i)
    if (counts[i]) j.field(node::to_string(static_cast<node::Drop>(i)), counts[i]);
  j.end_object();
}

}  // namespace amorph::cli
