// Internal: the row-wise element operations the graph architectures apply between their matrix
// products (tanh, F.normalize, zeroing column ranges). Real-time safe; inline.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>

#include "amorph/realtime.h"
#include "../kernels.h"

namespace amorph::detail {

inline constexpr float kNormalizeEps = 1e-12f;  // F.normalize's default

// x = tanh(x) for `rows` rows of `width` floats, stride ld, with the kernel set's tanh.
inline void tanh_rows(const KernelSet& k, float* x, int ld, int rows, int width) noexcept
    AMORPH_NONBLOCKING {
  if (ld == width) {
    k.tanh(x, rows * width);
    return;
  }
  for (int r = 0; r < rows; ++r) k.tanh(x + static_cast<size_t>(r) * ld, width);
}

// F.normalize(x, dim=-1): x / max(|x|, 1e-12), row by row.
inline void normalize_rows(float* x, int ld, int rows, int width) noexcept AMORPH_NONBLOCKING {
  for (int r = 0; r < rows; ++r) {
    float* row = x + static_cast<size_t>(r) * ld;
    double sum = 0;
    for (int i = 0; i < width; ++i) sum += static_cast<double>(row[i]) * row[i];
    const float scale = 1.0f / std::max(static_cast<float>(std::sqrt(sum)), kNormalizeEps);
    for (int i = 0; i < width; ++i) row[i] *= scale;
  }
}

// Columns [from, from + width) of `rows` rows set to zero.
inline void zero_cols(float* x, int ld, int rows, int from, int width) noexcept
    AMORPH_NONBLOCKING {
  for (int r = 0; r < rows; ++r)
    std::memset(x + static_cast<size_t>(r) * ld + from, 0, sizeof(float) * width);
}

}  // namespace amorph::detail
