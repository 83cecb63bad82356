// NerveNet's settings: propagation over the body's graph with a GRU node update (Wang et al.
// 2018; schemas/policy.fbs, NerveNetConfig, gives the computation and the tensors). Plain data;
// copying allocates (the MLP widths).
#pragma once

#include <vector>

#include "amorph/body_graph.h"

namespace amorph {

struct NerveNetConfig {
  static constexpr const char* kName = "nervenet";
  static constexpr int kMaxMlpLayers = 4;
  GraphKind graph = GraphKind::kMorphology;  // every kind, full included
  int hidden_dim = 64;                       // H: the node state (and the GRU's width)
  int propagation_steps = 4;                 // T
  std::vector<int> mlp_hidden = {64, 64};    // the message and output MLPs' hidden widths
};

}  // namespace amorph
