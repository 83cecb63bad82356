// SimBridge: robots simulated in MuJoCo and controlled over LCM by a policy node (`amorph serve`):
// what `amorph sim` runs, and the robot side of the message contract in schemas/*.lcm.
//
// Every control step, each robot (on its stepping thread, below) applies its current action,
// steps its Env, and at once publishes its observation_t (sequence numbers count control steps
// from 0 within the bridge's incarnation, a random number drawn at create(): a restarted bridge
// is a new incarnation). Real time (default): control steps start 1/rate_hz of wall time apart;
// the action answering a robot's step k must arrive before that robot's step k+1 (its deadline:
// about a full period after its observation went out, wherever it is in its thread's stepping
// order), otherwise the robot holds its last action and counts a deadline miss. Lockstep: each
// step waits until every robot is answered or policy_timeout_ms has passed (misses counted the
// same way), then the next step starts at once: as fast as the policy allows, and a dead node
// cannot hang it.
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
// Threads: run()'s caller is thread 0 of a StepPool (step_pool.h) of BridgeOptions::threads
// stepping threads; each robot is stepped by one of them all run (shares fixed at create() from
// a cost estimate per body). Per control step, each thread steps its robots one after another
// (take the answer to the last step or count the miss, apply it, step the Env, observe, encode,
// publish); the step ends when every thread is done (a barrier), then thread 0 announces,
// reports progress and waits for the next step's start. Thread 0 alone reads the action channel
// (on udpm:// with a UdpmReceiver, every datagram counted in BridgeReport::input): between its
// own robots and, while the other threads step theirs or it waits for the next step, whenever
// something arrives. It checks each answer and hands it to its robot through a per-robot atomic
// hand-over (no lock): the answer counts if it was handed over before the robot's stepping
// thread took the step's deadline, else it is late. With threads = 1 this is the one-thread
// loop exactly.
// Round trips, both ways, from the observation's publish (RobotReport): rtt_us until thread 0
// handled the answer, which includes any time it spent stepping its own robots before it looked
// (as a robot's controller running this loop would see it); arrival_rtt_us until the answer
// reached the sim's socket (the kernel's receive timestamp, read in the handler: what the network
// and the node took); beside them step_us, the robot's own stepping time, and per control step
// BridgeReport::tick_us.
// Real time: after create(), run() allocates nothing (the samples are reserved for the run's
// length; tests/lcm/bridge_no_alloc_test.cpp counts whole runs), and a robot's step takes no
// lock and makes no system call but its publish (one sendmsg: on udpm:// each stepping thread
// sends from a socket of its own, node::UdpmSender, not through LCM's mutex) and, on thread 0,
// the reads of the action channel (recvmmsg): the RealtimeSanitizer build aborts otherwise
// (tests/lcm/bridge_realtime_test.cpp). Between control steps thread 0 polls, and the pool
// wakes and waits through a futex and an eventfd. With on_progress, one callback per period.
// Ownership: the bridge owns its Envs, its pool, its sockets and its LCM instance, or borrows an
// LCM that must outlive it and on which nobody else calls handle() during run() (then every
// thread publishes through it, which LCM serialises with its mutex: for memq:// tests).
// Cost: create() compiles every MJCF (milliseconds per robot), starts threads - 1 threads,
// allocates; run() reserves 3 samples per robot and step and 2 per step (8 bytes each: 3.9 MB
// for 32 robots over 5000 steps).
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
#include "amorph/node/udpm_sender.h"
#include "amorph/sim/env.h"
#include "amorph/sim/step_pool.h"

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
  // Stepping threads, run()'s caller included (1..StepPool::kMaxThreads); 0: one per CPU this
  // process may run on. Never more than one per robot.
  int threads = 0;
  // Pin stepping thread i to the i-th CPU this process may run on, counting from CPU `cpu`
  // (StepPool::cpus_from; thread 0, the caller, during run()). -1: do not pin.
  int cpu = -1;
  // Authenticated control (node/auth.h): sign every observation and announcement, accept only
  // actions whose MAC verifies. Null: unauthenticated.
  std::shared_ptr<const node::MessageKey> auth_key;
  // Called from run()'s thread when something needs a person's attention (a second node); may be
  // empty. Not on the control path: at most once per robot and node.
  std::function<void(const std::string&)> on_warning;
  std::string channel_prefix;         // node::Channels::with_prefix; "" for the plain names
  // Called from run()'s thread every progress_period_s of wall time (not at all when empty or
  // the period is 0), between two control steps: what a person watching wants to see. The
  // bridge's side allocates nothing (the period's percentiles use a buffer reserved by run();
  // samples beyond it are left out of them); what the callback does is the caller's.
  std::function<void(const BridgeProgress&)> on_progress;
  double progress_period_s = 1.0;
};

// The run so far, for BridgeOptions::on_progress.
struct BridgeProgress {
  int64_t control_steps = 0, planned_steps = 0;
  double wall_s = 0;
  int64_t steps = 0, deadline_misses = 0;   // every robot, since the start
  int64_t period_steps = 0, period_misses = 0;  // every robot, in the last period
  // Over the last period (0: no sample): the round trips of its answers, both ways
  // (RobotReport), the robots' step times and the control steps' stepping times.
  double rtt_p50_us = 0, rtt_p99_us = 0;
  double arrival_rtt_p50_us = 0, arrival_rtt_p99_us = 0;
  double step_p50_us = 0, step_p99_us = 0;
  double tick_p50_us = 0, tick_p99_us = 0;
  int64_t answers_in_period = 0;
};

struct RobotReport {
  std::string env;
  int32_t robot_id = 0;
  int limbs = 0;
  int64_t steps = 0;                  // observations published
  int64_t answered = 0;               // answered before their deadline (applied)
  int64_t deadline_misses = 0;        // steps not answered by their deadline: last action held
  int thread = 0;                     // the stepping thread that steps it (0: run()'s caller)
  // [us] per first answer to an observation, on time or late, from the observation's publish:
  // until thread 0 handled it (its stepping included) ...
  std::vector<double> rtt_us;
  // ... and until it reached the sim's socket (kernel receive timestamp on udpm://; on other
  // providers the moment it was handled): what the network and the node took.
  std::vector<double> arrival_rtt_us;
  // [us] per control step, the robot's own stepping: take the answer, apply it, step the Env,
  // observe, encode (and sign).
  std::vector<double> step_us;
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
  int threads = 1;                    // stepping threads
  std::vector<int> cpus;              // the CPU of each stepping thread (empty: not pinned)
  // [us] per control step: from its start until the last stepping thread finished its robots ...
  std::vector<double> tick_us;
  // ... and until the last stepping thread started them (its wake-up; 0 with one thread).
  std::vector<double> wake_us;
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

class SimBridge : private StepPool::Work {
 public:
  static BridgeResult create(const BridgeOptions& options, lcm::LCM* borrowed_lcm = nullptr);

  // Runs every control step (or until *stop becomes true) and reports. Call once.
  BridgeReport run(const std::atomic<bool>* stop = nullptr);

  int robots() const;
  const Env& env(int robot) const;
  int threads() const;                // stepping threads (BridgeOptions::threads resolved)
  int thread_of(int robot) const;     // the stepping thread of a robot
  const BridgeOptions& options() const { return options_; }

  ~SimBridge();
  SimBridge(const SimBridge&) = delete;
  SimBridge& operator=(const SimBridge&) = delete;

 private:
  struct Robot;
  SimBridge();
  // StepPool::Work: one robot's control step on its stepping thread.
  void step(int thread, int robot, int64_t tick) noexcept override;
  // The robot's step between the deadline and the publish: nothing blocking (AMORPH_NONBLOCKING).
  void advance(Robot& r, int64_t k) noexcept AMORPH_NONBLOCKING;
  // The deadline of step `step`: its answer, if handed over, becomes the action; else a miss.
  void take_answer(Robot& r, int64_t step) noexcept AMORPH_NONBLOCKING;
  // Publishes robot r's encoded observation from stepping thread `thread`.
  void publish_observation(int thread, const Robot& r);
  void on_action(const uint8_t* data, size_t size);
  // Handles LCM until deadline_ns (CLOCK_MONOTONIC), or in lockstep until every robot answered.
  void pump_until(int64_t deadline_ns, bool until_all_answered);
  // Handles LCM until every stepping thread has finished the control step.
  void pump_until_stepped();
  bool all_answered() const;
  // action_ comes from another node than r's: true when r takes it as its node now.
  bool take_node(Robot& r, int64_t now_ns);
  void note_node(Robot& r, int64_t node_id);
  void announce();
  void close_deadline(Robot& r);        // at the end: an unanswered awaited step becomes a miss
  void report_progress(int64_t k, int64_t steps, int64_t start, int64_t now);

  BridgeOptions options_;
  std::unique_ptr<lcm::LCM> owned_lcm_;
  lcm::LCM* lcm_ = nullptr;
  // On an owned udpm:// LCM, per stepping thread: a socket of its own to publish with (no lock,
  // no allocation); empty otherwise (everything goes through lcm_).
  std::vector<std::unique_ptr<node::UdpmSender>> senders_;
  std::unique_ptr<node::MessageInput> input_;  // the action channel
  node::Channels channels_;
  std::vector<std::unique_ptr<Robot>> robots_;
  std::unique_ptr<StepPool> pool_;
  std::vector<int> cpus_;
  amorph_lcm::action_t action_{};     // decode target, capacity for the largest robot
  int max_limbs_ = 0;
  int64_t incarnation_ = 0;
  BridgeReport report_;
  // Progress: each robot's samples already reported, and the last period's samples (reserved).
  struct ProgressMarks {
    size_t rtt = 0, arrival = 0, step = 0;
    int64_t steps = 0, misses = 0;
  };
  std::vector<ProgressMarks> progress_marks_;
  size_t progress_ticks_ = 0;
  std::vector<double> period_samples_;
};

}  // namespace amorph::sim
