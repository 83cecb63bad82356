// One Linear layer's views into a flat parameter array (ModelLayout), for the architectures
// whose layers are plain Linears (SMP, NerveNet). Binding allocates nothing.
#pragma once

#include <string>

#include "amorph/nn/model.h"

namespace amorph::nn {

template <typename T>
struct LinearParams {
  T* weight = nullptr;  // (out x in)
  T* bias = nullptr;    // (out)
  int in = 0, out = 0;
};

// The tensors "<prefix>weight" and "<prefix>bias" of base; throws std::invalid_argument when the
// layout has no such tensor.
template <typename T>
LinearParams<T> bind_linear(const ModelLayout& layout, T* base, const std::string& prefix) {
  const TensorSlot& w = layout.slot(prefix + "weight");
  LinearParams<T> l;
  l.weight = base + w.offset;
  l.bias = base + layout.slot(prefix + "bias").offset;
  l.out = static_cast<int>(w.shape[0]);
  l.in = static_cast<int>(w.shape[1]);
  return l;
}

}  // namespace amorph::nn
