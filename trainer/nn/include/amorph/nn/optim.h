// Optimisation on flat parameter arrays: Adam (torch.optim.Adam), gradient-norm clipping
// (torch.nn.utils.clip_grad_norm_) and the Polyak average of target networks.
//
// Every function works on a range [begin, end) of a flat array so that threads can split one
// update between them (td3_update.cpp does); the whole-array forms are one call over [0, n).
// The scalar coefficients (bias corrections, clip factor) are computed once per step, in double
// as PyTorch computes them in Python, and used in float.
//
// Shapes: n = length of the flat arrays (TransformerModel::param_floats, or twice it for a twin
// critic). Alignment padding between tensors holds zeros in params and gradients; Adam, clipping
// and Polyak leave zeros there.
//
// Cost: AdamState allocates its moments once; nothing else allocates. Thread safety: calls on
// disjoint ranges may run concurrently.
#pragma once

#include <cstddef>
#include <cstdint>

#include "amorph/nn/buffer.h"

namespace amorph::nn {

// torch.optim.Adam's arguments; weight decay 0, amsgrad off (the reference's settings).
struct AdamConfig {
  double lr = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
};

// Adam's moments (exp_avg, exp_avg_sq) and step count for one parameter array.
struct AdamState {
  explicit AdamState(size_t n) : m(n), v(n) {}
  AlignedBuffer<float> m;  // (n)
  AlignedBuffer<float> v;  // (n)
  int64_t step = 0;
};

// The per-step scalars of an Adam update.
struct AdamStep {
  float beta1 = 0, one_minus_beta1 = 0, beta2 = 0, one_minus_beta2 = 0;
  float step_size = 0;             // lr / (1 - beta1^t)
  float bias_correction2_sqrt = 0; // sqrt(1 - beta2^t)
  float eps = 0;
};

// Counts one step and returns its scalars; call once per step, before adam_update.
AdamStep adam_begin_step(AdamState& state, const AdamConfig& config);

// On [begin, end), as torch.optim.Adam (1.13, single-tensor path), with g = grads * grad_scale:
//   m = beta1 m + (1 - beta1) g;  v = beta2 v + (1 - beta2) g²;
//   p -= step_size m / (sqrt(v) / sqrt(1 - beta2^t) + eps).
// grad_scale is clip_grad_norm_'s factor applied on the fly (g is then exactly the clipped
// gradient PyTorch would hold); zero_grads leaves grads zeroed for the next step (zero_grad in
// the same pass over memory).
void adam_update(float* params /*(n)*/, float* grads /*(n)*/, AdamState& state,
                 const AdamStep& step, size_t begin, size_t end, float grad_scale = 1.0f,
                 bool zero_grads = false);

// Both of the above over the whole array.
void adam_step(float* params /*(n)*/, float* grads /*(n)*/, AdamState& state,
               const AdamConfig& config, size_t n);

// Sum of squares of grads[begin, end), accumulated in double.
double sum_of_squares(const float* grads /*(n)*/, size_t begin, size_t end);

// clip_grad_norm_'s factor for a total norm: min(1, max_norm / (total_norm + 1e-6)).
float clip_coefficient(double total_norm, double max_norm);

// grads[begin, end) *= factor.
void scale_range(float* grads /*(n)*/, float factor, size_t begin, size_t end);

// clip_grad_norm_ over one parameter set: scales grads so that their total L2 norm is at most
// max_norm; returns the norm before clipping.
double clip_grad_norm(float* grads /*(n)*/, size_t n, double max_norm);

// target = tau * source + (1 - tau) * target on [begin, end) (the TD3 target update).
void polyak_update(float* target /*(n)*/, const float* source /*(n)*/, double tau, size_t begin,
                   size_t end);

}  // namespace amorph::nn
