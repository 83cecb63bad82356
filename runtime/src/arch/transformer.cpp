// The AMORPHEUS transformer: its range checks, tensors, schema table, packing and forward pass
// over preallocated scratch memory (schemas/policy.fbs, TransformerConfig, gives the
// computation).
//
// Shapes: T = tokens in the call (sum of limbs), n = one robot's limbs, F = features per token,
// D = d_model, FF = ff_dim, O = outputs per token, dh = D / heads.
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "../network.h"

namespace amorph::detail {

namespace fb = amorph::schema;

namespace {

int decoder_inputs(const NetworkConfig& c, const TransformerConfig& t) {
  return t.d_model + (t.condition_decoder ? c.features_per_token : 0);
}

}  // namespace

std::string validate_architecture(const NetworkConfig&, const TransformerConfig& t) {
  auto bad = [](const char* field, long long value, const char* rule) {
    return std::string(field) + " = " + std::to_string(value) + ": " + rule;
  };
  auto out_of = [](const char* field, float value, double lo, double hi) -> std::string {
    if (std::isfinite(value) && value >= lo && value <= hi) return "";
    char text[160];
    std::snprintf(text, sizeof text, "%s = %g: must be finite and in [%g, %g]", field,
                  static_cast<double>(value), lo, hi);
    return text;
  };
  if (t.d_model < 1 || t.d_model > 4096) return bad("d_model", t.d_model, "must be in 1..4096");
  if (t.heads < 1 || t.heads > t.d_model || t.d_model % t.heads != 0)
    return bad("heads", t.heads, "must divide d_model");
  if (t.ff_dim < 1 || t.ff_dim > 16384) return bad("ff_dim", t.ff_dim, "must be in 1..16384");
  if (t.layers < 0 || t.layers > 64) return bad("layers", t.layers, "must be in 0..64");
  if (std::string why = out_of("encoder_scale", t.encoder_scale, 1e-3, 1e3); !why.empty())
    return why;
  if (std::string why = out_of("layer_norm_eps", t.layer_norm_eps, 1e-12, 0.1); !why.empty())
    return why;
  return "";
}

void add_expected_tensors(const NetworkConfig& c, const TransformerConfig& t,
                          std::vector<TensorData>& out) {
  const uint32_t F = c.features_per_token, D = t.d_model, FF = t.ff_dim, O = c.outputs_per_token;
  auto add = [&](std::string name, std::vector<uint32_t> shape) {
    out.push_back(TensorData{std::move(name), std::move(shape), {}});
  };
  add("encoder.weight", {D, F});
  add("encoder.bias", {D});
  for (int i = 0; i < t.layers; ++i) {
    const std::string p = "layers." + std::to_string(i) + ".";
    add(p + "in_proj_weight", {3 * D, D});
    add(p + "in_proj_bias", {3 * D});
    add(p + "out_proj_weight", {D, D});
    add(p + "out_proj_bias", {D});
    add(p + "linear1_weight", {FF, D});
    add(p + "linear1_bias", {FF});
    add(p + "linear2_weight", {D, FF});
    add(p + "linear2_bias", {D});
    add(p + "norm1_weight", {D});
    add(p + "norm1_bias", {D});
    add(p + "norm2_weight", {D});
    add(p + "norm2_bias", {D});
  }
  if (t.final_norm) {
    add("final_norm.weight", {D});
    add("final_norm.bias", {D});
  }
  add("decoder.weight", {O, static_cast<uint32_t>(decoder_inputs(c, t))});
  add("decoder.bias", {O});
}

double architecture_flops(const NetworkConfig& c, const TransformerConfig& t, int n) {
  const double D = t.d_model, F = c.features_per_token, FF = t.ff_dim, O = c.outputs_per_token;
  const double per_layer = n * (2 * D * 3 * D + 2 * D * D + 2 * D * FF + 2 * FF * D) +
                           2.0 * 2.0 * n * n * D;  // QKᵀ and PV
  return n * 2 * F * D + t.layers * per_layer + n * 2.0 * decoder_inputs(c, t) * O;
}

std::string read_arch_table(const fb::TransformerConfig& table, TransformerConfig& t) {
  auto as_int = [](uint32_t v) { return v > 1000000u ? -1 : static_cast<int>(v); };
  t.d_model = as_int(table.d_model());
  t.heads = as_int(table.heads());
  t.ff_dim = as_int(table.ff_dim());
  t.layers = as_int(table.layers());
  t.encoder_scale = table.encoder_scale();
  switch (table.norm_placement()) {
    case fb::NormPlacement::PostNorm: t.norm_placement = NormPlacement::kPostNorm; break;
    case fb::NormPlacement::PreNorm: t.norm_placement = NormPlacement::kPreNorm; break;
    default:
      return "norm_placement = " + std::to_string(static_cast<int>(table.norm_placement())) +
             " is unknown";
  }
  t.final_norm = table.final_norm();
  t.condition_decoder = table.condition_decoder();
  t.layer_norm_eps = table.layer_norm_eps();
  return "";
}

flatbuffers::Offset<void> write_arch_table(flatbuffers::FlatBufferBuilder& fbb,
                                           const TransformerConfig& t) {
  return fb::CreateTransformerConfig(
             fbb, static_cast<uint32_t>(t.d_model), static_cast<uint32_t>(t.heads),
             static_cast<uint32_t>(t.ff_dim), static_cast<uint32_t>(t.layers), t.encoder_scale,
             t.norm_placement == NormPlacement::kPreNorm ? fb::NormPlacement::PreNorm
                                                         : fb::NormPlacement::PostNorm,
             t.final_norm, t.condition_decoder, t.layer_norm_eps)
      .Union();
}

namespace {

struct EncoderLayerWeights {
  LinearLayer in_proj;   // D -> 3D (q, k, v stacked as PyTorch's in_proj)
  LinearLayer out_proj;  // D -> D
  LinearLayer linear1;   // D -> FF
  LinearLayer linear2;   // FF -> D
  const float* norm1_weight = nullptr;  // (D)
  const float* norm1_bias = nullptr;
  const float* norm2_weight = nullptr;
  const float* norm2_bias = nullptr;
};

constexpr size_t round_up16(size_t n) { return (n + 15) / 16 * 16; }  // keep blocks 64-byte aligned

class TransformerNetwork final : public Network {
 public:
  TransformerNetwork(const Policy& policy, const TransformerConfig& t, const KernelSet& kernels)
      : common_(policy.config()), t_(t), kernels_(kernels) {
    auto data = [&](const std::string& name) { return policy.find_tensor(name)->data.data(); };
    encoder_ = view_linear(policy, "encoder.");
    encoder_.scale = t.encoder_scale;
    for (int i = 0; i < t.layers; ++i) {
      const std::string p = "layers." + std::to_string(i) + ".";
      EncoderLayerWeights l;
      l.in_proj = view_linear(policy, p + "in_proj_");
      l.out_proj = view_linear(policy, p + "out_proj_");
      l.linear1 = view_linear(policy, p + "linear1_");
      l.linear2 = view_linear(policy, p + "linear2_");
      l.norm1_weight = data(p + "norm1_weight");
      l.norm1_bias = data(p + "norm1_bias");
      l.norm2_weight = data(p + "norm2_weight");
      l.norm2_bias = data(p + "norm2_bias");
      layers_.push_back(l);
    }
    if (t.final_norm) {
      final_norm_weight_ = data("final_norm.weight");
      final_norm_bias_ = data("final_norm.bias");
    }
    decoder_ = view_linear(policy, "decoder.");
    std::vector<LinearLayer*> order{&encoder_};
    for (EncoderLayerWeights& l : layers_)
      for (LinearLayer* layer : {&l.in_proj, &l.out_proj, &l.linear1, &l.linear2})
        order.push_back(layer);
    order.push_back(&decoder_);
    pack_layers(kernels, order, packed_);
  }

  ScratchSize scratch(int max_limbs, int max_robots) const override {
    size_t floats = 0;
    for (size_t s : sizes(max_limbs, max_robots)) floats += round_up16(s);
    return {floats, 0};
  }

  size_t attention_floats(const int* limbs, int n_robots) const noexcept override {
    size_t per_layer_head = 0;
    for (int r = 0; r < n_robots; ++r) per_layer_head += static_cast<size_t>(limbs[r]) * limbs[r];
    return per_layer_head * t_.layers * t_.heads;
  }

  const KernelSet& kernels() const noexcept override { return kernels_; }

  ActStatus run(const Batch& b, const Workspace& ws, float* out,
                float* attention) const noexcept AMORPH_NONBLOCKING override;

 private:
  // The scratch blocks in arena order: h, normed, qkv, ctx, ff, dec_in, probs [floats].
  std::array<size_t, 7> sizes(int max_limbs, int max_robots) const {
    const size_t T = static_cast<size_t>(max_limbs) * static_cast<size_t>(max_robots);
    const size_t D = t_.d_model;
    return {T * D,         T * D,
            T * 3 * D,     T * D,
            T * t_.ff_dim, T * decoder_inputs(common_, t_),
            static_cast<size_t>(max_limbs) * max_limbs};
  }

  NetworkConfig common_;
  TransformerConfig t_;
  const KernelSet& kernels_;
  LinearLayer encoder_;  // F -> D, scale = encoder_scale
  std::vector<EncoderLayerWeights> layers_;
  const float* final_norm_weight_ = nullptr;  // (D), null without a final norm
  const float* final_norm_bias_ = nullptr;
  LinearLayer decoder_;  // D (+F) -> O
  PackedBlock packed_;
};

ActStatus TransformerNetwork::run(const Batch& b, const Workspace& ws, float* out,
                                  float* attention) const noexcept AMORPH_NONBLOCKING {
  const KernelSet& k = kernels_;
  const int F = common_.features_per_token, D = t_.d_model, FF = t_.ff_dim;
  const int O = common_.outputs_per_token, T = b.total_limbs;
  const int* limbs = b.limbs;
  // Carve the arena (sizes() order).
  float* blocks[7];
  float* cursor = ws.floats;
  const std::array<size_t, 7> size = sizes(ws.max_limbs, ws.max_robots);
  for (size_t i = 0; i < size.size(); ++i) {
    blocks[i] = cursor;
    cursor += round_up16(size[i]);
  }
  float *h = blocks[0], *normed = blocks[1], *qkv = blocks[2], *ctx = blocks[3], *ff = blocks[4],
        *dec = blocks[5], *probs = blocks[6];
  const float eps = t_.layer_norm_eps;
  const bool pre_norm = t_.norm_placement == NormPlacement::kPreNorm;

  k.linear(encoder_, b.tokens, F, T, h, D, Epilogue::kStore);  // scaled by sqrt(D) in the kernel

  for (int l = 0; l < t_.layers; ++l) {
    const EncoderLayerWeights& lw = layers_[static_cast<size_t>(l)];
    // Attention block.
    const float* attn_in = h;
    if (pre_norm) {
      k.layer_norm(h, D, T, D, lw.norm1_weight, lw.norm1_bias, eps, normed, D);
      attn_in = normed;
    }
    k.linear(lw.in_proj, attn_in, D, T, qkv, 3 * D, Epilogue::kStore);
    int row = 0;
    for (int r = 0; r < b.n_robots; ++r) {
      float* robot_attention = nullptr;
      if (attention) {
        // Robots before r own (layers x heads x n_j x n_j) each; layer l of robot r follows.
        size_t before = 0;
        for (int j = 0; j < r; ++j) before += static_cast<size_t>(limbs[j]) * limbs[j];
        robot_attention = attention + before * t_.layers * t_.heads +
                          static_cast<size_t>(l) * t_.heads * limbs[r] * limbs[r];
      }
      k.attention(qkv + static_cast<size_t>(row) * 3 * D, 3 * D, limbs[r], D, t_.heads, probs,
                  ctx + static_cast<size_t>(row) * D, D, robot_attention);
      row += limbs[r];
    }
    k.linear(lw.out_proj, ctx, D, T, h, D, Epilogue::kAccumulate);
    if (!pre_norm) k.layer_norm(h, D, T, D, lw.norm1_weight, lw.norm1_bias, eps, h, D);
    // Feed-forward block.
    const float* ff_in = h;
    if (pre_norm) {
      k.layer_norm(h, D, T, D, lw.norm2_weight, lw.norm2_bias, eps, normed, D);
      ff_in = normed;
    }
    k.linear(lw.linear1, ff_in, D, T, ff, FF, Epilogue::kRelu);
    k.linear(lw.linear2, ff, FF, T, h, D, Epilogue::kAccumulate);
    if (!pre_norm) k.layer_norm(h, D, T, D, lw.norm2_weight, lw.norm2_bias, eps, h, D);
  }

  const int dec_in = decoder_inputs(common_, t_);
  if (t_.final_norm)
    k.layer_norm(h, D, T, D, final_norm_weight_, final_norm_bias_, eps, dec, dec_in);
  for (int i = 0; i < T; ++i) {
    float* di = dec + static_cast<size_t>(i) * dec_in;
    if (!t_.final_norm) std::memcpy(di, h + static_cast<size_t>(i) * D, sizeof(float) * D);
    if (t_.condition_decoder)
      std::memcpy(di + D, b.tokens + static_cast<size_t>(i) * F, sizeof(float) * F);
  }
  k.linear(decoder_, dec, dec_in, T, out, O, Epilogue::kStore);
  return ActStatus::kOk;
}

}  // namespace

std::unique_ptr<const Network> make_network(const Policy& policy, const TransformerConfig& t,
                                            const KernelSet& kernels) {
  return std::make_unique<TransformerNetwork>(policy, t, kernels);
}

}  // namespace amorph::detail
