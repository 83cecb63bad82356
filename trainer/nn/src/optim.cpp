// Adam, clipping, Polyak (optim.h). The float expressions follow PyTorch's element-wise kernels
// operand by operand, so that one step here and one step there agree to float rounding.
#include "amorph/nn/optim.h"

#include <cmath>

namespace amorph::nn {

AdamStep adam_begin_step(AdamState& state, const AdamConfig& c) {
  state.step += 1;
  const double t = static_cast<double>(state.step);
  AdamStep s;
  s.beta1 = static_cast<float>(c.beta1);
  s.one_minus_beta1 = static_cast<float>(1.0 - c.beta1);
  s.beta2 = static_cast<float>(c.beta2);
  s.one_minus_beta2 = static_cast<float>(1.0 - c.beta2);
  s.step_size = static_cast<float>(c.lr / (1.0 - std::pow(c.beta1, t)));
  s.bias_correction2_sqrt = static_cast<float>(std::sqrt(1.0 - std::pow(c.beta2, t)));
  s.eps = static_cast<float>(c.eps);
  return s;
}

void adam_update(float* params, float* grads, AdamState& state, const AdamStep& s, size_t begin,
                 size_t end, float grad_scale, bool zero_grads) {
  float* __restrict p = params;
  float* __restrict gr = grads;
  float* __restrict m = state.m.data();
  float* __restrict v = state.v.data();
  const float neg_step = -s.step_size;
  for (size_t i = begin; i < end; ++i) {
    const float g = gr[i] * grad_scale;
    if (zero_grads) gr[i] = 0.0f;
    m[i] = m[i] * s.beta1 + s.one_minus_beta1 * g;   // exp_avg.mul_(b1).add_(g, alpha=1-b1)
    v[i] = v[i] * s.beta2 + s.one_minus_beta2 * g * g;  // exp_avg_sq.mul_(b2).addcmul_(g, g, 1-b2)
    const float denom = std::sqrt(v[i]) / s.bias_correction2_sqrt + s.eps;
    p[i] = p[i] + neg_step * m[i] / denom;  // param.addcdiv_(m, denom, -step_size)
  }
}

void adam_step(float* params, float* grads, AdamState& state, const AdamConfig& config,
               size_t n) {
  adam_update(params, grads, state, adam_begin_step(state, config), 0, n);
}

double sum_of_squares(const float* grads, size_t begin, size_t end) {
  // Four partial sums keep the loop vectorisable without reassociating floating point.
  double s[4] = {0, 0, 0, 0};
  size_t i = begin;
  for (; i + 4 <= end; i += 4)
    for (int k = 0; k < 4; ++k) {
      const double g = grads[i + k];
      s[k] += g * g;
    }
  for (; i < end; ++i) s[0] += static_cast<double>(grads[i]) * grads[i];
  return (s[0] + s[1]) + (s[2] + s[3]);
}

float clip_coefficient(double total_norm, double max_norm) {
  const double c = max_norm / (total_norm + 1e-6);
  return static_cast<float>(c < 1.0 ? c : 1.0);
}

void scale_range(float* grads, float factor, size_t begin, size_t end) {
  for (size_t i = begin; i < end; ++i) grads[i] *= factor;
}

double clip_grad_norm(float* grads, size_t n, double max_norm) {
  const double norm = std::sqrt(sum_of_squares(grads, 0, n));
  scale_range(grads, clip_coefficient(norm, max_norm), 0, n);
  return norm;
}

void polyak_update(float* target, const float* source, double tau, size_t begin, size_t end) {
  const float a = static_cast<float>(tau), b = static_cast<float>(1.0 - tau);
  for (size_t i = begin; i < end; ++i) target[i] = a * source[i] + b * target[i];
}

}  // namespace amorph::nn
