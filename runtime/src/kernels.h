// Internal: the kernel sets that run the dense layers, and the weights packed for them.
//
// A kernel set is a table of plain functions (dispatch happens once, at load). The reference set
// (kernels_reference.cpp) is the readable definition; the SIMD sets (kernels_avx2.cpp,
// kernels_avx512.cpp) must give the same results to float rounding, which
// tests/runtime/kernels_test.cpp checks for every shape the network uses.
//
// Shapes: m = rows (tokens), in = input features, out = output features. Row strides (ld*) are
// in floats. Every `linear` is real-time safe: no allocation, no locks, no system calls.
#pragma once

#include <cstddef>
#include <memory>
#include <vector>

#include "amorph/policy.h"
#include "amorph/realtime.h"

namespace amorph::detail {

// What happens to z = x Wᵀ + b before it lands in y.
enum class Epilogue {
  kStore,       // y = z
  kRelu,        // y = max(z, 0)
  kAccumulate,  // y += z (a residual connection)
};

// One Linear layer, y = x Wᵀ + b, ready for a kernel set.
struct LinearLayer {
  int in = 0, out = 0;
  const float* weight = nullptr;  // (out x in) row-major, viewing the policy's file copy
  const float* bias = nullptr;    // (out)
  const float* packed = nullptr;  // the kernel set's own layout of `weight`; null if it has none
};

struct KernelSet {
  const char* name;
  // Floats the packed form of an (out x in) weight needs; 0 when the set reads `weight` directly.
  size_t (*packed_floats)(int in, int out);
  // Writes the packed form of weight (out x in) into `packed` (64-byte aligned).
  void (*pack)(const float* weight, int in, int out, float* packed);
  // y (m x out, stride ldy) = epilogue(x (m x in, stride ldx) Wᵀ + b).
  void (*linear)(const LinearLayer& layer, const float* x, int ldx, int m, float* y, int ldy,
                 Epilogue epilogue) noexcept AMORPH_NONBLOCKING;
};

const KernelSet& reference_kernels();
// Null when not compiled in or when this CPU lacks the instructions.
const KernelSet* avx2_kernels();
const KernelSet* avx512_kernels();
// The set for a choice (kAuto: the environment variable AMORPH_KERNELS, else the fastest).
// Null, with `error` filled, when the named set is unavailable here.
const KernelSet* select_kernels(KernelChoice choice, std::string* error);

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

}  // namespace amorph::detail

namespace amorph {

// The network's weights for one kernel set; pointers view the Policy's file copy and `storage`.
struct PackedWeights {
  const detail::KernelSet* kernels = nullptr;
  detail::LinearLayer encoder;  // F -> D
  std::vector<detail::EncoderLayerWeights> layers;
  const float* final_norm_weight = nullptr;  // (D), null without a final norm
  const float* final_norm_bias = nullptr;
  detail::LinearLayer decoder;  // D (+F) -> O
  std::vector<float*> owned;    // aligned blocks holding the packed weights
  ~PackedWeights();
};

namespace detail {
// 64-byte aligned float blocks; the hot path never calls these.
float* aligned_alloc_floats(size_t count);
void aligned_free_floats(float* p);
}  // namespace detail

}  // namespace amorph
