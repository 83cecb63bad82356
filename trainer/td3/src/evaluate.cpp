#include "amorph/trainer/evaluate.h"

#include <cmath>

#include "amorph/sim/rng.h"

namespace amorph::trainer {

double EvalStats::mean_return() const {
  if (returns.empty()) return 0;
  double s = 0;
  for (double r : returns) s += r;
  return s / returns.size();
}

double EvalStats::stderr_return() const {
  const size_t n = returns.size();
  if (n < 2) return 0;
  const double mean = mean_return();
  double ss = 0;
  for (double r : returns) ss += (r - mean) * (r - mean);
  return std::sqrt(ss / (n - 1)) / std::sqrt(static_cast<double>(n));
}

double EvalStats::mean_length() const {
  if (lengths.empty()) return 0;
  double s = 0;
  for (int l : lengths) s += l;
  return s / lengths.size();
}

bool evaluate(const sim::Morphology& morphology, int episodes, uint64_t seed,
              const sim::EnvOptions& options, const ActFn& act, EvalStats* out,
              std::string* error) {
  *out = EvalStats{};
  out->env = morphology.name;
  if (episodes < 1) {
    *error = "episodes = " + std::to_string(episodes) + ", must be >= 1";
    return false;
  }
  sim::EnvResult created = sim::Env::create(morphology, seed, options);
  if (!created.ok()) {
    *error = created.error;
    return false;
  }
  sim::Env& env = *created.env;
  const int L = env.limbs();
  std::vector<float> tokens(static_cast<size_t>(L) * env.features_per_limb()), actions(L);
  for (int k = 0; k < episodes; ++k) {
    env.reset();
    double ret = 0;
    for (;;) {
      env.observe(tokens.data());
      if (!act(tokens.data(), env.parents().data(), L, actions.data(), error)) {
        *error = "env '" + morphology.name + "', episode " + std::to_string(k) + ", step " +
                 std::to_string(env.episode_steps()) + ": " + *error;
        return false;
      }
      const sim::StepResult r = env.step(actions.data());
      if (r.status == sim::StepStatus::kNonFiniteAction) {
        *error = "env '" + morphology.name + "': the actor gave a non-finite action";
        return false;
      }
      ret += r.reward;
      if (r.done()) {
        out->terminated += r.terminated;
        break;
      }
    }
    out->returns.push_back(ret);
    out->lengths.push_back(env.episode_steps());
  }
  return true;
}

namespace {

bool session_act(Session& session, const float* tokens, const int* parents, int limbs,
                 float* actions, std::string* error) {
  const ActStatus st = session.act(tokens, parents, limbs, actions);
  if (st != ActStatus::kOk) *error = std::string("the policy refused the tokens: ") + to_string(st);
  return st == ActStatus::kOk;
}

}  // namespace

ActFn session_actor(Session& session) {
  return [&session](const float* tokens, const int* parents, int limbs, float* actions,
                    std::string* error) {
    return session_act(session, tokens, parents, limbs, actions, error);
  };
}

bool evaluate_policy(const std::shared_ptr<const Policy>& policy,
                     const sim::Morphology& morphology, int episodes, uint64_t seed,
                     const sim::EnvOptions& options, EvalStats* out, std::string* error) {
  const NetworkConfig& c = policy->config();
  const int features = morphology.features_per_limb();
  if (c.features_per_token != features || c.outputs_per_token != 1) {
    *error = "env '" + morphology.name + "' gives " + std::to_string(features) +
             " features per limb and needs 1 action per limb; the policy reads " +
             std::to_string(c.features_per_token) + " (" + c.token_layout + ") and writes " +
             std::to_string(c.outputs_per_token);
    return false;
  }
  // The session is sized by the env's limb count, known once the env exists (first call).
  std::unique_ptr<Session> session;
  ActFn act = [&](const float* tokens, const int* parents, int limbs, float* actions,
                  std::string* why) {
    if (!session) {
      SessionResult s = Session::create(policy, limbs);
      if (!s.ok()) {
        *why = "cannot run the policy: " + s.message;
        return false;
      }
      session = std::move(s.session);
    }
    return session_act(*session, tokens, parents, limbs, actions, why);
  };
  return evaluate(morphology, episodes, seed, options, act, out, error);
}

ActFn random_actor(uint64_t seed) {
  auto rng = std::make_shared<sim::Rng>(seed);
  return [rng](const float*, const int*, int limbs, float* actions, std::string*) {
    for (int l = 0; l < limbs; ++l) actions[l] = static_cast<float>(rng->uniform(-1.0, 1.0));
    return true;
  };
}

}  // namespace amorph::trainer
