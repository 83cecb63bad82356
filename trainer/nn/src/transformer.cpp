// The transformer model (transformer.h). Shapes as there: N = B * L tokens, F in, D model,
// H heads, FF feed-forward, O out, DI decoder inputs.
#include "amorph/nn/transformer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace amorph::nn {

namespace {

// Offsets of tensors in parameter arrays are multiples of this many elements (64 bytes in
// float), the same for float and double arrays so that one layout serves both.
constexpr size_t kSlotAlign = 16;

size_t round_up(size_t n, size_t k) { return (n + k - 1) / k * k; }

template <typename T>
void zero(T* p, size_t n) {
  std::memset(static_cast<void*>(p), 0, n * sizeof(T));
}

[[noreturn]] void fail(const std::string& message) { throw std::invalid_argument(message); }

}  // namespace

std::string check_config(const NetworkConfig& c) {
  if (std::string why = validate_config(c); !why.empty()) return why;
  const TransformerConfig* t = c.as<TransformerConfig>();
  if (!t) return std::string("architecture ") + c.architecture_name() + ": not a transformer";
  // Stricter than a loadable file: the trainer needs a layer to learn and divides by the scale.
  if (t->layers < 1) return "layers = " + std::to_string(t->layers) + ": must be in 1..64";
  if (c.output_scale == 0.0f)
    return "output_scale must be finite and nonzero (the tanh backward divides by it)";
  return "";
}

TransformerModel make_model(const NetworkConfig& config) {
  if (std::string why = check_config(config); !why.empty())
    fail("bad network configuration: " + why);
  return make_layout(config);
}

template <typename T>
TransformerParams<T> bind_params(const TransformerModel& model, T* base) {
  auto at = [&](const std::string& name) { return base + model.slot(name).offset; };
  TransformerParams<T> p;
  p.base = base;
  p.encoder_weight = at("encoder.weight");
  p.encoder_bias = at("encoder.bias");
  const TransformerConfig& t = model.config.transformer();
  for (int i = 0; i < t.layers; ++i) {
    const std::string pre = "layers." + std::to_string(i) + ".";
    EncoderLayerParams<T> l;
    l.attn.in_proj_weight = at(pre + "in_proj_weight");
    l.attn.in_proj_bias = at(pre + "in_proj_bias");
    l.attn.out_proj_weight = at(pre + "out_proj_weight");
    l.attn.out_proj_bias = at(pre + "out_proj_bias");
    l.linear1_weight = at(pre + "linear1_weight");
    l.linear1_bias = at(pre + "linear1_bias");
    l.linear2_weight = at(pre + "linear2_weight");
    l.linear2_bias = at(pre + "linear2_bias");
    l.norm1_weight = at(pre + "norm1_weight");
    l.norm1_bias = at(pre + "norm1_bias");
    l.norm2_weight = at(pre + "norm2_weight");
    l.norm2_bias = at(pre + "norm2_bias");
    p.layers.push_back(l);
  }
  if (t.final_norm) {
    p.final_norm_weight = at("final_norm.weight");
    p.final_norm_bias = at("final_norm.bias");
  }
  p.decoder_weight = at("decoder.weight");
  p.decoder_bias = at("decoder.bias");
  return p;
}

template <typename T>
void encoder_layer_forward(const EncoderLayerActivations<T>& a, const T* inp,
                           const EncoderLayerParams<T>& p, const EncoderLayerDims& d) {
  const int N = d.B * d.L, D = d.D, FF = d.FF;
  const T eps = static_cast<T>(d.eps);
  if (!d.pre_norm) {
    mha_forward<T>(a.resid1, a.attn, inp, p.attn, inp, d.B, d.L, D, d.H);
    layernorm_forward<T>(a.norm1, a.norm1_mean, a.norm1_rstd, a.resid1, p.norm1_weight,
                         p.norm1_bias, N, D, eps);
    linear_forward<T>(a.ff, a.norm1, p.linear1_weight, p.linear1_bias, nullptr, N, D, FF);
    relu_forward<T>(a.ff, a.ff, N * FF);
    linear_forward<T>(a.resid2, a.ff, p.linear2_weight, p.linear2_bias, a.norm1, N, FF, D);
    layernorm_forward<T>(a.norm2, a.norm2_mean, a.norm2_rstd, a.resid2, p.norm2_weight,
                         p.norm2_bias, N, D, eps);
  } else {
    layernorm_forward<T>(a.norm1, a.norm1_mean, a.norm1_rstd, inp, p.norm1_weight, p.norm1_bias,
                         N, D, eps);
    mha_forward<T>(a.resid1, a.attn, a.norm1, p.attn, inp, d.B, d.L, D, d.H);
    layernorm_forward<T>(a.norm2, a.norm2_mean, a.norm2_rstd, a.resid1, p.norm2_weight,
                         p.norm2_bias, N, D, eps);
    linear_forward<T>(a.ff, a.norm2, p.linear1_weight, p.linear1_bias, nullptr, N, D, FF);
    relu_forward<T>(a.ff, a.ff, N * FF);
    linear_forward<T>(a.resid2, a.ff, p.linear2_weight, p.linear2_bias, a.resid1, N, FF, D);
  }
}

template <typename T>
void encoder_layer_backward(T* dinp, const EncoderLayerParams<T>* g,
                            const EncoderLayerScratch<T>& s, const T* dout,
                            const EncoderLayerActivations<T>& a, const T* inp,
                            const EncoderLayerParams<T>& p, const EncoderLayerDims& d,
                            GradMode mode) {
  const int N = d.B * d.L, D = d.D, FF = d.FF;
  const size_t nd = static_cast<size_t>(N) * D;
  const MhaParams<T>* gattn = g ? &g->attn : nullptr;
  constexpr GradMode kOverwrite = GradMode::kOverwrite;
  // The first contribution to dinp overwrites it in kOverwrite mode; the rest add.
  auto skip_path = [&](const T* grad) {
    if (mode == kOverwrite) std::copy_n(grad, nd, dinp);
    else add_into<T>(dinp, grad, static_cast<int>(nd));
  };
  if (!d.pre_norm) {
    // dout = d norm2; norm2 = LN2(resid2).
    layernorm_backward<T>(s.dres, g ? g->norm2_weight : nullptr, g ? g->norm2_bias : nullptr,
                          dout, a.resid2, p.norm2_weight, a.norm2_mean, a.norm2_rstd, N, D,
                          kOverwrite);
    // resid2 = norm1 + linear2(ReLU(linear1(norm1))): the skip path, then the FFN.
    std::copy_n(s.dres, nd, s.dmid);
    linear_backward<T>(s.dff, g ? g->linear2_weight : nullptr, g ? g->linear2_bias : nullptr,
                       s.dres, a.ff, p.linear2_weight, N, FF, D, kOverwrite);
    relu_backward_inplace<T>(s.dff, a.ff, N * FF);
    linear_backward<T>(s.dmid, g ? g->linear1_weight : nullptr, g ? g->linear1_bias : nullptr,
                       s.dff, a.norm1, p.linear1_weight, N, D, FF);
    // dmid = d norm1; norm1 = LN1(resid1).
    layernorm_backward<T>(s.dres, g ? g->norm1_weight : nullptr, g ? g->norm1_bias : nullptr,
                          s.dmid, a.resid1, p.norm1_weight, a.norm1_mean, a.norm1_rstd, N, D,
                          kOverwrite);
    // resid1 = inp + MHA(inp).
    skip_path(s.dres);
    mha_backward<T>(dinp, gattn, s.attn, s.dres, a.attn, inp, p.attn, d.B, d.L, D, d.H);
  } else {
    // dout = d resid2; resid2 = resid1 + FFN(norm2).
    std::copy_n(dout, nd, s.dmid);
    linear_backward<T>(s.dff, g ? g->linear2_weight : nullptr, g ? g->linear2_bias : nullptr,
                       dout, a.ff, p.linear2_weight, N, FF, D, kOverwrite);
    relu_backward_inplace<T>(s.dff, a.ff, N * FF);
    linear_backward<T>(s.dres, g ? g->linear1_weight : nullptr, g ? g->linear1_bias : nullptr,
                       s.dff, a.norm2, p.linear1_weight, N, D, FF, kOverwrite);
    layernorm_backward<T>(s.dmid, g ? g->norm2_weight : nullptr, g ? g->norm2_bias : nullptr,
                          s.dres, a.resid1, p.norm2_weight, a.norm2_mean, a.norm2_rstd, N, D);
    // dmid = d resid1; resid1 = inp + MHA(norm1).
    skip_path(s.dmid);
    mha_backward<T>(s.dres, gattn, s.attn, s.dmid, a.attn, a.norm1, p.attn, d.B, d.L, D, d.H,
                    kOverwrite);
    layernorm_backward<T>(dinp, g ? g->norm1_weight : nullptr, g ? g->norm1_bias : nullptr,
                          s.dres, inp, p.norm1_weight, a.norm1_mean, a.norm1_rstd, N, D);
  }
}

template <typename T>
TransformerWorkspace<T>::TransformerWorkspace(const TransformerModel& model, int max_batch,
                                              int max_limbs)
    : max_batch_(max_batch), max_limbs_(max_limbs) {
  if (max_batch < 1 || max_limbs < 1)
    fail("workspace sizes must be >= 1, got max_batch " + std::to_string(max_batch) +
         ", max_limbs " + std::to_string(max_limbs));
  const NetworkConfig& c = model.config;
  const TransformerConfig& t = c.transformer();
  const size_t N = static_cast<size_t>(max_batch) * max_limbs;
  const size_t F = c.features_per_token, D = t.d_model, FF = t.ff_dim, O = c.outputs_per_token,
               DI = t.decoder_inputs(c.features_per_token);
  const size_t probs = static_cast<size_t>(max_batch) * t.heads * max_limbs * max_limbs;
  const size_t LL = static_cast<size_t>(max_limbs) * max_limbs;
  // Two passes over the same carving: the first counts, the second hands out pointers.
  T* base = nullptr;
  size_t used = 0;
  auto take = [&](size_t n) {
    T* p = base ? base + used : nullptr;
    used += round_up(n, kSlotAlign);
    return p;
  };
  for (int pass = 0; pass < 2; ++pass) {
    used = 0;
    input = take(N * F);
    encoded = take(N * D);
    layers.assign(t.layers, {});
    for (EncoderLayerActivations<T>& l : layers) {
      l.norm1 = take(N * D);
      l.norm1_mean = take(N);
      l.norm1_rstd = take(N);
      l.attn.qkv = take(N * 3 * D);
      l.attn.probs = take(probs);
      l.attn.ctx = take(N * D);
      l.resid1 = take(N * D);
      l.norm2 = take(N * D);
      l.norm2_mean = take(N);
      l.norm2_rstd = take(N);
      l.ff = take(N * FF);
      l.resid2 = take(N * D);
    }
    final_norm = take(N * D);
    final_norm_mean = take(N);
    final_norm_rstd = take(N);
    decoder_input = take(N * DI);
    decoder_out = take(N * O);
    output = take(N * O);
    scratch.dres = take(N * D);
    scratch.dmid = take(N * D);
    scratch.dff = take(N * FF);
    scratch.attn.dqkv = take(N * 3 * D);
    scratch.attn.dctx = take(N * D);
    scratch.attn.dprobs = take(LL);
    dh[0] = take(N * D);
    dh[1] = take(N * D);
    ddecoder_input = take(N * DI);
    ddecoder_out = take(N * O);
    dinput = take(N * F);
    if (pass == 0) {
      if (used * sizeof(T) > (size_t{4} << 30))
        fail("a workspace for " + std::to_string(max_batch) + " x " + std::to_string(max_limbs) +
             " tokens would take " + std::to_string(used * sizeof(T) >> 20) +
             " MiB, over the 4 GiB limit");
      memory_ = AlignedBuffer<T>(used);
      base = memory_.data();
    }
  }
}

template <typename T>
void transformer_forward(TransformerWorkspace<T>& ws, const TransformerModel& model,
                         const TransformerParams<T>& params, const T* input, int B, int L) {
  if (B < 1 || B > ws.max_batch() || L < 1 || L > ws.max_limbs())
    fail("transformer_forward: batch " + std::to_string(B) + " x limbs " + std::to_string(L) +
         " is outside the workspace's 1.." + std::to_string(ws.max_batch()) + " x 1.." +
         std::to_string(ws.max_limbs()));
  const NetworkConfig& c = model.config;
  const TransformerConfig& t = c.transformer();
  const int N = B * L, F = c.features_per_token, D = t.d_model, O = c.outputs_per_token;
  const int DI = t.decoder_inputs(c.features_per_token);
  ws.batch = B;
  ws.limbs = L;
  if (input != ws.input) std::copy_n(input, static_cast<size_t>(N) * F, ws.input);
  linear_forward<T>(ws.encoded, ws.input, params.encoder_weight, params.encoder_bias, nullptr, N,
                    F, D);
  scale_forward<T>(ws.encoded, ws.encoded, N * D, static_cast<T>(t.encoder_scale));
  const bool pre_norm = t.norm_placement == NormPlacement::kPreNorm;
  const EncoderLayerDims dims{B, L, D, t.heads, t.ff_dim, pre_norm, t.layer_norm_eps};
  const T* h = ws.encoded;
  for (int l = 0; l < t.layers; ++l) {
    encoder_layer_forward<T>(ws.layers[l], h, params.layers[l], dims);
    h = encoder_layer_output(ws.layers[l], dims.pre_norm);
  }
  if (t.final_norm) {
    layernorm_forward<T>(ws.final_norm, ws.final_norm_mean, ws.final_norm_rstd, h,
                         params.final_norm_weight, params.final_norm_bias, N, D,
                         static_cast<T>(t.layer_norm_eps));
    h = ws.final_norm;
  }
  if (t.condition_decoder) {
    concat_forward<T>(ws.decoder_input, h, ws.input, N, D, F);
    h = ws.decoder_input;
  }
  linear_forward<T>(ws.decoder_out, h, params.decoder_weight, params.decoder_bias, nullptr, N, DI,
                    O);
  const T scale = static_cast<T>(c.output_scale);
  if (c.output_squash == OutputSquash::kTanh)
    tanh_forward<T>(ws.output, ws.decoder_out, N * O, scale);
  else
    scale_forward<T>(ws.output, ws.decoder_out, N * O, scale);
}

template <typename T>
void transformer_backward(T* dinput, const TransformerParams<T>* grads,
                          TransformerWorkspace<T>& ws, const T* doutput,
                          const TransformerModel& model, const TransformerParams<T>& params) {
  const NetworkConfig& c = model.config;
  const int B = ws.batch, L = ws.limbs;
  if (B < 1) fail("transformer_backward: the workspace holds no forward pass");
  const TransformerConfig& t = c.transformer();
  const int N = B * L, F = c.features_per_token, D = t.d_model, O = c.outputs_per_token;
  const int DI = t.decoder_inputs(c.features_per_token);
  const size_t nd = static_cast<size_t>(N) * D;
  const bool pre_norm = t.norm_placement == NormPlacement::kPreNorm;
  const EncoderLayerDims dims{B, L, D, t.heads, t.ff_dim, pre_norm, t.layer_norm_eps};
  const T scale = static_cast<T>(c.output_scale);
  if (c.output_squash == OutputSquash::kTanh) {
    zero(ws.ddecoder_out, static_cast<size_t>(N) * O);
    tanh_backward<T>(ws.ddecoder_out, doutput, ws.output, N * O, scale);
  } else {
    scale_forward<T>(ws.ddecoder_out, doutput, N * O, scale);
  }
  // What the decoder read: the top of the stack, possibly with the tokens appended.
  const T* top = t.final_norm  ? ws.final_norm
                 : t.layers > 0 ? encoder_layer_output(ws.layers.back(), dims.pre_norm)
                                : ws.encoded;
  T* cur = ws.dh[0];
  T* other = ws.dh[1];
  constexpr GradMode kOverwrite = GradMode::kOverwrite;
  if (t.condition_decoder) {
    linear_backward<T>(ws.ddecoder_input, grads ? grads->decoder_weight : nullptr,
                       grads ? grads->decoder_bias : nullptr, ws.ddecoder_out, ws.decoder_input,
                       params.decoder_weight, N, DI, O, kOverwrite);
    zero(cur, nd);
    concat_backward<T>(cur, dinput, ws.ddecoder_input, N, D, F);
  } else {
    linear_backward<T>(cur, grads ? grads->decoder_weight : nullptr,
                       grads ? grads->decoder_bias : nullptr, ws.ddecoder_out, top,
                       params.decoder_weight, N, D, O, kOverwrite);
  }
  if (t.final_norm) {
    const T* below = encoder_layer_output(ws.layers.back(), dims.pre_norm);
    layernorm_backward<T>(other, grads ? grads->final_norm_weight : nullptr,
                          grads ? grads->final_norm_bias : nullptr, cur, below,
                          params.final_norm_weight, ws.final_norm_mean, ws.final_norm_rstd, N, D,
                          kOverwrite);
    std::swap(cur, other);
  }
  for (int l = t.layers - 1; l >= 0; --l) {
    const T* inp = l == 0 ? ws.encoded : encoder_layer_output(ws.layers[l - 1], dims.pre_norm);
    encoder_layer_backward<T>(other, grads ? &grads->layers[l] : nullptr, ws.scratch, cur,
                              ws.layers[l], inp, params.layers[l], dims, kOverwrite);
    std::swap(cur, other);
  }
  // encoded = encoder_scale * (input Wᵀ + b).
  scale_forward<T>(cur, cur, static_cast<int>(nd), static_cast<T>(t.encoder_scale));
  linear_backward<T>(dinput, grads ? grads->encoder_weight : nullptr,
                     grads ? grads->encoder_bias : nullptr, cur, ws.input, params.encoder_weight,
                     N, F, D);
}

double uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * (static_cast<double>(rng() >> 11) * 0x1.0p-53);
}

template <typename T>
void init_reference(T* params, const TransformerModel& model, std::mt19937_64& rng) {
  const NetworkConfig& c = model.config;
  zero(params, model.param_floats);
  auto fill_uniform = [&](const std::string& name, double bound) {
    const TensorSlot& s = model.slot(name);
    for (size_t i = 0; i < s.count; ++i)
      params[s.offset + i] = static_cast<T>(uniform(rng, -bound, bound));
  };
  auto fill_value = [&](const std::string& name, T value) {
    const TensorSlot& s = model.slot(name);
    std::fill_n(params + s.offset, s.count, value);
  };
  const TransformerConfig& t = c.transformer();
  const double D = t.d_model, F = c.features_per_token, FF = t.ff_dim;
  // nn.Linear default: kaiming_uniform_(a = sqrt(5)) gives bound 1/sqrt(fan_in) for the weight;
  // the bias uses the same bound.
  fill_uniform("encoder.weight", 0.1);
  fill_uniform("encoder.bias", 1.0 / std::sqrt(F));
  fill_uniform("layers.0.in_proj_weight", std::sqrt(6.0 / (D + 3 * D)));
  fill_value("layers.0.in_proj_bias", T(0));
  fill_uniform("layers.0.out_proj_weight", 1.0 / std::sqrt(D));
  fill_value("layers.0.out_proj_bias", T(0));
  fill_uniform("layers.0.linear1_weight", 1.0 / std::sqrt(D));
  fill_uniform("layers.0.linear1_bias", 1.0 / std::sqrt(D));
  fill_uniform("layers.0.linear2_weight", 1.0 / std::sqrt(FF));
  fill_uniform("layers.0.linear2_bias", 1.0 / std::sqrt(FF));
  for (const char* norm : {"layers.0.norm1", "layers.0.norm2"}) {
    fill_value(std::string(norm) + "_weight", T(1));
    fill_value(std::string(norm) + "_bias", T(0));
  }
  // nn.TransformerEncoder deep-copies the layer: every layer starts equal to layer 0.
  for (int l = 1; l < t.layers; ++l) {
    const std::string to = "layers." + std::to_string(l) + ".";
    for (const TensorSlot& s : model.tensors)
      if (s.name.rfind("layers.0.", 0) == 0) {
        const TensorSlot& dst = model.slot(to + s.name.substr(9));
        std::copy_n(params + s.offset, s.count, params + dst.offset);
      }
  }
  if (t.final_norm) {
    fill_value("final_norm.weight", T(1));
    fill_value("final_norm.bias", T(0));
  }
  fill_uniform("decoder.weight", 0.1);
  fill_value("decoder.bias", T(0));
}

template <typename T>
void import_policy(T* params, const TransformerModel& model, const Policy& policy) {
  const NetworkConfig& a = model.config;
  const NetworkConfig& b = policy.config();
  auto differ = [](const char* field, double ours, double theirs) {
    fail(std::string("import_policy: ") + field + " is " + std::to_string(theirs) +
         " in the policy but " + std::to_string(ours) + " in the model");
  };
  if (a.features_per_token != b.features_per_token)
    differ("features_per_token", a.features_per_token, b.features_per_token);
  const TransformerConfig* bt = b.as<TransformerConfig>();
  if (!bt)
    fail(std::string("import_policy: the policy is ") + b.architecture_name() +
         ", the model a transformer");
  const TransformerConfig& at = a.transformer();
  if (at.d_model != bt->d_model) differ("d_model", at.d_model, bt->d_model);
  if (at.heads != bt->heads) differ("heads", at.heads, bt->heads);
  if (at.ff_dim != bt->ff_dim) differ("ff_dim", at.ff_dim, bt->ff_dim);
  if (at.layers != bt->layers) differ("layers", at.layers, bt->layers);
  if (a.outputs_per_token != b.outputs_per_token)
    differ("outputs_per_token", a.outputs_per_token, b.outputs_per_token);
  if (at.encoder_scale != bt->encoder_scale)
    differ("encoder_scale", at.encoder_scale, bt->encoder_scale);
  if (at.norm_placement != bt->norm_placement)
    differ("norm_placement", static_cast<int>(at.norm_placement),
           static_cast<int>(bt->norm_placement));
  if (at.final_norm != bt->final_norm) differ("final_norm", at.final_norm, bt->final_norm);
  if (at.condition_decoder != bt->condition_decoder)
    differ("condition_decoder", at.condition_decoder, bt->condition_decoder);
  if (a.output_squash != b.output_squash)
    differ("output_squash", static_cast<int>(a.output_squash), static_cast<int>(b.output_squash));
  if (a.output_scale != b.output_scale) differ("output_scale", a.output_scale, b.output_scale);
  if (at.layer_norm_eps != bt->layer_norm_eps)
    differ("layer_norm_eps", at.layer_norm_eps, bt->layer_norm_eps);
  zero(params, model.param_floats);
  for (const TensorSlot& s : model.tensors) {
    const TensorView* t = policy.find_tensor(s.name);
    if (!t || t->data.size() != s.count)
      fail("import_policy: the policy's tensor '" + s.name + "' is missing or has " +
           std::to_string(t ? t->data.size() : 0) + " values, expected " +
           std::to_string(s.count));
    std::copy(t->data.begin(), t->data.end(), params + s.offset);
  }
}

#define AMORPH_NN_INSTANTIATE_TRANSFORMER(T)                                                    \
  template TransformerParams<T> bind_params<T>(const TransformerModel&, T*);                    \
  template void encoder_layer_forward<T>(const EncoderLayerActivations<T>&, const T*,           \
                                         const EncoderLayerParams<T>&, const EncoderLayerDims&);\
  template void encoder_layer_backward<T>(T*, const EncoderLayerParams<T>*,                     \
                                          const EncoderLayerScratch<T>&, const T*,              \
                                          const EncoderLayerActivations<T>&, const T*,          \
                                          const EncoderLayerParams<T>&, const EncoderLayerDims&,\
                                          GradMode);                                            \
  template class TransformerWorkspace<T>;                                                       \
  template void transformer_forward<T>(TransformerWorkspace<T>&, const TransformerModel&,       \
                                       const TransformerParams<T>&, const T*, int, int);        \
  template void transformer_backward<T>(T*, const TransformerParams<T>*,                        \
                                        TransformerWorkspace<T>&, const T*,                     \
                                        const TransformerModel&, const TransformerParams<T>&);  \
  template void init_reference<T>(T*, const TransformerModel&, std::mt19937_64&);               \
  template void import_policy<T>(T*, const TransformerModel&, const Policy&);

AMORPH_NN_INSTANTIATE_TRANSFORMER(float)
AMORPH_NN_INSTANTIATE_TRANSFORMER(double)

}  // namespace amorph::nn
