#include "amorph/node/policy_node.h"

#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <poll.h>

#include <algorithm>
#include <cstring>

#include <lcm/lcm-cpp.hpp>

namespace amorph::node {
namespace {
// The channels the node listens to, in the order MessageInput numbers them.
enum NodeChannel : int { kObservations, kAnnouncements, kActions };
}  // namespace

std::string set_realtime_priority(int priority) {
  sched_param sp{};
  sp.sched_priority = priority;
  const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
  if (rc != 0)
    return "SCHED_FIFO priority " + std::to_string(priority) + ": " + std::strerror(rc) +
           " (needs root or CAP_SYS_NICE)";
  return "";
}

size_t node_memory_bytes(const Policy& policy, const NodeOptions& o) {
  const NetworkConfig& c = policy.config();
  const size_t slots = static_cast<size_t>(o.max_robots), limbs = static_cast<size_t>(o.max_limbs);
  const size_t token_floats = slots * limbs * static_cast<size_t>(c.features_per_token);
  // The board keeps three buffers per slot, the inference step one more copy, plus the session.
  return sizeof(float) * (4 * token_floats +
                          Session::scratch_floats(policy, o.max_limbs, o.max_robots)) +
         slots * limbs * 64;  // actions, headers and wire messages: well under 64 bytes per limb
}

NodeResult PolicyNode::create(std::shared_ptr<const Policy> policy, const NodeOptions& options,
                              lcm::LCM* borrowed_lcm) {
  NodeResult r;
  if (!policy) {
    r.error = "no policy";
    return r;
  }
  if (const std::string why = Channels::check_prefix(options.channel_prefix); !why.empty()) {
    r.error = why;
    return r;
  }
  if (options.max_limbs < 1 || options.max_robots < 1) {
    r.error = "max_limbs and max_robots must be >= 1";
    return r;
  }
  if (policy->metadata().role != "actor") {
    r.error = "the policy's role is '" + policy->metadata().role +
              "', not 'actor': the node answers observations with actions, which only an actor "
              "gives (a critic's outputs are values)";
    return r;
  }
  const NetworkConfig& c = policy->config();
  // Every buffer's size is known before any is allocated: refuse a node that would not fit.
  const int F = c.features_per_token;
  const size_t node_bytes = node_memory_bytes(*policy, options);
  if (options.max_limbs > 4096 || options.max_robots > 4096 || node_bytes > kMaxNodeBytes) {
    r.error = "a node for " + std::to_string(options.max_robots) + " robots of " +
              std::to_string(options.max_limbs) + " limbs of " + std::to_string(F) +
              " features would need " + std::to_string(node_bytes >> 20) +
              " MiB (observation board, inference buffers, scratch), over the limit of " +
              std::to_string(kMaxNodeBytes >> 20) + " MiB: lower max_robots or max_limbs";
    return r;
  }
  std::unique_ptr<PolicyNode> node(new PolicyNode());
  node->options_ = options;
  node->channels_ = Channels::with_prefix(options.channel_prefix);
  node->node_id_ = new_run_id();
  const MessageKey* key = options.auth_key.get();
  node->board_ = std::make_unique<ObservationBoard>(options.max_robots, options.max_limbs, F);
  InferenceResult inf = InferenceStep::create(policy, node->board_.get(), node->node_id_, key);
  if (!inf.ok()) {
    r.error = inf.error;
    return r;
  }
  node->inference_ = std::move(inf.step);
  node->receiver_ = std::make_unique<ObservationReceiver>(
      node->board_.get(), ObservationLimits{F, options.max_limbs, c.max_children(),
                                             c.graph() ? *c.graph() : GraphKind::kMorphology},
      options.reclaim_after_ms * 1'000'000, key);
  reserve_action(&node->heard_action_, kMaxAnnouncedLimbs);
  if (borrowed_lcm) {
    node->lcm_ = borrowed_lcm;
  } else {
    node->owned_lcm_ = std::make_unique<lcm::LCM>(options.lcm_url);
    node->lcm_ = node->owned_lcm_.get();
  }
  if (!node->lcm_->good()) {
    r.error = "LCM did not start on '" + options.lcm_url +
              "' (udpm needs a multicast route: see docs/lcm.md)";
    return r;
  }
  // The largest message worth reading: an observation of max_limbs, an announcement, an action
  // of another node for a robot this node could serve.
  const size_t max_message = std::max(
      {static_cast<size_t>(observation_bytes(options.max_limbs * F)),
       max_morphology_bytes(std::min(options.max_limbs, kMaxAnnouncedLimbs)),
       static_cast<size_t>(action_bytes(kMaxAnnouncedLimbs))});
  PolicyNode* self = node.get();
  node->input_ = MessageInput::create(
      node->lcm_, borrowed_lcm != nullptr, options.lcm_url,
      {node->channels_.observations, node->channels_.announcements, node->channels_.actions},
      max_message,
      [self](int channel, const uint8_t* data, size_t size) { self->on_message(channel, data, size); },
      &r.error);
  if (!node->input_) {
    r.error = "cannot listen on '" + options.lcm_url + "': " + r.error;
    return r;
  }
  r.node = std::move(node);
  return r;
}

void PolicyNode::start() {
  if (started_) return;
  started_ = true;
  receive_thread_ = std::thread([this] { receive_loop(); });
  inference_thread_ = std::thread([this] { inference_loop(); });
}

void PolicyNode::stop() {
  stop_.store(true);
  board_->wake();
  if (receive_thread_.joinable()) receive_thread_.join();
  if (inference_thread_.joinable()) inference_thread_.join();
}

PolicyNode::~PolicyNode() {
  stop();
  input_.reset();  // unsubscribes first: a borrowed LCM lives on and must not call back into us
}

void PolicyNode::receive_loop() {
  if (options_.receive_cpu >= 0) pin_this_thread(options_.receive_cpu);
  pollfd p{input_->fd(), POLLIN, 0};
  while (!stop_.load(std::memory_order_relaxed))
    if (::poll(&p, 1, 50) > 0) input_->drain();
}

void PolicyNode::inference_loop() {
  if (options_.inference_cpu >= 0) pin_this_thread(options_.inference_cpu);
  while (!stop_.load(std::memory_order_relaxed)) {
    const uint32_t seen = board_->epoch();
    const int n = inference_->step();
    if (n == 0) {
      board_->wait(seen);
      continue;
    }
    for (int i = 0; i < n; ++i) {
      const EncodedAction& a = inference_->encoded(i);
      if (lcm_->publish(channels_.actions, a.data, static_cast<unsigned>(a.size)) != 0)
        publish_failures_.fetch_add(1, std::memory_order_relaxed);
    }
  }
}

void PolicyNode::on_message(int channel, const uint8_t* data, size_t size) {
  switch (static_cast<NodeChannel>(channel)) {
    case kObservations: receiver_->on_observation(data, size, monotonic_ns()); return;
    case kAnnouncements: receiver_->on_morphology(data, size, monotonic_ns()); return;
    case kActions: on_action(data, size); return;
  }
}

void PolicyNode::on_action(const uint8_t* data, size_t size) {
  // Our own actions come back too (multicast loopback): only another node id is news. The MAC is
  // checked separately so that a second node is reported whether or not it holds our key.
  const Drop d = decode_action(data, size, kMaxAnnouncedLimbs, &heard_action_);
  if (d != Drop::kNone) {
    action_drops_.add(d);
    return;
  }
  if (heard_action_.node_id == node_id_) return;
  const MessageKey* key = options_.auth_key.get();
  other_node_authenticated_.store(
      key && key->verify(data, size),
      std::memory_order_relaxed);
  other_node_id_.store(heard_action_.node_id, std::memory_order_relaxed);
  other_node_actions_.fetch_add(1, std::memory_order_relaxed);
}

NodeStats PolicyNode::stats() const {
  NodeStats s;
  s.observations = receiver_->observations_accepted();
  s.announcements = receiver_->announcements_accepted();
  s.calls = inference_->calls();
  s.answered = inference_->answered();
  s.publish_failures = publish_failures_.load(std::memory_order_relaxed);
  s.restarts = receiver_->restarts();
  s.resyncs = receiver_->resyncs();
  s.other_node_actions = other_node_actions_.load(std::memory_order_relaxed);
  s.other_node_id = other_node_id_.load(std::memory_order_relaxed);
  s.other_node_authenticated = other_node_authenticated_.load(std::memory_order_relaxed);
  s.input = input_->stats();
  s.counts_datagrams = input_->counts_datagrams();
  for (int i = 0; i < kDropReasons; ++i) {
    const Drop d = static_cast<Drop>(i);
    s.observation_drops[i] = receiver_->observation_drops().get(d) + inference_->drops().get(d);
    s.morphology_drops[i] = receiver_->morphology_drops().get(d);
    s.action_drops[i] = action_drops_.get(d);
  }
  return s;
}

int PolicyNode::live_robots(int64_t window_ns) const {
  return receiver_->live_robots(monotonic_ns() - window_ns);
}

}  // namespace amorph::node
