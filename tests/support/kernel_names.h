// Readable names for tests parameterised over the kernel sets.
#pragma once

#include <string>

#include <gtest/gtest.h>

#include "amorph/policy.h"

namespace amorph::testing {

inline std::string kernel_choice_name(const ::testing::TestParamInfo<KernelChoice>& info) {
  switch (info.param) {
    case KernelChoice::kReference: return "reference";
    case KernelChoice::kAvx2: return "avx2";
    case KernelChoice::kAvx512: return "avx512";
    case KernelChoice::kAuto: return "auto";
  }
  return "unknown";
}

inline const auto kAllKernelChoices = ::testing::Values(
    KernelChoice::kReference, KernelChoice::kAvx2, KernelChoice::kAvx512);

}  // namespace amorph::testing
