// The whole network (transformer.h, actor_critic.h): the double-precision forward against the
// independent reference model (tests/support/reference_model.h); one encoder layer and the whole
// actor and critic end to end against central finite differences, for every parameter and the
// inputs, over several shapes (one limb included); the reference initialisation; errors.
#include "amorph/nn/transformer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "amorph/nn/actor_critic.h"
#include "support/reference_model.h"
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

NetworkConfig small_config(bool pre_norm, bool final_norm, bool condition, bool tanh) {
  NetworkConfig c;
  c.features_per_token = 5;
  c.token_layout = "test-5";
  c.transformer().d_model = 8;
  c.transformer().heads = 2;
  c.transformer().ff_dim = 12;
  c.transformer().layers = 2;
  c.outputs_per_token = 1;
  c.transformer().encoder_scale = std::sqrt(8.0f);
  c.transformer().norm_placement = pre_norm ? NormPlacement::kPreNorm : NormPlacement::kPostNorm;
  c.transformer().final_norm = final_norm;
  c.transformer().condition_decoder = condition;
  c.output_squash = tanh ? OutputSquash::kTanh : OutputSquash::kIdentity;
  c.output_scale = tanh ? 1.5f : 1.0f;
  return c;
}

// Reference initialisation plus noise, so that LayerNorm weights, zero biases and identical
// layers do not hide a wrong gradient.
Vec perturbed_params(const TransformerModel& model, uint64_t seed) {
  Vec p(model.param_floats);
  std::mt19937_64 rng(seed);
  init_reference<double>(p.data(), model, rng);
  std::normal_distribution<double> g(0.0, 0.1);
  for (const TensorSlot& s : model.tensors)
    for (size_t i = 0; i < s.count; ++i) p[s.offset + i] += g(rng);
  return p;
}

std::vector<TensorData> as_tensor_data(const TransformerModel& model, const Vec& params) {
  std::vector<float> f(params.begin(), params.end());
  return export_tensors(model, f.data());
}

struct ConfigCase {
  const char* name;
  NetworkConfig config;
};

class ForwardTest : public ::testing::TestWithParam<ConfigCase> {};

TEST_P(ForwardTest, MatchesReferenceModelInDouble) {
  const TransformerModel model = make_model(GetParam().config);
  const NetworkConfig& c = model.config;
  // The reference model reads float tensors: round the parameters to float first.
  Vec params = perturbed_params(model, 1);
  for (double& v : params) v = static_cast<float>(v);
  TransformerParams<double> p = bind_params(model, params.data());
  testing::ReferenceModel reference(c, as_tensor_data(model, params));
  for (const auto& [B, L] : {std::pair{1, 1}, std::pair{3, 1}, std::pair{2, 4}, std::pair{4, 7}}) {
    TransformerWorkspace<double> ws(model, 4, 7);
    std::mt19937_64 rng(B * 100 + L);
    Vec tokens = normal_vector(static_cast<size_t>(B) * L * c.features_per_token, rng);
    transformer_forward<double>(ws, model, p, tokens.data(), B, L);
    for (int b = 0; b < B; ++b) {
      testing::Matrix in(L, std::vector<double>(c.features_per_token));
      for (int i = 0; i < L; ++i)
        for (int f = 0; f < c.features_per_token; ++f)
          in[i][f] = tokens[(static_cast<size_t>(b) * L + i) * c.features_per_token + f];
      const testing::Matrix expect = reference.forward(in);
      for (int i = 0; i < L; ++i)
        for (int o = 0; o < c.outputs_per_token; ++o)
          EXPECT_NEAR(ws.output[(b * L + i) * c.outputs_per_token + o], expect[i][o], 1e-9)
              << "B " << B << " L " << L << " sample " << b << " limb " << i;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    Configs, ForwardTest,
    ::testing::Values(ConfigCase{"post_final_cond_tanh", small_config(false, true, true, true)},
                      ConfigCase{"post_plain_identity", small_config(false, false, false, false)},
                      ConfigCase{"pre_final_cond_identity", small_config(true, true, true, false)},
                      ConfigCase{"pre_plain_tanh", small_config(true, false, false, true)},
                      ConfigCase{"paper_actor", paper_actor_config()},
                      ConfigCase{"paper_critic", critic_config(paper_actor_config())}),
    [](const ::testing::TestParamInfo<ConfigCase>& info) { return std::string(info.param.name); });

TEST(EncoderLayer, BackwardMatchesFiniteDifferences) {
  for (const bool pre_norm : {false, true})
    for (const auto& [B, L] : {std::pair{2, 3}, std::pair{3, 1}}) {
      const NetworkConfig c = small_config(pre_norm, false, false, false);
      const TransformerModel model = make_model(c);
      Vec params = perturbed_params(model, 2), grads(model.param_floats, 0.0);
      TransformerParams<double> p = bind_params(model, params.data());
      TransformerParams<double> g = bind_params(model, grads.data());
      TransformerWorkspace<double> ws(model, B, L);
      const TransformerConfig& t = c.transformer();
      const EncoderLayerDims dims{B, L, t.d_model, t.heads, t.ff_dim, pre_norm, t.layer_norm_eps};
      const int N = B * L;
      std::mt19937_64 rng(3);
      Vec x = normal_vector(static_cast<size_t>(N) * c.transformer().d_model, rng);
      Vec R = normal_vector(x.size(), rng), dx(x.size(), 0.0);
      const EncoderLayerActivations<double>& acts = ws.layers[0];
      encoder_layer_forward<double>(acts, x.data(), p.layers[0], dims);
      encoder_layer_backward<double>(dx.data(), &g.layers[0], ws.scratch, R.data(), acts, x.data(),
                                     p.layers[0], dims);
      auto loss = [&] {
        encoder_layer_forward<double>(acts, x.data(), p.layers[0], dims);
        return dot(encoder_layer_output(acts, pre_norm), R.data(), R.size());
      };
      std::vector<Probe> probes = {{"inp", x.data(), dx.data(), dx.size()}};
      for (const TensorSlot& s : model.tensors)
        if (s.name.rfind("layers.0.", 0) == 0)
          probes.push_back({s.name, params.data() + s.offset, grads.data() + s.offset, s.count});
      SCOPED_TRACE(pre_norm ? "pre-norm" : "post-norm");
      expect_gradients_match(probes, loss);
      // kOverwrite writes the same input gradient over whatever dinp held.
      encoder_layer_forward<double>(acts, x.data(), p.layers[0], dims);
      Vec dx_over = normal_vector(x.size(), rng);
      encoder_layer_backward<double>(dx_over.data(), nullptr, ws.scratch, R.data(), acts,
                                     x.data(), p.layers[0], dims, GradMode::kOverwrite);
      EXPECT_TRUE(all_close(dx_over, dx, dx.size(), 1e-12, 1e-10));
    }
}

// Every parameter tensor and the tokens of a whole network, against finite differences.
void check_network_gradients(const NetworkConfig& c, int B, int L) {
  const TransformerModel model = make_model(c);
  Vec params = perturbed_params(model, 4), grads(model.param_floats, 0.0);
  TransformerParams<double> p = bind_params(model, params.data());
  TransformerParams<double> g = bind_params(model, grads.data());
  TransformerWorkspace<double> ws(model, B, L);
  const int N = B * L, O = c.outputs_per_token;
  std::mt19937_64 rng(5);
  Vec tokens = normal_vector(static_cast<size_t>(N) * c.features_per_token, rng);
  Vec R = normal_vector(static_cast<size_t>(N) * O, rng);
  Vec dtokens(tokens.size(), 0.0);
  transformer_forward<double>(ws, model, p, tokens.data(), B, L);
  transformer_backward<double>(dtokens.data(), &g, ws, R.data(), model, p);
  // The same backward without parameter gradients gives the same input gradient.
  Vec dtokens_only(tokens.size(), 0.0);
  transformer_backward<double>(dtokens_only.data(), nullptr, ws, R.data(), model, p);
  EXPECT_TRUE(all_close(dtokens_only, dtokens, dtokens.size(), 1e-14, 1e-12));
  auto loss = [&] {
    transformer_forward<double>(ws, model, p, tokens.data(), B, L);
    return dot(ws.output, R.data(), R.size());
  };
  std::vector<Probe> probes = {{"tokens", tokens.data(), dtokens.data(), tokens.size()}};
  for (const TensorSlot& s : model.tensors)
    probes.push_back({s.name, params.data() + s.offset, grads.data() + s.offset, s.count});
  expect_gradients_match(probes, loss);
}

TEST(Network, ActorGradientsMatchFiniteDifferences) {
  for (const auto& [B, L] : {std::pair{2, 3}, std::pair{3, 1}, std::pair{1, 5}}) {
    SCOPED_TRACE("B " + std::to_string(B) + " L " + std::to_string(L));
    check_network_gradients(small_config(false, true, true, true), B, L);
  }
}

TEST(Network, OtherConfigurationsGradientsMatchFiniteDifferences) {
  check_network_gradients(small_config(true, true, true, true), 2, 3);
  check_network_gradients(small_config(false, false, false, false), 2, 2);
  check_network_gradients(small_config(true, false, true, false), 1, 1);
  NetworkConfig three_out = small_config(false, true, true, false);
  three_out.outputs_per_token = 3;
  three_out.transformer().heads = 4;
  check_network_gradients(three_out, 2, 3);
}

TEST(Network, CriticGradientsMatchFiniteDifferences) {
  // The critic as TD3 uses it: Q = critic(concat(state, action)); gradients for its parameters,
  // the state and the action (what the actor loss back-propagates through).
  const NetworkConfig actor = small_config(false, true, true, true);
  const TransformerModel critic = make_model(critic_config(actor));
  EXPECT_EQ(critic.config.features_per_token, actor.features_per_token + 1);
  EXPECT_EQ(critic.config.output_squash, OutputSquash::kIdentity);
  for (const auto& [B, L] : {std::pair{2, 3}, std::pair{2, 1}}) {
    SCOPED_TRACE("B " + std::to_string(B) + " L " + std::to_string(L));
    Vec params = perturbed_params(critic, 6), grads(critic.param_floats, 0.0);
    TransformerParams<double> p = bind_params(critic, params.data());
    TransformerParams<double> g = bind_params(critic, grads.data());
    TransformerWorkspace<double> ws(critic, B, L);
    const int N = B * L, S = actor.features_per_token;
    std::mt19937_64 rng(7);
    Vec state = normal_vector(static_cast<size_t>(N) * S, rng);
    Vec action = normal_vector(N, rng, 0.5), R = normal_vector(N, rng), daction(N, 0.0);
    critic_forward<double>(ws, critic, p, state.data(), action.data(), B, L);
    critic_backward<double>(daction.data(), &g, ws, R.data(), critic, p);
    // critic_backward leaves the whole input gradient (N x (S + 1)) in ws.dinput.
    Vec dstate(state.size());
    for (int i = 0; i < N; ++i)
      for (int f = 0; f < S; ++f) dstate[i * S + f] = ws.dinput[i * (S + 1) + f];
    auto loss = [&] {
      critic_forward<double>(ws, critic, p, state.data(), action.data(), B, L);
      return dot(ws.output, R.data(), R.size());
    };
    std::vector<Probe> probes = {{"action", action.data(), daction.data(), action.size()},
                                 {"state", state.data(), dstate.data(), state.size()}};
    for (const TensorSlot& s : critic.tensors)
      probes.push_back({s.name, params.data() + s.offset, grads.data() + s.offset, s.count});
    expect_gradients_match(probes, loss);
  }
}

TEST(Network, SamplesOfABatchAreIndependent) {
  // A batch of B samples gives each sample what it would get alone.
  const TransformerModel model = make_model(small_config(false, true, true, true));
  Vec params = perturbed_params(model, 8);
  TransformerParams<double> p = bind_params(model, params.data());
  const int B = 3, L = 4, F = model.config.features_per_token;
  std::mt19937_64 rng(9);
  Vec tokens = normal_vector(static_cast<size_t>(B) * L * F, rng);
  TransformerWorkspace<double> batch(model, B, L), single(model, 1, L);
  transformer_forward<double>(batch, model, p, tokens.data(), B, L);
  for (int b = 0; b < B; ++b) {
    transformer_forward<double>(single, model, p, tokens.data() + b * L * F, 1, L);
    EXPECT_TRUE(all_close(batch.output + b * L, single.output, L, 1e-12, 1e-12)) << b;
  }
}

TEST(Init, PaperParameterCountsMatchFacts) {
  // docs/reference.md §1.4: actor 400,404 parameters, each critic 400,533.
  EXPECT_EQ(make_model(paper_actor_config()).parameter_count, 400404);
  EXPECT_EQ(make_model(critic_config(paper_actor_config())).parameter_count, 400533);
  EXPECT_EQ(make_model(paper_actor_config()).parameter_count,
            paper_actor_config().parameter_count());
}

TEST(Init, FollowsThePyTorchDefaultsOfTheReference) {
  const TransformerModel model = make_model(paper_actor_config());
  std::vector<float> p(model.param_floats);
  std::mt19937_64 rng(10);
  init_reference<float>(p.data(), model, rng);
  const double D = 128, F = 19, FF = 256;
  struct Expect {
    const char* name;
    double bound;  // U(-bound, bound); 0: constant `value`
    double value;
  };
  const Expect expect[] = {
      {"encoder.weight", 0.1, 0},
      {"encoder.bias", 1 / std::sqrt(F), 0},
      {"layers.0.in_proj_weight", std::sqrt(6 / (D + 3 * D)), 0},
      {"layers.0.in_proj_bias", 0, 0},
      {"layers.0.out_proj_weight", 1 / std::sqrt(D), 0},
      {"layers.0.out_proj_bias", 0, 0},
      {"layers.0.linear1_weight", 1 / std::sqrt(D), 0},
      {"layers.0.linear1_bias", 1 / std::sqrt(D), 0},
      {"layers.0.linear2_weight", 1 / std::sqrt(FF), 0},
      {"layers.0.linear2_bias", 1 / std::sqrt(FF), 0},
      {"layers.0.norm1_weight", 0, 1},
      {"layers.0.norm1_bias", 0, 0},
      {"layers.0.norm2_weight", 0, 1},
      {"final_norm.weight", 0, 1},
      {"final_norm.bias", 0, 0},
      {"decoder.weight", 0.1, 0},
      {"decoder.bias", 0, 0},
  };
  for (const Expect& e : expect) {
    const TensorSlot& s = model.slot(e.name);
    double max_abs = 0, mean = 0;
    for (size_t i = 0; i < s.count; ++i) {
      const double v = p[s.offset + i];
      if (e.bound == 0) {
        ASSERT_EQ(v, e.value) << e.name << "[" << i << "]";
        continue;
      }
      ASSERT_LE(std::abs(v), static_cast<float>(e.bound)) << e.name << "[" << i << "]";
      max_abs = std::max(max_abs, std::abs(v));
      mean += v / s.count;
    }
    if (e.bound > 0) {
      // A uniform sample of >= 19 values reaches most of its range and centres near zero.
      EXPECT_GT(max_abs, (s.count >= 1000 ? 0.99 : 0.7) * e.bound) << e.name;
      EXPECT_LT(std::abs(mean), 4 * e.bound / std::sqrt(3.0 * s.count)) << e.name;
    }
  }
  // nn.TransformerEncoder deep-copies its layer: all layers start identical.
  for (const TensorSlot& s : model.tensors)
    if (s.name.rfind("layers.0.", 0) == 0)
      for (int l = 1; l < 3; ++l) {
        const TensorSlot& other =
            model.slot("layers." + std::to_string(l) + "." + s.name.substr(9));
        for (size_t i = 0; i < s.count; ++i)
          ASSERT_EQ(p[s.offset + i], p[other.offset + i]) << other.name;
      }
}

TEST(Init, IsSeeded) {
  const TransformerModel model = make_model(small_config(false, true, true, true));
  std::vector<float> a(model.param_floats), b(model.param_floats), c(model.param_floats);
  std::mt19937_64 r1(42), r2(42), r3(43);
  init_reference<float>(a.data(), model, r1);
  init_reference<float>(b.data(), model, r2);
  init_reference<float>(c.data(), model, r3);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
}

TEST(Errors, BadConfigurationsAndSizesAreNamed) {
  NetworkConfig c = small_config(false, true, true, true);
  c.transformer().heads = 3;
  try {
    make_model(c);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("heads = 3"), std::string::npos) << e.what();
  }
  c = small_config(false, true, true, true);
  c.output_scale = 0;
  EXPECT_THROW(make_model(c), std::invalid_argument);
  c = small_config(false, true, true, true);
  c.transformer().layers = 0;
  EXPECT_THROW(make_model(c), std::invalid_argument);

  const TransformerModel model = make_model(small_config(false, true, true, true));
  EXPECT_THROW(TransformerWorkspace<float>(model, 0, 3), std::invalid_argument);
  TransformerWorkspace<float> ws(model, 2, 3);
  std::vector<float> params(model.param_floats), tokens(3 * 4 * 5);
  TransformerParams<float> p = bind_params(model, params.data());
  try {
    transformer_forward<float>(ws, model, p, tokens.data(), 3, 3);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("batch 3"), std::string::npos) << e.what();
  }
  EXPECT_THROW(transformer_forward<float>(ws, model, p, tokens.data(), 2, 4),
               std::invalid_argument);
  EXPECT_THROW(model.slot("layers.9.in_proj_weight"), std::invalid_argument);
  // Backward before any forward.
  std::vector<float> d(6);
  EXPECT_THROW(transformer_backward<float>(nullptr, nullptr, ws, d.data(), model, p),
               std::invalid_argument);
}

}  // namespace
}  // namespace amorph::nn
