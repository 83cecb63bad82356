// The body tree of an MJCF document, read without MuJoCo: body names in document (pre-)order and
// each body's parent. Internal to the morphology part; MuJoCo orders bodies the same way, so the
// env can check these against the compiled model (docs/reference.md §3.4).
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace amorph::sim::detail {

struct BodyTree {
  std::vector<std::string> names;  // pre-order, the torso first
  std::vector<int> parents;        // index into names; -1 for the torso
};

// Fails (returns false, sets *error) on malformed XML (an unterminated tag, comment or quote; a
// closing tag that does not match), a body without a name, a repeated body name, or not exactly
// one body directly under <worldbody>. Bodies brought in by <include> are not seen.
bool scan_body_tree(std::string_view xml, BodyTree* out, std::string* error);

}  // namespace amorph::sim::detail
