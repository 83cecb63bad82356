// The AVX-512 kernel set (compiled with -mavx512f -mavx512vl -mavx512dq -mavx512bw -mfma; see
// runtime/CMakeLists.txt): the templates of kernels_simd.h over 16-float zmm vectors. Register
// tile: up to 12 rows x 32 columns: 24 accumulators, 2 panel vectors and a broadcast of the 32
// zmm registers. Measured on Zen 5 against 6 x 64, 7 x 64 (one accumulator spills: GCC 12 does
// not fold the broadcast into the FMA), 8 x 64 (spills) and 8 x 48: as fast or faster at every
// limb count, and the one shape that runs the 7- and 9-limb calls as a single tile. Reached only through
// avx512_kernels(), which checks the CPU first.

// GCC 12's AVX-512 headers build their "undefined" vectors as `__m512 __Y = __Y;`, which
// -Wmaybe-uninitialized reports at every inlined use: a false positive.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <immintrin.h>

#include "kernels.h"
#include "kernels_simd.h"

namespace amorph::detail {
namespace {

struct Avx512 {
  using V = __m512;
  static constexpr int kLanes = 16;
  static constexpr int kPanelVectors = 2;
  static constexpr int kMaxRows = 12;

  static __mmask16 first(int n) noexcept AMORPH_NONBLOCKING {
    return static_cast<__mmask16>((1u << n) - 1u);
  }
  static V zero() noexcept AMORPH_NONBLOCKING { return _mm512_setzero_ps(); }
  static V set1(float a) noexcept AMORPH_NONBLOCKING { return _mm512_set1_ps(a); }
  static V load(const float* p) noexcept AMORPH_NONBLOCKING { return _mm512_load_ps(p); }
  static V loadu(const float* p) noexcept AMORPH_NONBLOCKING { return _mm512_loadu_ps(p); }
  static V loadu_part(const float* p, int n) noexcept AMORPH_NONBLOCKING {
    return _mm512_maskz_loadu_ps(first(n), p);
  }
  static void storeu(float* p, V v) noexcept AMORPH_NONBLOCKING { _mm512_storeu_ps(p, v); }
  static void storeu_part(float* p, V v, int n) noexcept AMORPH_NONBLOCKING {
    _mm512_mask_storeu_ps(p, first(n), v);
  }
  static V keep_first(V v, int n) noexcept AMORPH_NONBLOCKING {
    return _mm512_maskz_mov_ps(first(n), v);
  }
  static V fmadd(V a, V b, V c) noexcept AMORPH_NONBLOCKING { return _mm512_fmadd_ps(a, b, c); }
  static V add(V a, V b) noexcept AMORPH_NONBLOCKING { return _mm512_add_ps(a, b); }
  static V sub(V a, V b) noexcept AMORPH_NONBLOCKING { return _mm512_sub_ps(a, b); }
  static V mul(V a, V b) noexcept AMORPH_NONBLOCKING { return _mm512_mul_ps(a, b); }
  static V div(V a, V b) noexcept AMORPH_NONBLOCKING { return _mm512_div_ps(a, b); }
  static V max(V a, V b) noexcept AMORPH_NONBLOCKING { return _mm512_max_ps(a, b); }
  static float reduce_add(V v) noexcept AMORPH_NONBLOCKING { return _mm512_reduce_add_ps(v); }
  static V round(V v) noexcept AMORPH_NONBLOCKING {
    return _mm512_roundscale_ps(v, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  }
  static V ldexp(V p, V n) noexcept AMORPH_NONBLOCKING { return _mm512_scalef_ps(p, n); }
};

constexpr KernelSet kAvx512Set = kernel_set<Avx512>("avx512");

}  // namespace

const KernelSet* avx512_kernels() {
  __builtin_cpu_init();
  const bool supported = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
                         __builtin_cpu_supports("avx512dq") &&
                         __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("fma");
  return supported ? &kAvx512Set : nullptr;
}

}  // namespace amorph::detail
