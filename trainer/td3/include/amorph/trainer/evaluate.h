// Evaluation: whole episodes of one morphology under a fixed actor, scored as the reference's
// visualize.py scores a trained model (the deterministic policy, no exploration noise, until
// done or the time limit). `amorph eval`, the trainer's --eval-every and the learning test use
// it; the actor is normally an exported policy file run by the runtime's Session, exactly what a
// robot would run.
//
// Seeds: episode k of a morphology runs in an env created with `seed` and reset k + 1 times, so
// the same seed gives the same initial states whatever the actor.
//
// Ownership: evaluate() creates and destroys its env. Cost: compiles the MJCF once (ms), then
// steps at simulation speed plus the actor's cost. Thread safety: reentrant (no shared state;
// one Session per caller). Errors: a message naming the env, its token layout or the actor's
// failure; no exception.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "amorph/session.h"
#include "amorph/sim/env.h"
#include "amorph/sim/morphology.h"

namespace amorph::trainer {

struct EvalStats {
  std::string env;
  std::vector<double> returns;  // per episode
  std::vector<int> lengths;     // per episode (steps)
  int terminated = 0;           // episodes that ended by termination, not the time limit
  double mean_return() const;
  double stderr_return() const;  // sample std / sqrt(episodes); 0 for one episode
  double mean_length() const;
};

// Fills actions (L) for tokens (L x F) of a body of this graph (parents, L entries:
// amorph/body_graph.h); returns false and sets *error when it cannot.
using ActFn = std::function<bool(const float* tokens, const int* parents, int limbs,
                                 float* actions, std::string* error)>;

// Runs `episodes` episodes of `morphology` (max_episode_steps from its rules) under `act`.
// Returns false and sets *error on failure.
bool evaluate(const sim::Morphology& morphology, int episodes, uint64_t seed,
              const sim::EnvOptions& options, const ActFn& act, EvalStats* out,
              std::string* error);

// An ActFn running a Session (one robot per call). The session must have room for the env's
// limbs; the policy's token layout is checked against the env's by evaluate_policy.
ActFn session_actor(Session& session);

// evaluate() with `policy` through a fresh Session; refuses a policy whose features per token
// or token layout differ from the env's.
bool evaluate_policy(const std::shared_ptr<const Policy>& policy,
                     const sim::Morphology& morphology, int episodes, uint64_t seed,
                     const sim::EnvOptions& options, EvalStats* out, std::string* error);

// An ActFn drawing U(-1, 1) per limb from Rng(seed): the random policy's baseline.
ActFn random_actor(uint64_t seed);

}  // namespace amorph::trainer
