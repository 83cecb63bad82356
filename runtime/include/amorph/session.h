// Session: the mutable state for running one Policy: all scratch memory, sized once.
//
// What it is for: a control loop creates one Session at start-up for the largest robot (and the
// most robots per call) it will serve, then calls act() every control step.
//
// Real-time contract: after create(), act() and act_batch() allocate no memory, take no locks,
// make no system calls and throw nothing, for every architecture, every limb count from 1 to
// max_limbs and every graph (proved by tests/runtime/no_alloc_test.cpp and by the
// RealtimeSanitizer build). Their cost depends only on the limb counts and graphs, not on the
// token values. On any status other than kOk the action buffer is left untouched.
//
// Graphs: graph policies (SMP) pass messages along each robot's body graph, given as parents
// (amorph/body_graph.h). A policy on the morphology graph needs it (kMissingGraph without);
// on the star or line graph it is made from the limb count. The transformer ignores it.
//
// Ownership: a Session keeps its Policy alive (shared_ptr). Caller buffers are only read or
// written during the call.
//
// Thread safety: one Session per thread; many Sessions may share one Policy.
#pragma once

#include <cstddef>
#include <memory>

#include "amorph/policy.h"
#include "amorph/realtime.h"
#include "amorph/status.h"

namespace amorph {

struct SessionResult;

class Session {
 public:
  // Allocates scratch memory for up to `max_robots` robots of up to `max_limbs` limbs each in one
  // act_batch call. Fails with kBadArgument when a size is below 1 or the memory would exceed
  // 1 GiB.
  static SessionResult create(std::shared_ptr<const Policy> policy, int max_limbs,
                              int max_robots = 1);
  static constexpr size_t kMaxScratchBytes = size_t{1} << 30;
  // The scratch create() would allocate, in floats (sizes >= 1; computes, allocates nothing).
  static size_t scratch_floats(const Policy& policy, int max_limbs, int max_robots);

  // One robot: tokens (n_limbs x F, row-major, limb order as the robot defines it) in,
  // actions (n_limbs x O) out. Optional: attention (layers x heads x n_limbs x n_limbs), the
  // softmax weights, row = the attending limb, column = the attended one (transformer only;
  // other architectures write nothing there). A graph policy on the morphology graph refuses
  // this call (kMissingGraph): use the overload with parents.
  ActStatus act(const float* tokens, int n_limbs, float* actions,
                float* attention = nullptr) noexcept AMORPH_NONBLOCKING;

  // Several robots in one call. tokens: the robots' tokens one after another
  // (sum(limbs) x F); limbs: limbs[r] for each of n_robots robots; actions: (sum(limbs) x O).
  // Each robot's limbs attend only to its own limbs, so the result equals one act() per robot
  // (to float rounding). Optional attention: per robot (layers x heads x n_r x n_r), one after
  // another; attention_floats() says how many.
  ActStatus act_batch(const float* tokens, const int* limbs, int n_robots, float* actions,
                      float* attention = nullptr) noexcept AMORPH_NONBLOCKING;

  // The same with each robot's body graph: parents has n_limbs entries (act) or sum(limbs), each
  // robot's in its own limb indices (act_batch); see amorph/body_graph.h. Every architecture
  // checks it (kBadGraph when it is not a pre-order tree); graph policies pass their messages
  // along it (kTooManyChildren when a limb has more children than the policy has slots); the
  // transformer ignores it, so its results equal the calls above.
  ActStatus act(const float* tokens, const int* parents, int n_limbs, float* actions,
                float* attention = nullptr) noexcept AMORPH_NONBLOCKING;
  ActStatus act_batch(const float* tokens, const int* parents, const int* limbs, int n_robots,
                      float* actions, float* attention = nullptr) noexcept AMORPH_NONBLOCKING;

  // Floats in the attention output for these robots.
  size_t attention_floats(const int* limbs, int n_robots) const noexcept;

  const Policy& policy() const { return *policy_; }
  int max_limbs() const { return max_limbs_; }
  int max_robots() const { return max_robots_; }
  // Bytes of scratch memory this session owns.
  size_t scratch_bytes() const { return scratch_floats_ * sizeof(float); }

  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

 private:
  Session() = default;
  ActStatus run(const float* tokens, const int* parents, const int* limbs, int n_robots,
                float* actions, float* attention) noexcept AMORPH_NONBLOCKING;
  std::shared_ptr<const Policy> policy_;
  int max_limbs_ = 0, max_robots_ = 0;
  size_t scratch_floats_ = 0;
  float* arena_ = nullptr;  // one aligned block: the network's scratch, then out_, then ints_
  float* out_ = nullptr;    // (T x O) the output, copied to the caller only when all is well
  int* ints_ = nullptr;     // the network's integer scratch
};

struct SessionResult {
  std::unique_ptr<Session> session;  // null on failure
  LoadError error = LoadError::kNone;
  std::string message;
  bool ok() const { return session != nullptr; }
};

}  // namespace amorph
