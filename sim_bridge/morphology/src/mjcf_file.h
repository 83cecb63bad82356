// Reading a user's MJCF file, with what the reference's own body files need: their
// <include>s of the reference's rendering files (../../misc/*.xml), which its body folders do not
// ship, and numbers written as a quotient ("0.13/2"), which MuJoCo 2.2 refuses. Internal to the
// morphology part; docs/morphologies.md ("The reference's own files") says what is tolerated.
#pragma once

#include <string>
#include <vector>

namespace amorph::sim::detail {

constexpr size_t kMaxMjcfBytes = 16u << 20;  // a body file, includes inlined; far above any body
constexpr int kMaxIncludeDepth = 8;

struct MjcfFile {
  std::string text;  // the document MuJoCo should compile
  // True when a tolerance changed the document: compile `text`. False: compile the file itself
  // (where relative meshes and includes resolve), as MuJoCo would.
  bool rewritten = false;
  std::vector<std::string> notes;  // one line per tolerance applied, for the user
};

// Reads `path` (a regular file of at most kMaxMjcfBytes). <include file="F"/> is inlined when F
// exists (relative to the including file); a missing F that is one of the reference's rendering
// files is left out, and then so are the material="..." references it would have defined; any
// other missing include is an error. Each "a/b" number in an attribute becomes the quotient.
// Fails (returns false, sets *error) on an unreadable, oversized or non-regular file, or an
// include that is missing, too deep or not a <mujoco> document.
bool read_mjcf_file(const std::string& path, MjcfFile* out, std::string* error);

// The quotient rewrite alone, on a document's text: returns the number of values rewritten and
// appends a note for each.
int rewrite_quotients(std::string& text, std::vector<std::string>* notes);

}  // namespace amorph::sim::detail
