// Internal: the kernel sets that run the network's arithmetic, and the weights packed for them.
//
// A kernel set is a table of plain functions; the choice is made once, at load. The reference set
// (kernels_reference.cpp) is the readable definition of every function; the SIMD sets
// (kernels_avx2.cpp, kernels_avx512.cpp, sharing the templates of kernels_simd.h) give the same
// results to float rounding, which tests/runtime/kernels_test.cpp checks for every shape the
// network uses and odd ones.
//
// Shapes: m = rows (tokens), in = input features, out = output features, D = row width of a
// LayerNorm, n = one robot's tokens, dh = D / heads. Row strides (ld*) are in floats and at least
// the row width.
//
// Cost and safety: every function of a KernelSet after `pack` is real-time safe (no allocation,
// no locks, no system calls, no exceptions) and carries AMORPH_NONBLOCKING; pack and the
// aligned allocation helpers are load-time only. Kernel sets are immutable and thread-safe.
#pragma once

#include <cstddef>
#include <memory>
#include <vector>

#include "amorph/policy.h"
#include "amorph/realtime.h"

namespace amorph::detail {

// What happens to z = scale · (x Wᵀ + b) before it lands in y.
enum class Epilogue {
  kStore,       // y = z
  kRelu,        // y = max(z, 0)
  kAccumulate,  // y += z (a residual connection)
};

// One Linear layer, y = scale · (x Wᵀ + b), ready for a kernel set.
struct LinearLayer {
  int in = 0, out = 0;
  const float* weight = nullptr;  // (out x in) row-major, viewing the policy's file copy
  const float* bias = nullptr;    // (out)
  const float* packed = nullptr;  // the kernel set's own layout of `weight`; null if it has none
  float scale = 1.0f;             // the encoder's sqrt(D), fused here; 1 elsewhere
};

struct KernelSet {
  const char* name;
  // Floats the packed form of an (out x in) weight needs; 0 when the set reads `weight` directly.
  size_t (*packed_floats)(int in, int out);
  // Writes the packed form of weight (out x in) into `packed` (64-byte aligned).
  void (*pack)(const float* weight, int in, int out, float* packed);
  // y (m x out, stride ldy) = epilogue(scale · (x (m x in, stride ldx) Wᵀ + b)). m may be 0.
  // x and y must not overlap.
  void (*linear)(const LinearLayer& layer, const float* x, int ldx, int m, float* y, int ldy,
                 Epilogue epilogue) noexcept AMORPH_NONBLOCKING;
  // y (rows x D, stride ldy) = LayerNorm(x (rows x D, stride ldx)) · weight + bias, biased
  // variance as PyTorch. y may be x (same stride), row by row in place.
  void (*layer_norm)(const float* x, int ldx, int rows, int D, const float* weight,
                     const float* bias, float eps, float* y, int ldy) noexcept AMORPH_NONBLOCKING;
  // Self-attention of one robot's n tokens, every head: qkv (n x 3D, stride ldqkv; q, k, v
  // side by side, each split into heads of dh) in, ctx (n x D, stride ldctx) out, softmax(q kᵀ /
  // sqrt(dh)) v per head. probs: scratch of n x n floats. Nullable: attention, where each head's
  // softmax weights (n x n, row = attending token) are written, head after head.
  void (*attention)(const float* qkv, int ldqkv, int n, int D, int heads, float* probs,
                    float* ctx, int ldctx, float* attention) noexcept AMORPH_NONBLOCKING;
  // x[0..n) = tanh(x) and = 1 / (1 + e^-x), in place (the graph policies' activations). The
  // SIMD sets are within 1e-7 (tanh, absolute) and a few ulp (sigmoid) of the reference's libm.
  void (*tanh)(float* x, int n) noexcept AMORPH_NONBLOCKING;
  void (*sigmoid)(float* x, int n) noexcept AMORPH_NONBLOCKING;
};

const KernelSet& reference_kernels();
// Null when not compiled in or when this CPU (or its OS) lacks the instructions.
const KernelSet* avx2_kernels();
const KernelSet* avx512_kernels();
// The set for a choice (kAuto: the environment variable AMORPH_KERNELS, else the fastest).
// Null, with `error` filled, when the named set is unavailable here.
const KernelSet* select_kernels(KernelChoice choice, std::string* error);

// The panel layout the SIMD sets share: the output columns in panels of `panel_width` (a
// multiple of `lanes`); the last panel only as wide as its columns rounded up to `lanes`, its
// extra columns zero. Panel after panel, each (in x width) row-major: row k holds the weights
// the micro-kernel multiplies by x[., k], in the order it loads them. Defined in
// kernels_reference.cpp (plain code, no ISA flags).
size_t panel_floats(int in, int out, int lanes);
void pack_panels(const float* weight, int in, int out, int panel_width, int lanes, float* packed);

// 64-byte aligned float blocks; the hot path never calls these.
float* aligned_alloc_floats(size_t count);
void aligned_free_floats(float* p);

}  // namespace amorph::detail
