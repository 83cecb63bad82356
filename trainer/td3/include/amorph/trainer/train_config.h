// TrainConfig: everything that decides what a TD3 run computes (docs/reference.md §1.4 and 2), with
// the presets `paper` and `small`, and one table of named fields through which the command line
// overrides any of them, config.json shows them and a checkpoint checks that a resumed run is the
// same run.
//
// Defaults are the reference's (AM's scripts on top of AM's argument defaults). Every departure
// is a field whose default is the reference's behaviour; docs/training.md says what each does.
//
// Ownership: plain values. Cost: building the field table allocates; nothing here is hot.
// Thread safety: none needed (no shared state). Errors: set_field and validate return a message
// naming the field and the bad value; nothing throws.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "amorph/nn/td3_update.h"
#include "amorph/policy.h"
#include "amorph/sim/env.h"

namespace amorph::trainer {

// How collection treats the end of an episode. The defaults reproduce the reference (AM
// main.py with baselines' SubprocVecEnv); docs/training.md explains each.
struct CollectionOptions {
  // The reference keeps stepping an env that finished its first episode (SubprocVecEnv
  // auto-resets it) and adds those transitions to its buffer until every env of the round is
  // done, with that env's step counters stopped. false: a finished env waits for the round.
  bool continue_finished_envs = true;
  // At an episode end the reference stores the auto-reset env's first observation as next_obs.
  // false: the observation after the final step (what the transition really led to).
  bool post_reset_next_obs = true;
  // The reference's step counters skip the step that ends an episode (a 1000-step timeout counts
  // 999 towards total_timesteps, per_morph_iter and the logged length). true: count it.
  bool count_episode_end_step = false;
};

struct TrainConfig {
  std::string preset = "paper";   // which preset the network came from (paper, small)
  std::vector<std::string> envs;  // morphology names or paths; the trainer sorts them
  NetworkConfig actor;            // features_per_token / token_layout come from the envs
  nn::Td3Config td3;              // discount, tau, policy_noise, noise_clip, policy_freq, lr, clip
  int batch_size = 100;
  // Morphologies per TD3 step: 1 is the reference (one batch of one morphology per step); M > 1
  // steps on M morphologies' batches at once, their gradients averaged (the large-batch mode of
  // docs/scale.md: M times fewer, M times larger steps, each batch on its own MPI rank).
  int morphologies_per_step = 1;
  double expl_noise = 0.126;            // std of the Gaussian exploration noise, per limb
  int64_t start_timesteps = 10000;      // random actions while total < this x number of envs
  int max_episode_steps = 1000;         // TimeLimit; the last step is not terminal
  int64_t rb_max = 10000000;            // total replay budget (the reference's rb_max)
  int64_t replay_size = 0;              // per buffer; 0: the reference's rule (replay_capacity)
  CollectionOptions collection;
  sim::EnvOptions env_options;          // the env's own departures (limb types, kinematics)
  uint64_t seed = 0;
};

// The paper's configuration (AM scripts): d_model 128, 3 layers, 2 heads, ff 256, final norm,
// condition decoder, lr 1e-4, gradient clip 0.1, and the TD3 defaults above.
TrainConfig paper_config();
// The same structure, smaller, for quick runs on a 2-core machine: d_model 64, 2 layers,
// 2 heads, ff 128, lr 3e-4 (docs/training.md gives the measurements behind the choice).
TrainConfig small_config();
// "paper" or "small"; nullopt otherwise.
// A preset ("paper", "small") of an architecture ("transformer", "smp"); nullopt for unknown
// names. SMP's paper preset is the reference's SMP scripts' (msg 32, MLP bases 400-300, both-way
// messages, lr 1e-4, no gradient clipping); its small one is narrower (msg 16, 96-96, lr 3e-4,
// clip 0.1). NerveNet's paper preset is the original's network (hidden 64, 4 propagation steps,
// MLPs 64-64) with the AMORPHEUS TD3 settings; its small one hidden 64, 2 steps, MLPs 64,
// lr 3e-4.
std::optional<TrainConfig> preset_config(const std::string& name,
                                         const std::string& arch = "transformer");
std::vector<std::string> preset_names();

// A list of env names as the command line gives it: ';'-separated when the text holds a ';'
// (one-line variants such as "walker:left1,right1" hold commas), else ','-separated; empty
// items are dropped.
std::vector<std::string> parse_env_list(const std::string& text);

// Per-buffer capacity: replay_size when set, else the reference's rule: 1e6, or
// rb_max // num_envs when num_envs > rb_max // 1e6 (more than 10 envs at rb_max = 10e6).
int64_t replay_capacity(const TrainConfig& config, int num_envs);

// "" if the configuration can run, else what is wrong (the field and its value).
std::string validate(const TrainConfig& config);

// One named field of the configuration. Keys are snake_case; the command line spells them with
// dashes (--expl-noise). value is canonical text: integers in decimal, reals with 17 significant
// digits (exact round trip), bools as true/false, the env list separated by ';' (names may
// hold commas).
struct ConfigField {
  enum class Kind { kInteger, kReal, kBool, kString, kList };
  std::string key;
  Kind kind = Kind::kReal;
  std::string value;
  std::string help;
  bool settable = true;  // false: derived (e.g. features_per_token, from the envs)
};

// Every field of the configuration's architecture, in a stable order (the network, TD3,
// collection, env options, seed).
std::vector<ConfigField> config_fields(const TrainConfig& config);
// Every field of every architecture once, with the paper preset's values (for --help and the
// command line's options).
std::vector<ConfigField> all_config_fields();

// Sets one field from text. Setting d_model also sets encoder_scale to sqrt(d_model), so set
// encoder_scale after d_model to override it. Returns "" or what is wrong.
std::string set_field(TrainConfig& config, const std::string& key, const std::string& value);

// The fields whose values differ between two configurations, as "key: a vs b" lines; empty when
// they describe the same run.
std::vector<std::string> config_differences(const TrainConfig& a, const TrainConfig& b);

}  // namespace amorph::trainer
