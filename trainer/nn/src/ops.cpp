// The layer library (ops.h). Shapes as in ops.h: N rows, C in, OC out, D model, H heads.
#include "amorph/nn/ops.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "eigen_maps.h"

namespace amorph::nn {

using detail::ArrayMap;
using detail::ConstArrayMap;
using detail::ConstMatMap;
using detail::ConstRowVecMap;
using detail::ConstStridedMap;
using detail::MatMap;
using detail::RowVecMap;
using detail::StridedMap;

template <typename T>
void linear_forward(T* out, const T* inp, const T* weight, const T* bias, const T* residual,
                    int N, int C, int OC) {
  MatMap<T> y(out, N, OC);
  ConstMatMap<T> x(inp, N, C);
  ConstMatMap<T> w(weight, OC, C);
  if (residual) {
    if (residual != out) y = ConstMatMap<T>(residual, N, OC);
    y.noalias() += x * w.transpose();
  } else {
    y.noalias() = x * w.transpose();
  }
  if (bias) y.rowwise() += ConstRowVecMap<T>(bias, OC);
}

template <typename T>
void linear_backward(T* dinp, T* dweight, T* dbias, const T* dout, const T* inp, const T* weight,
                     int N, int C, int OC) {
  ConstMatMap<T> dy(dout, N, OC);
  if (dinp) MatMap<T>(dinp, N, C).noalias() += dy * ConstMatMap<T>(weight, OC, C);
  if (dweight) MatMap<T>(dweight, OC, C).noalias() += dy.transpose() * ConstMatMap<T>(inp, N, C);
  if (dbias) RowVecMap<T>(dbias, OC) += dy.colwise().sum();
}

template <typename T>
void layernorm_forward(T* out, T* mean, T* rstd, const T* inp, const T* weight, const T* bias,
                       int N, int C, T eps) {
  ConstArrayMap<T> w(weight, C), b(bias, C);
  for (int i = 0; i < N; ++i) {
    ConstArrayMap<T> x(inp + static_cast<size_t>(i) * C, C);
    const T m = x.sum() / T(C);
    const T var = (x - m).square().sum() / T(C);
    const T r = T(1) / std::sqrt(var + eps);
    ArrayMap<T>(out + static_cast<size_t>(i) * C, C) = (x - m) * r * w + b;
    mean[i] = m;
    rstd[i] = r;
  }
}

template <typename T>
void layernorm_backward(T* dinp, T* dweight, T* dbias, const T* dout, const T* inp,
                        const T* weight, const T* mean, const T* rstd, int N, int C) {
  ConstArrayMap<T> w(weight, C);
  for (int i = 0; i < N; ++i) {
    const size_t row = static_cast<size_t>(i) * C;
    ConstArrayMap<T> x(inp + row, C), dy(dout + row, C);
    const auto norm = (x - mean[i]) * rstd[i];
    const auto dnorm = dy * w;
    const T dnorm_mean = dnorm.sum() / T(C);
    const T dnorm_norm_mean = (dnorm * norm).sum() / T(C);
    if (dweight) ArrayMap<T>(dweight, C) += dy * norm;
    if (dbias) ArrayMap<T>(dbias, C) += dy;
    ArrayMap<T>(dinp + row, C) += (dnorm - dnorm_mean - norm * dnorm_norm_mean) * rstd[i];
  }
}

template <typename T>
void attention_forward(T* out, T* probs, const T* qkv, int B, int L, int D, int H) {
  const int hs = D / H;
  const T scale = T(1) / std::sqrt(T(hs));
  const Eigen::OuterStride<> qkv_stride(3 * D), out_stride(D);
  for (int b = 0; b < B; ++b) {
    const T* sample = qkv + static_cast<size_t>(b) * L * 3 * D;
    for (int h = 0; h < H; ++h) {
      ConstStridedMap<T> q(sample + h * hs, L, hs, qkv_stride);
      ConstStridedMap<T> k(sample + D + h * hs, L, hs, qkv_stride);
      ConstStridedMap<T> v(sample + 2 * D + h * hs, L, hs, qkv_stride);
      MatMap<T> p(probs + (static_cast<size_t>(b) * H + h) * L * L, L, L);
      // The 1/sqrt(hs) goes into the exponent: a scaled product would make Eigen evaluate the
      // product into a heap temporary.
      p.noalias() = q * k.transpose();
      for (int i = 0; i < L; ++i) {
        auto row = p.row(i).array();
        row = ((row - row.maxCoeff()) * scale).exp();
        row /= row.sum();
      }
      StridedMap<T>(out + static_cast<size_t>(b) * L * D + h * hs, L, hs, out_stride).noalias() =
          p * v;
    }
  }
}

template <typename T>
void attention_backward(T* dqkv, T* scratch, const T* dout, const T* qkv, const T* probs, int B,
                        int L, int D, int H) {
  const int hs = D / H;
  const T scale = T(1) / std::sqrt(T(hs));
  const Eigen::OuterStride<> qkv_stride(3 * D), out_stride(D);
  MatMap<T> ds(scratch, L, L);
  for (int b = 0; b < B; ++b) {
    const size_t qkv_offset = static_cast<size_t>(b) * L * 3 * D;
    const T* sample = qkv + qkv_offset;
    T* dsample = dqkv + qkv_offset;
    for (int h = 0; h < H; ++h) {
      ConstStridedMap<T> q(sample + h * hs, L, hs, qkv_stride);
      ConstStridedMap<T> k(sample + D + h * hs, L, hs, qkv_stride);
      ConstStridedMap<T> v(sample + 2 * D + h * hs, L, hs, qkv_stride);
      StridedMap<T> dq(dsample + h * hs, L, hs, qkv_stride);
      StridedMap<T> dk(dsample + D + h * hs, L, hs, qkv_stride);
      StridedMap<T> dv(dsample + 2 * D + h * hs, L, hs, qkv_stride);
      ConstMatMap<T> p(probs + (static_cast<size_t>(b) * H + h) * L * L, L, L);
      ConstStridedMap<T> dctx(dout + static_cast<size_t>(b) * L * D + h * hs, L, hs, out_stride);
      // ctx = p v: dp = dctx vᵀ, dv += pᵀ dctx.
      ds.noalias() = dctx * v.transpose();
      dv.noalias() += p.transpose() * dctx;
      // Softmax rows: ds = p * (dp - sum_j p_j dp_j); then the 1/sqrt(hs) of the scores.
      for (int i = 0; i < L; ++i) {
        const T dot = (p.row(i).array() * ds.row(i).array()).sum();
        ds.row(i).array() = p.row(i).array() * (ds.row(i).array() - dot) * scale;
      }
      // scores = q kᵀ: dq += ds k, dk += dsᵀ q.
      dq.noalias() += ds * k;
      dk.noalias() += ds.transpose() * q;
    }
  }
}

template <typename T>
void mha_forward(T* out, const MhaActivations<T>& acts, const T* inp, const MhaParams<T>& params,
                 const T* residual, int B, int L, int D, int H) {
  const int N = B * L;
  linear_forward<T>(acts.qkv, inp, params.in_proj_weight, params.in_proj_bias, nullptr, N, D,
                    3 * D);
  attention_forward<T>(acts.ctx, acts.probs, acts.qkv, B, L, D, H);
  linear_forward<T>(out, acts.ctx, params.out_proj_weight, params.out_proj_bias, residual, N, D,
                    D);
}

template <typename T>
void mha_backward(T* dinp, const MhaParams<T>* grads, const MhaScratch<T>& scratch,
                  const T* dout, const MhaActivations<T>& acts, const T* inp,
                  const MhaParams<T>& params, int B, int L, int D, int H) {
  const int N = B * L;
  const size_t nd = static_cast<size_t>(N) * D;
  std::memset(scratch.dctx, 0, nd * sizeof(T));
  linear_backward<T>(scratch.dctx, grads ? grads->out_proj_weight : nullptr,
                     grads ? grads->out_proj_bias : nullptr, dout, acts.ctx,
                     params.out_proj_weight, N, D, D);
  std::memset(scratch.dqkv, 0, 3 * nd * sizeof(T));
  attention_backward<T>(scratch.dqkv, scratch.dprobs, scratch.dctx, acts.qkv, acts.probs, B, L, D,
                        H);
  linear_backward<T>(dinp, grads ? grads->in_proj_weight : nullptr,
                     grads ? grads->in_proj_bias : nullptr, scratch.dqkv, inp,
                     params.in_proj_weight, N, D, 3 * D);
}

template <typename T>
void relu_forward(T* out, const T* inp, int n) {
  for (int i = 0; i < n; ++i) out[i] = inp[i] > T(0) ? inp[i] : T(0);
}

template <typename T>
void relu_backward(T* dinp, const T* dout, const T* out, int n) {
  for (int i = 0; i < n; ++i) dinp[i] += out[i] > T(0) ? dout[i] : T(0);
}

template <typename T>
void tanh_forward(T* out, const T* inp, int n, T scale) {
  for (int i = 0; i < n; ++i) out[i] = scale * std::tanh(inp[i]);
}

template <typename T>
void tanh_backward(T* dinp, const T* dout, const T* out, int n, T scale) {
  for (int i = 0; i < n; ++i) {
    const T t = out[i] / scale;
    dinp[i] += dout[i] * scale * (T(1) - t * t);
  }
}

template <typename T>
void scale_forward(T* out, const T* x, int n, T scale) {
  for (int i = 0; i < n; ++i) out[i] = x[i] * scale;
}

template <typename T>
void concat_forward(T* out, const T* a, const T* b, int N, int CA, int CB) {
  const int C = CA + CB;
  for (int i = 0; i < N; ++i) {
    std::copy_n(a + static_cast<size_t>(i) * CA, CA, out + static_cast<size_t>(i) * C);
    std::copy_n(b + static_cast<size_t>(i) * CB, CB, out + static_cast<size_t>(i) * C + CA);
  }
}

template <typename T>
void concat_backward(T* da, T* db, const T* dout, int N, int CA, int CB) {
  const int C = CA + CB;
  for (int i = 0; i < N; ++i) {
    const T* row = dout + static_cast<size_t>(i) * C;
    if (da) add_into(da + static_cast<size_t>(i) * CA, row, CA);
    if (db) add_into(db + static_cast<size_t>(i) * CB, row + CA, CB);
  }
}

template <typename T>
void add_into(T* y, const T* x, int n) {
  for (int i = 0; i < n; ++i) y[i] += x[i];
}

template <typename T>
T mse_loss_forward(const T* pred, const T* target, int n, int n_total) {
  T sum = 0;
  for (int i = 0; i < n; ++i) sum += (pred[i] - target[i]) * (pred[i] - target[i]);
  return sum / T(n_total);
}

template <typename T>
void mse_loss_backward(T* dpred, const T* pred, const T* target, int n, int n_total, T dloss) {
  const T k = dloss * T(2) / T(n_total);
  for (int i = 0; i < n; ++i) dpred[i] += k * (pred[i] - target[i]);
}

template <typename T>
T negative_mean_forward(const T* x, int n, int n_total) {
  T sum = 0;
  for (int i = 0; i < n; ++i) sum += x[i];
  return -sum / T(n_total);
}

template <typename T>
void negative_mean_backward(T* dx, int n, int n_total, T dloss) {
  const T k = -dloss / T(n_total);
  for (int i = 0; i < n; ++i) dx[i] += k;
}

#define AMORPH_NN_INSTANTIATE_OPS(T)                                                          \
  template void linear_forward<T>(T*, const T*, const T*, const T*, const T*, int, int, int); \
  template void linear_backward<T>(T*, T*, T*, const T*, const T*, const T*, int, int, int);  \
  template void layernorm_forward<T>(T*, T*, T*, const T*, const T*, const T*, int, int, T);  \
  template void layernorm_backward<T>(T*, T*, T*, const T*, const T*, const T*, const T*,     \
                                      const T*, int, int);                                    \
  template void attention_forward<T>(T*, T*, const T*, int, int, int, int);                   \
  template void attention_backward<T>(T*, T*, const T*, const T*, const T*, int, int, int,    \
                                      int);                                                   \
  template void mha_forward<T>(T*, const MhaActivations<T>&, const T*, const MhaParams<T>&,   \
                               const T*, int, int, int, int);                                 \
  template void mha_backward<T>(T*, const MhaParams<T>*, const MhaScratch<T>&, const T*,      \
                                const MhaActivations<T>&, const T*, const MhaParams<T>&, int, \
                                int, int, int);                                               \
  template void relu_forward<T>(T*, const T*, int);                                           \
  template void relu_backward<T>(T*, const T*, const T*, int);                                \
  template void tanh_forward<T>(T*, const T*, int, T);                                        \
  template void tanh_backward<T>(T*, const T*, const T*, int, T);                             \
  template void scale_forward<T>(T*, const T*, int, T);                                       \
  template void concat_forward<T>(T*, const T*, const T*, int, int, int);                     \
  template void concat_backward<T>(T*, T*, const T*, int, int, int);                          \
  template void add_into<T>(T*, const T*, int);                                               \
  template T mse_loss_forward<T>(const T*, const T*, int, int);                               \
  template void mse_loss_backward<T>(T*, const T*, const T*, int, int, T);                    \
  template T negative_mean_forward<T>(const T*, int, int);                                    \
  template void negative_mean_backward<T>(T*, int, int, T);

AMORPH_NN_INSTANTIATE_OPS(float)
AMORPH_NN_INSTANTIATE_OPS(double)

}  // namespace amorph::nn
