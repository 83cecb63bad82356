// NerveNet in the trainer (nervenet.h): its forward against the runtime's (the file it exports,
// run by Session::act), and its backward against central finite differences in double
// precision, on every graph kind, actor and critic; the errors.
#include "amorph/nn/nervenet.h"

#include <gtest/gtest.h>

#include <random>
#include <stdexcept>
#include <vector>

#include "amorph/nn/model.h"
#include "amorph/session.h"
#include "support/random_policy.h"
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

TEST(NerveNetModel, ForwardEqualsTheRuntimeOnTheExportedFile) {
  for (GraphKind g : kAllGraphKinds)
    for (bool critic : {false, true}) {
      const NetworkConfig c = amorph::testing::small_nervenet_config(g, critic);
      auto model = make_train_model(c);
      std::vector<float> params(model->layout().param_floats);
      std::mt19937_64 rng(3);
      model->init_reference(params.data(), rng);
      auto bytes = export_policy(model->layout(), params.data(), {});
      LoadResult loaded = Policy::load_buffer(bytes.data(), bytes.size());
      ASSERT_TRUE(loaded.ok()) << loaded.message;
      auto session = Session::create(loaded.policy, 9);
      auto bound = model->bind(params.data());
      auto ws = model->workspace(3, 9);
      for (const std::vector<int>& tree :
           {std::vector<int>{-1, 0, 1, 2, 0, 4, 5}, std::vector<int>{-1, 0, 0, 2}, std::vector<int>{-1}}) {
        const int L = static_cast<int>(tree.size()), B = 3, F = c.features_per_token;
        auto tokens = amorph::testing::random_tokens(B * L, F, 7 + L);
        model->forward(*ws, *bound, tokens.data(), tree.data(), B, L);
        for (int b = 0; b < B; ++b) {
          std::vector<float> out(static_cast<size_t>(L));
          ASSERT_EQ(session.session->act(tokens.data() + b * L * F, tree.data(), L, out.data()),
                    ActStatus::kOk);
          EXPECT_TRUE(all_close(ws->output() + b * L, out, out.size(), 1e-5, 1e-5))
              << to_string(g) << (critic ? " critic" : " actor") << ", sample " << b;
        }
      }
    }
}

void check_gradients(const NetworkConfig& c, const std::vector<int>& tree, int B) {
  const ModelLayout layout = make_layout(c);
  const int L = static_cast<int>(tree.size()), N = B * L, O = c.outputs_per_token;
  std::mt19937_64 rng(13);
  Vec params(layout.param_floats, 0.0), grads(layout.param_floats, 0.0);
  nervenet_init_reference(params.data(), layout, rng);
  for (double& v : params) v *= 2;
  NerveNetParams<double> p = bind_nervenet(layout, params.data());
  NerveNetParams<double> g = bind_nervenet(layout, grads.data());
  NerveNetWorkspace<double> ws(layout, B, L);
  Vec x = normal_vector(static_cast<size_t>(N) * c.features_per_token, rng);
  Vec R = normal_vector(static_cast<size_t>(N) * O, rng);
  Vec dx(x.size(), 0.0);
  nervenet_forward<double>(ws, layout, p, x.data(), tree.data(), B, L);
  nervenet_backward<double>(dx.data(), &g, ws, R.data(), layout, p);
  Vec dx_only(x.size(), 0.0);
  nervenet_backward<double>(dx_only.data(), nullptr, ws, R.data(), layout, p);
  EXPECT_TRUE(all_close(dx_only, dx, dx.size(), 1e-14, 1e-12));
  auto loss = [&] {
    nervenet_forward<double>(ws, layout, p, x.data(), tree.data(), B, L);
    return dot(ws.output, R.data(), R.size());
  };
  std::vector<Probe> probes = {{"input", x.data(), dx.data(), x.size()}};
  for (const TensorSlot& s : layout.tensors)
    probes.push_back({s.name, params.data() + s.offset, grads.data() + s.offset, s.count});
  expect_gradients_match(probes, loss, 1e-7, 1e-5, 1e-6);
}

TEST(NerveNetModel, GradientsMatchFiniteDifferencesOnEveryGraph) {
  for (GraphKind g : kAllGraphKinds)
    for (bool critic : {false, true}) {
      SCOPED_TRACE(std::string(to_string(g)) + (critic ? " critic" : " actor"));
      NetworkConfig c = amorph::testing::small_nervenet_config(g, critic);
      c.as<NerveNetConfig>()->hidden_dim = 5;
      c.as<NerveNetConfig>()->mlp_hidden = {4};
      check_gradients(c, {-1, 0, 1, 0, 3}, 2);
    }
  // No hidden layers, two of them, no propagation at all, one limb.
  NetworkConfig c = amorph::testing::small_nervenet_config(GraphKind::kMorphology);
  c.as<NerveNetConfig>()->hidden_dim = 4;
  c.as<NerveNetConfig>()->mlp_hidden = {};
  check_gradients(c, {-1, 0, 0}, 2);
  c.as<NerveNetConfig>()->mlp_hidden = {3, 5};
  check_gradients(c, {-1, 0, 1}, 1);
  c.as<NerveNetConfig>()->propagation_steps = 0;
  check_gradients(c, {-1, 0}, 2);
  c.as<NerveNetConfig>()->propagation_steps = 3;
  check_gradients(c, {-1}, 2);
}

TEST(NerveNetModel, RefusesWhatItCannotRun) {
  const ModelLayout layout = make_layout(amorph::testing::small_nervenet_config(GraphKind::kMorphology));
  std::vector<float> params(layout.param_floats, 0.1f);
  NerveNetParams<float> p = bind_nervenet(layout, params.data());
  NerveNetWorkspace<float> ws(layout, 1, 4);
  std::vector<float> x(4 * 19, 0.1f);
  const std::vector<int> broken = {-1, 2, 0};
  EXPECT_THROW(nervenet_forward<float>(ws, layout, p, x.data(), broken.data(), 1, 3),
               std::invalid_argument);
  EXPECT_THROW(nervenet_forward<float>(ws, layout, p, x.data(), nullptr, 1, 3),
               std::invalid_argument);
  EXPECT_THROW(nervenet_forward<float>(ws, layout, p, x.data(), broken.data(), 1, 5),
               std::invalid_argument);
}

}  // namespace
}  // namespace amorph::nn
