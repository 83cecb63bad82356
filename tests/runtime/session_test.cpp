// Session::act against the double-precision reference model, for many configurations and every
// limb count; batching; attention output; the error codes.
#include "amorph/body_graph.h"
#include "amorph/session.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "support/random_policy.h"
#include "support/reference_model.h"
#include "support/tolerance.h"

namespace amorph {
namespace {

using testing::all_close;
using testing::Matrix;
using testing::ReferenceModel;

struct Net {
  NetworkConfig config;
  std::vector<TensorData> tensors;
  std::shared_ptr<const Policy> policy;
};

Net make_net(const NetworkConfig& c, uint32_t seed, KernelChoice kernels = KernelChoice::kAuto) {
  Net net{c, testing::random_tensors(c, seed), nullptr};
  PolicyMetadata m;
  auto bytes = serialize_policy(c, m, net.tensors);
  LoadOptions options;
  options.kernels = kernels;
  LoadResult r = Policy::load_buffer(bytes.data(), bytes.size(), options);
  EXPECT_TRUE(r.ok()) << r.message;
  net.policy = r.policy;
  return net;
}

Matrix as_matrix(const std::vector<float>& flat, int rows, int cols) {
  Matrix m(rows, std::vector<double>(cols));
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) m[i][j] = flat[static_cast<size_t>(i) * cols + j];
  return m;
}

std::vector<double> flatten(const Matrix& m) {
  std::vector<double> v;
  for (const auto& row : m) v.insert(v.end(), row.begin(), row.end());
  return v;
}

struct ConfigCase {
  const char* name;
  NetworkConfig config;
};

std::vector<ConfigCase> config_cases() {
  std::vector<ConfigCase> cases;
  NetworkConfig paper = testing::paper_actor_config();
  cases.push_back({"paper_actor", paper});
  NetworkConfig critic = paper;
  critic.features_per_token = 20;
  critic.output_squash = OutputSquash::kIdentity;
  cases.push_back({"paper_critic", critic});
  NetworkConfig small = paper;
  small.transformer().d_model = 32;
  small.transformer().heads = 4;
  small.transformer().ff_dim = 48;
  small.transformer().layers = 2;
  small.transformer().encoder_scale = std::sqrt(32.0f);
  cases.push_back({"small_4_heads", small});
  NetworkConfig pre = small;
  pre.transformer().norm_placement = NormPlacement::kPreNorm;
  pre.transformer().final_norm = false;
  pre.transformer().condition_decoder = false;
  cases.push_back({"pre_norm_plain_decoder", pre});
  NetworkConfig odd = small;
  odd.features_per_token = 21;
  odd.transformer().d_model = 24;
  odd.transformer().heads = 3;
  odd.transformer().ff_dim = 40;
  odd.transformer().layers = 1;
  odd.outputs_per_token = 3;
  odd.output_scale = 2.5f;
  odd.transformer().encoder_scale = 1.0f;
  cases.push_back({"odd_sizes_three_outputs", odd});
  NetworkConfig none = small;
  none.transformer().layers = 0;
  cases.push_back({"no_layers", none});
  return cases;
}

TEST(Session, MatchesDoubleReferenceForEveryLimbCount) {
  for (const ConfigCase& cc : config_cases()) {
    SCOPED_TRACE(cc.name);
    Net net = make_net(cc.config, 7);
    ReferenceModel ref(cc.config, net.tensors);
    const int max_limbs = 20;
    auto s = Session::create(net.policy, max_limbs);
    ASSERT_TRUE(s.ok()) << s.message;
    const int F = cc.config.features_per_token, O = cc.config.outputs_per_token;
    for (int n = 1; n <= max_limbs; ++n) {
      SCOPED_TRACE("n_limbs " + std::to_string(n));
      auto tokens = testing::random_tokens(n, F, 100 + n);
      std::vector<float> actions(static_cast<size_t>(n) * O);
      ASSERT_EQ(s.session->act(tokens.data(), n, actions.data()), ActStatus::kOk);
      auto expected = flatten(ref.forward(as_matrix(tokens, n, F)));
      EXPECT_TRUE(all_close(actions, expected, expected.size(), 2e-5, 1e-4));
    }
  }
}

TEST(Session, BatchEqualsSeparateCallsAndReference) {
  NetworkConfig c = testing::paper_actor_config();
  Net net = make_net(c, 11);
  ReferenceModel ref(c, net.tensors);
  const std::vector<int> limbs = {7, 1, 13, 4, 20, 9, 2};
  auto s = Session::create(net.policy, 20, static_cast<int>(limbs.size()));
  ASSERT_TRUE(s.ok());
  int T = 0;
  for (int n : limbs) T += n;
  auto tokens = testing::random_tokens(T, 19, 5);
  std::vector<float> batched(T);
  ASSERT_EQ(s.session->act_batch(tokens.data(), limbs.data(), static_cast<int>(limbs.size()),
                                 batched.data()),
            ActStatus::kOk);
  int row = 0;
  for (int n : limbs) {
    std::vector<float> single(n);
    ASSERT_EQ(s.session->act(tokens.data() + row * 19, n, single.data()), ActStatus::kOk);
    EXPECT_TRUE(all_close(batched.data() + row, single, n, 1e-6, 1e-5)) << "robot of " << n;
    std::vector<float> robot_tokens(tokens.begin() + row * 19, tokens.begin() + (row + n) * 19);
    auto expected = flatten(ref.forward(as_matrix(robot_tokens, n, 19)));
    EXPECT_TRUE(all_close(batched.data() + row, expected, n, 2e-5, 1e-4));
    row += n;
  }
}

TEST(Session, AttentionWeightsMatchReference) {
  NetworkConfig c = testing::paper_actor_config();
  Net net = make_net(c, 3);
  ReferenceModel ref(c, net.tensors);
  const std::vector<int> limbs = {5, 3};
  auto s = Session::create(net.policy, 8, 2);
  ASSERT_TRUE(s.ok());
  auto tokens = testing::random_tokens(8, 19, 9);
  std::vector<float> actions(8);
  std::vector<float> attention(s.session->attention_floats(limbs.data(), 2), -1.0f);
  ASSERT_EQ(attention.size(), size_t{(25 + 9) * 3 * 2});
  ASSERT_EQ(s.session->act_batch(tokens.data(), limbs.data(), 2, actions.data(), attention.data()),
            ActStatus::kOk);
  size_t offset = 0;
  int row = 0;
  for (int n : limbs) {
    std::vector<float> robot_tokens(tokens.begin() + row * 19, tokens.begin() + (row + n) * 19);
    std::vector<std::vector<Matrix>> expected;
    ref.forward(as_matrix(robot_tokens, n, 19), &expected);
    for (int l = 0; l < c.transformer().layers; ++l)
      for (int h = 0; h < c.transformer().heads; ++h) {
        auto e = flatten(expected[l][h]);
        EXPECT_TRUE(all_close(attention.data() + offset, e, e.size(), 1e-5))
            << "layer " << l << " head " << h;
        offset += e.size();
      }
    row += n;
  }
  EXPECT_EQ(offset, attention.size());
}

TEST(Session, RefusesBadCallsAndLeavesOutputUntouched) {
  NetworkConfig c = testing::paper_actor_config();
  Net net = make_net(c, 1);
  auto s = Session::create(net.policy, 8, 2);
  ASSERT_TRUE(s.ok());
  auto tokens = testing::random_tokens(16, 19, 2);
  std::vector<float> actions(16, 42.0f);
  auto untouched = [&] {
    for (float a : actions)
      if (a != 42.0f) return false;
    return true;
  };
  EXPECT_EQ(s.session->act(tokens.data(), 9, actions.data()), ActStatus::kTooManyLimbs);
  EXPECT_EQ(s.session->act(tokens.data(), 0, actions.data()), ActStatus::kNoLimbs);
  EXPECT_EQ(s.session->act(tokens.data(), -3, actions.data()), ActStatus::kNoLimbs);
  EXPECT_EQ(s.session->act(nullptr, 3, actions.data()), ActStatus::kNullArgument);
  EXPECT_EQ(s.session->act(tokens.data(), 3, nullptr), ActStatus::kNullArgument);
  const int three[] = {2, 2, 2};
  EXPECT_EQ(s.session->act_batch(tokens.data(), three, 3, actions.data()),
            ActStatus::kTooManyRobots);
  const int bad[] = {2, 9};
  EXPECT_EQ(s.session->act_batch(tokens.data(), bad, 2, actions.data()), ActStatus::kTooManyLimbs);
  for (float poison : {std::numeric_limits<float>::quiet_NaN(), INFINITY, -INFINITY}) {
    auto t = tokens;
    t[5 * 19 + 3] = poison;
    EXPECT_EQ(s.session->act(t.data(), 6, actions.data()), ActStatus::kNonFiniteInput);
  }
  EXPECT_TRUE(untouched());
  EXPECT_EQ(s.session->act(tokens.data(), 8, actions.data()), ActStatus::kOk);
  EXPECT_FALSE(untouched());
}

// The body graph (amorph/body_graph.h): the transformer checks it and ignores it, so every valid
// graph gives the graph-free call's actions bit for bit; a graph that is not a pre-order tree is
// refused with the outputs untouched, in act and in act_batch.
TEST(Session, AGraphIsCheckedAndTheTransformerIgnoresIt) {
  NetworkConfig c = testing::paper_actor_config();
  Net net = make_net(c, 3);
  auto s = Session::create(net.policy, 7, 2);
  ASSERT_TRUE(s.ok());
  auto tokens = testing::random_tokens(14, 19, 4);
  std::vector<float> plain(7), with_graph(7);
  ASSERT_EQ(s.session->act(tokens.data(), 7, plain.data()), ActStatus::kOk);
  const std::vector<int> walker = {-1, 0, 1, 2, 0, 4, 5};
  for (const std::vector<int>& parents : {walker, line_graph(7), star_graph(7)}) {
    ASSERT_EQ(s.session->act(tokens.data(), parents.data(), 7, with_graph.data()),
              ActStatus::kOk);
    EXPECT_EQ(with_graph, plain);
  }
  std::vector<float> out(14, 42.0f);
  for (const std::vector<int>& bad :
       {std::vector<int>{0, 0, 1, 2, 0, 4, 5}, std::vector<int>{-1, 0, 3, 2, 0, 4, 5},
        std::vector<int>{-1, 0, 1, -1, 0, 4, 5}, std::vector<int>{-3, 0, 1, 2, 0, 4, 5}}) {
    EXPECT_EQ(s.session->act(tokens.data(), bad.data(), 7, out.data()), ActStatus::kBadGraph);
  }
  EXPECT_EQ(s.session->act(tokens.data(), static_cast<const int*>(nullptr), 7, out.data()),
            ActStatus::kNullArgument);
  // A batch of two robots, each graph in its own indices; a bad second graph refuses the call.
  const int limbs[] = {7, 4};
  std::vector<int> graphs = walker;
  for (int p : {-1, 0, 0, 2}) graphs.push_back(p);
  std::vector<float> batch(11), batch_plain(11);
  ASSERT_EQ(s.session->act_batch(tokens.data(), limbs, 2, batch_plain.data()), ActStatus::kOk);
  ASSERT_EQ(s.session->act_batch(tokens.data(), graphs.data(), limbs, 2, batch.data()),
            ActStatus::kOk);
  EXPECT_EQ(batch, batch_plain);
  graphs[7 + 2] = 2;  // the second robot's limb 2 its own parent
  EXPECT_EQ(s.session->act_batch(tokens.data(), graphs.data(), limbs, 2, out.data()),
            ActStatus::kBadGraph);
  for (float a : out) EXPECT_EQ(a, 42.0f);
}

TEST(BodyGraph, ParsesListsAndRefusesWhatIsNotAPreorderTree) {
  std::vector<int> p;
  EXPECT_EQ(parse_parents("-1,0,1,2,0,4,5", &p), "");
  EXPECT_EQ(p, (std::vector<int>{-1, 0, 1, 2, 0, 4, 5}));
  EXPECT_EQ(parse_parents("-1", &p), "");
  EXPECT_EQ(parse_parents("-2,0,1", &p), "");  // a flipped root (SMP's flipped walkers)
  EXPECT_EQ(line_graph(4), (std::vector<int>{-1, 0, 1, 2}));
  EXPECT_EQ(star_graph(4), (std::vector<int>{-1, 0, 0, 0}));
  for (const char* bad : {"", "0", "-1,1", "-1,0,x", "-1,,0", "-1,0,", "-1, 0", "-1,99999999999",
                          "-1,0,2", "-3,0", "-2,-2"})
    EXPECT_NE(parse_parents(bad, &p), "") << "'" << bad << "'";
  EXPECT_FALSE(is_preorder_tree(nullptr, 3));
  EXPECT_FALSE(is_preorder_tree(p.data(), 0));
}

TEST(Session, CreateRefusesBadSizes) {
  Net net = make_net(testing::paper_actor_config(), 1);
  EXPECT_EQ(Session::create(net.policy, 0).error, LoadError::kBadArgument);
  EXPECT_EQ(Session::create(net.policy, 4, 0).error, LoadError::kBadArgument);
  EXPECT_EQ(Session::create(net.policy, 60000, 60000).error, LoadError::kBadArgument);
  EXPECT_EQ(Session::create(nullptr, 4).error, LoadError::kBadArgument);
}

TEST(Session, DeterministicAcrossCalls) {
  Net net = make_net(testing::paper_actor_config(), 4);
  auto s = Session::create(net.policy, 32);
  auto tokens = testing::random_tokens(32, 19, 8);
  std::vector<float> a(32), b(32);
  // A long call in between must not leave state behind that changes a short call.
  ASSERT_EQ(s.session->act(tokens.data(), 5, a.data()), ActStatus::kOk);
  ASSERT_EQ(s.session->act(tokens.data(), 32, b.data()), ActStatus::kOk);
  ASSERT_EQ(s.session->act(tokens.data(), 5, b.data()), ActStatus::kOk);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(a[i], b[i]);
}

}  // namespace
}  // namespace amorph
