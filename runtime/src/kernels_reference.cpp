// The reference kernel set: the readable definition of `linear`, in plain loops. The SIMD sets
// are tested against it.
#include <algorithm>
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
      switch (epilogue) {
        case Epilogue::kStore: yi[j] = z; break;
        case Epilogue::kRelu: yi[j] = z > 0.0f ? z : 0.0f; break;
        case Epilogue::kAccumulate: yi[j] += z; break;
      }
    }
  }
}

}  // namespace

const KernelSet& reference_kernels() {
  static const KernelSet set{"reference", reference_packed_floats, reference_pack,
                             reference_linear};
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

float* aligned_alloc_floats(size_t count) {
  size_t bytes = (std::max<size_t>(count, 1) * sizeof(float) + 63) / 64 * 64;
  return static_cast<float*>(std::aligned_alloc(64, bytes));
}

void aligned_free_floats(float* p) { std::free(p); }

}  // namespace amorph::detail
