// Fuzzes what reads a user's MJCF text before MuJoCo does: the body-tree scan and the quotient
// rewrite of the reference files' "0.13/2". Any text must give a tree or an error message, never
// a crash (AddressSanitizer, UBSan).
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "body_tree.h"
#include "mjcf_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string text(reinterpret_cast<const char*>(data), size);
  amorph::sim::detail::BodyTree tree;
  std::string error;
  if (!amorph::sim::detail::scan_body_tree(text, &tree, &error) && error.empty()) std::abort();
  if (tree.names.size() != tree.parents.size()) std::abort();
  std::vector<std::string> notes;
  const int rewritten = amorph::sim::detail::rewrite_quotients(text, &notes);
  if (rewritten != static_cast<int>(notes.size())) std::abort();
  return 0;
}
