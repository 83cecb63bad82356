#include "amorph/node/observation_board.h"

namespace amorph::node {

namespace {
constexpr uint8_t kFresh = 4;  // in Slot::middle: the middle buffer holds an untaken observation
constexpr uint8_t kIndex = 3;
}  // namespace

// The producer's and the consumer's indices live on separate cache lines, so that the two
// threads do not invalidate each other's line on every observation.
struct ObservationBoard::Slot {
  alignas(64) std::atomic<uint8_t> middle{1};
  alignas(64) uint8_t back = 0;  // producer only
  alignas(64) uint8_t front = 2; // consumer only
};

ObservationBoard::ObservationBoard(int slots, int max_limbs, int features_per_limb)
    : slots_(slots),
      max_limbs_(max_limbs),
      features_(features_per_limb),
      state_(new Slot[static_cast<size_t>(slots)]),
      headers_(static_cast<size_t>(slots) * 3),
      tokens_(static_cast<size_t>(slots) * 3 * max_limbs * features_per_limb, 0.0f),
      parents_(static_cast<size_t>(slots) * 3 * max_limbs, -1) {}

ObservationBoard::~ObservationBoard() = default;

ObservationHeader* ObservationBoard::back_header(int slot) noexcept {
  return &headers_[buffer_index(slot, state_[slot].back)];
}

float* ObservationBoard::back_tokens(int slot) noexcept {
  return tokens_.data() +
         buffer_index(slot, state_[slot].back) * static_cast<size_t>(max_limbs_) * features_;
}

int* ObservationBoard::back_parents(int slot) noexcept {
  return parents_.data() + buffer_index(slot, state_[slot].back) * static_cast<size_t>(max_limbs_);
}

bool ObservationBoard::publish(int slot) noexcept {
  Slot& s = state_[slot];
  const uint8_t previous = s.middle.exchange(s.back | kFresh, std::memory_order_acq_rel);
  s.back = previous & kIndex;
  epoch_.fetch_add(1, std::memory_order_release);
  epoch_.notify_one();
  return (previous & kFresh) != 0;
}

bool ObservationBoard::take(int slot, const ObservationHeader** header, const float** tokens,
                            const int** parents) noexcept {
  Slot& s = state_[slot];
  if (!(s.middle.load(std::memory_order_relaxed) & kFresh)) return false;
  const uint8_t previous = s.middle.exchange(s.front, std::memory_order_acq_rel);
  s.front = previous & kIndex;
  const size_t b = buffer_index(slot, s.front);
  *header = &headers_[b];
  *tokens = tokens_.data() + b * static_cast<size_t>(max_limbs_) * features_;
  if (parents) *parents = parents_.data() + b * static_cast<size_t>(max_limbs_);
  return true;
}

void ObservationBoard::wake() noexcept {
  epoch_.fetch_add(1, std::memory_order_release);
  epoch_.notify_all();
}

}  // namespace amorph::node
