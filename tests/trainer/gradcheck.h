// Finite-difference gradient checks in double precision for the trainer's tests.
//
// The pattern: a scalar loss = sum(output * R) for a fixed random R (so dloss/doutput = R); the
// analytic gradients come from one backward with dout = R; every element of every probed
// tensor is then perturbed by ±h and the central difference compared with the analytic value.
#pragma once

#include <cmath>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "support/tolerance.h"

namespace amorph::testing {

// A tensor whose gradient is checked: its values (perturbed in place, then restored) and the
// analytic gradient computed for them.
struct Probe {
  std::string name;
  double* value;
  const double* grad;
  size_t n;
};

inline void fill_normal(double* x, size_t n, std::mt19937_64& rng, double scale = 1.0) {
  std::normal_distribution<double> g(0.0, scale);
  for (size_t i = 0; i < n; ++i) x[i] = g(rng);
}

inline std::vector<double> normal_vector(size_t n, std::mt19937_64& rng, double scale = 1.0) {
  std::vector<double> v(n);
  fill_normal(v.data(), n, rng, scale);
  return v;
}

// sum(a * b) over n values.
inline double dot(const double* a, const double* b, size_t n) {
  double s = 0;
  for (size_t i = 0; i < n; ++i) s += a[i] * b[i];
  return s;
}

// Compares each probe's analytic gradient with central differences of loss(). Tolerance:
// |analytic - numeric| <= abs_tol + rel_tol * |numeric|, per element.
inline void expect_gradients_match(const std::vector<Probe>& probes,
                                   const std::function<double()>& loss, double abs_tol = 1e-8,
                                   double rel_tol = 1e-6, double h = 1e-5) {
  for (const Probe& p : probes) {
    std::vector<double> numeric(p.n);
    for (size_t i = 0; i < p.n; ++i) {
      const double saved = p.value[i];
      p.value[i] = saved + h;
      const double up = loss();
      p.value[i] = saved - h;
      const double down = loss();
      p.value[i] = saved;
      numeric[i] = (up - down) / (2 * h);
    }
    EXPECT_TRUE(all_close(p.grad, numeric, p.n, abs_tol, rel_tol)) << "gradient of " << p.name;
  }
}

}  // namespace amorph::testing
