// SimBridge: robots simulated in MuJoCo and controlled over LCM by a policy node (`amorph serve`):
// what `amorph sim` runs, and the robot side of the message contract in schemas/*.lcm.
//
// Every control step, robot after robot applies its current action, steps its Env, and at once
// publishes its observation_t (sequence numbers count control steps from 0 within the bridge's
// incarnation, a random number drawn at create(): a restarted bridge is a new incarnation). Real time (default): control steps start
// 1/rate_hz of wall time apart; the action answering a robot's step k must arrive before that
// robot's step k+1 (its deadline: a full period after its observation went out, wherever it is
// in the stepping order), otherwise the robot holds its last action and counts a deadline miss. Lockstep: each step waits until every
// robot is answered or policy_timeout_ms has passed (misses counted the same way), then the next
// step starts at once: as fast as the policy allows, and a dead node cannot hang it.
// Either way the run is round(rate_hz x seconds) control steps; each advances every robot by its
// own Env::dt() of simulated time.
// Every robot's morphology_t is announced at start and every announce_period_s, so a node that
// (re)starts mid-run learns the bodies.
// Actions are checked (messages.h; with a key, their MAC too) and matched by robot id,
// incarnation and sequence: an answer to an older step (late) or to an earlier incarnation, a
// second answer (duplicate), an answer to a step not yet published, or one with the wrong limb
// count is dropped and counted per robot; actions for robot ids this bridge does not run are
// ignored (another bridge's) and counted as foreign.
// One node answers a robot: the first whose answer it takes. Answers from another node id while
// that one still answers (within kNodeSwitchAfterNs) are refused (other_node), counted, and
// reported through BridgeOptions::on_warning once per robot and node: two policy nodes on one
// network. After that long without an answer from its node, a robot takes the next node that
// answers (a restarted node has a new id).
//
// Threads: run() uses the calling thread only (it steps, publishes and reads the action channel
// in one loop: on udpm:// with a UdpmReceiver, every datagram counted in BridgeReport::input;
// round-trip times are taken when the loop handles the answer, so while it is stepping other
// robots an answer waits: the times include that, as a robot's controller would see it). Ownership: the bridge owns its
// Envs and its LCM instance, or borrows one that must outlive it and on which nobody else calls
// handle() during run(). Cost: create() compiles every MJCF (milliseconds per robot, allocates);
// run() allocates only to record round-trip samples (reserved up front for the run's length)
// and, with on_progress, once per progress period for its report.
// Failure: create() returns an error naming the morphology or the LCM URL at fault.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "amorph/node/messages.h"
#include "amorph/node/udpm_receiver.h"
#include "amorph/sim/env.h"

namespace lcm {
class LCM;
class Subscription;
struct ReceiveBuffer;
}  // namespace lcm

namespace amorph::sim {

// A robot whose node has not answered for this long takes answers from another node.
inline constexpr int64_t kNodeSwitchAfterNs = 500'000'000;

struct BridgeProgress;

struct BridgeOptions {
  std::vector<std::string> envs;      // morphology names or MJCF paths: one robot each
  double rate_hz = 500;               // control steps per second of wall time
  double seconds = 10;                // with rate_hz: the number of control steps
  bool lockstep = false;
  double policy_timeout_ms = 100;     // lockstep: the longest wait for one step's answers
  std::string lcm_url = node::kDefaultLcmUrl;
  uint64_t seed = 0;                  // robot r's Env seed is seed + r
  int32_t robot_id_base = 0;          // robot r is robot id robot_id_base + r
  double announce_period_s = 1.0;
  int cpu = -1;                       // pin the calling thread during run() (-1: do not)
  // Authenticated control (node/auth.h): sign every observation and announcement, accept only
  // actions whose MAC verifies. Null: unauthenticated.
  std::shared_ptr<const node::MessageKey> auth_key;
  // Called from run()'s thread when something needs a person's attention (a second node); may be
  // empty. Not on the control path: at most once per robot and node.
  std::function<void(const std::string&)> on_warning;
  std::string channel_prefix;         // node::Channels::with_prefix; "" for the plain names
  // Called from run()'s thread every progress_period_s of wall time (not at all when empty or
  // the period is 0), between two control steps: what a person watching wants to see. It
  // allocates a little (percentiles over the period); keep it off for the tightest loops.
  std::function<void(const BridgeProgress&)> on_progress;
  double progress_period_s = 1.0;
};

// The run so far, for BridgeOptions::on_progress.
struct BridgeProgress {
  int64_t control_steps = 0, planned_steps = 0;
  double wall_s = 0;
  int64_t steps = 0, deadline_misses = 0;   // every robot, since the start
  double rtt_p50_us = 0, rtt_p99_us = 0;    // over the answers of the last period (0: none)
  int64_t answers_in_period = 0;
};

struct RobotReport {
  std::string env;
  int32_t robot_id = 0;
  int limbs = 0;
  int64_t steps = 0;                  // observations published
  int64_t answered = 0;               // answered before their deadline (applied)
  int64_t deadline_misses = 0;        // steps not answered by their deadline: last action held
  // [us] publish to handling of the first answer to each observation, on time or late.
  std::vector<double> rtt_us;
  double total_return = 0;            // sum of rewards over the run (across episodes)
  int64_t episodes = 0;               // episodes that ended (terminated or truncated)
  uint64_t drops[node::kDropReasons] = {};  // this robot's actions refused, by reason
  // Every node id that answered this robot, in order of first answer (at most kMaxNodesReported).
  std::vector<int64_t> node_ids;
  int64_t node_switches = 0;          // times it took a new node after its node fell silent
};
inline constexpr size_t kMaxNodesReported = 8;

struct BridgeReport {
  std::vector<RobotReport> robots;
  int64_t control_steps = 0;          // steps run (fewer than planned if stopped early)
  int64_t overruns = 0;               // real time: steps that started after their slot ended
  double wall_s = 0;
  int64_t incarnation = 0;            // the bridge's, in every observation and announcement
  uint64_t foreign_actions = 0;       // well-formed actions for robot ids not in this bridge
  uint64_t drops[node::kDropReasons] = {};  // actions refused before a robot could be named
  // On udpm://: every datagram the bridge's socket delivered (the bridge reads the action channel
  // with a UdpmReceiver); counts_datagrams is false on other providers.
  node::UdpmStats input;
  bool counts_datagrams = false;
};

class SimBridge;
struct BridgeResult {
  std::unique_ptr<SimBridge> bridge;  // null on failure
  std::string error;
  bool ok() const { return bridge != nullptr; }
};

class SimBridge {
 public:
  static BridgeResult create(const BridgeOptions& options, lcm::LCM* borrowed_lcm = nullptr);

  // Runs every control step (or until *stop becomes true) and reports. Call once.
  BridgeReport run(const std::atomic<bool>* stop = nullptr);

  int robots() const;
  const Env& env(int robot) const;
  const BridgeOptions& options() const { return options_; }

  ~SimBridge();
  SimBridge(const SimBridge&) = delete;
  SimBridge& operator=(const SimBridge&) = delete;

 private:
  struct Robot;
  SimBridge();
  void on_action(const uint8_t* data, size_t size);
  // Handles LCM until deadline_ns (CLOCK_MONOTONIC), or in lockstep until every robot answered.
  void pump_until(int64_t deadline_ns, bool until_all_answered);
  bool all_answered() const;
  // action_ comes from another node than r's: true when r takes it as its node now.
  bool take_node(Robot& r, int64_t now_ns);
  void note_node(Robot& r, int64_t node_id);
  void drain();                        // handles every message already waiting
  void announce();
  void close_deadline(Robot& r);        // an unanswered awaited step becomes a miss

  BridgeOptions options_;
  std::unique_ptr<lcm::LCM> owned_lcm_;
  lcm::LCM* lcm_ = nullptr;
  std::unique_ptr<node::MessageInput> input_;  // the action channel
  node::Channels channels_;
  std::vector<std::unique_ptr<Robot>> robots_;
  amorph_lcm::action_t action_{};     // decode target, capacity for the largest robot
  int max_limbs_ = 0;
  int64_t incarnation_ = 0;
  BridgeReport report_;
};

}  // namespace amorph::sim
