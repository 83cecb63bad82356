// NetworkConfig: what a policy file's network is. The settings every architecture shares (token
// size, outputs, squash) and one architecture's own settings (arch/*.h), held in a variant.
//
// The architectures, registered here and nowhere else in the public API: the variant below. Code
// that depends on the architecture visits it (std::visit), so an architecture a visitor forgets
// fails to compile. docs/architectures.md lists the files an architecture consists of.
// Plain data; copying allocates (the token layout string).
#pragma once

#include <cstdint>
#include <string>
#include <variant>

#include "amorph/arch/nervenet.h"
#include "amorph/arch/smp.h"
#include "amorph/arch/transformer.h"

namespace amorph {

using ArchitectureConfig = std::variant<TransformerConfig, SmpConfig, NerveNetConfig>;

enum class OutputSquash { kIdentity, kTanh };

struct NetworkConfig {
  int features_per_token = 0;       // F: floats per limb token
  std::string token_layout;         // name of the token contract ("smp-limb-19", ...)
  int outputs_per_token = 0;        // O
  OutputSquash output_squash = OutputSquash::kIdentity;
  float output_scale = 1.0f;        // y = output_scale * squash(network output)
  ArchitectureConfig architecture;  // a TransformerConfig unless set otherwise

  // The architecture's settings; null when the network is another architecture.
  template <typename A>
  const A* as() const { return std::get_if<A>(&architecture); }
  template <typename A>
  A* as() { return std::get_if<A>(&architecture); }
  // The transformer's settings (the common case in code that only knows the transformer):
  // throws std::bad_variant_access for another architecture.
  const TransformerConfig& transformer() const { return std::get<TransformerConfig>(architecture); }
  TransformerConfig& transformer() { return std::get<TransformerConfig>(architecture); }

  const char* architecture_name() const;  // "transformer", "smp", "nervenet"
  // Does a call need each robot's body graph (parents)? The transformer never does; a graph
  // policy on the morphology graph does, while star and line are made from the limb count.
  bool needs_graph() const;
  // The graph a graph policy passes messages along; null for the transformer.
  const GraphKind* graph() const;
  // The most children a limb may have on that graph (a graph policy's message slots); 0 when
  // any number will do (the transformer).
  int max_children() const;
  // Multiply-adds x 2 for one call on n tokens in one robot (the GFLOP/s numerator); for graph
  // policies the count on that many limbs whatever the graph.
  double flops(int n_tokens) const;
  int64_t parameter_count() const;
};

}  // namespace amorph
