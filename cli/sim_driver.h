// The rollout loop shared by `amorph rollout` and `amorph render`: make an Env from a name, pick
// the actions (a policy file through the runtime, or U(-1, 1) from a seed), and run K steps,
// resetting after every done.
//
// Ownership: a SimDriver owns its Env, Policy and Session. Not real-time: the callbacks may
// allocate (they write files). Errors come back as strings for the command to print.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "amorph/session.h"
#include "amorph/sim/env.h"
#include "amorph/sim/rng.h"
#include "args.h"

namespace amorph::cli {

// Declares --env, --policy, --random, --seed, --fixed-limb-types,
// --recompute-kinematics, --xpos-aliasing. stdin_policy: the command loads --policy itself and
// takes '-' (standard input) for it, which the help then says.
void add_sim_options(ArgParser& args, bool random_flag, bool stdin_policy = false);

struct EpisodeStats {
  int finished = 0, terminated = 0, truncated = 0, unstable = 0;
  std::vector<double> returns;       // of the finished episodes, in order
  std::vector<int> lengths;
  double current_return = 0;         // the episode under way when the run ended
  int current_steps = 0;
};

class SimDriver {
 public:
  // Reads the options add_sim_options declared; on failure returns null and sets *error.
  // Without --policy the actions are U(-1, 1) from Rng(seed + 1) (the env has Rng(seed)).
  static std::unique_ptr<SimDriver> create(ArgParser& args, std::string* error);
  // The same with a policy the command loaded itself (null: random actions), `name` naming it in
  // messages (its path). Reads every option of add_sim_options but --policy.
  static std::unique_ptr<SimDriver> create(ArgParser& args, std::shared_ptr<const Policy> policy,
                                           const std::string& name, std::string* error);

  sim::Env& env() { return *env_; }
  const std::string& actor_description() const { return actor_; }  // "random U(-1, 1)", ...
  uint64_t seed() const { return seed_; }

  // Fills actions (limbs) for tokens (limbs x F); false and *error if the policy failed.
  bool act(const float* tokens, float* actions, std::string* error);

  // From now on every act() also keeps the policy's attention (Session::act's output): false
  // and *error unless the actions come from a transformer policy.
  bool record_attention(std::string* error);
  // The latest act()'s attention, (layers x heads x limbs x limbs); empty unless recorded.
  const std::vector<float>& attention() const { return attention_; }

  // Called after every reset (the env's first state too) and after every step.
  using OnReset = std::function<void(int episode)>;
  using OnStep = std::function<void(long step, int episode, const sim::StepResult& result,
                                    const float* actions)>;
  // Runs `steps` steps from the env's current (freshly reset) state. The tokens passed to the
  // policy are observed before each step; after a done the env resets and on_reset runs.
  bool run(long steps, const OnReset& on_reset, const OnStep& on_step, EpisodeStats* stats,
           std::string* error);

  const std::vector<float>& tokens() const { return tokens_; }  // the latest observation

 private:
  SimDriver() = default;
  std::unique_ptr<sim::Env> env_;
  std::shared_ptr<const Policy> policy_;
  std::unique_ptr<Session> session_;
  sim::Rng action_rng_;
  std::string actor_;
  uint64_t seed_ = 0;
  std::vector<float> tokens_, actions_, attention_;
};

}  // namespace amorph::cli
