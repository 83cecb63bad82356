// The reference kernel set: the readable definition of every kernel, in plain loops. The SIMD
// sets (kernels_avx2.cpp, kernels_avx512.cpp) are tested against it. Also here: the kernel-set
// selection, the panel packing the SIMD sets share, and the aligned allocation helpers; this file
// is compiled without ISA flags, so all of it runs on any x86-64.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>

#include "kernels.h"

namespace amorph::detail {
namespace {

size_t reference_packed_floats(int, int) { return 0; }
void reference_pack(const float*, int, int, float*) {}

void reference_linear(const LinearLayer& layer, const float* x, int ldx, int m, float* y, int ldy,
                      Epilogue epilogue) noexcept AMORPH_NONBLOCKING {
  for (int i = 0; i < m; ++i) {
    const float* xi = x + static_cast<size_t>(i) * ldx;
    float* yi = y + static_cast<size_t>(i) * ldy;
    for (int j = 0; j < layer.out; ++j) {
      const float* wj = layer.weight + static_cast<size_t>(j) * layer.in;
      float z = layer.bias[j];
      for (int k = 0; k < layer.in; ++k) z += xi[k] * wj[k];
      z *= layer.scale;
      switch (epilogue) {
        case Epilogue::kStore: yi[j] = z; break;
        case Epilogue::kRelu: yi[j] = z > 0.0f ? z : 0.0f; break;
        case Epilogue::kAccumulate: yi[j] += z; break;
      }
    }
  }
}

void reference_layer_norm(const float* x, int ldx, int rows, int D, const float* weight,
                          const float* bias, float eps, float* y,
                          int ldy) noexcept AMORPH_NONBLOCKING {
  for (int i = 0; i < rows; ++i) {
    const float* xi = x + static_cast<size_t>(i) * ldx;
    float* yi = y + static_cast<size_t>(i) * ldy;
    float mean = 0.0f;
    for (int k = 0; k < D; ++k) mean += xi[k];
    mean /= static_cast<float>(D);
    float var = 0.0f;
    for (int k = 0; k < D; ++k) var += (xi[k] - mean) * (xi[k] - mean);
    var /= static_cast<float>(D);
    const float inv = 1.0f / std::sqrt(var + eps);
    for (int k = 0; k < D; ++k) yi[k] = (xi[k] - mean) * inv * weight[k] + bias[k];
  }
}

void reference_attention(const float* qkv, int ldqkv, int n, int D, int heads, float* probs,
                         float* ctx, int ldctx, float* attention) noexcept AMORPH_NONBLOCKING {
  const int dh = D / heads;
  const size_t ld = static_cast<size_t>(ldqkv);
  const float scale = 1.0f / std::sqrt(static_cast<float>(dh));
  for (int hd = 0; hd < heads; ++hd) {
    const float* q = qkv + hd * dh;
    const float* k = qkv + D + hd * dh;
    const float* v = qkv + 2 * D + hd * dh;
    for (int i = 0; i < n; ++i) {
      float* p = probs + static_cast<size_t>(i) * n;
      float row_max = -INFINITY;
      for (int j = 0; j < n; ++j) {
        float s = 0.0f;
        for (int c = 0; c < dh; ++c) s += q[i * ld + c] * k[j * ld + c];
        p[j] = s * scale;
        row_max = p[j] > row_max ? p[j] : row_max;
      }
      float sum = 0.0f;
      for (int j = 0; j < n; ++j) {
        p[j] = std::exp(p[j] - row_max);
        sum += p[j];
      }
      const float inv = 1.0f / sum;
      for (int j = 0; j < n; ++j) p[j] *= inv;
      float* ci = ctx + static_cast<size_t>(i) * ldctx + hd * dh;
      for (int c = 0; c < dh; ++c) ci[c] = 0.0f;
      for (int j = 0; j < n; ++j)
        for (int c = 0; c < dh; ++c) ci[c] += p[j] * v[j * ld + c];
    }
    if (attention) {
      std::memcpy(attention, probs, sizeof(float) * n * n);
      attention += static_cast<size_t>(n) * n;
    }
  }
}

void reference_tanh(float* x, int n) noexcept AMORPH_NONBLOCKING {
  for (int i = 0; i < n; ++i) x[i] = std::tanh(x[i]);
}

void reference_sigmoid(float* x, int n) noexcept AMORPH_NONBLOCKING {
  for (int i = 0; i < n; ++i) x[i] = 1.0f / (1.0f + std::exp(-x[i]));
}

}  // namespace

const KernelSet& reference_kernels() {
  static const KernelSet set{"reference",        reference_packed_floats, reference_pack,
                             reference_linear,   reference_layer_norm,    reference_attention,
                             reference_tanh,     reference_sigmoid};
  return set;
}

#ifndef AMORPH_HAVE_AVX2
const KernelSet* avx2_kernels() { return nullptr; }
#endif
#ifndef AMORPH_HAVE_AVX512
const KernelSet* avx512_kernels() { return nullptr; }
#endif

const KernelSet* select_kernels(KernelChoice choice, std::string* error) {
  if (choice == KernelChoice::kAuto) {
    const char* env = std::getenv("AMORPH_KERNELS");
    std::string name = env ? env : "";
    if (name.empty() || name == "auto") {
      if (const KernelSet* k = avx512_kernels()) return k;
      if (const KernelSet* k = avx2_kernels()) return k;
      return &reference_kernels();
    }
    if (name == "reference") choice = KernelChoice::kReference;
    else if (name == "avx2") choice = KernelChoice::kAvx2;
    else if (name == "avx512") choice = KernelChoice::kAvx512;
    else {
      *error = "AMORPH_KERNELS='" + name + "' is not one of auto, reference, avx2, avx512";
      return nullptr;
    }
  }
  const KernelSet* set = nullptr;
  const char* wanted = "";
  switch (choice) {
    case KernelChoice::kReference: return &reference_kernels();
    case KernelChoice::kAvx2: set = avx2_kernels(); wanted = "avx2"; break;
    case KernelChoice::kAvx512: set = avx512_kernels(); wanted = "avx512"; break;
    case KernelChoice::kAuto: break;
  }
  if (!set) *error = std::string("kernel set '") + wanted + "' is not available on this CPU or build";
  return set;
}

size_t panel_floats(int in, int out, int lanes) {
  const size_t columns = (static_cast<size_t>(out) + lanes - 1) / lanes * lanes;
  return columns * static_cast<size_t>(in);
}

void pack_panels(const float* weight, int in, int out, int panel_width, int lanes,
                 float* packed) {
  for (int j0 = 0; j0 < out; j0 += panel_width) {
    const int columns = std::min(panel_width, out - j0);
    const int width = (columns + lanes - 1) / lanes * lanes;
    for (int k = 0; k < in; ++k)
      for (int c = 0; c < width; ++c)
        *packed++ = c < columns ? weight[static_cast<size_t>(j0 + c) * in + k] : 0.0f;
  }
}

float* aligned_alloc_floats(size_t count) {
  size_t bytes = (std::max<size_t>(count, 1) * sizeof(float) + 63) / 64 * 64;
  return static_cast<float*>(std::aligned_alloc(64, bytes));
}

void aligned_free_floats(float* p) { std::free(p); }

}  // namespace amorph::detail
