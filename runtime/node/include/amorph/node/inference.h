// InferenceStep: the inference thread's work between two waits: take every robot whose
// observation is waiting on the ObservationBoard, run one Session::act_batch over all of them
// (robots of different limb counts in one call), and encode one action_t per robot into
// preallocated buffers, ready to publish (signed, when the node has a key).
//
// Real-time contract: after create(), step() allocates nothing, takes no lock and makes no system
// call (clock_gettime is the vDSO): tests/lcm/node_no_alloc_test.cpp counts allocations, and
// tests/lcm/node_realtime_test.cpp runs it under RealtimeSanitizer. Publishing the
// encoded bytes is the caller's, outside step(): that is where LCM (a sendmsg under LCM's mutex)
// takes over.
//
// Ownership: keeps its Policy alive through its Session; `board` and `key` (if any) must outlive
// it. The encoded messages stay valid until the next step().
//
// Thread model: step() and the encoded messages on one thread (the board's consumer). The
// counters and the SampleRing's pop side may be used from any one other thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "amorph/node/messages.h"
#include "amorph/node/observation_board.h"
#include "amorph/realtime.h"
#include "amorph/session.h"

namespace amorph::node {

// One act_batch call, for the stats.
struct StepSample {
  float act_us = 0;     // [us] wall time of act_batch
  int32_t robots = 0;   // robots in the call
  int32_t limbs = 0;    // their limbs in total
};

// Single-producer single-consumer ring of StepSamples with a fixed capacity: push() never blocks
// or allocates; when the reader falls behind, new samples are dropped and counted.
class SampleRing {
 public:
  explicit SampleRing(size_t capacity_pow2 = 1u << 16);
  void push(const StepSample& s) noexcept AMORPH_NONBLOCKING;
  bool pop(StepSample* s) noexcept;
  uint64_t overflowed() const { return overflowed_.load(std::memory_order_relaxed); }

 private:
  std::vector<StepSample> buf_;
  size_t mask_;
  alignas(64) std::atomic<size_t> head_{0};  // written by the producer
  alignas(64) std::atomic<size_t> tail_{0};  // written by the consumer
  std::atomic<uint64_t> overflowed_{0};
};

// One encoded action_t, ready for publish.
struct EncodedAction {
  const uint8_t* data = nullptr;
  int size = 0;
  int32_t robot_id = 0;
  int64_t sequence = 0;
};

class InferenceStep;
struct InferenceResult {
  std::unique_ptr<InferenceStep> step;  // null on failure
  std::string error;
  bool ok() const { return step != nullptr; }
};

class InferenceStep {
 public:
  // A session for board->slots() robots of board->max_limbs() limbs. Fails when the policy's
  // outputs per token is not 1 (a node answers with one action per limb), when its features per
  // token are not the board's, or when the session cannot be made. node_id goes into every
  // action; with a key every action is signed.
  static InferenceResult create(std::shared_ptr<const Policy> policy, ObservationBoard* board,
                                int64_t node_id = 1, const MessageKey* key = nullptr);

  // Gathers, acts, encodes. Returns how many actions are ready (0: nothing was waiting).
  int step() noexcept AMORPH_NONBLOCKING;
  const EncodedAction& encoded(int i) const { return encoded_[static_cast<size_t>(i)]; }

  // Observations the policy refused (act_failed); counted per robot.
  const DropCounts& drops() const { return drops_; }
  uint64_t calls() const { return calls_.load(std::memory_order_relaxed); }
  uint64_t answered() const { return answered_.load(std::memory_order_relaxed); }
  SampleRing& samples() { return samples_; }
  const Session& session() const { return *session_; }

  ~InferenceStep();

 private:
  InferenceStep() = default;
  ObservationBoard* board_ = nullptr;
  const MessageKey* key_ = nullptr;
  std::unique_ptr<Session> session_;
  int features_ = 0;
  // Batch scratch, sized for board->slots() robots of max_limbs each.
  std::vector<float> tokens_;            // (sum(limbs) x F)
  std::vector<float> actions_;           // (sum(limbs))
  std::vector<int> limbs_;               // (robots)
  std::vector<int> parents_;             // (sum(limbs)): each robot's announced graph
  std::vector<ObservationHeader> headers_;
  std::vector<uint8_t> failed_;          // (robots) 1: act refused this robot
  amorph_lcm::action_t message_{};        // capacity max_limbs
  std::vector<uint8_t> wire_;            // (robots x action_bytes(max_limbs))
  int wire_stride_ = 0;
  std::vector<EncodedAction> encoded_;   // (robots)
  DropCounts drops_;
  std::atomic<uint64_t> calls_{0}, answered_{0};
  SampleRing samples_;
};

}  // namespace amorph::node
