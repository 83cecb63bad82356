#include "sim_driver.h"

#include <cstdio>

namespace amorph::cli {

void add_sim_options(ArgParser& args, bool random_flag, bool stdin_policy) {
  args.option("--env", "NAME|FILE.xml",
              "a morphology name (amorph morphologies lists them) or an MJCF file", "", true);
  if (stdin_policy)
    args.option("--policy", "FILE|-",
                "a policy file (actor) to choose the actions ('-': standard input)");
  else
    args.option("--policy", "FILE", "a policy file (actor) to choose the actions");
  if (random_flag) args.flag("--random", "actions U(-1, 1) from the seed instead of a policy");
  args.option("--seed", "S", "seed of the env's reset noise (and of random actions: S + 1)", "1");
  args.flag("--fixed-limb-types",
            "limb types as the reference meant them for humanoids and NerveNet cheetahs "
            "(docs/sim_bridge.md)");
  args.flag("--recompute-kinematics",
            "tokens from kinematics recomputed after the step (docs/sim_bridge.md)");
  args.flag("--xpos-aliasing",
            "the reference code's absolute limb x (mujoco-py view aliasing, docs/sim_bridge.md)");
}

std::unique_ptr<SimDriver> SimDriver::create(ArgParser& args, std::string* error) {
  if (!args.has("--policy")) return create(args, nullptr, "", error);
  const std::string path = args.str("--policy");
  LoadResult loaded = Policy::load_file(path);
  if (!loaded.ok()) {
    *error = path + ": " + loaded.message + " [" + to_string(loaded.error) + "]";
    return nullptr;
  }
  return create(args, loaded.policy, path, error);
}

std::unique_ptr<SimDriver> SimDriver::create(ArgParser& args, std::shared_ptr<const Policy> policy,
                                             const std::string& path, std::string* error) {
  std::unique_ptr<SimDriver> driver(new SimDriver());
  const long long seed = args.integer("--seed");
  if (args.failed()) {
    *error = "";  // the parser printed the usage error
    return nullptr;
  }
  driver->seed_ = static_cast<uint64_t>(seed);

  std::string why;
  std::optional<sim::Morphology> morphology = sim::resolve_morphology(args.str("--env"), &why);
  if (!morphology) {
    *error = why.empty() ? "unknown morphology '" + args.str("--env") + "'" : why;
    return nullptr;
  }
  std::fputs(sim::loading_report(*morphology).c_str(), stderr);
  sim::EnvOptions options;
  options.fixed_humanoid_limb_types = args.set("--fixed-limb-types");
  options.fixed_nervenet_cheetah_limb_types = args.set("--fixed-limb-types");
  options.recompute_kinematics_after_step = args.set("--recompute-kinematics");
  options.mujoco_py_xpos_aliasing = args.set("--xpos-aliasing");
  sim::EnvResult made = sim::Env::create(*morphology, driver->seed_, options);
  if (!made.ok()) {
    *error = made.error;
    return nullptr;
  }
  driver->env_ = std::move(made.env);
  const sim::Env& env = *driver->env_;
  driver->tokens_.assign(static_cast<size_t>(env.limbs()) * env.features_per_limb(), 0.0f);
  driver->actions_.assign(env.limbs(), 0.0f);

  if (!policy) {
    driver->action_rng_.reseed(driver->seed_ + 1);
    driver->actor_ = "random U(-1, 1)";
    return driver;
  }
  const NetworkConfig& c = policy->config();
  if (c.features_per_token != env.features_per_limb()) {
    *error = path + ": the policy reads " + std::to_string(c.features_per_token) +
             " features per token (layout '" + c.token_layout + "'), but " +
             env.morphology().name + " gives " + std::to_string(env.features_per_limb()) +
             " (layout '" + env.token_layout() + "'): this policy was not trained for this body";
    return nullptr;
  }
  if (c.outputs_per_token != 1) {
    *error = path + ": the policy gives " + std::to_string(c.outputs_per_token) +
             " outputs per token; an actor gives 1 (is this a critic?)";
    return nullptr;
  }
  if (c.token_layout != env.token_layout())
    std::fprintf(stderr, "warning: the policy's token layout is '%s', the env's '%s'\n",
                 c.token_layout.c_str(), env.token_layout());
  SessionResult session = Session::create(policy, env.limbs());
  if (!session.ok()) {
    *error = path + ": " + session.message;
    return nullptr;
  }
  driver->policy_ = policy;
  driver->session_ = std::move(session.session);
  driver->actor_ = "policy " + path;
  return driver;
}

bool SimDriver::act(const float* tokens, float* actions, std::string* error) {
  const int n = env_->limbs();
  if (!session_) {
    for (int i = 0; i < n; ++i) actions[i] = static_cast<float>(action_rng_.uniform(-1.0, 1.0));
    return true;
  }
  const ActStatus status = session_->act(tokens, env_->parents().data(), n, actions,
                                         attention_.empty() ? nullptr : attention_.data());
  if (status != ActStatus::kOk) {
    *error = std::string("the policy failed: ") + to_string(status);
    return false;
  }
  return true;
}

bool SimDriver::record_attention(std::string* error) {
  const TransformerConfig* t = policy_ ? policy_->config().as<TransformerConfig>() : nullptr;
  if (!t) {
    *error = policy_ ? std::string("attention masks exist for the transformer only, not for ") +
                           policy_->config().architecture_name() + " policies"
                     : "random actions have no attention";
    return false;
  }
  const int n = env_->limbs();
  attention_.assign(session_->attention_floats(&n, 1), 0.0f);
  return true;
}

bool SimDriver::run(long steps, const OnReset& on_reset, const OnStep& on_step,
                    EpisodeStats* stats, std::string* error) {
  sim::Env& env = *env_;
  int episode = stats->finished;
  if (on_reset) on_reset(episode);
  for (long k = 0; k < steps; ++k) {
    env.observe(tokens_.data());
    if (!act(tokens_.data(), actions_.data(), error)) return false;
    const sim::StepResult r = env.step(actions_.data());
    if (r.status == sim::StepStatus::kNonFiniteAction) {
      *error = "step " + std::to_string(k) + ": the actions are not finite";
      return false;
    }
    stats->current_return += r.reward;
    ++stats->current_steps;
    if (on_step) on_step(k, episode, r, actions_.data());
    if (r.done()) {
      ++stats->finished;
      stats->terminated += r.terminated;
      stats->truncated += r.truncated;
      stats->unstable += r.status == sim::StepStatus::kUnstable;
      stats->returns.push_back(stats->current_return);
      stats->lengths.push_back(stats->current_steps);
      stats->current_return = 0;
      stats->current_steps = 0;
      env.reset();
      ++episode;
      if (on_reset) on_reset(episode);
    }
  }
  env.observe(tokens_.data());
  return true;
}

}  // namespace amorph::cli
