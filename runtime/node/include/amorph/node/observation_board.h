// ObservationBoard: the lock-free hand-off of observations from the node's receive thread to its
// inference thread.
//
// What it is for: LCM allocates and locks while it receives; the inference thread must not. The
// receive thread decodes and checks each observation, writes it into a slot here, and publishes
// it; the inference thread takes every slot that holds a new observation, without waiting for
// the receive thread and without a lock.
//
// How: one latest-value slot per robot, each a triple buffer (back: the producer's, front: the
// consumer's, middle: the newest published, with a "fresh" bit). publish() and take() are one
// atomic exchange each. The consumer always gets the newest observation of a robot; an older one
// it had not taken yet is superseded (publish() says so, and the node counts it).
//
// Ownership and cost: the constructor allocates 3 x slots x (max_limbs x F) floats and as many
// parents as limbs (each observation travels with its robot's body graph); nothing after that
// allocates. A taken observation stays valid until the consumer's next take() of that slot.
//
// Thread model: exactly one producer thread (back_*, publish, wake) and one consumer thread
// (take, wait) at a time. Anyone may call epoch().
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

#include "amorph/realtime.h"

namespace amorph::node {

// What travels with the tokens of one observation.
struct ObservationHeader {
  int32_t robot_id = 0;
  int32_t n_limbs = 0;
  int64_t incarnation = 0;
  int64_t sequence = 0;
  int64_t morphology_hash = 0;
  int64_t received_ns = 0;  // [ns] CLOCK_MONOTONIC when the receive thread accepted it
};

class ObservationBoard {
 public:
  ObservationBoard(int slots, int max_limbs, int features_per_limb);
  ~ObservationBoard();
  ObservationBoard(const ObservationBoard&) = delete;
  ObservationBoard& operator=(const ObservationBoard&) = delete;

  int slots() const { return slots_; }
  int max_limbs() const { return max_limbs_; }
  int features_per_limb() const { return features_; }

  // Producer: the buffer to fill for `slot`: its header, its tokens (max_limbs x F) and its
  // robot's parents (max_limbs).
  ObservationHeader* back_header(int slot) noexcept;
  float* back_tokens(int slot) noexcept;
  int* back_parents(int slot) noexcept;
  // Producer: makes the back buffer of `slot` its newest observation and wakes the consumer.
  // Returns true when that replaced an observation the consumer had not taken (superseded).
  bool publish(int slot) noexcept;

  // Consumer: if `slot` holds an observation not taken yet, takes it and returns true; *header,
  // *tokens (n_limbs x F) and *parents (n_limbs, if asked for) then stay valid until the next
  // take() of this slot.
  bool take(int slot, const ObservationHeader** header, const float** tokens,
            const int** parents = nullptr) noexcept AMORPH_NONBLOCKING;

  // A counter that every publish() and wake() increments. The consumer reads it before looking
  // at the slots and, if it found nothing, blocks in wait() until it has moved on: no lost
  // wake-ups, no polling.
  uint32_t epoch() const noexcept { return epoch_.load(std::memory_order_acquire); }
  void wait(uint32_t seen) const noexcept { epoch_.wait(seen, std::memory_order_acquire); }
  // Wakes a waiting consumer with nothing published (for shutdown).
  void wake() noexcept;

 private:
  struct Slot;
  size_t buffer_index(int slot, int buffer) const {
    return static_cast<size_t>(slot) * 3 + static_cast<size_t>(buffer);
  }
  int slots_, max_limbs_, features_;
  std::unique_ptr<Slot[]> state_;
  std::vector<ObservationHeader> headers_;  // (slots x 3)
  std::vector<float> tokens_;               // (slots x 3 x max_limbs x F)
  std::vector<int> parents_;                // (slots x 3 x max_limbs)
  alignas(64) std::atomic<uint32_t> epoch_{0};
};

}  // namespace amorph::node
