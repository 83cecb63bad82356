// Internal: the seam between Session and the architectures. An architecture is a Network
// subclass in runtime/src/arch/ (its packing and forward) plus its config in
// include/amorph/arch/ and its schema table; runtime/src/architectures.cpp registers it.
//
// A Network is built once, at load, from a verified Policy: it views the policy's tensors and
// owns whatever packed weights its kernels want. It is immutable and thread-safe; every call's
// state lives in the Workspace the Session owns. run() is real-time safe (no allocation, lock,
// system call or exception) and writes nothing but the workspace and `out`.
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <variant>
#include <vector>

#include "amorph/policy.h"
#include "amorph/policy_writer.h"
#include "amorph/realtime.h"
#include "amorph/status.h"
#include "kernels.h"
#include "policy_generated.h"

namespace amorph::detail {

// Scratch a session needs for its largest call, in floats and ints.
struct ScratchSize {
  size_t floats = 0;
  size_t ints = 0;
};

// A session's scratch, sized by Network::scratch for (max_limbs, max_robots).
struct Workspace {
  float* floats = nullptr;  // 64-byte aligned
  int* ints = nullptr;
  int max_limbs = 0, max_robots = 0;
};

// One call, already checked by Session: 1 <= limbs[r] <= max_limbs, n_robots <= max_robots,
// finite tokens, and parents (when not null) a pre-order tree per robot, each robot's in its own
// limb indices.
struct Batch {
  const float* tokens = nullptr;  // (T x F)
  const int* parents = nullptr;   // (T) or null: no graph given
  const int* limbs = nullptr;     // (n_robots)
  int n_robots = 0;
  int total_limbs = 0;            // T
};

class Network {
 public:
  virtual ~Network() = default;
  // The scratch a call of up to max_robots robots of up to max_limbs limbs needs.
  virtual ScratchSize scratch(int max_limbs, int max_robots) const = 0;
  // Floats of the optional attention output for these robots (0: the architecture has none).
  virtual size_t attention_floats(const int* limbs, int n_robots) const noexcept = 0;
  // out (T x O) = the network's output before output_squash and output_scale, tokens in the
  // caller's order. kOk, or a data-dependent status (then `out` may hold anything).
  virtual ActStatus run(const Batch& batch, const Workspace& ws, float* out,
                        float* attention) const noexcept AMORPH_NONBLOCKING = 0;
  // The kernel set the weights were packed for.
  virtual const KernelSet& kernels() const noexcept = 0;
};

// Builds the network of a verified policy for a kernel set (architectures.cpp visits the
// config). Allocates.
std::unique_ptr<const Network> make_network(const Policy& policy, const KernelSet& kernels);

// Every architecture, by its config type, which is also its table's name in the schema (the
// union Architecture). architectures.cpp generates its dispatch from this list; the variant in
// amorph/network_config.h must hold the same types (checked below).
#define AMORPH_ARCHITECTURES(X) X(TransformerConfig) X(SmpConfig) X(NerveNetConfig)

// What each architecture's arch/*.cpp defines: its range checks, expected tensors, FLOPs,
// its Network, and its schema table read and written.
#define AMORPH_DECLARE_ARCHITECTURE(A)                                                        \
  std::string validate_architecture(const NetworkConfig& config, const A& arch);             \
  void add_expected_tensors(const NetworkConfig& config, const A& arch,                      \
                            std::vector<TensorData>& out);                                   \
  double architecture_flops(const NetworkConfig& config, const A& arch, int n);              \
  std::unique_ptr<const Network> make_network(const Policy& policy, const A& arch,           \
                                              const KernelSet& kernels);                     \
  std::string read_arch_table(const schema::A& table, A& arch);                              \
  flatbuffers::Offset<void> write_arch_table(flatbuffers::FlatBufferBuilder& fbb, const A& arch);
AMORPH_ARCHITECTURES(AMORPH_DECLARE_ARCHITECTURE)
#undef AMORPH_DECLARE_ARCHITECTURE

#define AMORPH_COUNT_ARCHITECTURE(A) +1
static_assert(std::variant_size_v<ArchitectureConfig> == 0 AMORPH_ARCHITECTURES(AMORPH_COUNT_ARCHITECTURE),
              "AMORPH_ARCHITECTURES and ArchitectureConfig must list the same architectures");
#undef AMORPH_COUNT_ARCHITECTURE

// The schema's GraphKind, read ("" or what is wrong) and written: the graph policies' tables
// share it.
std::string read_graph_kind(schema::GraphKind stored, GraphKind* kind);
schema::GraphKind write_graph_kind(GraphKind kind);

// The schema side, dispatched on the union: "" or what is wrong with the table.
std::string read_architecture(const schema::NetworkConfig& table, NetworkConfig& config);
// The union's type and offset for this config (writers).
struct ArchitectureTable {
  schema::Architecture type = schema::Architecture::NONE;
  flatbuffers::Offset<void> offset;
};
ArchitectureTable write_architecture(flatbuffers::FlatBufferBuilder& fbb,
                                     const NetworkConfig& config);

// Packing helpers the architectures share: a LinearLayer viewing the policy's tensors
// "<prefix>weight" and "<prefix>bias" (both present: the loader checked), and the packed forms
// of several layers in one block, in the order given (the order a call runs them).
LinearLayer view_linear(const Policy& policy, const std::string& prefix);
struct PackedBlock {
  float* block = nullptr;
  PackedBlock() = default;
  PackedBlock(const PackedBlock&) = delete;
  PackedBlock& operator=(const PackedBlock&) = delete;
  ~PackedBlock();
};
void pack_layers(const KernelSet& kernels, const std::vector<LinearLayer*>& order,
                 PackedBlock& owner);

}  // namespace amorph::detail
