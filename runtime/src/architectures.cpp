// The registration of every architecture: each visit below covers the variant of
// amorph/network_config.h, and each switch the schema's union, so an architecture left out
// fails to compile (-Werror=switch for the union). Everything architecture-specific lives in
// arch/*.cpp; docs/architectures.md lists the files.
#include <cmath>
#include <cstdio>
#include <variant>

#include "network.h"

namespace amorph {

namespace fb = amorph::schema;

const char* NetworkConfig::architecture_name() const {
  return std::visit([](const auto& a) { return std::decay_t<decltype(a)>::kName; }, architecture);
}

const GraphKind* NetworkConfig::graph() const {
  struct Visitor {
    const GraphKind* operator()(const TransformerConfig&) const { return nullptr; }
    const GraphKind* operator()(const SmpConfig& s) const { return &s.graph; }
    const GraphKind* operator()(const NerveNetConfig& n) const { return &n.graph; }
  };
  return std::visit(Visitor{}, architecture);
}

int NetworkConfig::max_children() const {
  struct Visitor {
    int operator()(const TransformerConfig&) const { return 0; }
    int operator()(const SmpConfig& s) const {
      return s.messages == SmpMessages::kNone ? 0 : s.max_children;  // no messages, no slots
    }
    int operator()(const NerveNetConfig&) const { return 0; }  // any number of neighbours
  };
  return std::visit(Visitor{}, architecture);
}

bool NetworkConfig::needs_graph() const {
  const GraphKind* g = graph();
  return g && *g == GraphKind::kMorphology;
}

double NetworkConfig::flops(int n) const {
  return std::visit([&](const auto& a) { return detail::architecture_flops(*this, a, n); },
                    architecture);
}

int64_t NetworkConfig::parameter_count() const {
  int64_t n = 0;
  for (const TensorData& t : expected_tensors(*this)) {
    int64_t size = 1;
    for (uint32_t d : t.shape) size *= d;
    n += size;
  }
  return n;
}

std::vector<TensorData> expected_tensors(const NetworkConfig& c) {
  std::vector<TensorData> out;
  std::visit([&](const auto& a) { detail::add_expected_tensors(c, a, out); }, c.architecture);
  return out;
}

std::string validate_config(const NetworkConfig& c) {
  auto bad = [](const char* field, long long value, const char* rule) {
    return std::string(field) + " = " + std::to_string(value) + ": " + rule;
  };
  if (c.features_per_token < 1 || c.features_per_token > 1024)
    return bad("features_per_token", c.features_per_token, "must be in 1..1024");
  if (c.outputs_per_token < 1 || c.outputs_per_token > 1024)
    return bad("outputs_per_token", c.outputs_per_token, "must be in 1..1024");
  if (!(std::isfinite(c.output_scale) && c.output_scale >= 1e-6 && c.output_scale <= 1e6)) {
    char text[160];
    std::snprintf(text, sizeof text, "output_scale = %g: must be finite and in [1e-06, 1e+06]",
                  static_cast<double>(c.output_scale));
    return text;
  }
  if (c.token_layout.size() > kMaxTokenLayoutChars)
    return bad("token_layout length", static_cast<long long>(c.token_layout.size()),
               "must be at most 64 characters");
  for (char ch : c.token_layout)
    if (ch < 32 || ch > 126) return "token_layout holds a non-printable character";
  return std::visit([&](const auto& a) { return detail::validate_architecture(c, a); },
                    c.architecture);
}

namespace detail {

std::unique_ptr<const Network> make_network(const Policy& policy, const KernelSet& kernels) {
  return std::visit([&](const auto& a) { return make_network(policy, a, kernels); },
                    policy.config().architecture);
}

std::string read_architecture(const fb::NetworkConfig& table, NetworkConfig& config) {
  // A union's type may be stored without its table: each case checks.
  auto read = [&](const auto* arch_table, auto& arch) -> std::string {
    if (arch_table == nullptr) return "the architecture's table is missing";
    return read_arch_table(*arch_table, arch);
  };
  switch (table.architecture_type()) {
    case fb::Architecture::NONE: return "no architecture";
#define AMORPH_READ_ARCHITECTURE(A) \
  case fb::Architecture::A: return read(table.architecture_as_##A(), config.architecture.emplace<A>());
    AMORPH_ARCHITECTURES(AMORPH_READ_ARCHITECTURE)
#undef AMORPH_READ_ARCHITECTURE
  }
  return "architecture " + std::to_string(static_cast<int>(table.architecture_type())) +
         " is unknown to this reader";
}

ArchitectureTable write_architecture(flatbuffers::FlatBufferBuilder& fbb,
                                     const NetworkConfig& config) {
  struct Visitor {
    flatbuffers::FlatBufferBuilder& fbb;
#define AMORPH_WRITE_ARCHITECTURE(A) \
  ArchitectureTable operator()(const A& a) const { return {fb::Architecture::A, write_arch_table(fbb, a)}; }
    AMORPH_ARCHITECTURES(AMORPH_WRITE_ARCHITECTURE)
#undef AMORPH_WRITE_ARCHITECTURE
  };
  return std::visit(Visitor{fbb}, config.architecture);
}

std::string read_graph_kind(fb::GraphKind stored, GraphKind* kind) {
  switch (stored) {
    case fb::GraphKind::Morphology: *kind = GraphKind::kMorphology; return "";
    case fb::GraphKind::Star: *kind = GraphKind::kStar; return "";
    case fb::GraphKind::Line: *kind = GraphKind::kLine; return "";
    case fb::GraphKind::Full: *kind = GraphKind::kFull; return "";
  }
  return "graph = " + std::to_string(static_cast<int>(stored)) + " is unknown";
}

fb::GraphKind write_graph_kind(GraphKind kind) {
  switch (kind) {
    case GraphKind::kMorphology: return fb::GraphKind::Morphology;
    case GraphKind::kStar: return fb::GraphKind::Star;
    case GraphKind::kLine: return fb::GraphKind::Line;
    case GraphKind::kFull: return fb::GraphKind::Full;
  }
  return fb::GraphKind::Morphology;
}

LinearLayer view_linear(const Policy& policy, const std::string& prefix) {
  const TensorView* weight = policy.find_tensor(prefix + "weight");
  LinearLayer layer;
  layer.out = static_cast<int>(weight->shape[0]);
  layer.in = static_cast<int>(weight->shape[1]);
  layer.weight = weight->data.data();
  layer.bias = policy.find_tensor(prefix + "bias")->data.data();
  return layer;
}

PackedBlock::~PackedBlock() { aligned_free_floats(block); }

void pack_layers(const KernelSet& kernels, const std::vector<LinearLayer*>& order,
                 PackedBlock& owner) {
  auto aligned = [](size_t floats) { return (floats + 15) / 16 * 16; };  // 64-byte boundaries
  size_t total = 0;
  for (const LinearLayer* layer : order) total += aligned(kernels.packed_floats(layer->in, layer->out));
  if (total == 0) return;
  owner.block = aligned_alloc_floats(total);
  float* at = owner.block;
  for (LinearLayer* layer : order) {
    kernels.pack(layer->weight, layer->in, layer->out, at);
    layer->packed = at;
    at += aligned(kernels.packed_floats(layer->in, layer->out));
  }
}

}  // namespace detail
}  // namespace amorph
