// ObservationReceiver: the receive thread's half of the policy node. It checks every incoming
// observation and morphology announcement (messages.h), keeps the table of robots (robot id ->
// board slot, announced incarnation and body, last sequence taken), and publishes accepted
// observations to the ObservationBoard for the inference thread.
//
// Slots go to announced robots only. An announcement (after decode_morphology's checks, and
// too_many_limbs / wrong_features against the node) for a robot id with no slot claims one: a
// free one, else the one idle longest if it has been idle for reclaim_after_ns (idle: no
// observation taken since the later of its last taken observation and its claim; announcing
// alone does not keep a slot), else too_many_robots. For a robot id with a slot: the same
// incarnation with another body is morphology_mismatch (a body does not change within a run);
// an incarnation the robot already left (the last kIncarnationsRemembered) is replayed; any
// other incarnation is a restart: the slot keeps its place, takes the new incarnation and body,
// and forgets the last sequence.
//
// An observation, after decode_observation's checks: unannounced (no slot for its robot id, or
// not the announced incarnation); morphology_mismatch (hash, limb count or F not the announced
// body's); then, unless none of the robot's observations was taken for kResyncAfterNs (its
// sequence is then re-based), stale (sequence not above the last taken) and sequence_jump (more
// than kMaxSequenceStep above it). Each refusal counts one drop by reason; a publish that
// replaces an untaken observation counts one superseded.
//
// With a key, every message's MAC is checked first (bad_mac): nobody without the key can claim a
// slot, restart a robot or feed it observations.
//
// Cost: allocates only in the constructor and for the strings of announcements; decoding an
// observation reuses one preallocated message. Not real-time, and need not be: it runs on the
// thread that also runs LCM.
//
// Thread model: on_* from one thread (the board's producer). The counters and live_robots() may
// be read from any thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>

#include "amorph/node/messages.h"
#include "amorph/node/observation_board.h"

namespace amorph::node {

class ObservationReceiver {
 public:
  static constexpr int kIncarnationsRemembered = 16;

  // `board` (and `key`, if any) must outlive the receiver. limits: the policy's F and the
  // session's max limbs. key: null for unauthenticated control.
  ObservationReceiver(ObservationBoard* board, const ObservationLimits& limits,
                      int64_t reclaim_after_ns = 2'000'000'000, const MessageKey* key = nullptr);
  ~ObservationReceiver();

  // One message from the observation / morphology channel; now_ns is CLOCK_MONOTONIC.
  Drop on_observation(const void* data, size_t size, int64_t now_ns);
  Drop on_morphology(const void* data, size_t size, int64_t now_ns);

  const DropCounts& observation_drops() const { return observation_drops_; }
  const DropCounts& morphology_drops() const { return morphology_drops_; }
  uint64_t observations_accepted() const { return accepted_.load(std::memory_order_relaxed); }
  uint64_t announcements_accepted() const { return announced_.load(std::memory_order_relaxed); }
  // Announcements of a new incarnation for a robot that had a slot (robot restarts).
  uint64_t restarts() const { return restarts_.load(std::memory_order_relaxed); }
  // Observations taken with a re-based sequence after kResyncAfterNs unserved.
  uint64_t resyncs() const { return resyncs_.load(std::memory_order_relaxed); }
  // Robots whose last accepted observation arrived at or after since_ns.
  int live_robots(int64_t since_ns) const;

 private:
  struct Robot;
  int find(int32_t robot_id) const;           // its slot, or -1
  int claim(int64_t now_ns);                  // a free or reclaimable slot, or -1

  ObservationBoard* board_;
  ObservationLimits limits_;
  int64_t reclaim_after_ns_;
  const MessageKey* key_;
  std::unique_ptr<Robot[]> robots_;
  std::unique_ptr<int[]> child_counts_;      // (max_limbs) scratch of the graph check
  amorph_lcm::observation_t observation_{}; // decode target, capacity for the largest accepted
  amorph_lcm::morphology_t morphology_{};
  DropCounts observation_drops_, morphology_drops_;
  std::atomic<uint64_t> accepted_{0}, announced_{0}, restarts_{0}, resyncs_{0};
};

}  // namespace amorph::node
