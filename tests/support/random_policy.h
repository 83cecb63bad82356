// Random but well-conditioned networks for tests: PyTorch-like initial scales, so activations stay
// in a realistic range.
#pragma once

#include <cmath>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "amorph/policy.h"
#include "amorph/policy_writer.h"

namespace amorph::testing {

// The paper's actor: 19 -> 128, 3 post-norm layers, 2 heads, ff 256, final norm, condition decoder.
inline NetworkConfig paper_actor_config() {
  NetworkConfig c;
  c.features_per_token = 19;
  c.token_layout = "smp-limb-19";
  c.transformer().d_model = 128;
  c.transformer().heads = 2;
  c.transformer().ff_dim = 256;
  c.transformer().layers = 3;
  c.outputs_per_token = 1;
  c.transformer().encoder_scale = std::sqrt(128.0f);
  c.transformer().final_norm = true;
  c.transformer().condition_decoder = true;
  c.output_squash = OutputSquash::kTanh;
  return c;
}

// A small SMP (the reference's layout, narrower): 19 state features, msg_dim 8, up 16,
// bases 24-20; a critic's tokens carry the limb's action too, and it has two Q heads.
inline NetworkConfig small_smp_config(SmpMessages messages, bool critic,
                                      GraphKind graph = GraphKind::kMorphology,
                                      int max_children = 3) {
  NetworkConfig c;
  c.features_per_token = critic ? 20 : 19;
  c.token_layout = critic ? "smp-limb-19+action" : "smp-limb-19";
  c.outputs_per_token = critic ? 2 : 1;
  c.output_squash = critic ? OutputSquash::kIdentity : OutputSquash::kTanh;
  c.output_scale = critic ? 1.0f : 0.8f;
  SmpConfig& s = c.architecture.emplace<SmpConfig>();
  s.messages = messages;
  s.graph = graph;
  s.msg_dim = 8;
  s.max_children = max_children;
  s.up_hidden = 16;
  s.mlp_hidden1 = 24;
  s.mlp_hidden2 = 20;
  s.action_features = critic ? 1 : 0;
  return c;
}

// A small NerveNet: 19 features (20 for a critic, whose tokens carry the limb's action too),
// hidden 12, two propagation steps, message and output MLPs of one hidden layer of 10.
inline NetworkConfig small_nervenet_config(GraphKind graph, bool critic = false) {
  NetworkConfig c;
  c.features_per_token = critic ? 20 : 19;
  c.token_layout = critic ? "smp-limb-19+action" : "smp-limb-19";
  c.outputs_per_token = 1;
  c.output_squash = critic ? OutputSquash::kIdentity : OutputSquash::kTanh;
  NerveNetConfig& n = c.architecture.emplace<NerveNetConfig>();
  n.graph = graph;
  n.hidden_dim = 12;
  n.propagation_steps = 2;
  n.mlp_hidden = {10};
  return c;
}

inline std::vector<TensorData> random_tensors(const NetworkConfig& c, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<TensorData> tensors = expected_tensors(c);
  for (TensorData& t : tensors) {
    size_t n = 1;
    for (uint32_t d : t.shape) n *= d;
    const bool is_norm = t.name.find("norm") != std::string::npos;
    const bool is_bias = t.name.find("bias") != std::string::npos;
    const double fan_in = t.shape.size() == 2 ? t.shape[1] : 1.0;
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    t.data.resize(n);
    for (float& v : t.data) {
      if (is_norm) v = (is_bias ? 0.0f : 1.0f) + 0.1f * u(rng);
      else if (is_bias) v = 0.1f * u(rng);
      else v = static_cast<float>(u(rng) / std::sqrt(fan_in));
    }
  }
  return tensors;
}

inline std::vector<uint8_t> random_policy_bytes(const NetworkConfig& c, uint32_t seed) {
  PolicyMetadata m;
  m.role = c.output_squash == OutputSquash::kTanh ? "actor" : "critic";
  m.trained_on = {"walker_7_main"};
  m.program_version = "tests";
  return serialize_policy(c, m, random_tensors(c, seed));
}

inline std::vector<float> random_tokens(int n, int F, uint32_t seed, float scale = 1.0f) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.0f, scale);
  std::vector<float> t(static_cast<size_t>(n) * F);
  for (float& v : t) v = g(rng);
  return t;
}

}  // namespace amorph::testing
