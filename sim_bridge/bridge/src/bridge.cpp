#include "amorph/sim/bridge.h"

#include <poll.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

#include <lcm/lcm-cpp.hpp>
#include <mujoco/mujoco.h>

#include "amorph/clock.h"

namespace amorph::sim {

using node::Drop;

namespace {

// A robot's hand-over state (Robot::state): the last step it published and what became of that
// step's answer, packed into one atomic so that "the answer arrived in time" and "the deadline
// passed" are decided once, by whichever of the two threads gets there first.
constexpr int64_t kNothingPublished = -1;
constexpr int64_t kOpen = 0;      // awaiting the answer
constexpr int64_t kAnswered = 1;  // thread 0 handed the answer over in time
constexpr int64_t kClosed = 2;    // the deadline passed first: a miss
constexpr int64_t kStatusBits = 2, kStatusMask = (1 << kStatusBits) - 1;
constexpr int64_t slot_state(int64_t step, int64_t status) { return (step << kStatusBits) | status; }
constexpr int64_t step_of(int64_t state) { return state < 0 ? -1 : state >> kStatusBits; }

// The fewest control steps a progress period's percentiles have room for (lockstep).
constexpr double kMinProgressSteps = 4096;

// What one env step of a body costs, in arbitrary units, for dividing the robots among the
// stepping threads: MuJoCo's forward passes per env step (4 per mj_step with RK4, 1 with Euler,
// times frame_skip), each roughly linear in the bodies and degrees of freedom of these planar
// models. Within ~25 % of the measured ratios of docs/sim_bridge.md's env_bench table.
double step_cost(const Env& env) {
  const mjModel* m = env.model();
  const double passes_per_step = m->opt.integrator == mjINT_RK4 ? 4 : 1;
  const double frame_skip = std::max(1.0, std::round(env.dt() / m->opt.timestep));
  return passes_per_step * frame_skip * static_cast<double>(m->nv + m->nbody);
}

// Appends [from, to) to v within v's capacity (what does not fit is left out): no allocation.
void append_within_capacity(std::vector<double>& v, std::vector<double>::const_iterator from,
                            std::vector<double>::const_iterator to) {
  const size_t room = v.capacity() - v.size();
  if (static_cast<size_t>(to - from) > room) to = from + static_cast<long>(room);
  v.insert(v.end(), from, to);
}

// Nearest-rank percentile (as cli/percentiles.h) of v, reordering it in place; no allocation.
double nearest_rank(std::vector<double>& v, double q) {
  if (v.empty()) return 0;
  const size_t rank = static_cast<size_t>(std::ceil(q * static_cast<double>(v.size())));
  const size_t i = std::min(v.size() - 1, rank == 0 ? 0 : rank - 1);
  std::nth_element(v.begin(), v.begin() + static_cast<long>(i), v.end());
  return v[i];
}

}  // namespace

struct SimBridge::Robot {
  // Fixed at create().
  std::unique_ptr<Env> env;
  int32_t id = 0;
  int limbs = 0, features = 0;
  int64_t morphology_hash = 0;
  std::vector<uint8_t> announcement_wire;  // encoded morphology_t, the same all run

  // The robot's stepping thread's during a control step; thread 0 reads them only between
  // control steps (after StepPool::finished()) and after the run.
  struct alignas(64) Stepper {
    std::vector<float> action;             // (limbs) applied at every step until replaced
    amorph_lcm::observation_t observation{};
    std::vector<uint8_t> wire;             // encoded observation_t
    int wire_bytes = 0;
    int64_t steps = 0, deadline_misses = 0, episodes = 0;
    double total_return = 0;
    std::vector<double> step_us;
  } stepper;

  // Thread 0's: what it learns from the answers it reads.
  struct alignas(64) Listener {
    std::vector<float> answer;             // the on-time answer, handed over through `state`
    int64_t node_id = 0;                   // the node this robot takes answers from (0: none yet)
    int64_t node_answered_ns = 0;          // when that node last answered
    std::vector<int64_t> warned_nodes;     // other nodes already reported for this robot
    int64_t answered = 0;
    std::vector<double> rtt_us, arrival_rtt_us;
    uint64_t drops[node::kDropReasons] = {};
    std::vector<int64_t> node_ids;
    int64_t node_switches = 0;
  } listener;

  // The hand-over between the two. state: slot_state(last published step, its answer's status),
  // or kNothingPublished. The stepping thread sets (k, kOpen) after it wrote sent[k] and before
  // it publishes step k; at its next step it turns (k, kOpen) into (k, kClosed) (a miss) unless
  // thread 0 turned it into (k, kAnswered) first, after writing listener.answer. listener.answer
  // is written only while the state is open and read only after it is answered, so the two
  // threads never touch it at once.
  alignas(64) std::atomic<int64_t> state{kNothingPublished};
  // The last kRing observations sent: to time answers and to tell late from duplicate. sequence
  // and sent_ns are the stepping thread's (atomics: thread 0 reads them); answered_sequence is
  // thread 0's. A slot is rewritten kRing steps after it was written, so an answer that old is
  // refused (stale) before its slot is read.
  static constexpr int kRing = 256;
  struct Sent {
    std::atomic<int64_t> sequence{-1};
    std::atomic<int64_t> sent_ns{0};
    int64_t answered_sequence = -1;
  };
  std::array<Sent, kRing> sent;
};

SimBridge::SimBridge() = default;

SimBridge::~SimBridge() {
  pool_.reset();   // joins the stepping threads first: they use the robots and the senders
  input_.reset();  // unsubscribes before a borrowed LCM can call back into us
}

int SimBridge::robots() const { return static_cast<int>(robots_.size()); }
const Env& SimBridge::env(int robot) const { return *robots_[static_cast<size_t>(robot)]->env; }
int SimBridge::threads() const { return pool_->threads(); }
int SimBridge::thread_of(int robot) const { return pool_->thread_of(robot); }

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
  if (options.threads < 0 || options.threads > StepPool::kMaxThreads) {
    r.error = "threads must be in 0.." + std::to_string(StepPool::kMaxThreads) + " (0: one per CPU)";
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
  std::vector<double> costs;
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
    costs.push_back(step_cost(env));
    robot->id = options.robot_id_base + static_cast<int32_t>(i);
    robot->limbs = env.limbs();
    robot->features = env.features_per_limb();
    robot->morphology_hash =
        node::morphology_hash(env.limb_names(), env.parents(), robot->features);
    Robot::Stepper& s = robot->stepper;
    s.action.assign(static_cast<size_t>(robot->limbs), 0.0f);
    robot->listener.answer.assign(static_cast<size_t>(robot->limbs), 0.0f);
    robot->listener.node_ids.reserve(kMaxNodesReported);
    amorph_lcm::observation_t& o = s.observation;
    o.n_limbs = robot->limbs;
    o.features_per_limb = robot->features;
    o.n_tokens = robot->limbs * robot->features;
    o.robot_id = robot->id;
    o.incarnation = b->incarnation_;
    o.morphology_hash = robot->morphology_hash;
    o.tokens.assign(static_cast<size_t>(o.n_tokens), 0.0f);
    s.wire_bytes = node::observation_bytes(o.n_tokens);
    s.wire.resize(static_cast<size_t>(s.wire_bytes));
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

  const int robots = static_cast<int>(b->robots_.size());
  int threads = options.threads > 0 ? options.threads : StepPool::available_cpus();
  threads = std::min(threads, robots);
  // On udpm://, each stepping thread publishes from a socket of its own (unless an observation
  // would not fit one datagram: then LCM, which fragments, sends everything).
  size_t largest = 0;
  for (const auto& robot : b->robots_)
    largest = std::max({largest, robot->stepper.wire.size(), robot->announcement_wire.size()});
  if (!borrowed_lcm && node::is_udpm_url(options.lcm_url) &&
      b->channels_.observations.size() + 1 + largest <= node::UdpmSender::kMaxShortPayload) {
    node::UdpmAddress address;
    if (!node::parse_udpm_url(options.lcm_url, &address, &r.error)) return r;
    for (int i = 0; i < threads; ++i) {
      b->senders_.push_back(node::UdpmSender::open(address, &r.error));
      if (!b->senders_.back()) {
        r.error = "cannot send on '" + options.lcm_url + "': " + r.error;
        return r;
      }
    }
  }
  b->cpus_ = StepPool::cpus_from(options.cpu, threads);
  StepPoolResult pool = StepPool::create(costs, threads, b->cpus_, self);
  if (!pool.ok()) {
    r.error = "stepping threads: " + pool.error;
    return r;
  }
  b->pool_ = std::move(pool.pool);
  b->report_.incarnation = b->incarnation_;
  b->report_.threads = threads;
  b->report_.cpus = b->cpus_;
  r.bridge = std::move(b);
  return r;
}

void SimBridge::publish_observation(int thread, const Robot& r) {
  const Robot::Stepper& s = r.stepper;
  if (!senders_.empty()) {
    senders_[static_cast<size_t>(thread)]->send(channels_.observations, s.wire.data(),
                                                static_cast<size_t>(s.wire_bytes));
    return;
  }
  lcm_->publish(channels_.observations, s.wire.data(), static_cast<unsigned>(s.wire_bytes));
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
  Robot::Listener& l = r.listener;
  auto refuse = [&](Drop why) { ++l.drops[static_cast<int>(why)]; };
  if (action_.incarnation != incarnation_) return refuse(Drop::kStale);  // an earlier run's
  if (action_.n_limbs != r.limbs) return refuse(Drop::kMorphologyMismatch);
  if (action_.node_id != l.node_id && !take_node(r, now)) return refuse(Drop::kOtherNode);
  const int64_t step = action_.sequence;
  const int64_t state = r.state.load(std::memory_order_acquire);
  const int64_t current = step_of(state);
  if (step > current) return refuse(Drop::kUnexpectedSequence);
  if (step < 0 || current - step >= Robot::kRing) return refuse(Drop::kStale);
  Robot::Sent& s = r.sent[static_cast<size_t>(step % Robot::kRing)];
  if (s.sequence.load(std::memory_order_acquire) != step) return refuse(Drop::kStale);
  const int64_t sent_ns = s.sent_ns.load(std::memory_order_relaxed);
  if (s.answered_sequence == step) return refuse(Drop::kDuplicate);
  s.answered_sequence = step;
  l.node_answered_ns = now;
  // The kernel's arrival time, if the input has one; within [sent, now] whatever the clocks did.
  int64_t arrived = input_->arrival_ns();
  arrived = std::clamp(arrived > 0 ? arrived : now, sent_ns, now);
  l.rtt_us.push_back(static_cast<double>(now - sent_ns) * 1e-3);
  l.arrival_rtt_us.push_back(static_cast<double>(arrived - sent_ns) * 1e-3);
  if (step != current || (state & kStatusMask) != kOpen) return refuse(Drop::kStale);  // late
  // In time so far: write the answer, then hand it over, unless the deadline closed meanwhile.
  std::copy(action_.actions.begin(), action_.actions.end(), l.answer.begin());
  int64_t expected = slot_state(step, kOpen);
  if (!r.state.compare_exchange_strong(expected, slot_state(step, kAnswered),
                                       std::memory_order_acq_rel, std::memory_order_relaxed))
    return refuse(Drop::kStale);  // late by a hair: its thread took the deadline first
  ++l.answered;
}

bool SimBridge::take_node(Robot& r, int64_t now_ns) {
  Robot::Listener& l = r.listener;
  const int64_t other = action_.node_id;
  if (l.node_id != 0 && now_ns - l.node_answered_ns < kNodeSwitchAfterNs) {
    // Two nodes answer this robot: keep the one it has, and say so once per node.
    if (std::find(l.warned_nodes.begin(), l.warned_nodes.end(), other) == l.warned_nodes.end()) {
      l.warned_nodes.push_back(other);
      note_node(r, other);
      if (options_.on_warning) {
        char text[320];
        std::snprintf(text, sizeof text,
                      "robot %d (%s) is answered by two policy nodes: %016llx (followed) and "
                      "%016llx (refused); two nodes on one LCM network fight over every robot",
                      r.id, options_.envs[static_cast<size_t>(r.id - options_.robot_id_base)].c_str(),
                      static_cast<unsigned long long>(l.node_id),
                      static_cast<unsigned long long>(other));
        options_.on_warning(text);
      }
    }
    return false;
  }
  if (l.node_id != 0) ++l.node_switches;
  l.node_id = other;
  note_node(r, other);
  return true;
}

void SimBridge::note_node(Robot& r, int64_t node_id) {
  std::vector<int64_t>& ids = r.listener.node_ids;
  if (ids.size() < kMaxNodesReported && std::find(ids.begin(), ids.end(), node_id) == ids.end())
    ids.push_back(node_id);
}

bool SimBridge::all_answered() const {
  for (const auto& r : robots_)
    if ((r->state.load(std::memory_order_acquire) & kStatusMask) != kAnswered) return false;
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
  // What has arrived counts, even if the loop was busy when it came.
  input_->drain();
}

void SimBridge::pump_until_stepped() {
  // The other threads are stepping their robots: read answers as they come meanwhile, so that
  // they are handed over (and timed) at once; the last thread to finish wakes us.
  pollfd p[2] = {{input_->fd(), POLLIN, 0}, {pool_->done_fd(), POLLIN, 0}};
  while (!pool_->finished()) {
    if (::ppoll(p, 2, nullptr, nullptr) <= 0) continue;
    if (p[0].revents & POLLIN) input_->drain();
    if (p[1].revents & POLLIN) pool_->clear_done();
  }
}

void SimBridge::close_deadline(Robot& r) {
  int64_t state = r.state.load(std::memory_order_acquire);
  if (state >= 0 && (state & kStatusMask) == kOpen &&
      r.state.compare_exchange_strong(state, slot_state(step_of(state), kClosed)))
    ++r.stepper.deadline_misses;
}

void SimBridge::announce() {
  for (auto& r : robots_) {
    const std::vector<uint8_t>& a = r->announcement_wire;
    if (senders_.empty() || !senders_[0]->send(channels_.announcements, a.data(), a.size()))
      lcm_->publish(channels_.announcements, a.data(), static_cast<unsigned>(a.size()));
  }
}

void SimBridge::take_answer(Robot& r, int64_t step) noexcept {
  int64_t expected = slot_state(step, kOpen);
  if (r.state.compare_exchange_strong(expected, slot_state(step, kClosed),
                                      std::memory_order_acq_rel, std::memory_order_acquire)) {
    ++r.stepper.deadline_misses;  // nothing in time: the last action is held
    return;
  }
  // Otherwise thread 0 answered it in time (the acquire makes its answer visible).
  if (expected == slot_state(step, kAnswered))
    std::copy(r.listener.answer.begin(), r.listener.answer.end(), r.stepper.action.begin());
}

void SimBridge::advance(Robot& r, int64_t k) noexcept {
  Robot::Stepper& s = r.stepper;
  const int64_t begun = monotonic_ns();
  // This robot's deadline for step k - 1 is now, just before its step k: every robot gets about
  // a full period for its round trip, wherever it sits in its thread's stepping order.
  if (k > 0) take_answer(r, k - 1);
  const StepResult res = r.env->step(s.action.data());
  s.total_return += res.reward;
  if (res.done()) {
    ++s.episodes;
    r.env->reset();
  }
  r.env->observe(s.observation.tokens.data());
  s.observation.sequence = k;
  s.observation.utime = monotonic_ns() / 1000;
  node::encode_message(s.observation, s.wire.data(), s.wire_bytes, options_.auth_key.get());
  const int64_t sent = monotonic_ns();
  s.step_us.push_back(static_cast<double>(sent - begun) * 1e-3);  // reserved for the run
  Robot::Sent& e = r.sent[static_cast<size_t>(k % Robot::kRing)];
  e.sent_ns.store(sent, std::memory_order_relaxed);
  e.sequence.store(k, std::memory_order_release);
  // Open before the publish: an answer can only come after it.
  r.state.store(slot_state(k, kOpen), std::memory_order_release);
  ++s.steps;
}

void SimBridge::step(int thread, int index, int64_t k) noexcept {
  Robot& r = *robots_[static_cast<size_t>(index)];
  if (thread == 0 && k > 0) {
    // Thread 0 reads the action channel between its robots, so that each of its robots'
    // deadlines is judged on everything that has arrived by then (recvmmsg: a system call).
    StepPool::SystemCall reading;
    input_->drain();
  }
  advance(r, k);
  // The one system call per robot and step: its observation out (sendmsg).
  StepPool::SystemCall publishing;
  publish_observation(thread, r);
}

void SimBridge::report_progress(int64_t k, int64_t steps, int64_t start, int64_t now) {
  BridgeProgress p;
  p.control_steps = k + 1;
  p.planned_steps = steps;
  p.wall_s = static_cast<double>(now - start) * 1e-9;
  // One kind of sample after another, each through the same reserved buffer.
  std::vector<double>& v = period_samples_;
  auto percentiles_into = [&](double* p50, double* p99) {
    *p50 = nearest_rank(v, 0.5);
    *p99 = nearest_rank(v, 0.99);
  };
  v.clear();
  for (size_t i = 0; i < robots_.size(); ++i) {
    const Robot& r = *robots_[i];
    ProgressMarks& m = progress_marks_[i];
    p.steps += r.stepper.steps;
    p.deadline_misses += r.stepper.deadline_misses;
    p.period_steps += r.stepper.steps - m.steps;
    p.period_misses += r.stepper.deadline_misses - m.misses;
    m.steps = r.stepper.steps;
    m.misses = r.stepper.deadline_misses;
    append_within_capacity(v, r.listener.rtt_us.begin() + static_cast<long>(m.rtt),
                           r.listener.rtt_us.end());
  }
  p.answers_in_period = static_cast<int64_t>(v.size());
  percentiles_into(&p.rtt_p50_us, &p.rtt_p99_us);
  v.clear();
  for (size_t i = 0; i < robots_.size(); ++i) {
    const std::vector<double>& a = robots_[i]->listener.arrival_rtt_us;
    append_within_capacity(v, a.begin() + static_cast<long>(progress_marks_[i].arrival), a.end());
  }
  percentiles_into(&p.arrival_rtt_p50_us, &p.arrival_rtt_p99_us);
  v.clear();
  for (size_t i = 0; i < robots_.size(); ++i) {
    const std::vector<double>& a = robots_[i]->stepper.step_us;
    append_within_capacity(v, a.begin() + static_cast<long>(progress_marks_[i].step), a.end());
  }
  percentiles_into(&p.step_p50_us, &p.step_p99_us);
  v.clear();
  append_within_capacity(v, report_.tick_us.begin() + static_cast<long>(progress_ticks_),
                         report_.tick_us.end());
  percentiles_into(&p.tick_p50_us, &p.tick_p99_us);
  for (size_t i = 0; i < robots_.size(); ++i) {
    progress_marks_[i].rtt = robots_[i]->listener.rtt_us.size();
    progress_marks_[i].arrival = robots_[i]->listener.arrival_rtt_us.size();
    progress_marks_[i].step = robots_[i]->stepper.step_us.size();
  }
  progress_ticks_ = report_.tick_us.size();
  options_.on_progress(p);
}

BridgeReport SimBridge::run(const std::atomic<bool>* stop) {
  if (!cpus_.empty()) pin_this_thread(cpus_[0]);
  const int64_t steps = std::llround(options_.rate_hz * options_.seconds);
  const int64_t period_ns = std::llround(1e9 / options_.rate_hz);
  const int64_t announce_ns = std::llround(options_.announce_period_s * 1e9);
  const int64_t timeout_ns = std::llround(options_.policy_timeout_ms * 1e6);
  const size_t reserve = static_cast<size_t>(steps);
  for (auto& r : robots_) {
    r->listener.rtt_us.reserve(reserve);
    r->listener.arrival_rtt_us.reserve(reserve);
    r->stepper.step_us.reserve(reserve);
  }
  report_.tick_us.reserve(reserve);
  report_.wake_us.reserve(reserve);
  const int64_t progress_ns =
      options_.on_progress && options_.progress_period_s > 0
          ? std::llround(options_.progress_period_s * 1e9) : 0;
  if (progress_ns > 0) {
    progress_marks_.assign(robots_.size(), ProgressMarks{});
    // A period's samples of one kind (every robot's, or one per control step), for its
    // percentiles: room for twice the period's planned steps (a report waits for the end of a
    // control step), at least kMinProgressSteps (lockstep runs faster than rate_hz); a period
    // with more leaves the rest out of its percentiles rather than allocate.
    const double steps_per_period = std::max(2 * options_.rate_hz * options_.progress_period_s,
                                             static_cast<double>(kMinProgressSteps));
    period_samples_.reserve(static_cast<size_t>(
        std::min(static_cast<double>(steps), steps_per_period) *
        static_cast<double>(robots_.size() + 1)));
  }

  announce();
  const int64_t start = monotonic_ns();
  int64_t t0 = start, next_announce = start + announce_ns;
  int64_t next_progress = start + progress_ns;
  int64_t k = 0;
  for (; k < steps; ++k) {
    if (stop && stop->load(std::memory_order_relaxed)) break;
    if (k > 0 && !options_.lockstep) pump_until(t0 + k * period_ns, false);
    pool_->begin_tick(k);
    pool_->run_own_share();
    pump_until_stepped();
    const TickTiming t = pool_->tick_timing();
    report_.tick_us.push_back(static_cast<double>(t.latest_end_ns - t.begun_ns) * 1e-3);
    report_.wake_us.push_back(static_cast<double>(t.latest_start_ns - t.begun_ns) * 1e-3);
    const int64_t now = monotonic_ns();
    if (now >= next_announce) {
      announce();
      next_announce = now + announce_ns;
    }
    if (progress_ns > 0 && now >= next_progress) {
      report_progress(k, steps, start, now);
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
  for (size_t i = 0; i < robots_.size(); ++i) {
    const Robot& r = *robots_[i];
    RobotReport rr;
    rr.env = options_.envs[i];
    rr.robot_id = r.id;
    rr.limbs = r.limbs;
    rr.thread = pool_->thread_of(static_cast<int>(i));
    rr.steps = r.stepper.steps;
    rr.answered = r.listener.answered;
    rr.deadline_misses = r.stepper.deadline_misses;
    rr.rtt_us = r.listener.rtt_us;
    rr.arrival_rtt_us = r.listener.arrival_rtt_us;
    rr.step_us = r.stepper.step_us;
    rr.total_return = r.stepper.total_return;
    rr.episodes = r.stepper.episodes;
    std::copy(std::begin(r.listener.drops), std::end(r.listener.drops), std::begin(rr.drops));
    rr.node_ids = r.listener.node_ids;
    rr.node_switches = r.listener.node_switches;
    report_.robots.push_back(std::move(rr));
  }
  return report_;
}

}  // namespace amorph::sim
