#include "amorph/node/receiver.h"

#include <algorithm>
#include <cstring>
#include <limits>

namespace amorph::node {

struct ObservationReceiver::Robot {
  bool used = false;
  int32_t robot_id = 0;
  int64_t last_sequence = std::numeric_limits<int64_t>::min();
  int64_t last_active_ns = 0;                   // observation or announcement
  std::atomic<int64_t> last_observation_ns{std::numeric_limits<int64_t>::min()};
  bool announced = false;
  int64_t morphology_hash = 0;
  int32_t n_limbs = 0, features = 0;
};

ObservationReceiver::ObservationReceiver(ObservationBoard* board, const ObservationLimits& limits,
                                         int64_t reclaim_after_ns)
    : board_(board),
      limits_(limits),
      reclaim_after_ns_(reclaim_after_ns),
      robots_(new Robot[static_cast<size_t>(board->slots())]) {
  reserve_observation(&observation_, limits.max_limbs * limits.features_per_limb);
  (void)amorph_lcm::morphology_t::getHash();
}

ObservationReceiver::~ObservationReceiver() = default;

int ObservationReceiver::slot_for(int32_t robot_id, int64_t now_ns) {
  const int n = board_->slots();
  int free_slot = -1, idlest = -1;
  for (int s = 0; s < n; ++s) {
    const Robot& r = robots_[s];
    if (r.used && r.robot_id == robot_id) return s;
    if (!r.used) {
      if (free_slot < 0) free_slot = s;
    } else if (now_ns - r.last_active_ns > reclaim_after_ns_ &&
               (idlest < 0 || r.last_active_ns < robots_[idlest].last_active_ns)) {
      idlest = s;
    }
  }
  const int s = free_slot >= 0 ? free_slot : idlest;
  if (s < 0) return -1;
  // A reclaimed slot may still hold an untaken observation of the robot that left; the
  // inference thread answers it under that robot's id (the header carries it), which is harmless.
  Robot& r = robots_[s];
  r.used = true;
  r.robot_id = robot_id;
  r.last_sequence = std::numeric_limits<int64_t>::min();
  r.last_observation_ns.store(std::numeric_limits<int64_t>::min(), std::memory_order_relaxed);
  r.announced = false;
  r.last_active_ns = now_ns;
  return s;
}

Drop ObservationReceiver::on_observation(const void* data, size_t size, int64_t now_ns) {
  Drop d = decode_observation(data, size, limits_, &observation_);
  int slot = -1;
  if (d == Drop::kNone) {
    // Look the robot up without claiming first, so that a refused message takes no slot.
    for (int s = 0; s < board_->slots(); ++s)
      if (robots_[s].used && robots_[s].robot_id == observation_.robot_id) slot = s;
    if (slot >= 0) {
      const Robot& r = robots_[slot];
      if (r.announced && r.morphology_hash == observation_.morphology_hash &&
          (r.n_limbs != observation_.n_limbs || r.features != observation_.features_per_limb))
        d = Drop::kMorphologyMismatch;
      else if (observation_.sequence <= r.last_sequence)
        d = Drop::kStale;
    } else {
      slot = slot_for(observation_.robot_id, now_ns);
      if (slot < 0) d = Drop::kTooManyRobots;
    }
  }
  if (d != Drop::kNone) {
    observation_drops_.add(d);
    return d;
  }
  Robot& r = robots_[slot];
  r.last_sequence = observation_.sequence;
  r.last_active_ns = now_ns;
  r.last_observation_ns.store(now_ns, std::memory_order_relaxed);
  ObservationHeader* h = board_->back_header(slot);
  h->robot_id = observation_.robot_id;
  h->n_limbs = observation_.n_limbs;
  h->sequence = observation_.sequence;
  h->morphology_hash = observation_.morphology_hash;
  h->received_ns = now_ns;
  std::memcpy(board_->back_tokens(slot), observation_.tokens.data(),
              observation_.tokens.size() * sizeof(float));
  if (board_->publish(slot)) observation_drops_.add(Drop::kSuperseded);
  accepted_.fetch_add(1, std::memory_order_relaxed);
  return Drop::kNone;
}

Drop ObservationReceiver::on_morphology(const void* data, size_t size, int64_t now_ns) {
  Drop d = decode_morphology(data, size, &morphology_);
  if (d == Drop::kNone) {
    // An announcement the node could never serve is refused here, so that the stats show why
    // that robot gets no answers before its first observation does.
    if (morphology_.n_limbs > limits_.max_limbs) d = Drop::kTooManyLimbs;
    else if (morphology_.features_per_limb != limits_.features_per_limb) d = Drop::kWrongFeatures;
  }
  int slot = -1;
  if (d == Drop::kNone) {
    slot = slot_for(morphology_.robot_id, now_ns);
    if (slot < 0) d = Drop::kTooManyRobots;
  }
  if (d != Drop::kNone) {
    morphology_drops_.add(d);
    return d;
  }
  Robot& r = robots_[slot];
  r.announced = true;
  r.morphology_hash = morphology_.morphology_hash;
  r.n_limbs = morphology_.n_limbs;
  r.features = morphology_.features_per_limb;
  r.last_active_ns = now_ns;
  announced_.fetch_add(1, std::memory_order_relaxed);
  return Drop::kNone;
}

int ObservationReceiver::live_robots(int64_t since_ns) const {
  int n = 0;
  for (int s = 0; s < board_->slots(); ++s)
    if (robots_[s].last_observation_ns.load(std::memory_order_relaxed) >= since_ns) ++n;
  return n;
}

}  // namespace amorph::node
