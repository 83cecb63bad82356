// SMP in the runtime: Session::act against the recursive double-precision reference
// (tests/support/smp_reference.h) for every message variant, actor and critic, on trees, stars,
// lines and flipped roots; batches mixing graphs; graphs made from the limb count; the graph
// errors; the file's SMP settings and their range checks.
#include <gtest/gtest.h>

#include <cmath>

#include "amorph/body_graph.h"
#include "amorph/policy_writer.h"
#include "amorph/session.h"
#include "support/random_policy.h"
#include "support/smp_reference.h"
#include "support/tolerance.h"

namespace amorph {
namespace {

using testing::all_close;
using testing::small_smp_config;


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

// The reference on one robot: tokens (n x F) flat, the robot's own tree.
std::vector<double> reference(const Net& net, const std::vector<float>& tokens,
                              const std::vector<int>& tree) {
  const int n = static_cast<int>(tree.size()), F = net.config.features_per_token;
  std::vector<std::vector<double>> rows(n);
  for (int i = 0; i < n; ++i)
    rows[i].assign(tokens.begin() + i * F, tokens.begin() + (i + 1) * F);
  std::vector<int> graph(tree.size());
  tree_of_kind(*net.config.graph(), tree.data(), n, graph.data());
  testing::SmpReference ref(net.config, net.tensors);
  std::vector<double> flat;
  for (const auto& row : ref.forward(rows, graph)) flat.insert(flat.end(), row.begin(), row.end());
  return flat;
}

// Trees of the suites' shapes: a walker (two legs of three), a humanoid-like torso with three
// children, a chain, one limb, and the walker with the reference's flipped root.
const std::vector<std::vector<int>>& trees() {
  static const std::vector<std::vector<int>> t = {
      {-1, 0, 1, 2, 0, 4, 5},
      {-1, 0, 1, 0, 3, 0, 5, 6, 6},
      {-1, 0, 1, 2, 3},
      {-1},
      {-2, 0, 1, 2, 0, 4, 5},
  };
  return t;
}

TEST(Smp, MatchesTheRecursiveReferenceForEveryVariantAndGraph) {
  for (SmpMessages m : kAllSmpMessages)
    for (bool critic : {false, true})
      for (GraphKind g : {GraphKind::kMorphology, GraphKind::kStar, GraphKind::kLine}) {
        // Star graphs give the torso every limb: room for the 9-limb tree's 8 children.
        Net net = make_net(small_smp_config(m, critic, g, g == GraphKind::kStar ? 8 : 3), 5);
        auto s = Session::create(net.policy, 9);
        ASSERT_TRUE(s.ok()) << s.message;
        for (const std::vector<int>& tree : trees()) {
          const int n = static_cast<int>(tree.size());
          auto tokens = testing::random_tokens(n, net.config.features_per_token, 17 + n);
          std::vector<float> out(static_cast<size_t>(n) * net.config.outputs_per_token);
          ASSERT_EQ(s.session->act(tokens.data(), tree.data(), n, out.data()), ActStatus::kOk);
          const std::vector<double> expected = reference(net, tokens, tree);
          EXPECT_TRUE(all_close(out, expected, expected.size(), 1e-5, 1e-5))
              << to_string(m) << (critic ? " critic " : " actor ") << to_string(g) << ", " << n
              << " limbs, root " << tree[0];
        }
      }
}

TEST(Smp, TheFlippedRootChangesTheMessagesItShould) {
  // Flipping the torso's first child's slot changes what limb 1 (and its leg) hears top-down,
  // and nothing for a network without top-down messages.
  std::vector<int> plain = trees()[0], flipped = trees()[4];
  for (SmpMessages m : kAllSmpMessages) {
    Net net = make_net(small_smp_config(m, false), 8);
    auto s = Session::create(net.policy, 7);
    auto tokens = testing::random_tokens(7, 19, 3);
    std::vector<float> a(7), b(7);
    ASSERT_EQ(s.session->act(tokens.data(), plain.data(), 7, a.data()), ActStatus::kOk);
    ASSERT_EQ(s.session->act(tokens.data(), flipped.data(), 7, b.data()), ActStatus::kOk);
    const bool down = m == SmpMessages::kBothWays || m == SmpMessages::kTopDown;
    for (int i = 0; i < 7; ++i) {
      const bool first_leg = i >= 1 && i <= 3;
      if (down && first_leg) EXPECT_NE(a[i], b[i]) << to_string(m) << " limb " << i;
      else EXPECT_EQ(a[i], b[i]) << to_string(m) << " limb " << i;
    }
  }
}

TEST(Smp, ABatchMixingGraphsEqualsOneCallPerRobot) {
  for (SmpMessages m : kAllSmpMessages)
    for (bool critic : {false, true}) {
      Net net = make_net(small_smp_config(m, critic), 21);
      const int F = net.config.features_per_token, O = net.config.outputs_per_token;
      auto s = Session::create(net.policy, 9, 5);
      ASSERT_TRUE(s.ok());
      std::vector<int> limbs, parents;
      for (const std::vector<int>& tree : trees()) {
        limbs.push_back(static_cast<int>(tree.size()));
        parents.insert(parents.end(), tree.begin(), tree.end());
      }
      const int T = static_cast<int>(parents.size());
      auto tokens = testing::random_tokens(T, F, 99);
      std::vector<float> batch(static_cast<size_t>(T) * O);
      ASSERT_EQ(s.session->act_batch(tokens.data(), parents.data(), limbs.data(), 5, batch.data()),
                ActStatus::kOk);
      for (int r = 0, at = 0; r < 5; at += limbs[r], ++r) {
        std::vector<float> one(static_cast<size_t>(limbs[r]) * O);
        ASSERT_EQ(s.session->act(tokens.data() + at * F, parents.data() + at, limbs[r],
                                 one.data()),
                  ActStatus::kOk);
        EXPECT_TRUE(all_close(batch.data() + at * O, one, one.size(), 1e-6, 1e-6))
            << to_string(m) << " robot " << r;
      }
    }
}

TEST(Smp, GraphsAreNeededCheckedAndMadeFromTheLimbCount) {
  Net tree = make_net(small_smp_config(SmpMessages::kBothWays, false), 2);
  auto s = Session::create(tree.policy, 9);
  auto tokens = testing::random_tokens(9, 19, 1);
  std::vector<float> out(9, 42.0f);
  // The morphology graph is the robot's own: without it there is nothing to pass along.
  EXPECT_TRUE(tree.config.needs_graph());
  EXPECT_EQ(s.session->act(tokens.data(), 7, out.data()), ActStatus::kMissingGraph);
  // More children than slots: four at the torso, the policy has three. Refused, nothing written.
  const std::vector<int> four_at_the_torso = {-1, 0, 1, 0, 3, 0, 5, 6, 0};
  EXPECT_EQ(s.session->act(tokens.data(), four_at_the_torso.data(), 9, out.data()),
            ActStatus::kTooManyChildren);
  const std::vector<int> not_a_tree = {-1, 0, 2};
  EXPECT_EQ(s.session->act(tokens.data(), not_a_tree.data(), 3, out.data()),
            ActStatus::kBadGraph);
  for (float v : out) EXPECT_EQ(v, 42.0f);
  // Star and line are made from the limb count: parents optional, and ignored but the root's.
  for (GraphKind g : {GraphKind::kStar, GraphKind::kLine}) {
    Net net = make_net(small_smp_config(SmpMessages::kBothWays, false, g, 8), 2);
    EXPECT_FALSE(net.config.needs_graph());
    auto session = Session::create(net.policy, 9);
    std::vector<float> without(9), with(9);
    ASSERT_EQ(session.session->act(tokens.data(), 9, without.data()), ActStatus::kOk);
    ASSERT_EQ(session.session->act(tokens.data(), trees()[1].data(), 9, with.data()),
              ActStatus::kOk);
    EXPECT_EQ(without, with) << to_string(g);
  }
}

TEST(Smp, SettingsSurviveTheFileAndBadOnesAreRefused) {
  NetworkConfig c = small_smp_config(SmpMessages::kTopDown, true, GraphKind::kLine, 5);
  Net net = make_net(c, 4);
  ASSERT_NE(net.policy->config().as<SmpConfig>(), nullptr);
  const SmpConfig& s = *net.policy->config().as<SmpConfig>();
  EXPECT_EQ(s.messages, SmpMessages::kTopDown);
  EXPECT_EQ(s.graph, GraphKind::kLine);
  EXPECT_EQ(s.max_children, 5);
  EXPECT_EQ(s.msg_dim, 8);
  EXPECT_EQ(s.up_hidden, 16);
  EXPECT_EQ(s.mlp_hidden1, 24);
  EXPECT_EQ(s.mlp_hidden2, 20);
  EXPECT_EQ(s.action_features, 1);
  EXPECT_STREQ(net.policy->config().architecture_name(), "smp");
  EXPECT_EQ(net.policy->config().parameter_count(),
            [&] {
              int64_t n = 0;
              for (const TensorData& t : net.tensors) n += static_cast<int64_t>(t.data.size());
              return n;
            }());
  // The reference's tensor names, ".0" dropped.
  EXPECT_NE(net.policy->find_tensor("critic.baseQ2.l3.weight"), nullptr);
  EXPECT_NE(net.policy->find_tensor("critic.msg_base.l1.weight"), nullptr);
  EXPECT_EQ(net.policy->find_tensor("sNet.fc1.weight"), nullptr);  // top-down only: no sNet

  auto refused = [](NetworkConfig bad, const char* needle) {
    auto bytes = serialize_policy(bad, {}, testing::random_tensors(bad, 1));
    LoadResult r = Policy::load_buffer(bytes.data(), bytes.size());
    EXPECT_EQ(r.error, LoadError::kBadConfig) << needle;
    EXPECT_NE(r.message.find(needle), std::string::npos) << r.message;
  };
  NetworkConfig bad = c;
  bad.as<SmpConfig>()->graph = GraphKind::kFull;
  refused(bad, "graph = full");
  bad = c;
  bad.as<SmpConfig>()->max_children = 0;
  refused(bad, "max_children");
  bad = c;
  bad.as<SmpConfig>()->msg_dim = 5000;
  refused(bad, "msg_dim");
  bad = c;
  bad.as<SmpConfig>()->action_features = 2;
  refused(bad, "action_features");
  // A file whose tensors do not follow its settings names the tensor.
  bad = c;
  auto tensors = testing::random_tensors(c, 1);
  bad.as<SmpConfig>()->msg_dim = 9;
  auto bytes = serialize_policy(bad, {}, tensors);
  LoadResult r = Policy::load_buffer(bytes.data(), bytes.size());
  EXPECT_EQ(r.error, LoadError::kShapeMismatch) << r.message;
}

}  // namespace
}  // namespace amorph
