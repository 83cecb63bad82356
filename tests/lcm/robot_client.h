// A test robot (or several) for the policy node: announces chain bodies, publishes observation_t
// made from given tokens and collects every action_t that comes back, keyed by (robot id,
// sequence). Over memq:// it shares the node's LCM instance (the node's receive thread then runs
// its handler); over udpm it runs its own handle thread. With a key it signs what it sends and
// takes only actions whose MAC verifies.
#pragma once

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>
#include <optional>
#include <thread>
#include <utility>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "amorph/node/messages.h"
#include "lcm/wire.h"

namespace amorph::testing {

class RobotClient {
 public:
  // own_thread: run a handle() loop here (udpm); false when the node's thread handles (memq).
  RobotClient(lcm::LCM* lcm, bool own_thread, const node::MessageKey* key = nullptr)
      : lcm_(lcm), key_(key) {
    sub_ = lcm_->subscribe(node::kActionChannel, &RobotClient::on_action, this);
    if (own_thread)
      thread_ = std::thread([this] {
        while (!stop_) lcm_->handleTimeout(20);
      });
  }
  ~RobotClient() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    lcm_->unsubscribe(sub_);
  }

  // Announces robot `robot` as a chain of n_limbs limbs under `incarnation` (the robot's first:
  // 1 + its id; pass another to restart it). Later observe() calls for it use this body.
  void announce(int32_t robot, int n_limbs, int F, int64_t incarnation = 0) {
    if (incarnation == 0) incarnation = 1 + robot;
    announce_body(testing::chain_announcement(robot, n_limbs, F, incarnation));
  }
  // Announces any body (tree_announcement); its observations carry its incarnation and hash.
  void announce_body(const amorph_lcm::morphology_t& body) {
    bodies_[body.robot_id] = body;
    publish_raw(node::kMorphologyChannel, encode(body));
  }
  // Publishes one observation: tokens (n_limbs x F), with the incarnation and body hash of the
  // robot's announcement (none: incarnation 1 + id, the chain's hash).
  void observe(int32_t robot, int64_t sequence, int n_limbs, int F,
               const std::vector<float>& tokens) {
    auto it = bodies_.find(robot);
    const amorph_lcm::morphology_t body =
        it != bodies_.end() ? it->second : testing::chain_announcement(robot, n_limbs, F, 1 + robot);
    amorph_lcm::observation_t m = testing::observation_of(body, sequence, tokens);
    m.n_limbs = n_limbs;  // as given, so that a test can send a body that does not fit
    m.features_per_limb = F;
    m.n_tokens = n_limbs * F;
    publish_raw(node::kObservationChannel, encode(m));
  }
  void publish_raw(const char* channel, const std::vector<uint8_t>& bytes) {
    ASSERT_EQ(lcm_->publish(channel, bytes.data(), static_cast<unsigned>(bytes.size())), 0);
  }
  template <typename M>
  std::vector<uint8_t> encode(const M& m) const {
    return amorph::testing::encode_message(m, key_);
  }

  // The action answering (robot, sequence), waiting up to `timeout`; nullopt if none came.
  std::optional<amorph_lcm::action_t> wait_for(int32_t robot, int64_t sequence,
                                               std::chrono::milliseconds timeout =
                                                   std::chrono::milliseconds(5000)) {
    std::unique_lock<std::mutex> lock(mu_);
    const auto key = std::make_pair(robot, sequence);
    cv_.wait_for(lock, timeout, [&] { return actions_.count(key) > 0; });
    auto it = actions_.find(key);
    if (it == actions_.end()) return std::nullopt;
    return it->second;
  }
  // Actions received for (robot, sequence) so far (answers are never duplicated by the node).
  int count(int32_t robot, int64_t sequence) {
    std::lock_guard<std::mutex> lock(mu_);
    return static_cast<int>(counts_[std::make_pair(robot, sequence)]);
  }
  size_t received() {
    std::lock_guard<std::mutex> lock(mu_);
    return total_;
  }
  std::vector<int> batch_sizes() {
    std::lock_guard<std::mutex> lock(mu_);
    return batches_;
  }

 private:
  void on_action(const lcm::ReceiveBuffer* rbuf, const std::string&) {
    amorph_lcm::action_t a{};
    if (node::decode_action(rbuf->data, rbuf->data_size, node::kMaxAnnouncedLimbs, &a, key_) !=
        node::Drop::kNone) {
      ADD_FAILURE() << "the node sent an action that does not pass the checks";
      return;
    }
    std::lock_guard<std::mutex> lock(mu_);
    const auto key = std::make_pair(a.robot_id, a.sequence);
    ++counts_[key];
    ++total_;
    batches_.push_back(a.batch_robots);
    actions_[key] = std::move(a);
    cv_.notify_all();
  }

  lcm::LCM* lcm_;
  const node::MessageKey* key_;
  std::map<int32_t, amorph_lcm::morphology_t> bodies_;
  lcm::Subscription* sub_ = nullptr;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::mutex mu_;
  std::condition_variable cv_;
  std::map<std::pair<int32_t, int64_t>, amorph_lcm::action_t> actions_;
  std::map<std::pair<int32_t, int64_t>, size_t> counts_;
  std::vector<int> batches_;
  size_t total_ = 0;
};

// Polls `condition` every millisecond for up to `timeout`; true once it holds.
template <typename F>
bool eventually(F condition, std::chrono::milliseconds timeout = std::chrono::milliseconds(5000)) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return condition();
}

}  // namespace amorph::testing
