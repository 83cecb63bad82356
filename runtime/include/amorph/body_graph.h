// A robot's body graph, as amorph passes it everywhere (Session::act with parents, the policy
// node from morphology_t, `amorph act --parents`): parents[i] is limb i's parent, the limbs in
// pre-order with the torso first, so parents[0] < 0 and 0 <= parents[i] < i for every i > 0.
// parents[0] is -1, or kFlippedRoot (-2): the SMP reference's mark for its flipped walkers, whose
// torso hands its first child the message slot of the other end (docs/architectures.md).
// Graph policies pass messages along it; the transformer attends every limb to every limb and
// only checks it. Header-only; the functions marked noexcept allocate nothing (hot path).
#pragma once

#include <algorithm>
#include <string>
#include <vector>

namespace amorph {

inline constexpr int kNoParent = -1;
inline constexpr int kFlippedRoot = -2;

// True when parents[0..n) is such a tree (n >= 1).
inline bool is_preorder_tree(const int* parents, int n) noexcept {
  if (!parents || n < 1 || (parents[0] != kNoParent && parents[0] != kFlippedRoot)) return false;
  for (int i = 1; i < n; ++i)
    if (parents[i] < 0 || parents[i] >= i) return false;
  return true;
}

// The graph a graph policy passes its messages along, made from the robot's own tree
// (schemas/policy.fbs, GraphKind): the tree itself, every limb a child of the torso (star), the
// chain 0-1-2-... in pre-order (line), or every limb linked to every other (full: not a tree).
enum class GraphKind { kMorphology, kStar, kLine, kFull };
inline constexpr GraphKind kAllGraphKinds[] = {GraphKind::kMorphology, GraphKind::kStar,
                                               GraphKind::kLine, GraphKind::kFull};

inline const char* to_string(GraphKind kind) noexcept {
  switch (kind) {
    case GraphKind::kMorphology: return "morphology";
    case GraphKind::kStar: return "star";
    case GraphKind::kLine: return "line";
    case GraphKind::kFull: return "full";
  }
  return "?";
}

// Limb i's parent on the tree of this kind: -1 for the torso (i == 0) and on the full graph
// (no tree); 0 on a star, i - 1 on a line, parents[i] on the morphology (parents may be null
// for the other kinds).
inline int parent_on_graph(GraphKind kind, const int* parents, int i) noexcept {
  if (i == 0) return -1;
  switch (kind) {
    case GraphKind::kStar: return 0;
    case GraphKind::kLine: return i - 1;
    case GraphKind::kMorphology: return parents[i];
    case GraphKind::kFull: return -1;
  }
  return -1;
}

// The tree of a tree-shaped kind (morphology, star, line) for n limbs, written to out (n entries;
// may be parents itself). parents[0] is kept (a flipped root stays flipped, as the reference
// keeps it). Full is no tree: it copies parents.
inline void tree_of_kind(GraphKind kind, const int* parents, int n, int* out) noexcept {
  if (n < 1) return;
  out[0] = parents[0];
  for (int i = 1; i < n; ++i)
    out[i] = kind == GraphKind::kFull ? parents[i] : parent_on_graph(kind, parents, i);
}

// The most children any limb has in the tree of this kind made from parents (n >= 1): n - 1
// for a star, 1 for a line (0 for one limb), counted for the morphology with `counts` (n ints
// of scratch). Full is no tree: n - 1.
inline int most_children(GraphKind kind, const int* parents, int n, int* counts) noexcept {
  switch (kind) {
    case GraphKind::kStar:
    case GraphKind::kFull: return n - 1;
    case GraphKind::kLine: return n > 1 ? 1 : 0;
    case GraphKind::kMorphology: break;
  }
  for (int i = 0; i < n; ++i) counts[i] = 0;
  int most = 0;
  for (int i = 1; i < n; ++i) most = std::max(most, ++counts[parents[i]]);
  return most;
}

// The graphs a policy can be trained and run on, built from n limbs: the chain 0-1-2-... (line)
// and every limb a child of the torso (star). Allocates.
inline std::vector<int> line_graph(int n) {
  std::vector<int> p(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) p[static_cast<size_t>(i)] = i - 1;
  return p;
}
inline std::vector<int> star_graph(int n) {
  std::vector<int> p(static_cast<size_t>(n), 0);
  if (n > 0) p[0] = -1;
  return p;
}

// "-1,0,1,2,0,4,5" (comma-separated integers, no spaces) into parents; "" on success, else what
// is wrong (not an integer, over 4096 limbs, or not a pre-order tree). Allocates; for command
// lines and files.
inline std::string parse_parents(const std::string& text, std::vector<int>* parents) {
  parents->clear();
  size_t at = 0;
  while (at <= text.size()) {
    size_t comma = text.find(',', at);
    if (comma == std::string::npos) comma = text.size();
    const std::string item = text.substr(at, comma - at);
    // An optional minus and at most 9 digits: an int, no spaces, no overflow.
    const size_t digits_at = !item.empty() && item[0] == '-' ? 1 : 0;
    bool integer = item.size() > digits_at && item.size() - digits_at <= 9;
    for (size_t i = digits_at; integer && i < item.size(); ++i)
      integer = item[i] >= '0' && item[i] <= '9';
    if (!integer)
      return "parent " + std::to_string(parents->size()) + " ('" + item.substr(0, 16) +
             "') is not an integer";
    const int v = std::stoi(item);
    if (parents->size() >= 4096) return "more than 4096 limbs";
    parents->push_back(v);
    at = comma + 1;
  }
  if (!is_preorder_tree(parents->data(), static_cast<int>(parents->size())))
    return "not a tree in pre-order (parents[0] must be -1, or -2 for a flipped root, and "
           "0 <= parents[i] < i)";
  return "";
}

}  // namespace amorph
