// The calls the real-time tests make on a graph policy (no_alloc_test, realtime_sanitizer_test):
// every limb count with chains and bushy trees, a batch mixing graphs, and the graph error
// paths. Nothing here allocates once the buffers exist, so the tests can arm their checks
// around it.
#pragma once

#include <gtest/gtest.h>

#include <vector>

#include "amorph/session.h"

namespace amorph::testing {

// Buffers sized for a session of (max_limbs x max_robots) on F features and O outputs, and the
// graphs: per robot count n, a chain and a tree where each limb hangs under limb (i-1)/C
// (at most C children each).
struct GraphCalls {
  GraphCalls(int max_limbs, int max_robots, int F, int O, int max_children)
      : max_limbs(max_limbs), tokens(static_cast<size_t>(max_limbs) * max_robots * F, 0.25f),
        out(static_cast<size_t>(max_limbs) * max_robots * O) {
    for (int r = 0; r < max_robots; ++r) {
      const int n = 1 + (r * 7) % max_limbs;
      limbs.push_back(n);
      for (int i = 0; i < n; ++i) batch_parents.push_back(i == 0 ? -1 : (i - 1) / max_children);
    }
    for (int i = 0; i < max_limbs; ++i) {
      chain.push_back(i - 1);
      bushy.push_back(i == 0 ? -1 : (i - 1) / max_children);
      wide.push_back(i == 0 ? -1 : 0);
    }
  }

  // Runs them all; true when every status was the expected one. `slots_limit_children`: the
  // policy refuses a limb with more than max_children children (SMP with messages).
  bool run(Session& s, bool slots_limit_children = true) {
    bool ok = true;
    for (int n = 1; n <= max_limbs; ++n) {
      ok &= s.act(tokens.data(), chain.data(), n, out.data()) == ActStatus::kOk;
      ok &= s.act(tokens.data(), bushy.data(), n, out.data()) == ActStatus::kOk;
    }
    ok &= s.act_batch(tokens.data(), batch_parents.data(), limbs.data(),
                      static_cast<int>(limbs.size()), out.data()) == ActStatus::kOk;
    // A torso with more children than slots, a broken tree.
    ok &= s.act(tokens.data(), wide.data(), max_limbs, out.data()) ==
          (slots_limit_children ? ActStatus::kTooManyChildren : ActStatus::kOk);
    chain[2] = 5;
    ok &= s.act(tokens.data(), chain.data(), max_limbs, out.data()) == ActStatus::kBadGraph;
    chain[2] = 1;
    return ok;
  }

  int max_limbs;
  std::vector<float> tokens, out;
  std::vector<int> limbs, batch_parents, chain, bushy, wide;
};

}  // namespace amorph::testing
