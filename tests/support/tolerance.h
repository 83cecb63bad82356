// The one tolerance helper: |a - b| <= abs_tol + rel_tol * |b|, with the worst offender reported.
#pragma once

#include <cmath>
#include <cstddef>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

namespace amorph::testing {

template <typename A, typename B>
::testing::AssertionResult all_close(const A& actual, const B& expected, size_t n, double abs_tol,
                                     double rel_tol = 0.0) {
  double worst = -1;
  size_t worst_i = 0;
  for (size_t i = 0; i < n; ++i) {
    const double a = static_cast<double>(actual[i]), b = static_cast<double>(expected[i]);
    const double excess = std::abs(a - b) - (abs_tol + rel_tol * std::abs(b));
    if (!(excess <= 0) && (worst < 0 || excess > worst || std::isnan(excess))) {
      worst = std::isnan(excess) ? 1e300 : excess;
      worst_i = i;
    }
  }
  if (worst < 0) return ::testing::AssertionSuccess();
  std::ostringstream msg;
  msg << "element " << worst_i << ": actual " << actual[worst_i] << ", expected "
      << expected[worst_i] << " (abs_tol " << abs_tol << ", rel_tol " << rel_tol << ")";
  return ::testing::AssertionFailure() << msg.str();
}

}  // namespace amorph::testing
