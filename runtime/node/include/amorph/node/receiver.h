// ObservationReceiver: the receive thread's half of the policy node. It checks every incoming
// observation and morphology announcement (messages.h), keeps the table of robots (robot id ->
// board slot, last sequence taken, announced body), and publishes accepted observations to the
// ObservationBoard for the inference thread.
//
// Rules, in order, for an observation: the message checks of decode_observation(); then
// morphology_mismatch (an announcement with the same hash says another limb count or F); stale
// (sequence not above the last one taken for that robot id); too_many_robots (a new robot id and
// no slot free, where a slot is free when unused or idle for longer than reclaim_after_ns).
// Each refusal counts one drop by reason; a publish that replaces an untaken observation counts
// one superseded.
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
  // `board` must outlive the receiver. limits: the policy's F and the session's max limbs.
  ObservationReceiver(ObservationBoard* board, const ObservationLimits& limits,
                      int64_t reclaim_after_ns = 2'000'000'000);
  ~ObservationReceiver();

  // One message from the observation / morphology channel; now_ns is CLOCK_MONOTONIC.
  Drop on_observation(const void* data, size_t size, int64_t now_ns);
  Drop on_morphology(const void* data, size_t size, int64_t now_ns);

  const DropCounts& observation_drops() const { return observation_drops_; }
  const DropCounts& morphology_drops() const { return morphology_drops_; }
  uint64_t observations_accepted() const { return accepted_.load(std::memory_order_relaxed); }
  uint64_t announcements_accepted() const { return announced_.load(std::memory_order_relaxed); }
  // Robots whose last accepted observation arrived at or after since_ns.
  int live_robots(int64_t since_ns) const;

 private:
  struct Robot;
  // The slot of robot_id, claiming a free or idle one; -1 when every slot is taken.
  int slot_for(int32_t robot_id, int64_t now_ns);

  ObservationBoard* board_;
  ObservationLimits limits_;
  int64_t reclaim_after_ns_;
  std::unique_ptr<Robot[]> robots_;
  amorph_lcm::observation_t observation_{}; // decode target, capacity for the largest accepted
  amorph_lcm::morphology_t morphology_{};
  DropCounts observation_drops_, morphology_drops_;
  std::atomic<uint64_t> accepted_{0}, announced_{0};
};

}  // namespace amorph::node
