#include "amorph/node/policy_node.h"

#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <lcm/lcm-cpp.hpp>

namespace amorph::node {

std::string set_realtime_priority(int priority) {
  sched_param sp{};
  sp.sched_priority = priority;
  const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
  if (rc != 0)
    return "SCHED_FIFO priority " + std::to_string(priority) + ": " + std::strerror(rc) +
           " (needs root or CAP_SYS_NICE)";
  return "";
}

uint64_t udp_receive_drops() {
  // The inodes of this process's sockets ("socket:[12345]" links in /proc/self/fd)...
  std::set<unsigned long> inodes;
  std::error_code ec;
  for (const auto& fd : std::filesystem::directory_iterator("/proc/self/fd", ec)) {
    const std::string target = std::filesystem::read_symlink(fd.path(), ec).string();
    if (!ec && target.rfind("socket:[", 0) == 0)
      inodes.insert(std::strtoul(target.c_str() + 8, nullptr, 10));
  }
  // ...and the drops column of their lines in /proc/net/udp (inode is field 10, drops 13).
  uint64_t drops = 0;
  for (const char* table : {"/proc/net/udp", "/proc/net/udp6"}) {
    std::ifstream in(table);
    std::string line;
    std::getline(in, line);  // the header
    while (std::getline(in, line)) {
      std::istringstream fields(line);
      std::string f[13];
      for (std::string& x : f) fields >> x;
      if (inodes.count(std::strtoul(f[9].c_str(), nullptr, 10)))
        drops += std::strtoull(f[12].c_str(), nullptr, 10);
    }
  }
  return drops;
}

size_t node_memory_bytes(const NetworkConfig& c, const NodeOptions& o) {
  const size_t slots = static_cast<size_t>(o.max_robots), limbs = static_cast<size_t>(o.max_limbs);
  const size_t token_floats = slots * limbs * static_cast<size_t>(c.features_per_token);
  // The board keeps three buffers per slot, the inference step one more copy, plus the session.
  return sizeof(float) * (4 * token_floats +
                          Session::scratch_floats(c, o.max_limbs, o.max_robots)) +
         slots * limbs * 64;  // actions, headers and wire messages: well under 64 bytes per limb
}

NodeResult PolicyNode::create(std::shared_ptr<const Policy> policy, const NodeOptions& options,
                              lcm::LCM* borrowed_lcm) {
  NodeResult r;
  if (!policy) {
    r.error = "no policy";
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
  // Every buffer's size is known before any is allocated: refuse a node that would not fit.
  const int F = policy->config().features_per_token;
  const size_t node_bytes = node_memory_bytes(policy->config(), options);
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
      node->board_.get(), ObservationLimits{F, options.max_limbs},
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
  node->obs_sub_ = node->lcm_->subscribe(kObservationChannel, &PolicyNode::on_observation,
                                         node.get());
  node->morph_sub_ = node->lcm_->subscribe(kMorphologyChannel, &PolicyNode::on_morphology,
                                           node.get());
  node->action_sub_ = node->lcm_->subscribe(kActionChannel, &PolicyNode::on_action, node.get());
  if (!node->obs_sub_ || !node->morph_sub_ || !node->action_sub_) {
    r.error = "LCM subscribe failed";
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
  if (lcm_) {
    // A borrowed LCM lives on: it must not call back into this node.
    if (obs_sub_) lcm_->unsubscribe(obs_sub_);
    if (morph_sub_) lcm_->unsubscribe(morph_sub_);
    if (action_sub_) lcm_->unsubscribe(action_sub_);
  }
}

void PolicyNode::receive_loop() {
  if (options_.receive_cpu >= 0) pin_this_thread(options_.receive_cpu);
  while (!stop_.load(std::memory_order_relaxed)) lcm_->handleTimeout(50);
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
      if (lcm_->publish(kActionChannel, a.data, static_cast<unsigned>(a.size)) != 0)
        publish_failures_.fetch_add(1, std::memory_order_relaxed);
    }
  }
}

void PolicyNode::on_observation(const lcm::ReceiveBuffer* rbuf, const std::string&) {
  receiver_->on_observation(rbuf->data, rbuf->data_size, monotonic_ns());
}

void PolicyNode::on_morphology(const lcm::ReceiveBuffer* rbuf, const std::string&) {
  receiver_->on_morphology(rbuf->data, rbuf->data_size, monotonic_ns());
}

void PolicyNode::on_action(const lcm::ReceiveBuffer* rbuf, const std::string&) {
  // Our own actions come back too (multicast loopback): only another node id is news. The MAC is
  // checked separately so that a second node is reported whether or not it holds our key.
  const Drop d = decode_action(rbuf->data, rbuf->data_size, kMaxAnnouncedLimbs, &heard_action_);
  if (d != Drop::kNone) {
    action_drops_.add(d);
    return;
  }
  if (heard_action_.node_id == node_id_) return;
  const MessageKey* key = options_.auth_key.get();
  other_node_authenticated_.store(
      key && key->verify(static_cast<const uint8_t*>(rbuf->data), rbuf->data_size),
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
