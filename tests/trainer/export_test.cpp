// Export to the runtime: the trainer's float forward and the runtime's Session::act agree on
// exported weights to 1e-5, for several limb counts and a batch of mixed sizes through
// act_batch; metadata and import round trips; a mismatched import is refused.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "amorph/nn/actor_critic.h"
#include "amorph/nn/transformer.h"
#include "amorph/session.h"
#include "support/random_policy.h"
#include "support/tolerance.h"

namespace amorph::nn {
namespace {

using testing::all_close;

// Reference initialisation plus noise, like weights after some training.
std::vector<float> trained_like(const TransformerModel& model, uint64_t seed) {
  std::vector<float> p(model.param_floats);
  std::mt19937_64 rng(seed);
  init_reference<float>(p.data(), model, rng);
  std::normal_distribution<float> g(0.0f, 0.05f);
  for (const TensorSlot& s : model.tensors)
    for (size_t i = 0; i < s.count; ++i) p[s.offset + i] += g(rng);
  return p;
}

std::shared_ptr<const Policy> load(const std::vector<uint8_t>& bytes, KernelChoice kernels) {
  LoadOptions o;
  o.kernels = kernels;
  LoadResult r = Policy::load_buffer(bytes.data(), bytes.size(), o);
  EXPECT_TRUE(r.ok()) << r.message;
  return r.policy;
}

NetworkConfig small_pre_norm() {
  NetworkConfig c = paper_actor_config(21, 2.0f);
  c.transformer().d_model = 32;
  c.transformer().heads = 4;
  c.transformer().ff_dim = 48;
  c.transformer().layers = 2;
  c.transformer().encoder_scale = std::sqrt(32.0f);
  c.transformer().norm_placement = NormPlacement::kPreNorm;
  c.transformer().final_norm = false;
  return c;
}

struct Case {
  const char* name;
  NetworkConfig config;
  KernelChoice kernels;
};

class ExportTest : public ::testing::TestWithParam<Case> {};

TEST_P(ExportTest, RuntimeActAgreesWithTrainerForward) {
  const TransformerModel model = make_model(GetParam().config);
  const NetworkConfig& c = model.config;
  std::vector<float> params = trained_like(model, 1);
  TransformerParams<float> p = bind_params(model, params.data());
  PolicyMetadata meta;
  meta.role = c.output_squash == OutputSquash::kTanh ? "actor" : "critic";
  auto policy = load(export_policy(model, params.data(), meta), GetParam().kernels);
  ASSERT_TRUE(policy);
  const int max_limbs = 13;
  SessionResult s = Session::create(policy, max_limbs, 4);
  ASSERT_TRUE(s.ok()) << s.message;
  const int F = c.features_per_token;
  TransformerWorkspace<float> ws(model, 4, max_limbs);
  for (int L : {1, 2, 4, 7, 13}) {
    // Three samples in one trainer batch; the runtime runs each robot alone.
    const int B = 3;
    std::vector<float> tokens = testing::random_tokens(B * L, F, 100 + L);
    transformer_forward<float>(ws, model, p, tokens.data(), B, L);
    for (int b = 0; b < B; ++b) {
      std::vector<float> actions(L);
      ASSERT_EQ(s.session->act(tokens.data() + b * L * F, L, actions.data()), ActStatus::kOk);
      EXPECT_TRUE(all_close(actions.data(), ws.output + b * L, L, 1e-5))
          << "limbs " << L << " sample " << b;
    }
  }
  // A batch of robots of mixed sizes through act_batch, each compared with its own forward.
  const std::vector<int> limbs = {4, 7, 1, 13};
  int total = 0;
  for (int n : limbs) total += n;
  std::vector<float> tokens = testing::random_tokens(total, F, 7), actions(total);
  ASSERT_EQ(s.session->act_batch(tokens.data(), limbs.data(), 4, actions.data()), ActStatus::kOk);
  int offset = 0;
  for (int n : limbs) {
    transformer_forward<float>(ws, model, p, tokens.data() + offset * F, 1, n);
    EXPECT_TRUE(all_close(actions.data() + offset, ws.output, n, 1e-5)) << "robot of " << n;
    offset += n;
  }
}

INSTANTIATE_TEST_SUITE_P(
    Configs, ExportTest,
    ::testing::Values(Case{"paper_actor", paper_actor_config(), KernelChoice::kAuto},
                      Case{"paper_actor_reference_kernels", paper_actor_config(),
                           KernelChoice::kReference},
                      Case{"paper_critic", critic_config(paper_actor_config()),
                           KernelChoice::kAuto},
                      Case{"small_pre_norm", small_pre_norm(), KernelChoice::kAuto}),
    [](const ::testing::TestParamInfo<Case>& info) { return std::string(info.param.name); });

TEST(Export, CriticOnStateAndActionMatchesRuntimeOnConcatenatedTokens) {
  const NetworkConfig actor = paper_actor_config();
  const TransformerModel critic = make_model(critic_config(actor));
  std::vector<float> params = trained_like(critic, 2);
  TransformerParams<float> p = bind_params(critic, params.data());
  auto policy = load(export_policy(critic, params.data(), {}), KernelChoice::kAuto);
  ASSERT_TRUE(policy);
  EXPECT_EQ(policy->config().token_layout, "smp-limb-19+action");
  const int L = 6, S = 19;
  SessionResult s = Session::create(policy, L);
  ASSERT_TRUE(s.ok());
  std::vector<float> state = testing::random_tokens(L, S, 3);
  std::vector<float> action = testing::random_tokens(L, 1, 4);
  std::vector<float> tokens;
  for (int i = 0; i < L; ++i) {
    tokens.insert(tokens.end(), state.begin() + i * S, state.begin() + (i + 1) * S);
    tokens.push_back(action[i]);
  }
  std::vector<float> q(L);
  ASSERT_EQ(s.session->act(tokens.data(), L, q.data()), ActStatus::kOk);
  TransformerWorkspace<float> ws(critic, 1, L);
  critic_forward<float>(ws, critic, p, state.data(), action.data(), 1, L);
  EXPECT_TRUE(all_close(q.data(), ws.output, L, 1e-5));
}

TEST(Export, MetadataAndImportRoundTrip) {
  const TransformerModel model = make_model(paper_actor_config());
  std::vector<float> params = trained_like(model, 5);
  PolicyMetadata meta;
  meta.role = "actor";
  meta.trained_on = {"walker_7_main", "cheetah_4_front"};
  meta.training_steps = 12345;
  meta.program_version = "amorph-trainer test";
  auto policy = load(export_policy(model, params.data(), meta), KernelChoice::kAuto);
  ASSERT_TRUE(policy);
  EXPECT_EQ(policy->metadata().role, "actor");
  EXPECT_EQ(policy->metadata().trained_on, meta.trained_on);
  EXPECT_EQ(policy->metadata().training_steps, 12345u);
  EXPECT_EQ(policy->metadata().program_version, "amorph-trainer test");
  EXPECT_EQ(policy->config().parameter_count(), 400404);
  std::vector<float> back(model.param_floats, -1.0f);
  import_policy<float>(back.data(), model, *policy);
  EXPECT_EQ(back, params);  // bit for bit, padding zeros included
}

TEST(Export, ImportRefusesAnotherConfiguration) {
  const TransformerModel model = make_model(paper_actor_config());
  NetworkConfig other = paper_actor_config();
  other.transformer().ff_dim = 128;
  auto policy = load(testing::random_policy_bytes(other, 1), KernelChoice::kAuto);
  ASSERT_TRUE(policy);
  std::vector<float> params(model.param_floats);
  try {
    import_policy<float>(params.data(), model, *policy);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("ff_dim"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace amorph::nn
