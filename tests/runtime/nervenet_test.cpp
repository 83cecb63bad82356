// NerveNet in the runtime: Session::act against the edge-by-edge double-precision reference
// (tests/support/nervenet_reference.h) on every graph kind, actor and critic; batches mixing
// graphs; graphs made from the limb count; the file's settings and their range checks.
#include <gtest/gtest.h>

#include "amorph/body_graph.h"
#include "amorph/policy_writer.h"
#include "amorph/session.h"
#include "support/nervenet_reference.h"
#include "support/random_policy.h"
#include "support/tolerance.h"

namespace amorph {
namespace {

using testing::all_close;
using testing::small_nervenet_config;

struct Net {
  NetworkConfig config;
  std::vector<TensorData> tensors;
  std::shared_ptr<const Policy> policy;
};

Net make_net(const NetworkConfig& c, uint32_t seed) {
  Net net{c, testing::random_tensors(c, seed), nullptr};
  auto bytes = serialize_policy(c, {}, net.tensors);
  LoadResult r = Policy::load_buffer(bytes.data(), bytes.size());
  EXPECT_TRUE(r.ok()) << r.message;
  net.policy = r.policy;
  return net;
}

std::vector<double> reference(const Net& net, const std::vector<float>& tokens,
                              const std::vector<int>& tree) {
  const int n = static_cast<int>(tree.size()), F = net.config.features_per_token;
  std::vector<std::vector<double>> rows(n);
  for (int i = 0; i < n; ++i)
    rows[i].assign(tokens.begin() + i * F, tokens.begin() + (i + 1) * F);
  std::vector<double> flat;
  for (const auto& row : testing::NerveNetReference(net.config, net.tensors).forward(rows, tree))
    flat.insert(flat.end(), row.begin(), row.end());
  return flat;
}

const std::vector<std::vector<int>>& trees() {
  static const std::vector<std::vector<int>> t = {
      {-1, 0, 1, 2, 0, 4, 5}, {-1, 0, 1, 0, 3, 0, 5, 6, 6, 0, 9}, {-1, 0}, {-1}};
  return t;
}

TEST(NerveNet, MatchesTheEdgeByEdgeReferenceOnEveryGraph) {
  for (GraphKind g : kAllGraphKinds)
    for (bool critic : {false, true}) {
      Net net = make_net(small_nervenet_config(g, critic), 3);
      auto s = Session::create(net.policy, 11);
      ASSERT_TRUE(s.ok()) << s.message;
      for (const std::vector<int>& tree : trees()) {
        const int n = static_cast<int>(tree.size());
        auto tokens = testing::random_tokens(n, net.config.features_per_token, 5 + n);
        std::vector<float> out(static_cast<size_t>(n));
        ASSERT_EQ(s.session->act(tokens.data(), tree.data(), n, out.data()), ActStatus::kOk);
        const auto expected = reference(net, tokens, tree);
        EXPECT_TRUE(all_close(out, expected, expected.size(), 1e-5, 1e-5))
            << to_string(g) << (critic ? " critic, " : " actor, ") << n << " limbs";
      }
    }
}

TEST(NerveNet, TheGraphChangesTheActionsAndABatchEqualsOneCallPerRobot) {
  const std::vector<int>& walker = trees()[0];
  std::vector<std::vector<float>> by_graph;
  for (GraphKind g : kAllGraphKinds) {
    Net net = make_net(small_nervenet_config(g), 9);
    auto s = Session::create(net.policy, 11, 4);
    auto tokens = testing::random_tokens(7, 19, 2);
    std::vector<float> out(7);
    ASSERT_EQ(s.session->act(tokens.data(), walker.data(), 7, out.data()), ActStatus::kOk);
    by_graph.push_back(out);
    std::vector<int> limbs, parents;
    for (const auto& tree : trees()) {
      limbs.push_back(static_cast<int>(tree.size()));
      parents.insert(parents.end(), tree.begin(), tree.end());
    }
    const int T = static_cast<int>(parents.size());
    auto all = testing::random_tokens(T, 19, 4);
    std::vector<float> batch(static_cast<size_t>(T));
    ASSERT_EQ(s.session->act_batch(all.data(), parents.data(), limbs.data(), 4, batch.data()),
              ActStatus::kOk);
    for (int r = 0, at = 0; r < 4; at += limbs[r], ++r) {
      std::vector<float> one(static_cast<size_t>(limbs[r]));
      ASSERT_EQ(s.session->act(all.data() + at * 19, parents.data() + at, limbs[r], one.data()),
                ActStatus::kOk);
      EXPECT_TRUE(all_close(batch.data() + at, one, one.size(), 1e-6, 1e-6))
          << to_string(g) << " robot " << r;
    }
    // Only the morphology graph needs the robot's parents.
    std::vector<float> without(7);
    const ActStatus st = s.session->act(tokens.data(), 7, without.data());
    if (g == GraphKind::kMorphology) {
      EXPECT_EQ(st, ActStatus::kMissingGraph);
    } else {
      ASSERT_EQ(st, ActStatus::kOk);
      EXPECT_EQ(without, out) << to_string(g);
    }
  }
  // Different graphs, different messages, different actions (same weights: same seed).
  for (size_t a = 0; a < by_graph.size(); ++a)
    for (size_t b = a + 1; b < by_graph.size(); ++b) EXPECT_NE(by_graph[a], by_graph[b]);
}

TEST(NerveNet, SettingsSurviveTheFileAndBadOnesAreRefused) {
  NetworkConfig c = small_nervenet_config(GraphKind::kFull, true);
  c.as<NerveNetConfig>()->mlp_hidden = {10, 7};
  c.as<NerveNetConfig>()->propagation_steps = 3;
  Net net = make_net(c, 4);
  const NerveNetConfig* n = net.policy->config().as<NerveNetConfig>();
  ASSERT_NE(n, nullptr);
  EXPECT_EQ(n->graph, GraphKind::kFull);
  EXPECT_EQ(n->hidden_dim, 12);
  EXPECT_EQ(n->propagation_steps, 3);
  EXPECT_EQ(n->mlp_hidden, (std::vector<int>{10, 7}));
  EXPECT_STREQ(net.policy->config().architecture_name(), "nervenet");
  EXPECT_EQ(net.policy->config().max_children(), 0);
  EXPECT_NE(net.policy->find_tensor("message.2.weight"), nullptr);
  EXPECT_NE(net.policy->find_tensor("gru.weight_hh"), nullptr);
  auto refused = [](NetworkConfig bad, const char* needle) {
    auto bytes = serialize_policy(bad, {}, testing::random_tensors(bad, 1));
    LoadResult r = Policy::load_buffer(bytes.data(), bytes.size());
    EXPECT_EQ(r.error, LoadError::kBadConfig) << needle;
    EXPECT_NE(r.message.find(needle), std::string::npos) << r.message;
  };
  NetworkConfig bad = c;
  bad.as<NerveNetConfig>()->hidden_dim = 0;
  refused(bad, "hidden_dim");
  bad = c;
  bad.as<NerveNetConfig>()->propagation_steps = 17;
  refused(bad, "propagation_steps");
  bad = c;
  bad.as<NerveNetConfig>()->mlp_hidden = {1, 2, 3, 4, 5};
  refused(bad, "mlp_hidden");
  bad = c;
  bad.as<NerveNetConfig>()->mlp_hidden = {0};
  refused(bad, "mlp_hidden");
}

}  // namespace
}  // namespace amorph
