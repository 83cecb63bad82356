// PolicyNode: the policy served over LCM (what `amorph serve` runs). Any number of robots of any
// morphology up to the session's maximum send observation_t; the node answers each with an
// action_t, batching every robot whose observation is waiting into one act_batch call.
//
// Threads and the allocation/locking boundary:
//   receive thread   on udpm://, our own socket read in batches (UdpmReceiver: every datagram
//                    counted); on memq://, LCM's handle loop (LCM allocates and locks there);
//                    decode + checks (ObservationReceiver) into a preallocated board slot;
//        |  lock-free hand-off: one triple buffer per robot (ObservationBoard), a futex wake-up
//   inference thread gather every waiting robot -> one act_batch -> encode into preallocated
//                    buffers (InferenceStep::step: no allocation, lock or system call), then
//                    publish each encoded action: the one call into LCM on this thread, a sendmsg
//                    under LCM's transmit mutex, which the receive thread never holds.
// docs/lcm.md says why publish stays on the inference thread.
//
// Ownership: the node owns its threads, its LCM instance (or borrows one, below) and a Session;
// it keeps the Policy alive. A borrowed LCM (for memq:// tests, where publisher and subscriber
// must share one instance) must outlive the node, and while the node runs its receive thread is
// the one calling handle() on it. An owned LCM on udpm:// only publishes.
//
// Cost: create() allocates everything (the session, 3 board buffers per robot, encode buffers).
// Failure: create() returns an error string (LCM did not start, bad sizes, not an actor);
// malformed messages are counted per reason (stats()) and never stop the node.
//
// A second node: the receive thread also listens to the action channel. An action signed by
// another node id (two policy nodes answering the same robots) is counted in
// NodeStats::other_node_actions, with that node's id: `amorph serve` says so loudly.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>

#include "amorph/node/inference.h"
#include "amorph/node/messages.h"
#include "amorph/node/observation_board.h"
#include "amorph/node/receiver.h"
#include "amorph/node/udpm_receiver.h"
#include "amorph/clock.h"  // monotonic_ns, pin_this_thread
#include "amorph/policy.h"

namespace lcm {
class LCM;
class Subscription;
struct ReceiveBuffer;
}  // namespace lcm

namespace amorph::node {

struct NodeOptions {
  std::string lcm_url = kDefaultLcmUrl;  // ignored with a borrowed LCM
  int max_limbs = 32;                    // the largest robot served
  int max_robots = 32;                   // robots live at once, and the largest batch
  int64_t reclaim_after_ms = 2000;       // a robot silent this long gives up its slot
  int inference_cpu = -1;                // pin the inference thread (-1: do not)
  int receive_cpu = -1;                  // pin the receive thread (-1: do not)
  // Authenticated control: with a key every message in and out carries a MAC (auth.h); without
  // one the mac fields are ignored and sent as zeros.
  std::shared_ptr<const MessageKey> auth_key;
  std::string channel_prefix;            // Channels::with_prefix; "" for the plain names
};

// Counters since start; every field is read from relaxed atomics (a consistent-enough view).
struct NodeStats {
  uint64_t observations = 0;  // accepted
  uint64_t announcements = 0; // accepted
  uint64_t calls = 0;         // act_batch calls
  uint64_t answered = 0;      // actions published
  uint64_t publish_failures = 0;
  uint64_t restarts = 0;      // robots that announced a new incarnation (restarted)
  uint64_t resyncs = 0;       // robots whose sequence was re-based after kResyncAfterNs unserved
  uint64_t other_node_actions = 0;  // actions on the channel from another node id
  int64_t other_node_id = 0;        // the last such node's id (0: none seen)
  bool other_node_authenticated = false;  // ... and whether its MAC verified under our key
  uint64_t observation_drops[kDropReasons] = {};  // by Drop reason (incl. superseded, act_failed)
  uint64_t morphology_drops[kDropReasons] = {};
  uint64_t action_drops[kDropReasons] = {};  // actions heard on the channel that fail the checks
  // On udpm://: every datagram the node's socket delivered, and what went no further than the
  // framing (the kernel's drops at the socket included). counts_datagrams is false on memq://.
  UdpmStats input;
  bool counts_datagrams = false;
};

// The memory a node for these options allocates at create() [bytes], and the most it may.
size_t node_memory_bytes(const Policy& policy, const NodeOptions& options);
inline constexpr size_t kMaxNodeBytes = size_t{1} << 30;

class PolicyNode;
struct NodeResult {
  std::unique_ptr<PolicyNode> node;  // null on failure
  std::string error;
  bool ok() const { return node != nullptr; }
};

class PolicyNode {
 public:
  // Fails, allocating nothing large, on a policy whose metadata role is not "actor", on sizes
  // over 4096 or over kMaxNodeBytes in all; fails after one trial act() on a zero observation
  // that does not succeed; and when LCM does not start.
  static NodeResult create(std::shared_ptr<const Policy> policy, const NodeOptions& options,
                           lcm::LCM* borrowed_lcm = nullptr);

  // Starts both threads. Call once.
  void start();
  // Stops and joins both threads (the receive thread within ~50 ms). Idempotent.
  void stop();
  ~PolicyNode();

  NodeStats stats() const;
  // Robots with an accepted observation in the last `window_ns`.
  int live_robots(int64_t window_ns) const;
  // The per-call samples (act time, batch size), for one reader thread.
  SampleRing& samples() { return inference_->samples(); }
  const NodeOptions& options() const { return options_; }
  const Policy& policy() const { return inference_->session().policy(); }
  int64_t node_id() const { return node_id_; }  // random, drawn at create(); in every action

  PolicyNode(const PolicyNode&) = delete;
  PolicyNode& operator=(const PolicyNode&) = delete;

 private:
  PolicyNode() = default;
  void receive_loop();
  void inference_loop();
  void on_message(int channel, const uint8_t* data, size_t size);
  void on_action(const uint8_t* data, size_t size);

  NodeOptions options_;
  std::unique_ptr<lcm::LCM> owned_lcm_;
  lcm::LCM* lcm_ = nullptr;
  std::unique_ptr<MessageInput> input_;  // the three channels, in NodeChannel order
  Channels channels_;
  int64_t node_id_ = 0;
  amorph_lcm::action_t heard_action_{};  // decode target for other nodes' actions
  DropCounts action_drops_;
  std::atomic<uint64_t> other_node_actions_{0};
  std::atomic<int64_t> other_node_id_{0};
  std::atomic<bool> other_node_authenticated_{false};
  std::unique_ptr<ObservationBoard> board_;
  std::unique_ptr<ObservationReceiver> receiver_;
  std::unique_ptr<InferenceStep> inference_;
  std::thread receive_thread_, inference_thread_;
  std::atomic<bool> stop_{false};
  bool started_ = false;
  std::atomic<uint64_t> publish_failures_{0};
};

// Makes the calling thread SCHED_FIFO at `priority` (1..99; needs root or CAP_SYS_NICE). Threads
// it creates afterwards inherit the policy (LCM's internal receive thread included), so call it
// before creating the LCM instance and the node. Returns "" or what failed.
std::string set_realtime_priority(int priority);

}  // namespace amorph::node
