// NerveNet (Wang et al. 2018; the original's GatedGraphNetwork): its range checks, tensors,
// schema table, packing and forward pass (schemas/policy.fbs, NerveNetConfig, gives the
// computation).
//
// How a call runs: every limb of every robot is one row; the input MLP, the message MLP, both
// GRU products and the output MLP are each one matrix product over all rows. Messages depend on
// the sender only, so a step computes one message per limb and each limb averages its
// neighbours' (its parent and children on a tree; on the full graph every other limb of its
// robot, from the robot's sum).
//
// Shapes: T = limbs in the call, F features per token, H hidden_dim, W the widest MLP layer,
// O outputs per limb.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>

#include "../network.h"
#include "rows.h"

namespace amorph::detail {

namespace fb = amorph::schema;

namespace {

// The message MLP's widths (mlp_hidden..., H) and the output MLP's (mlp_hidden..., O).
std::vector<int> message_widths(const NerveNetConfig& n) {
  std::vector<int> w = n.mlp_hidden;
  w.push_back(n.hidden_dim);
  return w;
}
std::vector<int> output_widths(const NetworkConfig& c, const NerveNetConfig& n) {
  std::vector<int> w = n.mlp_hidden;
  w.push_back(c.outputs_per_token);
  return w;
}

constexpr float kMeanEps = 1e-10f;  // the original's denominator guard

}  // namespace

std::string validate_architecture(const NetworkConfig&, const NerveNetConfig& n) {
  auto bad = [](const char* field, long long value, const char* rule) {
    return std::string(field) + " = " + std::to_string(value) + ": " + rule;
  };
  if (n.hidden_dim < 1 || n.hidden_dim > 4096)
    return bad("hidden_dim", n.hidden_dim, "must be in 1..4096");
  if (n.propagation_steps < 0 || n.propagation_steps > 16)
    return bad("propagation_steps", n.propagation_steps, "must be in 0..16");
  if (n.mlp_hidden.size() > static_cast<size_t>(NerveNetConfig::kMaxMlpLayers))
    return bad("mlp_hidden layers", static_cast<long long>(n.mlp_hidden.size()),
               "must be at most 4");
  for (int w : n.mlp_hidden)
    if (w < 1 || w > 4096) return bad("mlp_hidden", w, "every width must be in 1..4096");
  return "";
}

void add_expected_tensors(const NetworkConfig& c, const NerveNetConfig& n,
                          std::vector<TensorData>& out) {
  auto linear = [&](const std::string& name, int in, int outs) {
    out.push_back(TensorData{name + "weight",
                             {static_cast<uint32_t>(outs), static_cast<uint32_t>(in)}, {}});
    out.push_back(TensorData{name + "bias", {static_cast<uint32_t>(outs)}, {}});
  };
  auto mlp = [&](const std::string& name, const std::vector<int>& widths) {
    int in = n.hidden_dim;
    for (size_t k = 0; k < widths.size(); ++k) {
      linear(name + "." + std::to_string(k) + ".", in, widths[k]);
      in = widths[k];
    }
  };
  const uint32_t H = static_cast<uint32_t>(n.hidden_dim);
  linear("input.", c.features_per_token, n.hidden_dim);
  mlp("message", message_widths(n));
  out.push_back(TensorData{"gru.weight_ih", {3 * H, H}, {}});
  out.push_back(TensorData{"gru.weight_hh", {3 * H, H}, {}});
  out.push_back(TensorData{"gru.bias_ih", {3 * H}, {}});
  out.push_back(TensorData{"gru.bias_hh", {3 * H}, {}});
  mlp("output", output_widths(c, n));
}

double architecture_flops(const NetworkConfig& c, const NerveNetConfig& n, int limbs) {
  auto mlp = [&](const std::vector<int>& widths) {
    double f = 0, in = n.hidden_dim;
    for (int w : widths) {
      f += in * w;
      in = w;
    }
    return f;
  };
  const double H = n.hidden_dim;
  const double step = mlp(message_widths(n)) + 2 * 3 * H * H;  // message, GRU's two products
  const double per_limb =
      double(c.features_per_token) * H + n.propagation_steps * step + mlp(output_widths(c, n));
  return 2.0 * limbs * per_limb;
}

std::string read_arch_table(const fb::NerveNetConfig& table, NerveNetConfig& n) {
  auto as_int = [](uint32_t v) { return v > 1000000u ? -1 : static_cast<int>(v); };
  if (std::string why = read_graph_kind(table.graph(), &n.graph); !why.empty()) return why;
  n.hidden_dim = as_int(table.hidden_dim());
  n.propagation_steps = as_int(table.propagation_steps());
  n.mlp_hidden.clear();
  if (const auto* widths = table.mlp_hidden()) {
    if (widths->size() > static_cast<uint32_t>(NerveNetConfig::kMaxMlpLayers))
      return "mlp_hidden layers = " + std::to_string(widths->size()) + ": must be at most 4";
    for (uint32_t w : *widths) n.mlp_hidden.push_back(as_int(w));
  }
  return "";
}

flatbuffers::Offset<void> write_arch_table(flatbuffers::FlatBufferBuilder& fbb,
                                           const NerveNetConfig& n) {
  const fb::GraphKind graph = write_graph_kind(n.graph);
  std::vector<uint32_t> widths(n.mlp_hidden.begin(), n.mlp_hidden.end());
  const auto widths_offset = fbb.CreateVector(widths);
  return fb::CreateNerveNetConfig(fbb, graph, static_cast<uint32_t>(n.hidden_dim),
                                  static_cast<uint32_t>(n.propagation_steps), widths_offset)
      .Union();
}

namespace {

constexpr size_t round_up16(size_t n) { return (n + 15) / 16 * 16; }  // keep blocks 64-byte aligned

// The float blocks of a call, in arena order, and the int blocks.
enum FloatBlock { kState, kMessage, kMean, kGateIn, kGateHidden, kWideA, kWideB, kRobotSum, kFloatBlocks };
enum IntBlock { kParentToken, kNeighbours, kRobotOf, kIntBlocks };

class NerveNetNetwork final : public Network {
 public:
  NerveNetNetwork(const Policy& policy, const NerveNetConfig& n, const KernelSet& kernels)
      : c_(policy.config()), n_(n), kernels_(kernels) {
    input_ = view_linear(policy, "input.");
    auto mlp = [&](const std::string& name, size_t layers) {
      std::vector<LinearLayer> out;
      for (size_t k = 0; k < layers; ++k)
        out.push_back(view_linear(policy, name + "." + std::to_string(k) + "."));
      return out;
    };
    message_ = mlp("message", n.mlp_hidden.size() + 1);
    gru_ih_ = view_gru(policy, "ih");
    gru_hh_ = view_gru(policy, "hh");
    output_ = mlp("output", n.mlp_hidden.size() + 1);
    widest_ = std::max(n.hidden_dim, c_.outputs_per_token);
    for (int w : n.mlp_hidden) widest_ = std::max(widest_, w);
    std::vector<LinearLayer*> order{&input_};
    for (LinearLayer& l : message_) order.push_back(&l);
    order.push_back(&gru_ih_);
    order.push_back(&gru_hh_);
    for (LinearLayer& l : output_) order.push_back(&l);
    pack_layers(kernels, order, packed_);
  }

  ScratchSize scratch(int max_limbs, int max_robots) const override {
    ScratchSize total;
    for (size_t f : float_sizes(static_cast<size_t>(max_limbs) * max_robots, max_robots))
      total.floats += round_up16(f);
    total.ints = kIntBlocks * static_cast<size_t>(max_limbs) * max_robots;
    return total;
  }

  size_t attention_floats(const int*, int) const noexcept override { return 0; }
  const KernelSet& kernels() const noexcept override { return kernels_; }

  ActStatus run(const Batch& b, const Workspace& ws, float* out,
                float* attention) const noexcept AMORPH_NONBLOCKING override;

 private:
  static LinearLayer view_gru(const Policy& policy, const std::string& which) {
    const TensorView* w = policy.find_tensor("gru.weight_" + which);
    LinearLayer l;
    l.out = static_cast<int>(w->shape[0]);
    l.in = static_cast<int>(w->shape[1]);
    l.weight = w->data.data();
    l.bias = policy.find_tensor("gru.bias_" + which)->data.data();
    return l;
  }
  std::array<size_t, kFloatBlocks> float_sizes(size_t T, size_t robots) const {
    const size_t H = n_.hidden_dim;
    return {T * H, T * H, T * H, T * 3 * H, T * 3 * H,
            T * widest_, T * widest_, robots * H};
  }
  // y = mlp(x) for m rows; tanh after every layer but the last, and after it too when
  // `tanh_last` (the message MLP). Ping-pongs through a and b; y may be neither.
  void mlp(const std::vector<LinearLayer>& layers, const float* x, int ldx, int m, float* a,
           float* b, float* y, int ldy, bool tanh_last) const noexcept AMORPH_NONBLOCKING {
    const float* in = x;
    int ld = ldx;
    for (size_t k = 0; k < layers.size(); ++k) {
      const bool last = k + 1 == layers.size();
      float* dst = last ? y : (k % 2 == 0 ? a : b);
      const int ld_dst = last ? ldy : layers[k].out;
      kernels_.linear(layers[k], in, ld, m, dst, ld_dst, Epilogue::kStore);
      if (!last || tanh_last) tanh_rows(kernels_, dst, ld_dst, m, layers[k].out);
      in = dst;
      ld = ld_dst;
    }
  }

  NetworkConfig c_;
  NerveNetConfig n_;
  const KernelSet& kernels_;
  LinearLayer input_, gru_ih_, gru_hh_;
  std::vector<LinearLayer> message_, output_;
  int widest_ = 0;
  PackedBlock packed_;
};

ActStatus NerveNetNetwork::run(const Batch& b, const Workspace& ws, float* out,
                               float*) const noexcept AMORPH_NONBLOCKING {
  const int T = b.total_limbs, H = n_.hidden_dim, F = c_.features_per_token;
  float* f[kFloatBlocks];
  {
    float* cursor = ws.floats;
    const auto sizes = float_sizes(static_cast<size_t>(ws.max_limbs) * ws.max_robots,
                                   static_cast<size_t>(ws.max_robots));
    for (int i = 0; i < kFloatBlocks; ++i) {
      f[i] = cursor;
      cursor += round_up16(sizes[static_cast<size_t>(i)]);
    }
  }
  const size_t Tmax = static_cast<size_t>(ws.max_limbs) * ws.max_robots;
  int* parent = ws.ints + kParentToken * Tmax;      // the tree's parent, as a token index
  int* neighbours = ws.ints + kNeighbours * Tmax;   // how many messages each limb receives
  int* robot_of = ws.ints + kRobotOf * Tmax;
  float *h = f[kState], *msg = f[kMessage], *mean = f[kMean];
  float *gi = f[kGateIn], *gh = f[kGateHidden], *robot_sum = f[kRobotSum];
  const bool full = n_.graph == GraphKind::kFull;

  // The graph: each limb's parent on the tree of the policy's kind (none on the full graph,
  // where each limb hears every other limb of its robot).
  for (int r = 0, base = 0; r < b.n_robots; base += b.limbs[r], ++r) {
    const int n = b.limbs[r];
    for (int i = 0; i < n; ++i) {
      const int t = base + i;
      robot_of[t] = r;
      neighbours[t] = full ? n - 1 : 0;
      // Session gave parents where the kind needs them.
      const int p = parent_on_graph(n_.graph, b.parents ? b.parents + base : nullptr, i);
      parent[t] = p < 0 ? -1 : base + p;
      if (p >= 0) {
        ++neighbours[t];
        ++neighbours[base + p];
      }
    }
  }

  const KernelSet& k = kernels_;
  k.linear(input_, b.tokens, F, T, h, H, Epilogue::kStore);
  tanh_rows(kernels_, h, H, T, H);
  for (int step = 0; step < n_.propagation_steps; ++step) {
    mlp(message_, h, H, T, f[kWideA], f[kWideB], msg, H, /*tanh_last=*/true);
    // Each limb's mean of its neighbours' messages.
    std::memset(mean, 0, sizeof(float) * static_cast<size_t>(T) * H);
    if (full) {
      std::memset(robot_sum, 0, sizeof(float) * static_cast<size_t>(b.n_robots) * H);
      for (int t = 0; t < T; ++t) {
        float* sum = robot_sum + static_cast<size_t>(robot_of[t]) * H;
        const float* m = msg + static_cast<size_t>(t) * H;
        for (int j = 0; j < H; ++j) sum[j] += m[j];
      }
      for (int t = 0; t < T; ++t) {
        const float* sum = robot_sum + static_cast<size_t>(robot_of[t]) * H;
        const float* m = msg + static_cast<size_t>(t) * H;
        float* a = mean + static_cast<size_t>(t) * H;
        for (int j = 0; j < H; ++j) a[j] = sum[j] - m[j];
      }
    } else {
      for (int t = 0; t < T; ++t) {
        const int p = parent[t];
        if (p < 0) continue;
        float* to_child = mean + static_cast<size_t>(t) * H;
        float* to_parent = mean + static_cast<size_t>(p) * H;
        const float* from_parent = msg + static_cast<size_t>(p) * H;
        const float* from_child = msg + static_cast<size_t>(t) * H;
        for (int j = 0; j < H; ++j) {
          to_child[j] += from_parent[j];
          to_parent[j] += from_child[j];
        }
      }
    }
    for (int t = 0; t < T; ++t) {
      const float scale = 1.0f / (static_cast<float>(neighbours[t]) + kMeanEps);
      float* a = mean + static_cast<size_t>(t) * H;
      for (int j = 0; j < H; ++j) a[j] *= scale;
    }
    // h = GRUCell(mean, h): PyTorch's gates r, z, n.
    k.linear(gru_ih_, mean, H, T, gi, 3 * H, Epilogue::kStore);
    k.linear(gru_hh_, h, H, T, gh, 3 * H, Epilogue::kStore);
    for (int t = 0; t < T; ++t) {
      // In gi's row: r and z (the sigmoids of both products' sums), then the candidate n.
      float* gates = gi + static_cast<size_t>(t) * 3 * H;
      const float* h_gates = gh + static_cast<size_t>(t) * 3 * H;
      for (int j = 0; j < 2 * H; ++j) gates[j] += h_gates[j];
      k.sigmoid(gates, 2 * H);
      for (int j = 0; j < H; ++j) gates[2 * H + j] += gates[j] * h_gates[2 * H + j];
      k.tanh(gates + 2 * H, H);
      float* state = h + static_cast<size_t>(t) * H;
      for (int j = 0; j < H; ++j) {
        const float z = gates[H + j];
        state[j] = (1.0f - z) * gates[2 * H + j] + z * state[j];
      }
    }
  }
  mlp(output_, h, H, T, f[kWideA], f[kWideB], out, c_.outputs_per_token, /*tanh_last=*/false);
  return ActStatus::kOk;
}

}  // namespace

std::unique_ptr<const Network> make_network(const Policy& policy, const NerveNetConfig& n,
                                            const KernelSet& kernels) {
  return std::make_unique<NerveNetNetwork>(policy, n, kernels);
}

}  // namespace amorph::detail
