// Each op of trainer/nn/include/amorph/nn/ops.h alone: the forward against a direct computation
// from the definition, the backward against central finite differences in double precision, for
// several shapes including one limb.
#include "amorph/nn/ops.h"

#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "support/tolerance.h"
#include "trainer/gradcheck.h"

namespace amorph::nn {
namespace {

using testing::all_close;
using testing::dot;
using testing::expect_gradients_match;
using testing::normal_vector;
using testing::Probe;
using Vec = std::vector<double>;

TEST(GradCheck, CatchesAWrongGradient) {
  // The checker itself must fail on a gradient that is 1% off, or the tests below prove nothing.
  Vec x = {0.3, -1.2, 2.0};
  Vec wrong = {2 * 0.3 * 1.01, 2 * -1.2, 2 * 2.0};  // d/dx sum(x²), first element 1% off
  auto loss = [&] { return dot(x.data(), x.data(), 3); };
  EXPECT_NONFATAL_FAILURE(expect_gradients_match({{"x", x.data(), wrong.data(), 3}}, loss),
                          "gradient of x");
}

struct LinearShape {
  int N, C, OC;
};

class LinearTest : public ::testing::TestWithParam<LinearShape> {};

TEST_P(LinearTest, ForwardMatchesDefinition) {
  const auto [N, C, OC] = GetParam();
  std::mt19937_64 rng(1);
  Vec x = normal_vector(N * C, rng), w = normal_vector(OC * C, rng), b = normal_vector(OC, rng);
  Vec r = normal_vector(N * OC, rng);
  Vec y(N * OC), y_res(N * OC), expect(N * OC);
  linear_forward<double>(y.data(), x.data(), w.data(), b.data(), nullptr, N, C, OC);
  linear_forward<double>(y_res.data(), x.data(), w.data(), b.data(), r.data(), N, C, OC);
  for (int i = 0; i < N; ++i)
    for (int o = 0; o < OC; ++o) {
      double z = b[o];
      for (int c = 0; c < C; ++c) z += x[i * C + c] * w[o * C + c];
      expect[i * OC + o] = z;
    }
  EXPECT_TRUE(all_close(y, expect, y.size(), 1e-12, 1e-12));
  for (size_t i = 0; i < expect.size(); ++i) expect[i] += r[i];
  EXPECT_TRUE(all_close(y_res, expect, y.size(), 1e-12, 1e-12));
  // In-place residual: out == residual.
  linear_forward<double>(r.data(), x.data(), w.data(), b.data(), r.data(), N, C, OC);
  EXPECT_TRUE(all_close(r, expect, r.size(), 1e-12, 1e-12));
}

TEST_P(LinearTest, BackwardMatchesFiniteDifferences) {
  const auto [N, C, OC] = GetParam();
  std::mt19937_64 rng(2);
  Vec x = normal_vector(N * C, rng), w = normal_vector(OC * C, rng), b = normal_vector(OC, rng);
  Vec R = normal_vector(N * OC, rng), y(N * OC);
  // Gradients start nonzero: backward must add into them.
  Vec dx = normal_vector(N * C, rng), dw = normal_vector(OC * C, rng), db = normal_vector(OC, rng);
  const Vec dx0 = dx, dw0 = dw, db0 = db;
  linear_backward<double>(dx.data(), dw.data(), db.data(), R.data(), x.data(), w.data(), N, C, OC);
  for (size_t i = 0; i < dx.size(); ++i) dx[i] -= dx0[i];
  for (size_t i = 0; i < dw.size(); ++i) dw[i] -= dw0[i];
  for (size_t i = 0; i < db.size(); ++i) db[i] -= db0[i];
  auto loss = [&] {
    linear_forward<double>(y.data(), x.data(), w.data(), b.data(), nullptr, N, C, OC);
    return dot(y.data(), R.data(), y.size());
  };
  expect_gradients_match({{"inp", x.data(), dx.data(), dx.size()},
                          {"weight", w.data(), dw.data(), dw.size()},
                          {"bias", b.data(), db.data(), db.size()}},
                         loss);
  // Null gradients are skipped, the others unchanged.
  Vec dx2(N * C, 0.0);
  linear_backward<double>(dx2.data(), nullptr, nullptr, R.data(), x.data(), w.data(), N, C, OC);
  EXPECT_TRUE(all_close(dx2, dx, dx.size(), 1e-12, 1e-12));
  // kOverwrite replaces whatever dinp held.
  Vec dx3 = normal_vector(N * C, rng);
  linear_backward<double>(dx3.data(), nullptr, nullptr, R.data(), x.data(), w.data(), N, C, OC,
                          GradMode::kOverwrite);
  EXPECT_TRUE(all_close(dx3, dx, dx.size(), 1e-12, 1e-12));
}

INSTANTIATE_TEST_SUITE_P(Shapes, LinearTest,
                         ::testing::Values(LinearShape{1, 1, 1}, LinearShape{7, 5, 3},
                                           LinearShape{12, 19, 8}, LinearShape{4, 3, 1}));

struct NormShape {
  int N, C;
};

class LayerNormTest : public ::testing::TestWithParam<NormShape> {};

TEST_P(LayerNormTest, ForwardMatchesDefinition) {
  const auto [N, C] = GetParam();
  std::mt19937_64 rng(3);
  Vec x = normal_vector(N * C, rng, 2.0), w = normal_vector(C, rng), b = normal_vector(C, rng);
  for (double& v : x) v += 3.0;  // a mean far from zero
  Vec y(N * C), mean(N), rstd(N), expect(N * C);
  const double eps = 1e-5;
  layernorm_forward<double>(y.data(), mean.data(), rstd.data(), x.data(), w.data(), b.data(), N,
                            C, eps);
  for (int i = 0; i < N; ++i) {
    double m = 0, v = 0;
    for (int c = 0; c < C; ++c) m += x[i * C + c] / C;
    for (int c = 0; c < C; ++c) v += (x[i * C + c] - m) * (x[i * C + c] - m) / C;
    for (int c = 0; c < C; ++c)
      expect[i * C + c] = (x[i * C + c] - m) / std::sqrt(v + eps) * w[c] + b[c];
  }
  EXPECT_TRUE(all_close(y, expect, y.size(), 1e-12, 1e-12));
}

TEST_P(LayerNormTest, BackwardMatchesFiniteDifferences) {
  const auto [N, C] = GetParam();
  std::mt19937_64 rng(4);
  Vec x = normal_vector(N * C, rng), w = normal_vector(C, rng), b = normal_vector(C, rng);
  Vec R = normal_vector(N * C, rng), y(N * C), mean(N), rstd(N);
  Vec dx(N * C), dw(C), db(C);
  layernorm_forward<double>(y.data(), mean.data(), rstd.data(), x.data(), w.data(), b.data(), N,
                            C, 1e-5);
  layernorm_backward<double>(dx.data(), dw.data(), db.data(), R.data(), x.data(), w.data(),
                             mean.data(), rstd.data(), N, C);
  auto loss = [&] {
    layernorm_forward<double>(y.data(), mean.data(), rstd.data(), x.data(), w.data(), b.data(),
                              N, C, 1e-5);
    return dot(y.data(), R.data(), y.size());
  };
  expect_gradients_match({{"inp", x.data(), dx.data(), dx.size()},
                          {"weight", w.data(), dw.data(), dw.size()},
                          {"bias", b.data(), db.data(), db.size()}},
                         loss);
  // kOverwrite replaces whatever dinp held.
  Vec dx2 = normal_vector(N * C, rng);
  layernorm_forward<double>(y.data(), mean.data(), rstd.data(), x.data(), w.data(), b.data(), N,
                            C, 1e-5);
  layernorm_backward<double>(dx2.data(), nullptr, nullptr, R.data(), x.data(), w.data(),
                             mean.data(), rstd.data(), N, C, GradMode::kOverwrite);
  EXPECT_TRUE(all_close(dx2, dx, dx.size(), 1e-12, 1e-12));
}

INSTANTIATE_TEST_SUITE_P(Shapes, LayerNormTest,
                         ::testing::Values(NormShape{1, 2}, NormShape{5, 8}, NormShape{3, 33}));

struct AttentionShape {
  int B, L, D, H;
};

class AttentionTest : public ::testing::TestWithParam<AttentionShape> {};

TEST_P(AttentionTest, ForwardMatchesDefinition) {
  const auto [B, L, D, H] = GetParam();
  const int N = B * L, hs = D / H;
  std::mt19937_64 rng(5);
  Vec qkv = normal_vector(N * 3 * D, rng), out(N * D), probs(B * H * L * L), expect(N * D);
  attention_forward<double>(out.data(), probs.data(), qkv.data(), B, L, D, H);
  Vec expect_probs(B * H * L * L);
  for (int b = 0; b < B; ++b)
    for (int h = 0; h < H; ++h)
      for (int i = 0; i < L; ++i) {
        std::vector<double> s(L);
        double mx = -1e300, sum = 0;
        for (int j = 0; j < L; ++j) {
          double z = 0;
          for (int k = 0; k < hs; ++k)
            z += qkv[(b * L + i) * 3 * D + h * hs + k] * qkv[(b * L + j) * 3 * D + D + h * hs + k];
          s[j] = z / std::sqrt(static_cast<double>(hs));
          mx = std::max(mx, s[j]);
        }
        for (int j = 0; j < L; ++j) sum += s[j] = std::exp(s[j] - mx);
        for (int j = 0; j < L; ++j) expect_probs[((b * H + h) * L + i) * L + j] = s[j] / sum;
        for (int k = 0; k < hs; ++k) {
          double z = 0;
          for (int j = 0; j < L; ++j)
            z += s[j] / sum * qkv[(b * L + j) * 3 * D + 2 * D + h * hs + k];
          expect[(b * L + i) * D + h * hs + k] = z;
        }
      }
  EXPECT_TRUE(all_close(out, expect, out.size(), 1e-12, 1e-12));
  EXPECT_TRUE(all_close(probs, expect_probs, probs.size(), 1e-12, 1e-12));
}

TEST_P(AttentionTest, BackwardMatchesFiniteDifferences) {
  const auto [B, L, D, H] = GetParam();
  const int N = B * L;
  std::mt19937_64 rng(6);
  Vec qkv = normal_vector(N * 3 * D, rng), R = normal_vector(N * D, rng);
  Vec out(N * D), probs(B * H * L * L), dqkv(N * 3 * D), scratch(L * L);
  attention_forward<double>(out.data(), probs.data(), qkv.data(), B, L, D, H);
  attention_backward<double>(dqkv.data(), scratch.data(), R.data(), qkv.data(), probs.data(), B,
                             L, D, H);
  auto loss = [&] {
    attention_forward<double>(out.data(), probs.data(), qkv.data(), B, L, D, H);
    return dot(out.data(), R.data(), out.size());
  };
  expect_gradients_match({{"qkv", qkv.data(), dqkv.data(), dqkv.size()}}, loss);
}

TEST(Attention, SamplesDoNotSeeEachOther) {
  for (const AttentionShape s : {AttentionShape{2, 3, 8, 2}, AttentionShape{3, 1, 6, 3},
                                 AttentionShape{2, 7, 12, 4}}) {
  const auto [B, L, D, H] = s;
  const int N = B * L;
  std::mt19937_64 rng(7);
  Vec qkv = normal_vector(N * 3 * D, rng), out2(N * D), probs(B * H * L * L);
  // Both runs write the same buffer: Eigen's small products round differently for differently
  // aligned destinations, and this test compares bits.
  attention_forward<double>(out2.data(), probs.data(), qkv.data(), B, L, D, H);
  const Vec out = out2;
  for (int i = L * 3 * D; i < N * 3 * D; ++i) qkv[i] += 1.0;  // change every sample but the first
  attention_forward<double>(out2.data(), probs.data(), qkv.data(), B, L, D, H);
  for (int i = 0; i < L * D; ++i) EXPECT_EQ(out[i], out2[i]) << i;
  int changed = 0;
  for (int i = L * D; i < N * D; ++i) changed += out[i] != out2[i];
  EXPECT_GT(changed, 0);
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, AttentionTest,
                         ::testing::Values(AttentionShape{2, 3, 8, 2}, AttentionShape{3, 1, 6, 3},
                                           AttentionShape{1, 5, 4, 1},
                                           AttentionShape{2, 7, 12, 4}));

TEST(Mha, BackwardMatchesFiniteDifferences) {
  for (const AttentionShape s : {AttentionShape{2, 4, 8, 2}, AttentionShape{3, 1, 6, 2}}) {
    const auto [B, L, D, H] = s;
    const int N = B * L;
    std::mt19937_64 rng(8);
    const double k = 1.0 / std::sqrt(D);
    Vec x = normal_vector(N * D, rng), R = normal_vector(N * D, rng);
    Vec wi = normal_vector(3 * D * D, rng, k), bi = normal_vector(3 * D, rng, k);
    Vec wo = normal_vector(D * D, rng, k), bo = normal_vector(D, rng, k);
    Vec qkv(N * 3 * D), probs(B * H * L * L), ctx(N * D), out(N * D);
    Vec dx(N * D), dwi(wi.size()), dbi(bi.size()), dwo(wo.size()), dbo(bo.size());
    Vec sdqkv(N * 3 * D), sdctx(N * D), sdprobs(L * L);
    MhaParams<double> p{wi.data(), bi.data(), wo.data(), bo.data()};
    MhaParams<double> g{dwi.data(), dbi.data(), dwo.data(), dbo.data()};
    MhaActivations<double> acts{qkv.data(), probs.data(), ctx.data()};
    MhaScratch<double> scratch{sdqkv.data(), sdctx.data(), sdprobs.data()};
    mha_forward<double>(out.data(), acts, x.data(), p, nullptr, B, L, D, H);
    mha_backward<double>(dx.data(), &g, scratch, R.data(), acts, x.data(), p, B, L, D, H);
    auto loss = [&] {
      mha_forward<double>(out.data(), acts, x.data(), p, nullptr, B, L, D, H);
      return dot(out.data(), R.data(), out.size());
    };
    expect_gradients_match({{"inp", x.data(), dx.data(), dx.size()},
                            {"in_proj_weight", wi.data(), dwi.data(), dwi.size()},
                            {"in_proj_bias", bi.data(), dbi.data(), dbi.size()},
                            {"out_proj_weight", wo.data(), dwo.data(), dwo.size()},
                            {"out_proj_bias", bo.data(), dbo.data(), dbo.size()}},
                           loss);
  }
}

TEST(Activations, ReluForwardAndBackward) {
  std::mt19937_64 rng(9);
  Vec x = normal_vector(50, rng), y(50), R = normal_vector(50, rng), dx(50);
  for (double& v : x)
    if (std::abs(v) < 1e-3) v = 0.5;  // keep finite differences away from the kink
  relu_forward<double>(y.data(), x.data(), 50);
  for (int i = 0; i < 50; ++i) EXPECT_EQ(y[i], std::max(x[i], 0.0));
  relu_backward<double>(dx.data(), R.data(), y.data(), 50);
  auto loss = [&] {
    relu_forward<double>(y.data(), x.data(), 50);
    return dot(y.data(), R.data(), 50);
  };
  expect_gradients_match({{"inp", x.data(), dx.data(), 50}}, loss);
}

TEST(Activations, ReluBackwardInPlaceEqualsAccumulating) {
  std::mt19937_64 rng(15);
  Vec x = normal_vector(30, rng), y(30), R = normal_vector(30, rng), dx(30, 0.0);
  relu_forward<double>(y.data(), x.data(), 30);
  relu_backward<double>(dx.data(), R.data(), y.data(), 30);
  relu_backward_inplace<double>(R.data(), y.data(), 30);
  EXPECT_EQ(R, dx);
}

TEST(Activations, TanhForwardAndBackward) {
  for (const double scale : {1.0, 2.5, -0.5}) {
    std::mt19937_64 rng(10);
    Vec x = normal_vector(40, rng, 2.0), y(40), R = normal_vector(40, rng), dx(40);
    tanh_forward<double>(y.data(), x.data(), 40, scale);
    for (int i = 0; i < 40; ++i) EXPECT_DOUBLE_EQ(y[i], scale * std::tanh(x[i]));
    tanh_backward<double>(dx.data(), R.data(), y.data(), 40, scale);
    auto loss = [&] {
      tanh_forward<double>(y.data(), x.data(), 40, scale);
      return dot(y.data(), R.data(), 40);
    };
    expect_gradients_match({{"inp", x.data(), dx.data(), 40}}, loss);
  }
}

TEST(Normalize, ForwardAndBackwardAsFNormalize) {
  // Rows of 6: random, tiny (below the 1e-12 floor: the forward only scales), and zero.
  std::mt19937_64 rng(12);
  Vec x = normal_vector(4 * 6, rng), y(x.size()), norm(4), R = normal_vector(x.size(), rng);
  for (int j = 0; j < 6; ++j) {
    x[2 * 6 + j] *= 1e-14;
    x[3 * 6 + j] = 0;
  }
  l2_normalize_forward<double>(y.data(), norm.data(), x.data(), 4, 6);
  for (int r = 0; r < 4; ++r) {
    double sum = 0;
    for (int j = 0; j < 6; ++j) sum += x[r * 6 + j] * x[r * 6 + j];
    const double n = std::max(std::sqrt(sum), 1e-12);
    EXPECT_DOUBLE_EQ(norm[r], n);
    for (int j = 0; j < 6; ++j) EXPECT_DOUBLE_EQ(y[r * 6 + j], x[r * 6 + j] / n);
  }
  Vec dx(x.size(), 0.0);
  l2_normalize_backward<double>(dx.data(), R.data(), y.data(), norm.data(), 4, 6);
  auto loss = [&] {
    l2_normalize_forward<double>(y.data(), norm.data(), x.data(), 4, 6);
    return dot(y.data(), R.data(), y.size());
  };
  // The first two rows against central differences (the others sit on the floor's kink).
  expect_gradients_match({{"inp", x.data(), dx.data(), 12}}, loss);
  // Below the floor the forward divides by the constant 1e-12.
  for (int j = 0; j < 6; ++j) EXPECT_DOUBLE_EQ(dx[3 * 6 + j], R[3 * 6 + j] / 1e-12);
}

TEST(Concat, ForwardAndBackward) {
  const int N = 4, CA = 3, CB = 2;
  std::mt19937_64 rng(11);
  Vec a = normal_vector(N * CA, rng), b = normal_vector(N * CB, rng), R = normal_vector(N * 5, rng);
  Vec out(N * 5), da(N * CA), db(N * CB);
  concat_forward<double>(out.data(), a.data(), b.data(), N, CA, CB);
  for (int i = 0; i < N; ++i) {
    for (int c = 0; c < CA; ++c) EXPECT_EQ(out[i * 5 + c], a[i * CA + c]);
    for (int c = 0; c < CB; ++c) EXPECT_EQ(out[i * 5 + CA + c], b[i * CB + c]);
  }
  concat_backward<double>(da.data(), db.data(), R.data(), N, CA, CB);
  auto loss = [&] {
    concat_forward<double>(out.data(), a.data(), b.data(), N, CA, CB);
    return dot(out.data(), R.data(), out.size());
  };
  expect_gradients_match(
      {{"a", a.data(), da.data(), da.size()}, {"b", b.data(), db.data(), db.size()}}, loss);
}

TEST(Losses, MseMatchesDefinitionAndSlicesAddUp) {
  std::mt19937_64 rng(12);
  Vec p = normal_vector(10, rng), t = normal_vector(10, rng), dp(10);
  double expect = 0;
  for (int i = 0; i < 10; ++i) expect += (p[i] - t[i]) * (p[i] - t[i]) / 10;
  EXPECT_NEAR(mse_loss_forward<double>(p.data(), t.data(), 10, 10), expect, 1e-14);
  // Two slices of a batch of 10 add up to the whole.
  EXPECT_NEAR(mse_loss_forward<double>(p.data(), t.data(), 4, 10) +
                  mse_loss_forward<double>(p.data() + 4, t.data() + 4, 6, 10),
              expect, 1e-14);
  mse_loss_backward<double>(dp.data(), p.data(), t.data(), 10, 10, 3.0);
  auto loss = [&] { return 3.0 * mse_loss_forward<double>(p.data(), t.data(), 10, 10); };
  expect_gradients_match({{"pred", p.data(), dp.data(), 10}}, loss);
}

TEST(Losses, NegativeMean) {
  std::mt19937_64 rng(13);
  Vec x = normal_vector(6, rng), dx(6);
  double sum = 0;
  for (double v : x) sum += v;
  EXPECT_NEAR(negative_mean_forward<double>(x.data(), 6, 6), -sum / 6, 1e-15);
  negative_mean_backward<double>(dx.data(), 6, 6);
  auto loss = [&] { return negative_mean_forward<double>(x.data(), 6, 6); };
  expect_gradients_match({{"x", x.data(), dx.data(), 6}}, loss);
}

TEST(Ops, FloatInstantiationAgreesWithDouble) {
  // The float path (training) runs the same code as the double path (checked above).
  const int B = 2, L = 5, D = 8, H = 2, N = B * L;
  std::mt19937_64 rng(14);
  Vec qkv = normal_vector(N * 3 * D, rng), out(N * D), probs(B * H * L * L);
  std::vector<float> qkvf(qkv.begin(), qkv.end()), outf(N * D), probsf(B * H * L * L);
  attention_forward<double>(out.data(), probs.data(), qkv.data(), B, L, D, H);
  attention_forward<float>(outf.data(), probsf.data(), qkvf.data(), B, L, D, H);
  EXPECT_TRUE(all_close(outf, out, out.size(), 1e-5, 1e-5));
}

}  // namespace
}  // namespace amorph::nn
