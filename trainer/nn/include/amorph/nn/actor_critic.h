// The AMORPHEUS actor and per-limb critic on top of transformer.h (docs/reference.md §1.2-1.3).
//
//   actor:  action = max_action * tanh(model(tokens))             one action per limb
//   critic: Q      = model(concat(token, action))                 one Q per limb; twin critics
//           are two independent models of this configuration.
//
// critic_forward/critic_backward here are the transformer's own, templated for the double-
// precision gradient checks; TD3 uses the float ones of model.h, which work on any architecture.
//
// Shapes: B samples, L limbs, N = B * L, S features per state token (19 for the SMP suites),
// A = 1 action per limb, so a critic token has S + 1 features.
// Cost and errors: as transformer.h (forward/backward allocate nothing; sizes over the
// workspace throw std::invalid_argument). Thread safety: one workspace per thread.
#pragma once

#include <string>

#include "amorph/nn/transformer.h"

namespace amorph::nn {

// The paper's actor: d_model 128, 3 post-norm layers, 2 heads, ff 256, final LayerNorm,
// condition decoder, encoder scale sqrt(128), tanh times max_action.
NetworkConfig paper_actor_config(int state_features = 19, float max_action = 1.0f);

// The critic matching an actor: the same network on S + 1 features (token and that limb's
// action), no squash, output scale 1. Its token layout is the actor's plus "+action". One
// output per limb (twin critics: two such networks), except SMP's: two, Q1 and Q2, as the
// reference's critic module has both heads.
NetworkConfig critic_config(const NetworkConfig& actor);

// Q = critic(concat(state, action)) into ws.output (N x 1).
template <typename T>
void critic_forward(TransformerWorkspace<T>& ws, const TransformerModel& critic,
                    const TransformerParams<T>& params, const T* state /*(N x S)*/,
                    const T* action /*(N)*/, int B, int L);

// Back-propagates dq through the critic's last forward: daction += dQ/daction (N values), and
// grads += the parameter gradients. Nullable: daction, grads. With daction, ws.dinput holds the
// whole input gradient (N x (S + 1)) afterwards.
template <typename T>
void critic_backward(T* daction /*(N)*/, const TransformerParams<T>* grads,
                     TransformerWorkspace<T>& ws, const T* dq /*(N)*/,
                     const TransformerModel& critic, const TransformerParams<T>& params);

}  // namespace amorph::nn
