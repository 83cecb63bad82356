#include "amorph/nn/actor_critic.h"

#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

namespace amorph::nn {

NetworkConfig paper_actor_config(int state_features, float max_action) {
  NetworkConfig c;
  c.features_per_token = state_features;
  c.token_layout = state_features == 19   ? "smp-limb-19"
                   : state_features == 21 ? "nervenet-limb-21"
                                          : "custom-" + std::to_string(state_features);
  c.transformer().d_model = 128;
  c.transformer().heads = 2;
  c.transformer().ff_dim = 256;
  c.transformer().layers = 3;
  c.outputs_per_token = 1;
  c.transformer().encoder_scale = std::sqrt(128.0f);
  c.transformer().norm_placement = NormPlacement::kPostNorm;
  c.transformer().final_norm = true;
  c.transformer().condition_decoder = true;
  c.output_squash = OutputSquash::kTanh;
  c.output_scale = max_action;
  return c;
}

NetworkConfig critic_config(const NetworkConfig& actor) {
  NetworkConfig c = actor;
  c.features_per_token = actor.features_per_token + 1;
  c.token_layout = actor.token_layout + "+action";
  c.outputs_per_token = 1;
  c.output_squash = OutputSquash::kIdentity;
  c.output_scale = 1.0f;
  // SMP's critic reads the action as the token's last feature and, as the reference's
  // CriticGraphPolicy, holds both Q heads over one message passing.
  if (SmpConfig* s = c.as<SmpConfig>()) {
    s->action_features = 1;
    c.outputs_per_token = 2;
  }
  return c;
}

template <typename T>
void critic_forward(TransformerWorkspace<T>& ws, const TransformerModel& critic,
                    const TransformerParams<T>& params, const T* state, const T* action, int B,
                    int L) {
  if (B < 1 || B > ws.max_batch() || L < 1 || L > ws.max_limbs())
    throw std::invalid_argument("critic_forward: batch " + std::to_string(B) + " x limbs " +
                                std::to_string(L) + " is outside the workspace's 1.." +
                                std::to_string(ws.max_batch()) + " x 1.." +
                                std::to_string(ws.max_limbs()));
  const int S = critic.config.features_per_token - 1;
  concat_forward<T>(ws.input, state, action, B * L, S, 1);
  transformer_forward<T>(ws, critic, params, ws.input, B, L);
}

template <typename T>
void critic_backward(T* daction, const TransformerParams<T>* grads, TransformerWorkspace<T>& ws,
                     const T* dq, const TransformerModel& critic,
                     const TransformerParams<T>& params) {
  const int N = ws.batch * ws.limbs, F = critic.config.features_per_token;
  if (daction) std::memset(static_cast<void*>(ws.dinput), 0, sizeof(T) * N * F);
  transformer_backward<T>(daction ? ws.dinput : nullptr, grads, ws, dq, critic, params);
  if (daction) concat_backward<T>(nullptr, daction, ws.dinput, N, F - 1, 1);
}

template void critic_forward<float>(TransformerWorkspace<float>&, const TransformerModel&,
                                    const TransformerParams<float>&, const float*, const float*,
                                    int, int);
template void critic_forward<double>(TransformerWorkspace<double>&, const TransformerModel&,
                                     const TransformerParams<double>&, const double*,
                                     const double*, int, int);
template void critic_backward<float>(float*, const TransformerParams<float>*,
                                     TransformerWorkspace<float>&, const float*,
                                     const TransformerModel&, const TransformerParams<float>&);
template void critic_backward<double>(double*, const TransformerParams<double>*,
                                      TransformerWorkspace<double>&, const double*,
                                      const TransformerModel&, const TransformerParams<double>&);

}  // namespace amorph::nn
