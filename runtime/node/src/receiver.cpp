#include "amorph/node/receiver.h"

#include <algorithm>
#include <array>
#include <cstring>
#include <limits>
#include <vector>

namespace amorph::node {
namespace {
constexpr int64_t kNever = std::numeric_limits<int64_t>::min();
}  // namespace

struct ObservationReceiver::Robot {
  bool used = false;
  int32_t robot_id = 0;
  int64_t incarnation = 0;                    // the announced one
  std::array<int64_t, kIncarnationsRemembered> left{};  // incarnations it left (0: none)
  int left_next = 0;
  int64_t morphology_hash = 0;
  int32_t n_limbs = 0, features = 0;
  std::vector<int> parents;                   // the announced graph (capacity max_limbs)
  int64_t claimed_ns = 0;
  bool has_sequence = false;
  int64_t last_sequence = 0;
  std::atomic<int64_t> last_observation_ns{kNever};

  bool has_left(int64_t incarnation) const {
    return std::find(left.begin(), left.end(), incarnation) != left.end();
  }
  void leave_incarnation() {
    left[static_cast<size_t>(left_next)] = incarnation;
    left_next = (left_next + 1) % kIncarnationsRemembered;
  }
  int64_t idle_since() const {
    return std::max(claimed_ns, last_observation_ns.load(std::memory_order_relaxed));
  }
};

ObservationReceiver::ObservationReceiver(ObservationBoard* board, const ObservationLimits& limits,
                                         int64_t reclaim_after_ns, const MessageKey* key)
    : board_(board),
      limits_(limits),
      reclaim_after_ns_(reclaim_after_ns),
      key_(key),
      robots_(new Robot[static_cast<size_t>(board->slots())]),
      child_counts_(new int[static_cast<size_t>(limits.max_limbs)]) {
  reserve_observation(&observation_, limits.max_limbs * limits.features_per_limb);
  for (int s = 0; s < board->slots(); ++s)
    robots_[s].parents.reserve(static_cast<size_t>(limits.max_limbs));
  (void)amorph_lcm::morphology_t::getHash();
}

ObservationReceiver::~ObservationReceiver() = default;

int ObservationReceiver::find(int32_t robot_id) const {
  for (int s = 0; s < board_->slots(); ++s)
    if (robots_[s].used && robots_[s].robot_id == robot_id) return s;
  return -1;
}

int ObservationReceiver::claim(int64_t now_ns) {
  int idlest = -1;
  for (int s = 0; s < board_->slots(); ++s) {
    const Robot& r = robots_[s];
    if (!r.used) return s;
    if (now_ns - r.idle_since() > reclaim_after_ns_ &&
        (idlest < 0 || r.idle_since() < robots_[idlest].idle_since()))
      idlest = s;
  }
  return idlest;
}

Drop ObservationReceiver::on_observation(const void* data, size_t size, int64_t now_ns) {
  Drop d = decode_observation(data, size, limits_, &observation_, key_);
  const amorph_lcm::observation_t& o = observation_;
  const int slot = d == Drop::kNone ? find(o.robot_id) : -1;
  bool resync = false;
  if (d == Drop::kNone) {
    if (slot < 0 || robots_[slot].incarnation != o.incarnation) {
      d = Drop::kUnannounced;
    } else {
      const Robot& r = robots_[slot];
      if (r.morphology_hash != o.morphology_hash || r.n_limbs != o.n_limbs ||
          r.features != o.features_per_limb) {
        d = Drop::kMorphologyMismatch;
      } else {
        const int64_t last_taken = r.last_observation_ns.load(std::memory_order_relaxed);
        resync = !r.has_sequence || last_taken == kNever || now_ns - last_taken >= kResyncAfterNs;
        if (!resync && o.sequence <= r.last_sequence)
          d = Drop::kStale;
        else if (!resync && static_cast<uint64_t>(o.sequence) -
                                    static_cast<uint64_t>(r.last_sequence) >
                                static_cast<uint64_t>(kMaxSequenceStep))
          d = Drop::kSequenceJump;
      }
    }
  }
  if (d != Drop::kNone) {
    observation_drops_.add(d);
    return d;
  }
  Robot& r = robots_[slot];
  if (resync && r.has_sequence) resyncs_.fetch_add(1, std::memory_order_relaxed);
  r.has_sequence = true;
  r.last_sequence = o.sequence;
  r.last_observation_ns.store(now_ns, std::memory_order_relaxed);
  ObservationHeader* h = board_->back_header(slot);
  h->robot_id = o.robot_id;
  h->n_limbs = o.n_limbs;
  h->incarnation = o.incarnation;
  h->sequence = o.sequence;
  h->morphology_hash = o.morphology_hash;
  h->received_ns = now_ns;
  std::memcpy(board_->back_tokens(slot), o.tokens.data(), o.tokens.size() * sizeof(float));
  std::memcpy(board_->back_parents(slot), r.parents.data(), r.parents.size() * sizeof(int));
  if (board_->publish(slot)) observation_drops_.add(Drop::kSuperseded);
  accepted_.fetch_add(1, std::memory_order_relaxed);
  return Drop::kNone;
}

Drop ObservationReceiver::on_morphology(const void* data, size_t size, int64_t now_ns) {
  Drop d = decode_morphology(data, size, &morphology_, key_);
  const amorph_lcm::morphology_t& m = morphology_;
  if (d == Drop::kNone) {
    // An announcement the node could never serve is refused here, so that the stats show why
    // that robot gets no answers.
    if (m.n_limbs > limits_.max_limbs) d = Drop::kTooManyLimbs;
    else if (m.features_per_limb != limits_.features_per_limb) d = Drop::kWrongFeatures;
    else if (limits_.max_children > 0 &&
             most_children(limits_.graph, m.parents.data(), m.n_limbs, child_counts_.get()) >
                 limits_.max_children)
      d = Drop::kUnsupportedGraph;
  }
  int slot = -1;
  bool restart = false;
  if (d == Drop::kNone) {
    slot = find(m.robot_id);
    if (slot >= 0) {
      const Robot& r = robots_[slot];
      if (m.incarnation == r.incarnation) {
        if (m.morphology_hash != r.morphology_hash) d = Drop::kMorphologyMismatch;
      } else if (r.has_left(m.incarnation)) {
        d = Drop::kReplayed;
      } else {
        restart = true;
      }
    } else {
      slot = claim(now_ns);
      if (slot < 0) d = Drop::kTooManyRobots;
    }
  }
  if (d != Drop::kNone) {
    morphology_drops_.add(d);
    return d;
  }
  Robot& r = robots_[slot];
  if (!r.used || r.robot_id != m.robot_id) {
    // A free or reclaimed slot. A reclaimed one may still hold an untaken observation of the
    // robot that left; the inference thread answers it under that robot's id and incarnation
    // (the header carries them), which is harmless.
    r.used = true;
    r.robot_id = m.robot_id;
    r.left.fill(0);
    r.left_next = 0;
    r.claimed_ns = now_ns;
    r.incarnation = m.incarnation;
    r.has_sequence = false;
    r.last_observation_ns.store(kNever, std::memory_order_relaxed);
  } else if (restart) {
    r.leave_incarnation();
    r.incarnation = m.incarnation;
    r.has_sequence = false;
    restarts_.fetch_add(1, std::memory_order_relaxed);
  }
  r.morphology_hash = m.morphology_hash;
  r.parents.assign(m.parents.begin(), m.parents.end());  // within capacity: n_limbs <= max_limbs
  r.n_limbs = m.n_limbs;
  r.features = m.features_per_limb;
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
