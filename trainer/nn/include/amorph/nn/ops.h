// The layer library: forward and backward of every operation the AMORPHEUS transformer uses, as
// free functions on plain arrays (llm.c style). transformer.h composes them into the network.
//
// Shapes (row-major, the shape is written on every tensor argument):
//   B  samples in a batch (one morphology per batch: every sample has the same limb count)
//   L  limbs = tokens per sample; attention mixes tokens of one sample only
//   N  = B * L rows (tokens)
//   C  input channels, OC output channels of a Linear (weights are PyTorch's (OC x C))
//   D  d_model, H heads, hs = D / H head size, FF feed-forward width
//
// Conventions:
//   - <op>_forward writes its outputs (overwrites them).
//   - <op>_backward ADDS into every gradient it writes: parameter gradients (dweight, dbias) and
//     input gradients (dinp) alike. Callers zero what needs zeroing; that is how gradients of
//     a tensor used twice (residual connections) sum up. Where a caller would only zero dinp to
//     add into it once, GradMode::kOverwrite writes it instead (it saves a pass over memory);
//     parameter gradients always accumulate.
//   - A null gradient pointer means "not needed": that part of the backward is skipped (no
//     parameter gradients for a frozen critic, no gradient for the raw tokens).
//   - Gradients never alias their forward tensors unless a function says so.
//   - Every function is a template instantiated for float (training) and double (the
//     finite-difference checks in tests/trainer/).
//
// Cost: no function here allocates (Eigen's matrix products run with stack blocking buffers; see
// trainer/CMakeLists.txt), takes a lock or throws. Thread safety: reentrant; distinct calls may
// run concurrently on disjoint outputs.
#pragma once

namespace amorph::nn {

// What a backward does with the input gradient dinp: add into it (the rule) or overwrite it.
enum class GradMode { kAccumulate, kOverwrite };

// out = inp weightᵀ + bias (+ residual). residual may equal out (in-place accumulation).
// Nullable: bias, residual.
template <typename T>
void linear_forward(T* out /*(N x OC)*/, const T* inp /*(N x C)*/, const T* weight /*(OC x C)*/,
                    const T* bias /*(OC)*/, const T* residual /*(N x OC)*/, int N, int C, int OC);

// dinp += dout weight; dweight += doutᵀ inp; dbias += column sums of dout.
// Nullable: dinp, dweight, dbias.
template <typename T>
void linear_backward(T* dinp /*(N x C)*/, T* dweight /*(OC x C)*/, T* dbias /*(OC)*/,
                     const T* dout /*(N x OC)*/, const T* inp /*(N x C)*/,
                     const T* weight /*(OC x C)*/, int N, int C, int OC,
                     GradMode mode = GradMode::kAccumulate);

// out = (inp - mean) * rstd * weight + bias per row, with the biased variance (nn.LayerNorm).
// Also writes each row's mean and rstd = 1 / sqrt(var + eps) for the backward.
template <typename T>
void layernorm_forward(T* out /*(N x C)*/, T* mean /*(N)*/, T* rstd /*(N)*/,
                       const T* inp /*(N x C)*/, const T* weight /*(C)*/, const T* bias /*(C)*/,
                       int N, int C, T eps);

// Nullable: dweight, dbias.
template <typename T>
void layernorm_backward(T* dinp /*(N x C)*/, T* dweight /*(C)*/, T* dbias /*(C)*/,
                        const T* dout /*(N x C)*/, const T* inp /*(N x C)*/,
                        const T* weight /*(C)*/, const T* mean /*(N)*/, const T* rstd /*(N)*/,
                        int N, int C, GradMode mode = GradMode::kAccumulate);

// Scaled dot-product attention of every head inside each sample, no mask:
//   per sample b and head h, with Q, K, V the head's columns of qkv (q | k | v blocks of D):
//   probs = softmax(Q Kᵀ / sqrt(hs)) row-wise, out[:, h*hs : (h+1)*hs] = probs V.
template <typename T>
void attention_forward(T* out /*(N x D)*/, T* probs /*(B x H x L x L)*/,
                       const T* qkv /*(N x 3D)*/, int B, int L, int D, int H);

// scratch: L x L floats of working memory (the softmax's input gradient of one head).
template <typename T>
void attention_backward(T* dqkv /*(N x 3D)*/, T* scratch /*(L x L)*/, const T* dout /*(N x D)*/,
                        const T* qkv /*(N x 3D)*/, const T* probs /*(B x H x L x L)*/, int B,
                        int L, int D, int H);

// nn.MultiheadAttention(D, H) used as self-attention (query = key = value = inp):
//   qkv = inp in_proj_weightᵀ + in_proj_bias     (PyTorch's fused in_proj: rows q, k, v)
//   ctx = attention(qkv)
//   out = ctx out_proj_weightᵀ + out_proj_bias (+ residual; residual may equal out)
template <typename T>
struct MhaParams {
  T* in_proj_weight = nullptr;   // (3D x D)
  T* in_proj_bias = nullptr;     // (3D)
  T* out_proj_weight = nullptr;  // (D x D)
  T* out_proj_bias = nullptr;    // (D)
};

template <typename T>
struct MhaActivations {
  T* qkv = nullptr;    // (N x 3D)
  T* probs = nullptr;  // (B x H x L x L)
  T* ctx = nullptr;    // (N x D)
};

// Working memory of mha_backward; every field is overwritten.
template <typename T>
struct MhaScratch {
  T* dqkv = nullptr;   // (N x 3D)
  T* dctx = nullptr;   // (N x D)
  T* dprobs = nullptr; // (L x L)
};

// Nullable: residual.
template <typename T>
void mha_forward(T* out /*(N x D)*/, const MhaActivations<T>& acts, const T* inp /*(N x D)*/,
                 const MhaParams<T>& params, const T* residual /*(N x D)*/, int B, int L, int D,
                 int H);

// Gradients of the four parameters go to grads (nullable: no parameter gradients); dinp
// receives the input gradient (the residual path is the caller's).
template <typename T>
void mha_backward(T* dinp /*(N x D)*/, const MhaParams<T>* grads, const MhaScratch<T>& scratch,
                  const T* dout /*(N x D)*/, const MhaActivations<T>& acts,
                  const T* inp /*(N x D)*/, const MhaParams<T>& params, int B, int L, int D,
                  int H, GradMode mode = GradMode::kAccumulate);

// out = max(inp, 0). out may equal inp.
template <typename T>
void relu_forward(T* out /*(n)*/, const T* inp /*(n)*/, int n);
// dinp += dout * [out > 0], from the forward's output.
template <typename T>
void relu_backward(T* dinp /*(n)*/, const T* dout /*(n)*/, const T* out /*(n)*/, int n);
// The same in place: d = d * [out > 0] turns the output's gradient into the input's.
template <typename T>
void relu_backward_inplace(T* d /*(n)*/, const T* out /*(n)*/, int n);

// out = scale * tanh(inp). scale must be nonzero (the backward reads tanh back from out).
template <typename T>
void tanh_forward(T* out /*(n)*/, const T* inp /*(n)*/, int n, T scale);
// dinp += dout * scale * (1 - (out / scale)²).
template <typename T>
void tanh_backward(T* dinp /*(n)*/, const T* dout /*(n)*/, const T* out /*(n)*/, int n, T scale);

// out = x * scale, elementwise. out may equal x. Its backward is the same call on gradients.
template <typename T>
void scale_forward(T* out /*(n)*/, const T* x /*(n)*/, int n, T scale);

// F.normalize(x, dim=-1) row by row: out = inp / max(|inp|, 1e-12); norm (N) keeps each row's
// max(|inp|, 1e-12) for the backward. out may equal inp.
template <typename T>
void l2_normalize_forward(T* out /*(N x C)*/, T* norm /*(N)*/, const T* inp /*(N x C)*/, int N,
                          int C);
// dinp += (dout - out (out . dout)) / norm for rows whose |inp| was above 1e-12, and
// dout / 1e-12 for the others (where the forward only scaled).
template <typename T>
void l2_normalize_backward(T* dinp /*(N x C)*/, const T* dout /*(N x C)*/, const T* out /*(N x C)*/,
                           const T* norm /*(N)*/, int N, int C);

// Row-wise concatenation: out[i] = (a[i], b[i]).
template <typename T>
void concat_forward(T* out /*(N x (CA + CB))*/, const T* a /*(N x CA)*/, const T* b /*(N x CB)*/,
                    int N, int CA, int CB);
// da += dout[:, :CA]; db += dout[:, CA:]. Nullable: da, db.
template <typename T>
void concat_backward(T* da /*(N x CA)*/, T* db /*(N x CB)*/, const T* dout /*(N x (CA + CB))*/,
                     int N, int CA, int CB);

// y += x, elementwise (the backward of a residual connection, and gradient sums).
template <typename T>
void add_into(T* y /*(n)*/, const T* x /*(n)*/, int n);

// Mean squared error of one slice of a prediction whose full size is n_total: returns
// sum over the slice of (pred - target)² / n_total, so the slices of a batch split across threads
// add up to F.mse_loss (mean over all n_total elements).
template <typename T>
T mse_loss_forward(const T* pred /*(n)*/, const T* target /*(n)*/, int n, int n_total);
// dpred += dloss * 2 (pred - target) / n_total.
template <typename T>
void mse_loss_backward(T* dpred /*(n)*/, const T* pred /*(n)*/, const T* target /*(n)*/, int n,
                       int n_total, T dloss = T(1));

// -mean: returns -sum(x) / n_total over one slice (the TD3 actor loss, -mean Q1).
template <typename T>
T negative_mean_forward(const T* x /*(n)*/, int n, int n_total);
// dx += -dloss / n_total.
template <typename T>
void negative_mean_backward(T* dx /*(n)*/, int n, int n_total, T dloss = T(1));

}  // namespace amorph::nn
