// SMP's settings: shared modular policies passing messages along the body's tree, bottom-up
// then top-down (Huang et al. 2020; schemas/policy.fbs, SmpConfig, gives the computation and the
// tensors). Plain data; no allocation.
#pragma once

#include <string>
#include <vector>

#include "amorph/body_graph.h"

namespace amorph {

// The reference's two switches: bu (bottom-up) and td (top-down).
enum class SmpMessages { kBothWays, kBottomUp, kTopDown, kNone };
inline constexpr SmpMessages kAllSmpMessages[] = {SmpMessages::kBothWays, SmpMessages::kBottomUp,
                                                  SmpMessages::kTopDown, SmpMessages::kNone};

// "both_ways", "bottom_up", "top_down", "none": for the CLI, configs and messages.
inline const char* to_string(SmpMessages m) noexcept {
  switch (m) {
    case SmpMessages::kBothWays: return "both_ways";
    case SmpMessages::kBottomUp: return "bottom_up";
    case SmpMessages::kTopDown: return "top_down";
    case SmpMessages::kNone: return "none";
  }
  return "?";
}

// The widths the computation uses (schemas/policy.fbs, SmpConfig): F features per token, A
// action features, S = F - A, M msg_dim, C max_children, U up_hidden, H1/H2 the MLP bases, O
// outputs per limb, X the limb's own input to the top-down module (M both ways, else S).
struct SmpDims {
  int F, A, S, M, C, U, H1, H2, O, X;
  SmpMessages messages;
  int up_in() const { return U + M * C; }    // [norm(fc1(x)) | children's messages]
  int down_in() const { return X + M; }      // [own input | the parent's message slice]
  int head_in() const {                      // what the output heads read
    if (messages == SmpMessages::kNone) return F;
    if (messages == SmpMessages::kBottomUp) return F + M * C;
    return A > 0 ? X + A + M : X + M;
  }
};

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
  SmpDims dims(int features_per_token, int outputs_per_token) const {
    SmpDims d{};
    d.F = features_per_token;
    d.A = action_features;
    d.S = d.F - d.A;
    d.M = msg_dim;
    d.C = max_children;
    d.U = up_hidden;
    d.H1 = mlp_hidden1;
    d.H2 = mlp_hidden2;
    d.O = outputs_per_token;
    d.X = messages == SmpMessages::kBothWays ? d.M : d.S;
    d.messages = messages;
    return d;
  }

  // The module holding the output heads (and the top-down message base), in the reference's
  // naming: "sNet." with bottom-up messages only, else "critic." or "actor.".
  std::string head_module() const {
    if (messages == SmpMessages::kBottomUp) return "sNet.";
    return is_critic() ? "critic." : "actor.";
  }
  // The output heads' tensor prefixes: one MLP of `outputs` outputs for an actor ("base." without
  // messages, else "action_base."), one MLP of one output per Q for a critic ("baseQ1." ...).
  std::vector<std::string> head_names(int outputs) const {
    if (!is_critic())
      return {head_module() + (messages == SmpMessages::kNone ? "base." : "action_base.")};
    std::vector<std::string> names;
    for (int q = 1; q <= outputs; ++q) names.push_back(head_module() + "baseQ" + std::to_string(q) + ".");
    return names;
  }
};

}  // namespace amorph
