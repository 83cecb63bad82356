// Adam, gradient clipping and Polyak averaging (optim.h) against hand computations in double;
// PyTorch itself is compared in torch_parity_test.cpp.
#include "amorph/nn/optim.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace amorph::nn {
namespace {

TEST(Adam, MatchesTheAlgorithmInDouble) {
  const size_t n = 64;
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<double> p(n), m(n, 0.0), v(n, 0.0);
  AlignedBuffer<float> pf(n), grad(n);
  for (size_t i = 0; i < n; ++i) pf[i] = static_cast<float>(p[i] = g(rng));
  AdamState state(n);
  const AdamConfig c{3e-3, 0.8, 0.99, 1e-6};
  for (int t = 1; t <= 4; ++t) {
    for (size_t i = 0; i < n; ++i) grad[i] = static_cast<float>(g(rng) * (i % 3 == 0 ? 1e-7 : 1));
    adam_step(pf.data(), grad.data(), state, c, n);
    for (size_t i = 0; i < n; ++i) {
      m[i] = c.beta1 * m[i] + (1 - c.beta1) * grad[i];
      v[i] = c.beta2 * v[i] + (1 - c.beta2) * grad[i] * grad[i];
      const double mhat = m[i] / (1 - std::pow(c.beta1, t));
      const double vhat = v[i] / (1 - std::pow(c.beta2, t));
      p[i] -= c.lr * mhat / (std::sqrt(vhat) + c.eps);
    }
    EXPECT_EQ(state.step, t);
    for (size_t i = 0; i < n; ++i) ASSERT_NEAR(pf[i], p[i], 1e-6) << "step " << t << " i " << i;
  }
}

TEST(Adam, RangesSplitOneStep) {
  // Two halves with one adam_begin_step equal one whole step.
  const size_t n = 37;
  AlignedBuffer<float> a(n), b(n), grad(n);
  for (size_t i = 0; i < n; ++i) a[i] = b[i] = 0.1f * i, grad[i] = std::sin(i + 1.0f);
  AdamState sa(n), sb(n);
  adam_step(a.data(), grad.data(), sa, AdamConfig{1e-2}, n);
  const AdamStep s = adam_begin_step(sb, AdamConfig{1e-2});
  adam_update(b.data(), grad.data(), sb, s, 20, n);
  adam_update(b.data(), grad.data(), sb, s, 0, 20);
  for (size_t i = 0; i < n; ++i) EXPECT_EQ(a[i], b[i]);
}

TEST(Clip, ScalesToTheMaxNormOnlyWhenAbove) {
  std::vector<float> g = {3.0f, 4.0f};  // norm 5
  EXPECT_NEAR(clip_grad_norm(g.data(), 2, 1.0), 5.0, 1e-12);
  // clip_grad_norm_: factor max_norm / (norm + 1e-6).
  EXPECT_NEAR(g[0], 3.0 / (5.0 + 1e-6), 1e-7);
  EXPECT_NEAR(g[1], 4.0 / (5.0 + 1e-6), 1e-7);
  std::vector<float> small = {0.03f, 0.04f};
  EXPECT_NEAR(clip_grad_norm(small.data(), 2, 0.1), 0.05, 1e-8);
  EXPECT_EQ(small[0], 0.03f);
  EXPECT_EQ(small[1], 0.04f);
  EXPECT_FLOAT_EQ(clip_coefficient(0.2, 0.1), static_cast<float>(0.1 / (0.2 + 1e-6)));
  EXPECT_EQ(clip_coefficient(0.05, 0.1), 1.0f);
}

TEST(Clip, SumOfSquaresOfRangesAddsUp) {
  std::vector<float> g(1001);
  double expect = 0;
  for (size_t i = 0; i < g.size(); ++i) {
    g[i] = std::cos(0.1f * i);
    expect += static_cast<double>(g[i]) * g[i];
  }
  EXPECT_NEAR(sum_of_squares(g.data(), 0, 1001), expect, 1e-9);
  EXPECT_NEAR(sum_of_squares(g.data(), 0, 333) + sum_of_squares(g.data(), 333, 1001), expect,
              1e-9);
}

TEST(Polyak, MovesTargetsTowardsSources) {
  std::vector<float> target = {1.0f, -2.0f, 0.0f}, source = {2.0f, 2.0f, 1.0f};
  polyak_update(target.data(), source.data(), 0.25, 0, 3);
  EXPECT_FLOAT_EQ(target[0], 1.25f);
  EXPECT_FLOAT_EQ(target[1], -1.0f);
  EXPECT_FLOAT_EQ(target[2], 0.25f);
  polyak_update(target.data(), source.data(), 1.0, 1, 2);  // only element 1
  EXPECT_FLOAT_EQ(target[0], 1.25f);
  EXPECT_FLOAT_EQ(target[1], 2.0f);
}

}  // namespace
}  // namespace amorph::nn
