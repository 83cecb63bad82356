#include "amorph/sim/bridge.h"

#include <poll.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

#include <lcm/lcm-cpp.hpp>

#include "amorph/clock.h"

namespace amorph::sim {

using node::Drop;

struct SimBridge::Robot {
  std::unique_ptr<Env> env;
  int32_t id = 0;
  int limbs = 0, features = 0;
  int64_t morphology_hash = 0;
  std::vector<float> action;              // (limbs) applied at every step until replaced
  amorph_lcm::observation_t observation{};
  std::vector<uint8_t> observation_wire;  // encoded observation_t
  int observation_bytes = 0;
  std::vector<uint8_t> announcement_wire; // encoded morphology_t, the same all run
  // The last kRing observations sent: to time answers and to tell late from duplicate.
  static constexpr int kRing = 256;
  struct Sent {
    int64_t sequence = -1;
    int64_t sent_ns = 0;
    bool answered = false;
  };
  std::array<Sent, kRing> sent;
  int64_t current_step = -1;              // the step whose answer is awaited
  bool current_answered = false;          // ... and has arrived (and will be applied)
  int64_t node_id = 0;                    // the node this robot takes answers from (0: none yet)
  int64_t node_answered_ns = 0;           // when that node last answered
  std::vector<int64_t> warned_nodes;      // other nodes already reported for this robot
  RobotReport report;
};

SimBridge::SimBridge() = default;

SimBridge::~SimBridge() = default;

int SimBridge::robots() const { return static_cast<int>(robots_.size()); }
const Env& SimBridge::env(int robot) const { return *robots_[static_cast<size_t>(robot)]->env; }

BridgeResult SimBridge::create(const BridgeOptions& options, lcm::LCM* borrowed_lcm) {
  BridgeResult r;
  if (options.envs.empty()) {
    r.error = "no robots: name at least one morphology";
    return r;
  }
  if (!(options.rate_hz > 0) || !(options.seconds >= 0) || !(options.policy_timeout_ms >= 0) ||
      !(options.announce_period_s > 0)) {
    r.error = "rate_hz and announce_period_s must be > 0, seconds and policy_timeout_ms >= 0";
    return r;
  }
  if (const std::string why = node::Channels::check_prefix(options.channel_prefix); !why.empty()) {
    r.error = why;
    return r;
  }
  std::unique_ptr<SimBridge> b(new SimBridge());
  b->options_ = options;
  b->channels_ = node::Channels::with_prefix(options.channel_prefix);
  b->incarnation_ = node::new_run_id();
  const node::MessageKey* key = options.auth_key.get();
  for (size_t i = 0; i < options.envs.size(); ++i) {
    std::string error;
    std::optional<Morphology> m = resolve_morphology(options.envs[i], &error);
    if (!m) {
      r.error = "robot " + std::to_string(i) + ": unknown morphology '" + options.envs[i] + "'" +
                (error.empty() ? "" : ": " + error);
      return r;
    }
    EnvResult e = Env::create(*m, options.seed + i);
    if (!e.ok()) {
      r.error = "robot " + std::to_string(i) + " ('" + options.envs[i] + "'): " + e.error;
      return r;
    }
    auto robot = std::make_unique<Robot>();
    robot->env = std::move(e.env);
    const Env& env = *robot->env;
    robot->id = options.robot_id_base + static_cast<int32_t>(i);
    robot->limbs = env.limbs();
    robot->features = env.features_per_limb();
    robot->morphology_hash =
        node::morphology_hash(env.limb_names(), env.parents(), robot->features);
    robot->action.assign(static_cast<size_t>(robot->limbs), 0.0f);
    amorph_lcm::observation_t& o = robot->observation;
    o.n_limbs = robot->limbs;
    o.features_per_limb = robot->features;
    o.n_tokens = robot->limbs * robot->features;
    o.robot_id = robot->id;
    o.incarnation = b->incarnation_;
    o.morphology_hash = robot->morphology_hash;
    o.tokens.assign(static_cast<size_t>(o.n_tokens), 0.0f);
    robot->observation_bytes = node::observation_bytes(o.n_tokens);
    robot->observation_wire.resize(static_cast<size_t>(robot->observation_bytes));
    amorph_lcm::morphology_t a{};
    a.n_limbs = robot->limbs;
    a.robot_id = robot->id;
    a.features_per_limb = robot->features;
    a.incarnation = b->incarnation_;
    a.morphology_hash = robot->morphology_hash;
    a.name = env.morphology().name.substr(0, node::kMaxNameBytes);
    a.limb_names = env.limb_names();
    a.parents = env.parents();
    robot->announcement_wire.resize(static_cast<size_t>(a.getEncodedSize()));
    node::encode_message(a, robot->announcement_wire.data(),
                         static_cast<int>(robot->announcement_wire.size()), key);
    robot->report.env = options.envs[i];
    robot->report.robot_id = robot->id;
    robot->report.limbs = robot->limbs;
    b->max_limbs_ = std::max(b->max_limbs_, robot->limbs);
    b->robots_.push_back(std::move(robot));
  }
  node::reserve_action(&b->action_, b->max_limbs_);
  if (borrowed_lcm) {
    b->lcm_ = borrowed_lcm;
  } else {
    b->owned_lcm_ = std::make_unique<lcm::LCM>(options.lcm_url);
    b->lcm_ = b->owned_lcm_.get();
  }
  if (!b->lcm_->good()) {
    r.error = "LCM did not start on '" + options.lcm_url +
              "' (udpm needs a multicast route: see docs/lcm.md)";
    return r;
  }
  SimBridge* self = b.get();
  b->input_ = node::MessageInput::create(
      b->lcm_, borrowed_lcm != nullptr, options.lcm_url,
      {b->channels_.actions}, static_cast<size_t>(node::action_bytes(b->max_limbs_)),
      [self](int, const uint8_t* data, size_t size) { self->on_action(data, size); }, &r.error);
  if (!b->input_) {
    r.error = "cannot listen on '" + options.lcm_url + "': " + r.error;
    return r;
  }
  b->report_.incarnation = b->incarnation_;
  r.bridge = std::move(b);
  return r;
}

void SimBridge::on_action(const uint8_t* data, size_t size) {
  const int64_t now = monotonic_ns();
  const Drop d = node::decode_action(data, size, max_limbs_, &action_, options_.auth_key.get());
  if (d != Drop::kNone) {
    ++report_.drops[static_cast<int>(d)];
    return;
  }
  const int64_t index = static_cast<int64_t>(action_.robot_id) - options_.robot_id_base;
  if (index < 0 || index >= static_cast<int64_t>(robots_.size())) {
    ++report_.foreign_actions;
    return;
  }
  Robot& r = *robots_[static_cast<size_t>(index)];
  auto refuse = [&](Drop why) { ++r.report.drops[static_cast<int>(why)]; };
  if (action_.incarnation != incarnation_) return refuse(Drop::kStale);  // an earlier run's
  if (action_.n_limbs != r.limbs) return refuse(Drop::kMorphologyMismatch);
  if (action_.node_id != r.node_id && !take_node(r, now)) return refuse(Drop::kOtherNode);
  const int64_t step = action_.sequence;
  if (step > r.current_step) return refuse(Drop::kUnexpectedSequence);
  if (step < 0 || r.current_step - step >= Robot::kRing) return refuse(Drop::kStale);
  Robot::Sent& s = r.sent[static_cast<size_t>(step % Robot::kRing)];
  if (s.sequence != action_.sequence) return refuse(Drop::kStale);
  if (s.answered) return refuse(Drop::kDuplicate);
  s.answered = true;
  r.node_answered_ns = now;
  r.report.rtt_us.push_back(static_cast<double>(now - s.sent_ns) * 1e-3);
  if (step != r.current_step || r.current_answered) return refuse(Drop::kStale);  // late
  r.action.assign(action_.actions.begin(), action_.actions.end());
  r.current_answered = true;
  ++r.report.answered;
}

bool SimBridge::take_node(Robot& r, int64_t now_ns) {
  const int64_t other = action_.node_id;
  if (r.node_id != 0 && now_ns - r.node_answered_ns < kNodeSwitchAfterNs) {
    // Two nodes answer this robot: keep the one it has, and say so once per node.
    if (std::find(r.warned_nodes.begin(), r.warned_nodes.end(), other) == r.warned_nodes.end()) {
      r.warned_nodes.push_back(other);
      note_node(r, other);
      if (options_.on_warning) {
        char text[320];
        std::snprintf(text, sizeof text,
                      "robot %d (%s) is answered by two policy nodes: %016llx (followed) and "
                      "%016llx (refused); two nodes on one LCM network fight over every robot",
                      r.id, r.report.env.c_str(), static_cast<unsigned long long>(r.node_id),
                      static_cast<unsigned long long>(other));
        options_.on_warning(text);
      }
    }
    return false;
  }
  if (r.node_id != 0) ++r.report.node_switches;
  r.node_id = other;
  note_node(r, other);
  return true;
}

void SimBridge::note_node(Robot& r, int64_t node_id) {
  std::vector<int64_t>& ids = r.report.node_ids;
  if (ids.size() < kMaxNodesReported && std::find(ids.begin(), ids.end(), node_id) == ids.end())
    ids.push_back(node_id);
}

bool SimBridge::all_answered() const {
  for (const auto& r : robots_)
    if (!r->current_answered) return false;
  return true;
}

void SimBridge::pump_until(int64_t deadline_ns, bool until_all_answered) {
  pollfd p{input_->fd(), POLLIN, 0};
  while (!(until_all_answered && all_answered())) {
    const int64_t remaining = deadline_ns - monotonic_ns();
    if (remaining <= 0) break;
    timespec ts{static_cast<time_t>(remaining / 1'000'000'000),
                static_cast<long>(remaining % 1'000'000'000)};
    if (ppoll(&p, 1, &ts, nullptr) > 0) input_->drain();
  }
  drain();
}

void SimBridge::drain() {
  // What has arrived counts, even if the loop was busy when it came.
  input_->drain();
}

void SimBridge::close_deadline(Robot& r) {
  if (r.current_step >= 0 && !r.current_answered) ++r.report.deadline_misses;
}

void SimBridge::announce() {
  for (auto& r : robots_)
    lcm_->publish(channels_.announcements, r->announcement_wire.data(),
                  static_cast<unsigned>(r->announcement_wire.size()));
}

BridgeReport SimBridge::run(const std::atomic<bool>* stop) {
  if (options_.cpu >= 0) pin_this_thread(options_.cpu);
  const int64_t steps = std::llround(options_.rate_hz * options_.seconds);
  const int64_t period_ns = std::llround(1e9 / options_.rate_hz);
  const int64_t announce_ns = std::llround(options_.announce_period_s * 1e9);
  const int64_t timeout_ns = std::llround(options_.policy_timeout_ms * 1e6);
  for (auto& r : robots_) r->report.rtt_us.reserve(static_cast<size_t>(steps));

  announce();
  const int64_t start = monotonic_ns();
  int64_t t0 = start, next_announce = start + announce_ns;
  const int64_t progress_ns =
      options_.on_progress && options_.progress_period_s > 0
          ? std::llround(options_.progress_period_s * 1e9) : 0;
  int64_t next_progress = start + progress_ns;
  std::vector<size_t> progress_from(robots_.size(), 0);  // each robot's rtt samples reported
  std::vector<double> period_rtt;
  int64_t k = 0;
  for (; k < steps; ++k) {
    if (stop && stop->load(std::memory_order_relaxed)) break;
    if (k > 0 && !options_.lockstep) pump_until(t0 + k * period_ns, false);
    for (auto& r : robots_) {
      // This robot's deadline is now, just before its next step: every robot gets a full
      // period for its round trip, wherever it sits in the stepping order.
      if (k > 0) {
        drain();
        close_deadline(*r);
      }
      const StepResult res = r->env->step(r->action.data());
      r->report.total_return += res.reward;
      if (res.done()) {
        ++r->report.episodes;
        r->env->reset();
      }
      r->env->observe(r->observation.tokens.data());
      r->observation.sequence = k;
      r->observation.utime = monotonic_ns() / 1000;
      node::encode_message(r->observation, r->observation_wire.data(), r->observation_bytes,
                           options_.auth_key.get());
      r->current_step = k;
      r->current_answered = false;
      Robot::Sent& s = r->sent[static_cast<size_t>(k % Robot::kRing)];
      s.sequence = k;
      s.answered = false;
      s.sent_ns = monotonic_ns();
      lcm_->publish(channels_.observations, r->observation_wire.data(),
                    static_cast<unsigned>(r->observation_bytes));
      ++r->report.steps;
    }
    const int64_t now = monotonic_ns();
    if (now >= next_announce) {
      announce();
      next_announce = now + announce_ns;
    }
    if (progress_ns > 0 && now >= next_progress) {
      BridgeProgress p;
      p.control_steps = k + 1;
      p.planned_steps = steps;
      p.wall_s = static_cast<double>(now - start) * 1e-9;
      period_rtt.clear();
      for (size_t i = 0; i < robots_.size(); ++i) {
        const RobotReport& rr = robots_[i]->report;
        p.steps += rr.steps;
        p.deadline_misses += rr.deadline_misses;
        period_rtt.insert(period_rtt.end(), rr.rtt_us.begin() + progress_from[i], rr.rtt_us.end());
        progress_from[i] = rr.rtt_us.size();
      }
      p.answers_in_period = static_cast<int64_t>(period_rtt.size());
      if (!period_rtt.empty()) {
        auto at = [&](double q) {
          const size_t i = std::min(period_rtt.size() - 1,
                                    static_cast<size_t>(q * static_cast<double>(period_rtt.size())));
          std::nth_element(period_rtt.begin(), period_rtt.begin() + static_cast<long>(i),
                           period_rtt.end());
          return period_rtt[i];
        };
        p.rtt_p50_us = at(0.5);
        p.rtt_p99_us = at(0.99);
      }
      options_.on_progress(p);
      next_progress = now + progress_ns;
    }
    if (options_.lockstep) {
      pump_until(now + timeout_ns, true);
    } else if (now > t0 + (k + 1) * period_ns) {
      // Stepping the robots took longer than the period: the next step starts at once.
      ++report_.overruns;
      if (now > t0 + (k + 2) * period_ns) t0 = now - (k + 1) * period_ns;  // do not burst
    }
  }
  if (k > 0) {
    if (!options_.lockstep) pump_until(t0 + k * period_ns, false);
    for (auto& r : robots_) close_deadline(*r);
  }
  report_.control_steps = k;
  report_.wall_s = static_cast<double>(monotonic_ns() - start) * 1e-9;
  report_.input = input_->stats();
  report_.counts_datagrams = input_->counts_datagrams();
  for (auto& r : robots_) report_.robots.push_back(r->report);
  return report_;
}

}  // namespace amorph::sim
