// The AMORPHEUS TransformerModel with forward and backward: the network the runtime runs
// (schemas/policy.fbs gives the computation), built from the ops in ops.h.
//
// Shapes: B samples, L limbs per sample (one morphology per batch), N = B * L tokens,
//   F features per token, D d_model, H heads, FF feed-forward width, O outputs per token,
//   DI = decoder inputs = D (+ F with condition_decoder).
//
// The pieces, one plain struct per concept (the trainer's Model seam, model.h, wraps them):
//   TransformerModel        the configuration and where each tensor lives in a flat parameter
//                           array (a ModelLayout, model.h). Immutable; shared by everything
//                           below.
//   TransformerParams<T>    pointers into one flat array of model.param_floats values: used for
//                           parameters and, with the same layout, for their gradients.
//   TransformerWorkspace<T> every activation the backward needs plus the backward's working
//                           memory, allocated once for up to (max_batch x max_limbs) tokens.
//                           One per thread and per model in flight.
//
// Ownership: params and gradients view memory the caller owns (an AlignedBuffer); they must
// outlive their use. A workspace owns its memory.
// Cost: make_model, bind_params and the workspace constructor allocate; transformer_forward and
// transformer_backward do not (checked by tests/trainer/no_alloc_test.cpp).
// Errors: bad configurations and sizes over a workspace's capacity throw std::invalid_argument
// naming the value; nothing is written in that case.
// Thread safety: a model and a parameter array may be read by any number of threads; each
// thread needs its own workspace and its own gradient array.
#pragma once

#include <cstddef>
#include <cstdint>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "amorph/nn/buffer.h"
#include "amorph/nn/model.h"
#include "amorph/nn/ops.h"
#include "amorph/policy.h"
#include "amorph/policy_writer.h"

namespace amorph::nn {

// The transformer's layout is a ModelLayout (model.h); make_model checks it is a transformer the
// trainer can differentiate.
using TransformerModel = ModelLayout;

// "" when the trainer can build and differentiate this configuration, else what is wrong.
// Stricter than the runtime's load check: layers >= 1 and a nonzero output_scale with tanh.
std::string check_config(const NetworkConfig& config);
// Throws std::invalid_argument with check_config's message.
TransformerModel make_model(const NetworkConfig& config);

template <typename T>
struct EncoderLayerParams {
  MhaParams<T> attn;              // layers.i.in_proj_*, layers.i.out_proj_*
  T* linear1_weight = nullptr;    // (FF x D)
  T* linear1_bias = nullptr;      // (FF)
  T* linear2_weight = nullptr;    // (D x FF)
  T* linear2_bias = nullptr;      // (D)
  T* norm1_weight = nullptr;      // (D)
  T* norm1_bias = nullptr;        // (D)
  T* norm2_weight = nullptr;      // (D)
  T* norm2_bias = nullptr;        // (D)
};

template <typename T>
struct TransformerParams {
  T* encoder_weight = nullptr;     // (D x F)
  T* encoder_bias = nullptr;       // (D)
  std::vector<EncoderLayerParams<T>> layers;
  T* final_norm_weight = nullptr;  // (D), null without final_norm
  T* final_norm_bias = nullptr;    // (D), null without final_norm
  T* decoder_weight = nullptr;     // (O x DI)
  T* decoder_bias = nullptr;       // (O)
  T* base = nullptr;               // the flat array (model.param_floats)
};

// Views of a flat array laid out as model.tensors says.
template <typename T>
TransformerParams<T> bind_params(const TransformerModel& model, T* base);

// Activations of one encoder layer. Which buffer holds what depends on the norm placement:
//   post-norm: resid1 = x + MHA(x);      norm1 = LN1(resid1);
//              resid2 = norm1 + FFN(norm1); norm2 = LN2(resid2);   output = norm2
//   pre-norm:  norm1 = LN1(x);          resid1 = x + MHA(norm1);
//              norm2 = LN2(resid1);     resid2 = resid1 + FFN(norm2); output = resid2
// with FFN(z) = linear2(ReLU(linear1(z))).
template <typename T>
struct EncoderLayerActivations {
  T* norm1 = nullptr;        // (N x D)
  T* norm1_mean = nullptr;   // (N)
  T* norm1_rstd = nullptr;   // (N)
  MhaActivations<T> attn;    // qkv (N x 3D), probs (B x H x L x L), ctx (N x D)
  T* resid1 = nullptr;       // (N x D)
  T* norm2 = nullptr;        // (N x D)
  T* norm2_mean = nullptr;   // (N)
  T* norm2_rstd = nullptr;   // (N)
  T* ff = nullptr;           // (N x FF) ReLU(linear1(.))
  T* resid2 = nullptr;       // (N x D)
};

// Working memory of encoder_layer_backward, shared by all layers of a model.
template <typename T>
struct EncoderLayerScratch {
  T* dres = nullptr;     // (N x D)
  T* dmid = nullptr;     // (N x D)
  T* dff = nullptr;      // (N x FF)
  MhaScratch<T> attn;    // dqkv (N x 3D), dctx (N x D), dprobs (L x L)
};

struct EncoderLayerDims {
  int B = 0, L = 0, D = 0, H = 0, FF = 0;
  bool pre_norm = false;
  double eps = 1e-5;
};

// One nn.TransformerEncoderLayer (ReLU, no dropout), post-norm or pre-norm (norm_first).
template <typename T>
void encoder_layer_forward(const EncoderLayerActivations<T>& acts, const T* inp /*(N x D)*/,
                           const EncoderLayerParams<T>& params, const EncoderLayerDims& dims);
// The layer's output within acts: norm2 (post-norm) or resid2 (pre-norm).
template <typename T>
const T* encoder_layer_output(const EncoderLayerActivations<T>& acts, bool pre_norm) {
  return pre_norm ? acts.resid2 : acts.norm2;
}
// dinp += (or, kOverwrite, =) the input gradient for dout; grads (nullable) += the parameter
// gradients.
template <typename T>
void encoder_layer_backward(T* dinp /*(N x D)*/, const EncoderLayerParams<T>* grads,
                            const EncoderLayerScratch<T>& scratch, const T* dout /*(N x D)*/,
                            const EncoderLayerActivations<T>& acts, const T* inp /*(N x D)*/,
                            const EncoderLayerParams<T>& params, const EncoderLayerDims& dims,
                            GradMode mode = GradMode::kAccumulate);

template <typename T>
class TransformerWorkspace {
 public:
  // Room for any batch <= max_batch of any limb count <= max_limbs. Throws std::invalid_argument
  // when a size is below 1 or the memory would exceed 4 GiB.
  TransformerWorkspace(const TransformerModel& model, int max_batch, int max_limbs);

  int max_batch() const { return max_batch_; }
  int max_limbs() const { return max_limbs_; }
  size_t bytes() const { return memory_.size() * sizeof(T); }

  // The sizes of the last forward; backward uses them.
  int batch = 0, limbs = 0;

  // Activations, written by transformer_forward.
  T* input = nullptr;          // (N x F) a copy of the tokens
  T* encoded = nullptr;        // (N x D) encoder output times encoder_scale
  std::vector<EncoderLayerActivations<T>> layers;
  T* final_norm = nullptr;     // (N x D), unused without final_norm
  T* final_norm_mean = nullptr;  // (N)
  T* final_norm_rstd = nullptr;  // (N)
  T* decoder_input = nullptr;  // (N x DI) concat(h, input); unused without condition_decoder
  T* decoder_out = nullptr;    // (N x O) before the squash
  T* output = nullptr;         // (N x O) the network's output

  // Working memory of transformer_backward.
  EncoderLayerScratch<T> scratch;
  T* dh[2] = {nullptr, nullptr};   // (N x D) the gradient flowing down, ping-pong
  T* ddecoder_input = nullptr;     // (N x DI)
  T* ddecoder_out = nullptr;       // (N x O)
  T* dinput = nullptr;             // (N x F) for callers that want the input gradient here

 private:
  int max_batch_ = 0, max_limbs_ = 0;
  AlignedBuffer<T> memory_;
};

// output = network(input) for B samples of L tokens; ws.output holds (N x O). input may be
// ws.input (filled in place by the caller, e.g. the critic's concat).
template <typename T>
void transformer_forward(TransformerWorkspace<T>& ws, const TransformerModel& model,
                         const TransformerParams<T>& params, const T* input /*(N x F)*/, int B,
                         int L);

// Back-propagates doutput through the last forward of ws. grads (nullable: no parameter
// gradients, e.g. a critic differentiated only for its input) receives += parameter gradients;
// dinput (nullable; may be ws.dinput) receives += the input gradient.
template <typename T>
void transformer_backward(T* dinput /*(N x F)*/, const TransformerParams<T>* grads,
                          TransformerWorkspace<T>& ws, const T* doutput /*(N x O)*/,
                          const TransformerModel& model, const TransformerParams<T>& params);

// The reference's initialisation (docs/reference.md §1.1, PyTorch 1.13 defaults), seeded by rng:
//   encoder.weight U(-0.1, 0.1), encoder.bias U(-1/sqrt(F), 1/sqrt(F)) (nn.Linear default);
//   in_proj_weight Xavier-uniform U(-sqrt(6 / (D + 3D)), +), in_proj_bias 0;
//   out_proj_weight U(-1/sqrt(D), +) (nn.Linear default), out_proj_bias 0 (as
//   nn.MultiheadAttention._reset_parameters does);
//   linear1 U(-1/sqrt(D), +) weight and bias, linear2 U(-1/sqrt(FF), +) weight and bias;
//   LayerNorms weight 1, bias 0; decoder.weight U(-0.1, 0.1), decoder.bias 0;
//   every layer a copy of layer 0 (nn.TransformerEncoder deep-copies its layer).
// Writes every element of params (padding included, as 0).
template <typename T>
void init_reference(T* params /*(model.param_floats)*/, const TransformerModel& model,
                    std::mt19937_64& rng);

// A uniform draw in [lo, hi) from 53 bits of rng: the same numbers on every platform.
double uniform(std::mt19937_64& rng, double lo, double hi);

// Copies a loaded policy's tensors into params. Throws std::invalid_argument when the policy's
// configuration differs from the model's (naming the field).
template <typename T>
void import_policy(T* params /*(model.param_floats)*/, const TransformerModel& model,
                   const Policy& policy);

}  // namespace amorph::nn
