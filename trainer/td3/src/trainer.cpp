// The multi-morphology TD3 loop (trainer.h). Shapes: L limbs of the env at hand, S features per
// limb, B = batch_size.
#include "amorph/trainer/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <set>
#include <sstream>
#include <stdexcept>
#include <type_traits>

#include "binary_io.h"

namespace amorph::trainer {

namespace {

constexpr char kMagic[8] = {'A', 'M', 'P', 'H', 'C', 'K', 'P', 'T'};
constexpr uint32_t kVersion = 1;
constexpr uint32_t kEndMarker = 0x21444e45u;  // "END!"

// Stream tags for derive_seed.
enum Stream : uint64_t {
  kNetworks = 1,
  kActions = 2,
  kSampling = 3,
  kSmoothing = 4,
  kEnvBase = 1000,
};

// sim::Rng keeps its state private; a checkpoint stores its bytes. It is four 64-bit words with
// no pointers, so its bytes are its state.
static_assert(std::is_trivially_copyable_v<sim::Rng> && sizeof(sim::Rng) == 32);

std::string config_text(const TrainConfig& c) {
  std::string s;
  for (const ConfigField& f : config_fields(c)) s += f.key + "=" + f.value + "\n";
  return s;
}

// The differences between a checkpoint's configuration text and the current configuration.
std::vector<std::string> text_differences(const std::string& stored, const TrainConfig& now) {
  std::vector<std::pair<std::string, std::string>> theirs;
  std::istringstream in(stored);
  for (std::string line; std::getline(in, line);) {
    const size_t eq = line.find('=');
    if (eq != std::string::npos) theirs.emplace_back(line.substr(0, eq), line.substr(eq + 1));
  }
  std::vector<std::string> out;
  std::set<std::string> seen;
  // A field added after the checkpoint was written comes with a default that keeps the old
  // behaviour: absent matches that default.
  const std::vector<ConfigField> defaults =
      config_fields(*preset_config("paper", now.actor.architecture_name()));
  for (const ConfigField& f : config_fields(now)) {
    seen.insert(f.key);
    auto it = std::find_if(theirs.begin(), theirs.end(),
                           [&](const auto& kv) { return kv.first == f.key; });
    auto d = std::find_if(defaults.begin(), defaults.end(),
                          [&](const ConfigField& g) { return g.key == f.key; });
    if (it == theirs.end() && !(d != defaults.end() && d->value == f.value))
      out.push_back(f.key + ": absent in the checkpoint, " + f.value + " now");
    else if (it == theirs.end())
      continue;
    else if (it->second != f.value)
      out.push_back(f.key + ": " + it->second + " in the checkpoint, " + f.value + " now");
  }
  for (const auto& kv : theirs)
    if (!seen.count(kv.first)) out.push_back(kv.first + ": " + kv.second + " in the checkpoint, unknown now");
  return out;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

const char* to_string(TrainError e) noexcept {
  switch (e) {
    case TrainError::kNone: return "none";
    case TrainError::kBadConfig: return "bad_config";
    case TrainError::kUnknownEnv: return "unknown_env";
    case TrainError::kEnvFailed: return "env_failed";
    case TrainError::kIncompatibleEnvs: return "incompatible_envs";
    case TrainError::kNoCheckpoint: return "no_checkpoint";
    case TrainError::kCorruptCheckpoint: return "corrupt_checkpoint";
    case TrainError::kCheckpointMismatch: return "checkpoint_mismatch";
    case TrainError::kIo: return "io";
  }
  return "unknown";
}

uint64_t derive_seed(uint64_t seed, uint64_t stream) {
  uint64_t z = seed + 0x9e3779b97f4a7c15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

Trainer::~Trainer() = default;

namespace {
// With a group, a start succeeds only where it succeeded on every rank: a rank that went on
// alone would wait for the others forever. The failing rank keeps its own message.
void agree_on_start(nn::Collective* group, TrainerResult& r) {
  if (!group) return;
  const int failed = group->max(r.error != TrainError::kNone ? group->rank() + 1 : 0);
  if (failed == 0 || r.error != TrainError::kNone) return;
  r.error = TrainError::kBadConfig;
  r.message = "rank " + std::to_string(failed - 1) + " of " + std::to_string(group->size()) +
              " could not start (its own output says why)";
}
}  // namespace

TrainerResult Trainer::create(const TrainConfig& config, int threads, nn::Collective* group) {
  TrainerResult r;
  std::unique_ptr<Trainer> t(new Trainer());
  r.error = t->init(config, threads, group, &r.message);
  agree_on_start(group, r);
  if (r.error == TrainError::kNone) r.trainer = std::move(t);
  return r;
}

TrainerResult Trainer::load(const std::string& path, const TrainConfig& config, int threads,
                            nn::Collective* group) {
  TrainerResult r;
  std::unique_ptr<Trainer> t(new Trainer());
  r.error = t->init(config, threads, group, &r.message);
  if (r.error == TrainError::kNone) r.error = t->read_state(path, &r.message);
  agree_on_start(group, r);
  if (r.error == TrainError::kNone) r.trainer = std::move(t);
  return r;
}

TrainError Trainer::init(const TrainConfig& config, int threads, nn::Collective* group,
                         std::string* error) {
  group_ = group;
  config_ = config;
  std::sort(config_.envs.begin(), config_.envs.end());
  for (size_t i = 1; i < config_.envs.size(); ++i)
    if (config_.envs[i] == config_.envs[i - 1]) {
      *error = "env '" + config_.envs[i] + "' is listed twice (one buffer per morphology)";
      return TrainError::kIncompatibleEnvs;
    }
  if (config_.envs.empty()) {
    *error = "no training envs";
    return TrainError::kBadConfig;
  }
  if (threads < 1 || threads > 256) {
    *error = "threads = " + std::to_string(threads) + ", must be in 1..256";
    return TrainError::kBadConfig;
  }
  const int n = static_cast<int>(config_.envs.size());
  for (int i = 0; i < n; ++i) {
    std::string why;
    std::optional<sim::Morphology> m = sim::resolve_morphology(config_.envs[i], &why);
    if (!m) {
      *error = "unknown env '" + config_.envs[i] + "': " + why;
      return TrainError::kUnknownEnv;
    }
    m->rules.max_episode_steps = config_.max_episode_steps;
    const uint64_t seed = derive_seed(config_.seed, kEnvBase + i);
    sim::EnvResult e = sim::Env::create(*m, seed, config_.env_options);
    if (!e.ok()) {
      *error = e.error;
      return TrainError::kEnvFailed;
    }
    if (i > 0 && e.env->features_per_limb() != envs_[0]->features_per_limb()) {
      *error = "env '" + config_.envs[i] + "' has " + std::to_string(e.env->features_per_limb()) +
               " features per limb (" + e.env->token_layout() + ") but '" + config_.envs[0] +
               "' has " + std::to_string(envs_[0]->features_per_limb()) + " (" +
               envs_[0]->token_layout() + "): one policy reads one token layout";
      return TrainError::kIncompatibleEnvs;
    }
    morphologies_.push_back(*m);
    envs_.push_back(std::move(e.env));
    env_seeds_.push_back(seed);
    env_resets_.push_back(0);
    max_limbs_ = std::max(max_limbs_, envs_.back()->limbs());
  }
  features_ = envs_[0]->features_per_limb();
  config_.actor.features_per_token = features_;
  config_.actor.token_layout = envs_[0]->token_layout();
  if (SmpConfig* s = config_.actor.as<SmpConfig>(); s && s->max_children == 0) {
    // The reference's findMaxChildren: the most children any limb has in a training body, on
    // the graph the messages follow (at least one slot).
    s->max_children = 1;
    for (const auto& env : envs_) {
      std::vector<int> counts(env->parents().size());
      s->max_children = std::max(s->max_children,
                                 most_children(s->graph, env->parents().data(), env->limbs(),
                                               counts.data()));
    }
  }
  if (std::string why = validate(config_); !why.empty()) {
    *error = why;
    return TrainError::kBadConfig;
  }
  const int64_t capacity = replay_capacity(config_, n);
  for (int i = 0; i < n; ++i)
    buffers_.push_back(std::make_unique<ReplayBuffer>(envs_[i]->limbs(), features_, capacity));
  try {
    learner_ = std::make_unique<nn::Td3Learner>(
        config_.actor, config_.td3, derive_seed(config_.seed, kNetworks), config_.batch_size,
        max_limbs_, threads, std::vector<int>{},
        nn::Td3Parallel{group, config_.morphologies_per_step});
    actor_ws_ = learner_->networks().actor_model->workspace(1, max_limbs_);
  } catch (const std::exception& e) {
    *error = e.what();
    return TrainError::kBadConfig;
  }
  action_rng_.reseed(derive_seed(config_.seed, kActions));
  sample_rng_.reseed(derive_seed(config_.seed, kSampling));
  smoothing_rng_.seed(derive_seed(config_.seed, kSmoothing));
  obs_.resize(n);
  for (int i = 0; i < n; ++i) obs_[i].assign(static_cast<size_t>(envs_[i]->limbs()) * features_, 0);
  next_obs_.assign(static_cast<size_t>(max_limbs_) * features_, 0);
  final_obs_.assign(next_obs_.size(), 0);
  actions_.assign(max_limbs_, 0);
  const int per_step = config_.morphologies_per_step;
  batches_.resize(per_step);
  noise_.assign(per_step, std::vector<float>(static_cast<size_t>(config_.batch_size) * max_limbs_));
  step_batches_.resize(per_step);
  return TrainError::kNone;
}

bool Trainer::random_phase() const {
  return counters_.total_steps < config_.start_timesteps * num_envs();
}

bool Trainer::act(int e, const float* tokens, float* actions) {
  const int L = envs_[e]->limbs();
  const nn::Td3Networks& nets = learner_->networks();
  nets.actor_model->forward(*actor_ws_, *nets.actor_params, tokens, envs_[e]->parents().data(), 1,
                            L);
  const double max_action = config_.actor.output_scale;
  for (int l = 0; l < L; ++l) {
    const double a = actor_ws_->output()[l];
    if (!std::isfinite(a)) return false;
    actions[l] = static_cast<float>(
        std::clamp(a + config_.expl_noise * action_rng_.normal(), -max_action, max_action));
  }
  return true;
}

bool Trainer::collect() {
  const int n = num_envs();
  const CollectionOptions& opt = config_.collection;
  round_ = RoundStats{};
  round_.round = counters_.rounds + 1;
  round_.random_phase = random_phase();
  round_.envs.assign(n, EnvRoundStats{});
  std::vector<char> first_done(n, 0);
  std::vector<double> running_return(n, 0);
  for (int i = 0; i < n; ++i) {
    envs_[i]->reset();
    ++env_resets_[i];
    ++counters_.episodes;
    round_.envs[i].episodes = 1;
    envs_[i]->observe(obs_[i].data());
  }
  const bool reset_at_end = opt.continue_finished_envs || opt.post_reset_next_obs;
  int finished = 0;
  while (finished < n) {
    // main.py decides random vs policy once per lockstep step, before any env moves.
    const bool random = random_phase();
    for (int i = 0; i < n; ++i) {
      if (first_done[i] && !opt.continue_finished_envs) continue;
      sim::Env& env = *envs_[i];
      EnvRoundStats& st = round_.envs[i];
      const int L = env.limbs();
      float* a = actions_.data();
      if (random) {
        for (int l = 0; l < L; ++l) a[l] = static_cast<float>(action_rng_.uniform(-1.0, 1.0));
      } else if (!act(i, obs_[i].data(), a)) {
        diverged_ = true;
        divergence_ = "the actor gave a non-finite action on " + config_.envs[i];
        return false;
      }
      const sim::StepResult res = env.step(a);
      if (res.status == sim::StepStatus::kNonFiniteAction) {
        diverged_ = true;
        divergence_ = "a non-finite action reached " + config_.envs[i];
        return false;
      }
      const bool was_done = first_done[i];
      const bool end = res.done();
      // done_bool: terminal unless this is the time limit's step (main.py sets it to 0 when
      // episode_timesteps + 1 == max_episode_steps, termination or not).
      const float done_bool =
          end && env.episode_steps() != config_.max_episode_steps ? 1.0f : 0.0f;
      if (!was_done) running_return[i] += res.reward;
      const float* stored_next = next_obs_.data();
      if (end) {
        env.observe(final_obs_.data());
        if (!was_done) {
          st.first_return = running_return[i];
          st.first_length = env.episode_steps();
          st.terminated = res.terminated && done_bool != 0.0f;
          first_done[i] = 1;
          ++finished;
        }
        if (reset_at_end) {
          // SubprocVecEnv resets a done env at once and returns the new episode's observation.
          env.reset();
          ++env_resets_[i];
          ++counters_.episodes;
          ++st.episodes;
          env.observe(next_obs_.data());
        }
        if (!opt.post_reset_next_obs) stored_next = final_obs_.data();
      } else {
        env.observe(next_obs_.data());
      }
      buffers_[i]->add(obs_[i].data(), stored_next, a, static_cast<float>(res.reward), done_bool);
      ++st.transitions;
      ++counters_.transitions;
      // main.py counts a step only while the env has never been done, and marks it done before
      // counting, so the step that ends the first episode is not counted.
      if (!was_done && (!end || opt.count_episode_end_step)) {
        ++st.counted_length;
        ++counters_.total_steps;
      }
      // The next action reads the auto-reset observation (continuing) or nothing (waiting).
      std::copy_n(next_obs_.data(), obs_[i].size(), obs_[i].data());
    }
    ++round_.lockstep_steps;
  }
  int64_t counted = 0;
  for (const EnvRoundStats& st : round_.envs) counted += st.counted_length;
  round_.per_morph_iter = counted / n;
  return true;
}

Trainer::Outcome Trainer::advance(const std::function<bool()>& should_stop) {
  if (diverged_) return Outcome::kDiverged;
  const auto t0 = std::chrono::steady_clock::now();
  struct AddTime {
    double& total;
    std::chrono::steady_clock::time_point t0;
    ~AddTime() { total += seconds_since(t0); }
  } add_time{train_seconds_, t0};

  if (phase_ == Phase::kBetweenRounds) {
    const bool collected = collect();
    collect_seconds_ += seconds_since(t0);
    if (!collected) return Outcome::kDiverged;
    phase_ = Phase::kUpdating;
    update_env_ = 0;
    update_it_ = 0;
  }
  const nn::Td3Config& td3 = config_.td3;
  const int B = config_.batch_size;
  const int per_step = config_.morphologies_per_step;
  // A stop any rank asks for is every rank's (each must make the same learner calls).
  auto stop_now = [&] {
    const bool stop = should_stop && should_stop();
    return group_ ? group_->max(stop ? 1 : 0) != 0 : stop;
  };
  // The envs in groups of per_step (sorted order); update_env_ is the group's first.
  for (; update_env_ < num_envs(); update_env_ += per_step, update_it_ = 0) {
    const int count = std::min(per_step, num_envs() - update_env_);
    for (; update_it_ < round_.per_morph_iter; ++update_it_) {
      if (stop_now()) return Outcome::kStopped;
      for (int m = 0; m < count; ++m) {
        const int e = update_env_ + m;
        const ReplayBuffer& buf = *buffers_[e];
        const int L = buf.limbs();
        buf.sample(batches_[m], B, sample_rng_);
        nn::draw_smoothing_noise(noise_[m].data(), B * L, td3.policy_noise, td3.noise_clip,
                                 smoothing_rng_);
        step_batches_[m] = nn::Td3Batch{batches_[m].state.data(),
                                        batches_[m].action.data(),
                                        batches_[m].reward.data(),
                                        batches_[m].not_done.data(),
                                        batches_[m].next_state.data(),
                                        noise_[m].data(),
                                        B,
                                        L,
                                        envs_[e]->parents().data()};
      }
      nn::Td3Report rep;
      try {
        rep = learner_->iteration(step_batches_.data(), count, update_it_);
      } catch (const std::invalid_argument& e) {
        // The learner checks batches for non-finite values before changing anything.
        diverged_ = true;
        std::string names = config_.envs[update_env_];
        for (int m = 1; m < count; ++m) names += ", " + config_.envs[update_env_ + m];
        divergence_ = "the learner refused a batch of " + names + ": " + e.what();
        return Outcome::kDiverged;
      }
      if (rep.status != nn::Td3Status::kOk) ++counters_.skipped_updates;
      ++counters_.updates;
      for (int m = 0; m < count; ++m) {
        EnvRoundStats& st = round_.envs[update_env_ + m];
        ++st.updates;
        st.critic_loss_sum += rep.critic_loss;
        if (rep.actor_updated) {
          ++st.actor_updates;
          st.actor_loss_sum += rep.actor_loss;
        }
      }
    }
  }
  phase_ = Phase::kBetweenRounds;
  ++counters_.rounds;
  return Outcome::kRoundDone;
}

std::vector<uint8_t> Trainer::export_actor(const std::string& created_utc,
                                           const std::string& program_version) const {
  const nn::Td3Networks& nets = learner_->networks();
  PolicyMetadata meta;
  meta.role = "actor";
  meta.trained_on = config_.envs;
  meta.training_steps = static_cast<uint64_t>(counters_.total_steps);
  meta.created_utc = created_utc;
  meta.program_version = program_version;
  std::ostringstream notes;
  notes << "amorph train: TD3, preset " << config_.preset << ", seed " << config_.seed
        << ", rounds " << counters_.rounds << ", updates " << counters_.updates
        << ", transitions " << counters_.transitions << "; env options: fixed_humanoid_limb_types="
        << config_.env_options.fixed_humanoid_limb_types
        << " fixed_nervenet_cheetah_limb_types="
        << config_.env_options.fixed_nervenet_cheetah_limb_types
        << " recompute_kinematics=" << config_.env_options.recompute_kinematics_after_step
        << " mujoco_py_xpos_aliasing=" << config_.env_options.mujoco_py_xpos_aliasing
        << " max_episode_steps=" << config_.max_episode_steps;
  meta.notes = notes.str();
  return nn::export_policy(nets.actor_model->layout(), nets.actor.data(), meta);
}

// ---- checkpoints ----------------------------------------------------------------------------

TrainError read_checkpoint_config(const std::string& path, TrainConfig* config,
                                  std::string* error) {
  io::FileReader r(path, kMagic, kVersion);
  const std::string text = r.ok() ? r.str() : "";
  if (!r.ok()) {
    *error = r.error();
    return r.missing() ? TrainError::kNoCheckpoint : TrainError::kCorruptCheckpoint;
  }
  TrainConfig c = paper_config();
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    const size_t eq = line.find('=');
    if (eq == std::string::npos) continue;
    const std::string key = line.substr(0, eq), value = line.substr(eq + 1);
    if (key == "preset") {
      c.preset = value;
    } else if (key == "envs") {
      c.envs.clear();
      std::istringstream names(value);
      for (std::string name; std::getline(names, name, ';');) c.envs.push_back(name);
    } else if (key == "features_per_token" || key == "token_layout") {
      // Derived from the envs.
    } else if (std::string why = set_field(c, key, value); !why.empty()) {
      *error = path + ": its configuration does not read back (" + why + ")";
      return TrainError::kCorruptCheckpoint;
    }
  }
  *config = c;
  return TrainError::kNone;
}

void Trainer::gather_for_save() { learner_->share_optimizer_state(); }

bool Trainer::save(const std::string& path, std::string* error) const {
  io::FileWriter w(path, kMagic, kVersion);
  w.str(config_text(config_));
  w.u32(static_cast<uint32_t>(threads()));
  w.i64(counters_.total_steps);
  w.i64(counters_.rounds);
  w.i64(counters_.updates);
  w.i64(counters_.transitions);
  w.i64(counters_.episodes);
  w.f64(train_seconds_);
  w.u32(phase_ == Phase::kUpdating ? 1 : 0);
  w.i32(update_env_);
  w.i64(update_it_);
  // The round in progress (or the last one).
  w.i64(round_.round);
  w.u32(round_.random_phase);
  w.i64(round_.per_morph_iter);
  w.i32(round_.lockstep_steps);
  w.u64(round_.envs.size());
  for (const EnvRoundStats& s : round_.envs) {
    w.f64(s.first_return);
    w.i32(s.first_length);
    w.i32(s.counted_length);
    w.u32(s.terminated);
    w.i64(s.transitions);
    w.i32(s.episodes);
    w.i64(s.updates);
    w.i64(s.actor_updates);
    w.f64(s.critic_loss_sum);
    w.f64(s.actor_loss_sum);
  }
  // Random streams.
  w.bytes(&action_rng_, sizeof action_rng_);
  w.bytes(&sample_rng_, sizeof sample_rng_);
  std::ostringstream mt;
  mt << smoothing_rng_;
  w.str(mt.str());
  // Envs: re-created from the seed and brought to the same place by replaying the resets.
  w.u64(envs_.size());
  for (size_t i = 0; i < envs_.size(); ++i) {
    w.str(config_.envs[i]);
    w.u64(env_seeds_[i]);
    w.i64(env_resets_[i]);
  }
  // Networks and optimisers.
  const nn::Td3Networks& nets = learner_->networks();
  w.floats(nets.actor.data(), nets.actor.size());
  w.floats(nets.actor_target.data(), nets.actor_target.size());
  w.floats(nets.critic.data(), nets.critic.size());
  w.floats(nets.critic_target.data(), nets.critic_target.size());
  for (const nn::AdamState* a : {&nets.actor_adam, &nets.critic_adam}) {
    w.i64(a->step);
    w.floats(a->m.data(), a->m.size());
    w.floats(a->v.data(), a->v.size());
  }
  // Replay buffers, ring slots in order.
  for (const auto& b : buffers_) {
    w.i32(b->limbs());
    w.i32(b->features());
    w.i64(b->capacity());
    w.i64(b->size());
    w.i64(b->ptr());
    w.i64(b->added());
    for (int64_t r = 0; r < b->runs(); ++r)
      w.bytes(b->run(r), static_cast<size_t>(b->run_records(r)) * b->floats_per_transition() *
                             sizeof(float));
  }
  w.i64(counters_.skipped_updates);
  w.u32(kEndMarker);
  if (!w.commit()) {
    *error = w.error();
    return false;
  }
  return true;
}

TrainError Trainer::read_state(const std::string& path, std::string* error) {
  io::FileReader r(path, kMagic, kVersion);
  if (!r.ok()) {
    *error = r.error();
    return r.missing() ? TrainError::kNoCheckpoint : TrainError::kCorruptCheckpoint;
  }
  auto corrupt = [&](const std::string& what) {
    *error = path + ": " + (r.ok() ? what : r.error());
    return TrainError::kCorruptCheckpoint;
  };
  const std::string stored = r.str();
  if (!r.ok()) return corrupt("");
  if (std::vector<std::string> diff = text_differences(stored, config_); !diff.empty()) {
    std::string msg = path + " was written by a run with another configuration:";
    for (const std::string& d : diff) msg += "\n  " + d;
    *error = msg;
    return TrainError::kCheckpointMismatch;
  }
  r.u32();  // the thread count of the run that wrote it (informational)
  counters_.total_steps = r.i64();
  counters_.rounds = r.i64();
  counters_.updates = r.i64();
  counters_.transitions = r.i64();
  counters_.episodes = r.i64();
  train_seconds_ = r.f64();
  const uint32_t phase = r.u32();
  update_env_ = r.i32();
  update_it_ = r.i64();
  round_ = RoundStats{};
  round_.round = r.i64();
  round_.random_phase = r.u32() != 0;
  round_.per_morph_iter = r.i64();
  round_.lockstep_steps = r.i32();
  const uint64_t round_envs = r.u64();
  if (!r.ok() || phase > 1 || round_envs > envs_.size() ||
      (phase == 1 && round_envs != envs_.size()) || update_env_ < 0 ||
      update_env_ > num_envs() + config_.morphologies_per_step ||
      update_env_ % config_.morphologies_per_step != 0 || update_it_ < 0 || round_.per_morph_iter < 0 ||
      counters_.total_steps < 0 || counters_.rounds < 0)
    return corrupt("its counters are inconsistent");
  phase_ = phase == 1 ? Phase::kUpdating : Phase::kBetweenRounds;
  round_.envs.resize(round_envs);
  for (EnvRoundStats& s : round_.envs) {
    s.first_return = r.f64();
    s.first_length = r.i32();
    s.counted_length = r.i32();
    s.terminated = r.u32() != 0;
    s.transitions = r.i64();
    s.episodes = r.i32();
    s.updates = r.i64();
    s.actor_updates = r.i64();
    s.critic_loss_sum = r.f64();
    s.actor_loss_sum = r.f64();
  }
  r.bytes(&action_rng_, sizeof action_rng_);
  r.bytes(&sample_rng_, sizeof sample_rng_);
  {
    std::istringstream mt(r.str(1 << 16));
    mt >> smoothing_rng_;
    if (!r.ok() || mt.fail()) return corrupt("its smoothing-noise generator state is unreadable");
  }
  if (r.u64() != envs_.size()) return corrupt("it holds another number of envs");
  for (size_t i = 0; i < envs_.size(); ++i) {
    const std::string name = r.str();
    const uint64_t seed = r.u64();
    const int64_t resets = r.i64();
    if (!r.ok() || name != config_.envs[i] || seed != env_seeds_[i] || resets < 0)
      return corrupt("env #" + std::to_string(i) + " ('" + name + "') does not match");
    env_resets_[i] = resets;
  }
  nn::Td3Networks& nets = learner_->networks();
  r.floats(nets.actor.data(), nets.actor.size(), "the actor");
  r.floats(nets.actor_target.data(), nets.actor_target.size(), "the actor target");
  r.floats(nets.critic.data(), nets.critic.size(), "the critics");
  r.floats(nets.critic_target.data(), nets.critic_target.size(), "the critic targets");
  for (nn::AdamState* a : {&nets.actor_adam, &nets.critic_adam}) {
    a->step = r.i64();
    r.floats(a->m.data(), a->m.size(), "an Adam first moment");
    r.floats(a->v.data(), a->v.size(), "an Adam second moment");
  }
  if (!r.ok()) return corrupt("");
  for (size_t i = 0; i < buffers_.size(); ++i) {
    ReplayBuffer& b = *buffers_[i];
    const int limbs = r.i32(), features = r.i32();
    const int64_t capacity = r.i64(), size = r.i64(), ptr = r.i64(), added = r.i64();
    if (!r.ok() || limbs != b.limbs() || features != b.features() || capacity != b.capacity())
      return corrupt("the replay buffer of '" + config_.envs[i] + "' has another shape");
    const uint64_t need = static_cast<uint64_t>(size) * b.floats_per_transition() * sizeof(float);
    if (size < 0 || need > r.remaining())
      return corrupt("the replay buffer of '" + config_.envs[i] + "' runs past the file's end");
    try {
      b.restore(size, ptr, added, [&](int64_t, float* dst, int64_t records) {
        r.bytes(dst, static_cast<size_t>(records) * b.floats_per_transition() * sizeof(float));
      });
    } catch (const std::invalid_argument& e) {
      return corrupt(e.what());
    }
  }
  // Written by later versions of format 1 only: a file without it ends at the marker.
  if (r.remaining() == sizeof(int64_t) + sizeof(uint32_t)) counters_.skipped_updates = r.i64();
  if (r.u32() != kEndMarker || !r.ok() || r.remaining() != 0)
    return corrupt("it does not end where its sections do");
  // Bring every env to the same point of its random stream: create() reset it once; replay the
  // resets the original run made. Between rounds and after a round's collection the env's state
  // is about to be replaced by the next round's reset, so the stream position is all there is.
  for (size_t i = 0; i < envs_.size(); ++i)
    for (int64_t k = 0; k < env_resets_[i]; ++k) envs_[i]->reset();
  for (size_t i = 0; i < envs_.size(); ++i) envs_[i]->observe(obs_[i].data());
  return TrainError::kNone;
}

}  // namespace amorph::trainer
