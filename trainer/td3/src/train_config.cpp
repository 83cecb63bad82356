#include "amorph/trainer/train_config.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <limits>

#include "amorph/nn/actor_critic.h"

namespace amorph::trainer {

namespace {

// The actor's settings of its architecture (the table's rows of an architecture are read and
// set only while the actor is of it).
TransformerConfig& tf(TrainConfig& c) { return c.actor.transformer(); }
const TransformerConfig& tf(const TrainConfig& c) { return c.actor.transformer(); }
SmpConfig& smp(TrainConfig& c) { return *c.actor.as<SmpConfig>(); }
NerveNetConfig& nervenet(TrainConfig& c) { return *c.actor.as<NerveNetConfig>(); }

// "64,64" <-> {64, 64} (an empty text: no hidden layers).
std::string widths_text(const std::vector<int>& widths) {
  std::string s;
  for (size_t i = 0; i < widths.size(); ++i) s += (i ? "," : "") + std::to_string(widths[i]);
  return s;
}

using Kind = ConfigField::Kind;

// The shortest text that reads back as exactly v ("0.1", not "0.10000000000000001"): what
// people write, and still exact for config.json and resume.
std::string real_text(double v) {
  char buf[40];
  for (int digits = 1; digits <= 17; ++digits) {
    std::snprintf(buf, sizeof buf, "%.*g", digits, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

// Env names may contain commas (one-line variants such as "walker:left1,right1"): ';' apart.
std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ";" : "") + v[i];
  return s;
}

bool parse_int(const std::string& s, int64_t* out) {
  if (s.empty()) return false;
  errno = 0;
  char* end = nullptr;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (errno || *end) {
    // Accept integral reals such as 1e4 (the reference writes start_timesteps = 1e4).
    const double d = std::strtod(s.c_str(), &end);
    if (*end || !std::isfinite(d) || d != std::floor(d) || std::abs(d) > 9.0e18) return false;
    *out = static_cast<int64_t>(d);
    return true;
  }
  *out = v;
  return true;
}

bool parse_real(const std::string& s, double* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  *out = std::strtod(s.c_str(), &end);
  return !*end && std::isfinite(*out);
}

bool parse_bool(const std::string& s, bool* out) {
  if (s == "1" || s == "true" || s == "on" || s == "yes") return *out = true, true;
  if (s == "0" || s == "false" || s == "off" || s == "no") return *out = false, true;
  return false;
}

// One row of the field table: how to read and write the field.
struct Descriptor {
  const char* key;
  Kind kind;
  const char* help;
  std::function<std::string(const TrainConfig&)> get;
  std::function<std::string(TrainConfig&, const std::string&)> set;  // null: derived
  const char* architecture = nullptr;  // a setting of this architecture only; null: of all
};

// The rows pushed inside `body` belong to architecture `arch`.
template <typename Body>
void for_architecture(std::vector<Descriptor>& t, const char* arch, Body body) {
  const size_t first = t.size();
  body();
  for (size_t i = first; i < t.size(); ++i) t[i].architecture = arch;
}

template <typename T>
Descriptor int_field(const char* key, const char* help, T TrainConfig::*member, int64_t lo,
                     int64_t hi = std::numeric_limits<int64_t>::max()) {
  return {key, Kind::kInteger, help,
          [member](const TrainConfig& c) { return std::to_string(c.*member); },
          [member, key, lo, hi](TrainConfig& c, const std::string& s) -> std::string {
            int64_t v;
            if (!parse_int(s, &v) || v < lo || v > hi)
              return std::string(key) + ": '" + s + "' is not an integer in " +
                     std::to_string(lo) + ".." + std::to_string(hi);
            c.*member = static_cast<T>(v);
            return "";
          }};
}

// A field reached through an accessor (nested structs).
template <typename T, typename Access>
Descriptor nested_int(const char* key, const char* help, Access access, int64_t lo, int64_t hi) {
  return {key, Kind::kInteger, help,
          [access](const TrainConfig& c) {
            return std::to_string(access(const_cast<TrainConfig&>(c)));
          },
          [access, key, lo, hi](TrainConfig& c, const std::string& s) -> std::string {
            int64_t v;
            if (!parse_int(s, &v) || v < lo || v > hi)
              return std::string(key) + ": '" + s + "' is not an integer in " +
                     std::to_string(lo) + ".." + std::to_string(hi);
            access(c) = static_cast<T>(v);
            return "";
          }};
}

template <typename Access>
Descriptor nested_real(const char* key, const char* help, Access access, double lo, double hi) {
  return {key, Kind::kReal, help,
          [access](const TrainConfig& c) {
            return real_text(access(const_cast<TrainConfig&>(c)));
          },
          [access, key, lo, hi](TrainConfig& c, const std::string& s) -> std::string {
            double v;
            if (!parse_real(s, &v) || v < lo || v > hi)
              return std::string(key) + ": '" + s + "' is not a number in [" + real_text(lo) +
                     ", " + real_text(hi) + "]";
            access(c) = static_cast<std::remove_reference_t<decltype(access(c))>>(v);
            return "";
          }};
}

template <typename Access>
Descriptor nested_bool(const char* key, const char* help, Access access) {
  return {key, Kind::kBool, help,
          [access](const TrainConfig& c) {
            return std::string(access(const_cast<TrainConfig&>(c)) ? "true" : "false");
          },
          [access, key](TrainConfig& c, const std::string& s) -> std::string {
            bool v;
            if (!parse_bool(s, &v))
              return std::string(key) + ": '" + s + "' is not a boolean (1/0, true/false)";
            access(c) = v;
            return "";
          }};
}

constexpr double kHuge = 1e300;

const std::vector<Descriptor>& descriptors() {
  static const std::vector<Descriptor> table = [] {
    std::vector<Descriptor> t;
    t.push_back({"preset", Kind::kString, "the preset the network came from (paper, small)",
                 [](const TrainConfig& c) { return c.preset; }, nullptr});
    t.push_back({"envs", Kind::kList, "training morphologies (sorted, separated by ';')",
                 [](const TrainConfig& c) { return join(c.envs); }, nullptr});
    // The network.
    t.push_back({"features_per_token", Kind::kInteger, "floats per limb token (from the envs)",
                 [](const TrainConfig& c) { return std::to_string(c.actor.features_per_token); },
                 nullptr});
    t.push_back({"token_layout", Kind::kString, "token contract (from the envs)",
                 [](const TrainConfig& c) { return c.actor.token_layout; }, nullptr});
    t.push_back({"arch", Kind::kString,
                 "network architecture: transformer (AMORPHEUS), smp (shared modular policies) or "
                 "nervenet",
                 [](const TrainConfig& c) { return std::string(c.actor.architecture_name()); },
                 [](TrainConfig& c, const std::string& s) -> std::string {
                   if (s == c.actor.architecture_name()) return "";
                   std::optional<TrainConfig> preset = preset_config(c.preset, s);
                   if (!preset)
                     return "arch: '" + s + "' is not one of transformer, smp, nervenet";
                   c.actor.architecture = preset->actor.architecture;
                   return "";
                 }});
    for_architecture(t, TransformerConfig::kName, [&] {
    t.push_back({"d_model", Kind::kInteger, "transformer width (sets encoder_scale = sqrt)",
                 [](const TrainConfig& c) { return std::to_string(tf(c).d_model); },
                 [](TrainConfig& c, const std::string& s) -> std::string {
                   int64_t v;
                   if (!parse_int(s, &v) || v < 1 || v > 4096)
                     return "d_model: '" + s + "' is not an integer in 1..4096";
                   tf(c).d_model = static_cast<int>(v);
                   tf(c).encoder_scale = std::sqrt(static_cast<float>(v));
                   return "";
                 }});
    t.push_back(nested_int<int>("layers", "encoder layers",
                                [](TrainConfig& c) -> int& { return tf(c).layers; }, 1, 64));
    t.push_back(nested_int<int>("heads", "attention heads (divide d_model)",
                                [](TrainConfig& c) -> int& { return tf(c).heads; }, 1, 256));
    t.push_back(nested_int<int>("ff_dim", "feed-forward width",
                                [](TrainConfig& c) -> int& { return tf(c).ff_dim; }, 1, 65536));
    t.push_back(nested_real("encoder_scale", "encoder output scale (sqrt(d_model) in the paper)",
                                [](TrainConfig& c) -> float& { return tf(c).encoder_scale; }, 1e-6,
                            1e6));
    t.push_back(nested_bool("final_norm", "LayerNorm after the encoder stack",
                                [](TrainConfig& c) -> bool& { return tf(c).final_norm; }));
    t.push_back(nested_bool("condition_decoder", "decoder sees concat(h, token)",
                                [](TrainConfig& c) -> bool& { return tf(c).condition_decoder; }));
    t.push_back({"norm_first", Kind::kBool, "pre-norm layers (the reference is post-norm)",
                 [](const TrainConfig& c) {
                   return std::string(tf(c).norm_placement == NormPlacement::kPreNorm
                                          ? "true"
                                          : "false");
                 },
                 [](TrainConfig& c, const std::string& s) -> std::string {
                   bool v;
                   if (!parse_bool(s, &v)) return "norm_first: '" + s + "' is not a boolean";
                   tf(c).norm_placement = v ? NormPlacement::kPreNorm : NormPlacement::kPostNorm;
                   return "";
                 }});
    });
    for_architecture(t, SmpConfig::kName, [&] {
      t.push_back({"messages", Kind::kString,
                   "SMP's message passing: both_ways, bottom_up, top_down or none",
                   [](const TrainConfig& c) {
                     return std::string(to_string(c.actor.as<SmpConfig>()->messages));
                   },
                   [](TrainConfig& c, const std::string& s) -> std::string {
                     for (SmpMessages m : kAllSmpMessages)
                       if (s == to_string(m)) {
                         smp(c).messages = m;
                         return "";
                       }
                     return "messages: '" + s + "' is not one of both_ways, bottom_up, top_down, none";
                   }});
      t.push_back({"graph", Kind::kString,
                   "the graph the messages follow: morphology, star, line (full: NerveNet only)",
                   [](const TrainConfig& c) {
                     return std::string(to_string(c.actor.as<SmpConfig>()->graph));
                   },
                   [](TrainConfig& c, const std::string& s) -> std::string {
                     for (GraphKind g : {GraphKind::kMorphology, GraphKind::kStar, GraphKind::kLine})
                       if (s == to_string(g)) {
                         smp(c).graph = g;
                         return "";
                       }
                     return "graph: '" + s + "' is not one of morphology, star, line";
                   }});
      t.push_back(nested_int<int>("msg_dim", "SMP message size",
                                  [](TrainConfig& c) -> int& { return smp(c).msg_dim; }, 1, 1024));
      t.push_back(nested_int<int>(
          "max_children", "message slots per limb; 0: the most children in the training bodies",
          [](TrainConfig& c) -> int& { return smp(c).max_children; }, 0, 256));
      t.push_back(nested_int<int>("up_hidden", "width of SMP's bottom-up module",
                                  [](TrainConfig& c) -> int& { return smp(c).up_hidden; }, 1, 4096));
      t.push_back(nested_int<int>("mlp_hidden1", "SMP's MLP bases, first hidden layer",
                                  [](TrainConfig& c) -> int& { return smp(c).mlp_hidden1; }, 1,
                                  4096));
      t.push_back(nested_int<int>("mlp_hidden2", "SMP's MLP bases, second hidden layer",
                                  [](TrainConfig& c) -> int& { return smp(c).mlp_hidden2; }, 1,
                                  4096));
    });
    for_architecture(t, NerveNetConfig::kName, [&] {
      t.push_back({"graph", Kind::kString,
                   "the graph the messages follow: morphology, star, line (full: NerveNet only)",
                   [](const TrainConfig& c) {
                     return std::string(to_string(c.actor.as<NerveNetConfig>()->graph));
                   },
                   [](TrainConfig& c, const std::string& s) -> std::string {
                     for (GraphKind g : kAllGraphKinds)
                       if (s == to_string(g)) {
                         nervenet(c).graph = g;
                         return "";
                       }
                     return "graph: '" + s + "' is not one of morphology, star, line, full";
                   }});
      t.push_back(nested_int<int>("hidden_dim", "NerveNet's node state width",
                                  [](TrainConfig& c) -> int& { return nervenet(c).hidden_dim; }, 1,
                                  4096));
      t.push_back(nested_int<int>(
          "propagation_steps", "NerveNet's propagation steps",
          [](TrainConfig& c) -> int& { return nervenet(c).propagation_steps; }, 0, 16));
      t.push_back({"mlp_hidden", Kind::kString,
                   "NerveNet's message and output MLPs' hidden widths, e.g. 64,64 ('' for none)",
                   [](const TrainConfig& c) {
                     return widths_text(c.actor.as<NerveNetConfig>()->mlp_hidden);
                   },
                   [](TrainConfig& c, const std::string& s) -> std::string {
                     std::vector<int> widths;
                     size_t at = 0;
                     while (at < s.size()) {
                       size_t comma = s.find(',', at);
                       if (comma == std::string::npos) comma = s.size();
                       int64_t v;
                       if (!parse_int(s.substr(at, comma - at), &v) || v < 1 || v > 4096)
                         return "mlp_hidden: '" + s + "' is not a list of widths in 1..4096";
                       widths.push_back(static_cast<int>(v));
                       at = comma + 1;
                     }
                     if (widths.size() > static_cast<size_t>(NerveNetConfig::kMaxMlpLayers))
                       return "mlp_hidden: at most 4 hidden layers";
                     nervenet(c).mlp_hidden = widths;
                     return "";
                   }});
    });
    t.push_back(nested_real("max_action", "action bound (tanh times this)",
                            [](TrainConfig& c) -> float& { return c.actor.output_scale; }, 1e-6,
                            1e6));
    // TD3.
    t.push_back(nested_real("lr", "Adam learning rate (actor and critics)",
                            [](TrainConfig& c) -> double& { return c.td3.lr; }, 0, 1));
    t.push_back(nested_real("grad_clip", "gradient-norm clip, actor and critics; <= 0: off",
                            [](TrainConfig& c) -> double& { return c.td3.grad_clip; }, -kHuge,
                            kHuge));
    t.push_back(nested_real("discount", "discount factor",
                            [](TrainConfig& c) -> double& { return c.td3.discount; }, 0, 1));
    t.push_back(nested_real("tau", "Polyak weight of the online networks",
                            [](TrainConfig& c) -> double& { return c.td3.tau; }, 0, 1));
    t.push_back(nested_real("policy_noise", "target smoothing noise std",
                            [](TrainConfig& c) -> double& { return c.td3.policy_noise; }, 0,
                            kHuge));
    t.push_back(nested_real("noise_clip", "target smoothing noise clip",
                            [](TrainConfig& c) -> double& { return c.td3.noise_clip; }, 0,
                            kHuge));
    t.push_back(nested_int<int>("policy_freq", "actor and targets every this many iterations",
                                [](TrainConfig& c) -> int& { return c.td3.policy_freq; }, 1,
                                1000000));
    t.push_back(int_field("batch_size", "transitions per TD3 iteration",
                          &TrainConfig::batch_size, 1, 1000000));
    t.push_back(int_field("morphologies_per_step",
                          "batches of this many morphologies per TD3 step, gradients averaged "
                          "(1: the reference)",
                          &TrainConfig::morphologies_per_step, 1, nn::kMaxBatchesPerStep));
    t.push_back(nested_real("expl_noise", "exploration noise std per limb",
                            [](TrainConfig& c) -> double& { return c.expl_noise; }, 0, kHuge));
    t.push_back(int_field("start_timesteps", "random phase: total steps < this x number of envs",
                          &TrainConfig::start_timesteps, 0));
    t.push_back(int_field("max_episode_steps", "time limit; its last step is not terminal",
                          &TrainConfig::max_episode_steps, 1, 100000000));
    t.push_back(int_field("rb_max", "total replay budget (per-buffer rule)", &TrainConfig::rb_max,
                          1));
    t.push_back(int_field("replay_size", "transitions per buffer; 0: the reference's rule",
                          &TrainConfig::replay_size, 0));
    // Collection.
    t.push_back(nested_bool("continue_finished_envs",
                            "finished envs keep stepping until the round ends (reference)",
                            [](TrainConfig& c) -> bool& {
                              return c.collection.continue_finished_envs;
                            }));
    t.push_back(nested_bool("post_reset_next_obs",
                            "store the auto-reset observation as next_obs at episode ends "
                            "(reference)",
                            [](TrainConfig& c) -> bool& {
                              return c.collection.post_reset_next_obs;
                            }));
    t.push_back(nested_bool("count_episode_end_step",
                            "count the step that ends an episode (the reference does not)",
                            [](TrainConfig& c) -> bool& {
                              return c.collection.count_episode_end_step;
                            }));
    // The env's departures.
    t.push_back(nested_bool("fixed_humanoid_limb_types",
                            "humanoid limb types from the joints the reference meant",
                            [](TrainConfig& c) -> bool& {
                              return c.env_options.fixed_humanoid_limb_types;
                            }));
    t.push_back(nested_bool("fixed_nervenet_cheetah_limb_types",
                            "NerveNet cheetah limb types as the reference meant",
                            [](TrainConfig& c) -> bool& {
                              return c.env_options.fixed_nervenet_cheetah_limb_types;
                            }));
    t.push_back(nested_bool("recompute_kinematics", "tokens from the state after the step",
                            [](TrainConfig& c) -> bool& {
                              return c.env_options.recompute_kinematics_after_step;
                            }));
    t.push_back(nested_bool("mujoco_py_xpos_aliasing",
                            "the reference code's absolute limb x (mujoco-py view aliasing)",
                            [](TrainConfig& c) -> bool& {
                              return c.env_options.mujoco_py_xpos_aliasing;
                            }));
    t.push_back(nested_int<uint64_t>("seed", "random seed (networks, envs, noise, sampling)",
                                     [](TrainConfig& c) -> uint64_t& { return c.seed; }, 0,
                                     std::numeric_limits<int64_t>::max()));
    return t;
  }();
  return table;
}

}  // namespace

TrainConfig paper_config() {
  TrainConfig c;
  c.preset = "paper";
  c.actor = nn::paper_actor_config(19, 1.0f);
  c.td3 = nn::Td3Config{};  // AM scripts: lr 1e-4, clip 0.1; TD3 defaults
  c.td3.lr = 1e-4;
  c.td3.grad_clip = 0.1;
  return c;
}

TrainConfig small_config() {
  TrainConfig c = paper_config();
  c.preset = "small";
  tf(c).d_model = 64;
  tf(c).layers = 2;
  tf(c).heads = 2;
  tf(c).ff_dim = 128;
  tf(c).encoder_scale = std::sqrt(64.0f);
  c.td3.lr = 3e-4;
  return c;
}

TrainConfig smp_paper_config() {
  TrainConfig c = paper_config();
  SmpConfig& s = c.actor.architecture.emplace<SmpConfig>();  // msg 32, 400-300, up 64
  s.messages = SmpMessages::kBothWays;
  s.max_children = 0;       // the training bodies' (the reference's findMaxChildren)
  c.td3.grad_clip = -1;     // the SMP scripts clip nothing (grad_clipping_value -1)
  return c;
}

TrainConfig smp_small_config() {
  TrainConfig c = smp_paper_config();
  c.preset = "small";
  SmpConfig& s = smp(c);
  s.msg_dim = 16;
  s.up_hidden = 32;
  s.mlp_hidden1 = 96;
  s.mlp_hidden2 = 96;
  c.td3.lr = 3e-4;
  // Clipped as AMORPHEUS clips: on cheetah_3_back (3000 steps) 6 of seeds 1-7 learned with it,
  // 2 of 5 without (docs/training.md).
  c.td3.grad_clip = 0.1;
  return c;
}

TrainConfig nervenet_paper_config() {
  TrainConfig c = paper_config();
  c.actor.architecture.emplace<NerveNetConfig>();  // the original's: hidden 64, 4 steps, 64-64
  return c;
}

TrainConfig nervenet_small_config() {
  TrainConfig c = nervenet_paper_config();
  c.preset = "small";
  // Hidden 32 with 3 steps did not learn the learning test's task in 3000 steps (seeds 1-3:
  // -1, -23, 2); 64 wide with 2 steps did (58, 96, 55): docs/training.md.
  NerveNetConfig& n = nervenet(c);
  n.hidden_dim = 64;
  n.propagation_steps = 2;
  n.mlp_hidden = {64};
  c.td3.lr = 3e-4;
  return c;
}

std::optional<TrainConfig> preset_config(const std::string& name, const std::string& arch) {
  const bool paper = name == "paper", small = name == "small";
  if (!paper && !small) return std::nullopt;
  if (arch == TransformerConfig::kName) return paper ? paper_config() : small_config();
  if (arch == SmpConfig::kName) return paper ? smp_paper_config() : smp_small_config();
  if (arch == NerveNetConfig::kName) return paper ? nervenet_paper_config() : nervenet_small_config();
  return std::nullopt;
}

std::vector<std::string> preset_names() { return {"paper", "small"}; }

std::vector<std::string> parse_env_list(const std::string& text) {
  const char sep = text.find(';') != std::string::npos ? ';' : ',';
  std::vector<std::string> out;
  size_t start = 0;
  while (start <= text.size()) {
    const size_t end = std::min(text.find(sep, start), text.size());
    if (end > start) out.push_back(text.substr(start, end - start));
    start = end + 1;
  }
  return out;
}

int64_t replay_capacity(const TrainConfig& c, int num_envs) {
  if (c.replay_size > 0) return c.replay_size;
  // main.py: `if num_envs_train > args.rb_max // 1e6: max_size = args.rb_max // num_envs_train`.
  const int64_t per_million = c.rb_max / 1000000;
  if (num_envs > per_million) return std::max<int64_t>(1, c.rb_max / std::max(1, num_envs));
  return 1000000;
}

std::string validate(const TrainConfig& c) {
  if (c.envs.empty()) return "no training envs";
  if (const TransformerConfig* t = c.actor.as<TransformerConfig>())
    if (t->heads < 1 || t->d_model % t->heads != 0)
      return "heads = " + std::to_string(t->heads) + " does not divide d_model = " +
             std::to_string(t->d_model);
  if (c.batch_size < 1) return "batch_size must be >= 1";
  if (c.td3.policy_freq < 1) return "policy_freq must be >= 1";
  if (c.max_episode_steps < 1) return "max_episode_steps must be >= 1";
  if (c.td3.lr < 0) return "lr must be >= 0";
  return "";
}

std::vector<ConfigField> config_fields(const TrainConfig& config) {
  std::vector<ConfigField> out;
  for (const Descriptor& d : descriptors())
    if (!d.architecture || std::string(d.architecture) == config.actor.architecture_name())
      out.push_back(ConfigField{d.key, d.kind, d.get(config), d.help, d.set != nullptr});
  return out;
}

std::vector<ConfigField> all_config_fields() {
  std::vector<ConfigField> out;
  for (const std::string& arch : {std::string(TransformerConfig::kName),
                                  std::string(SmpConfig::kName), std::string(NerveNetConfig::kName)})
    for (const ConfigField& f : config_fields(*preset_config("paper", arch))) {
      bool seen = false;
      for (const ConfigField& g : out) seen = seen || g.key == f.key;
      if (!seen) out.push_back(f);
    }
  return out;
}

std::string set_field(TrainConfig& config, const std::string& key, const std::string& value) {
  // A key may be a row of several architectures (graph): the row of this run's is the one.
  const char* other = nullptr;
  for (const Descriptor& d : descriptors()) {
    if (key != d.key) continue;
    if (d.architecture && std::string(d.architecture) != config.actor.architecture_name()) {
      other = d.architecture;
      continue;
    }
    if (!d.set) return key + " is derived, not set (it comes from the envs)";
    return d.set(config, value);
  }
  if (other)
    return key + " is a setting of the " + other + " architecture; this run's is " +
           config.actor.architecture_name();
  return "unknown configuration field '" + key + "'";
}

std::vector<std::string> config_differences(const TrainConfig& a, const TrainConfig& b) {
  std::vector<std::string> out;
  const std::vector<ConfigField> fa = config_fields(a), fb = config_fields(b);
  auto find = [](const std::vector<ConfigField>& fields, const std::string& key) {
    for (const ConfigField& f : fields)
      if (f.key == key) return &f;
    return static_cast<const ConfigField*>(nullptr);
  };
  for (const ConfigField& f : fa) {
    const ConfigField* g = find(fb, f.key);
    if (!g) out.push_back(f.key + ": " + f.value + " vs (not a setting of " +
                          b.actor.architecture_name() + ")");
    else if (g->value != f.value) out.push_back(f.key + ": " + f.value + " vs " + g->value);
  }
  for (const ConfigField& g : fb)
    if (!find(fa, g.key))
      out.push_back(g.key + ": (not a setting of " + std::string(a.actor.architecture_name()) +
                    ") vs " + g.value);
  return out;
}

}  // namespace amorph::trainer
