// SMP's settings: shared modular policies passing messages along the body's tree, bottom-up
// then top-down (Huang et al. 2020; schemas/policy.fbs, SmpConfig, gives the computation and the
// tensors). Plain data; no allocation.
#pragma once

#include "amorph/body_graph.h"

namespace amorph {

// The reference's two switches: bu (bottom-up) and td (top-down).
enum class SmpMessages { kBothWays, kBottomUp, kTopDown, kNone };

struct SmpConfig {
  static constexpr const char* kName = "smp";
  SmpMessages messages = SmpMessages::kBothWays;
  GraphKind graph = GraphKind::kMorphology;  // a tree: kFull is refused
  int msg_dim = 32;          // M
  int max_children = 0;      // C: message slots per limb (the most children a limb may have)
  int up_hidden = 64;        // U: width of the bottom-up module's fc1 and fc2
  int mlp_hidden1 = 400;     // H1, H2: the MLP bases' hidden layers (the reference's 400-300)
  int mlp_hidden2 = 300;
  int action_features = 0;   // A: 0 for an actor; 1 for a critic (each token ends in its action)

  bool passes_up() const {
    return messages == SmpMessages::kBothWays || messages == SmpMessages::kBottomUp;
  }
  bool passes_down() const {
    return messages == SmpMessages::kBothWays || messages == SmpMessages::kTopDown;
  }
  bool is_critic() const { return action_features > 0; }
};

}  // namespace amorph
