// Env: one robot of one morphology simulated with the MuJoCo C API, seen as limb tokens.
//
// What it is for: the trainer's collection loop and the LCM bridge step robots through it. It owns
// an mjModel and an mjData; tokens follow docs/reference.md §3.1 (19 features per limb, 21 for the
// NerveNet walkers), actions are one per limb with the torso's ignored (docs/reference.md §3.3),
// reward, termination, reset noise and the time limit follow the Morphology's TaskRules
// (docs/reference.md §4.7).
//
// Token layout, per limb (limbs() rows of features_per_limb() floats, torso first, XML pre-order):
//   [0..3)   xpos     body frame origin in the world [m], x taken relative to the torso's x
//   [3..6)   xvelp    linear velocity of the body frame origin, world frame [m/s], clipped to ±10
//   [6..9)   xvelr    angular velocity, world frame [rad/s], not clipped
//   [9..12)  expmap   world orientation as axis * angle, angle in [0, pi] [rad]
//   [12..12+S) type   limb-type one-hot, S = morphology.type_slots (4, or 6 for NerveNet)
//   [12+S]   angle    (q - lo) / (hi - lo) with q, lo, hi the limb joint's angle and range [deg]
//   [13+S..15+S) range ((180 + lo) / 360, (180 + hi) / 360)
//   The torso's angle and range are 0. docs/sim_bridge.md says how each field is computed and
//   which reference quirks are kept.
//
// Determinism: the same morphology, seed, options and actions give the same trajectory bit for
// bit (the env's own Rng, rng.h; MuJoCo is deterministic on one machine).
// Cost: create() compiles the MJCF (milliseconds, allocates). reset/step/observe/healthy allocate
// nothing (tests/sim_bridge/env_no_alloc_test.cpp) and take no locks and make no system calls
// (tests/sim_bridge/env_realtime_test.cpp under RealtimeSanitizer, MuJoCo's mj_step included,
// one body per family), except MuJoCo's default warning handler, which prints when the
// simulation goes unstable (StepStatus::kUnstable).
// A step costs ~25 us (cheetah, Euler) to ~175 us (13-limb NerveNet, RK4); observe() ~1 us.
// Thread safety: one Env per thread; independent Envs may run in parallel.
// Errors: create() checks the MJCF and returns a message naming the body, joint or actuator at
// fault; nothing after create() throws. step() reports data-dependent trouble in StepResult.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "amorph/realtime.h"
#include "amorph/sim/morphology.h"

struct mjModel_;
struct mjData_;

namespace amorph::sim {

// Where the reference's code and what it meant differ. Each default is stated; docs/sim_bridge.md
// ("The reference's quirks") gives the evidence for each.
struct EnvOptions {
  // Default (false): the reference's behaviour, for this and the next two.
  // The reference matches humanoid limb types against body names with the strings 'hip',
  // 'knee', 'shoulder' and 'elbow', which are joint names, so every humanoid limb (torso
  // included) gets an all-zero type vector. true: the morphology's intended_limb_types instead
  // (the body carrying that joint: thigh e0, shin e1, upper arm e2, lower arm e3; torso zeros).
  bool fixed_humanoid_limb_types = false;
  // Likewise the NerveNet HalfCheetah / FullCheetah rules test 'shin', but their shanks are
  // named leg_k (and 'headbody' matches nothing): all-zero types. true: intended_limb_types.
  bool fixed_nervenet_cheetah_limb_types = false;
  // The reference (mujoco-py after gym's do_simulation) reads body positions, orientations and
  // Jacobians as mj_step left them: computed in the last substep's forward pass, i.e. from the
  // state one substep before the end (Euler) or RK4's last stage, combined with the current
  // qpos and qvel. true: recompute kinematics after the last substep so every token field
  // describes the state after the step (costs one mj_kinematics + mj_comPos per step).
  bool recompute_kinematics_after_step = false;
  // The reference's _get_obs subtracts the torso's x in place from mujoco-py's get_body_xpos(),
  // a writable view of data.xpos: the torso row becomes 0 before the other limbs read the
  // torso's x (now 0), so every non-torso limb carries its absolute world x, and the torso's
  // xvelp is the Jacobian at the zeroed point (0, y, z), which adds w_y * x_torso to its z
  // velocity. Default (false): x relative to the torso as docs/reference.md §3.1 states it.
  // true: the reference code's tokens.
  bool mujoco_py_xpos_aliasing = false;
};

enum class StepStatus : int {
  kOk = 0,
  kNonFiniteAction,  // a NaN or infinity among the actions: nothing was simulated
  kUnstable,         // MuJoCo raised a warning (NaN/huge state, which it resets, or a full
                     // buffer): the episode is terminated and the reward is 0 (mujoco-py raised
                     // an exception here)
};
const char* to_string(StepStatus status) noexcept;

struct StepResult {
  double reward = 0;
  bool terminated = false;  // unhealthy: the episode ends and the value is not bootstrapped
  bool truncated = false;   // the time limit: the episode ends but is not terminal
  StepStatus status = StepStatus::kOk;
  bool done() const { return terminated || truncated; }
};

class Env;
struct EnvResult {
  std::unique_ptr<Env> env;  // null on failure
  std::string error;         // "body 'thigh' has two joints", ...
  bool ok() const { return env != nullptr; }
};

class Env {
 public:
  // Compiles the morphology's MJCF, checks it and resets once (the env is ready to step).
  // The Env keeps its own copy of the morphology.
  static EnvResult create(const Morphology& morphology, uint64_t seed,
                          const EnvOptions& options = {});

  int limbs() const;                             // bodies except the world, torso first
  int features_per_limb() const;                 // 19 or 21
  const char* token_layout() const;              // "smp-limb-19" or "nervenet-limb-21"
  const std::vector<std::string>& limb_names() const;
  // The body graph in pre-order (amorph/body_graph.h): -1 for the torso, or kFlippedRoot (-2)
  // for SMP's flipped walkers (Morphology::smp_flipped), as the reference marks them.
  const std::vector<int>& parents() const;
  const Morphology& morphology() const;
  const EnvOptions& options() const;
  double dt() const;                             // timestep * frame_skip [s]
  // The limb-type slot of each limb (-1: the all-zero vector), as the tokens carry it.
  const std::vector<int>& limb_type_slots() const;

  // A new episode: MuJoCo's initial state plus reset noise from the env's random stream
  // (docs/reference.md §3.2), then mj_forward.
  void reset() noexcept AMORPH_NONBLOCKING;
  // Applies actions (limbs() values: the torso's ignored, the others clipped to their motor's
  // control range), steps frame_skip times, scores and checks termination and the time limit.
  // The reward's control cost sums the clipped actions of the actuated limbs. Stepping on after
  // done() continues the physics; call reset() to start a new episode.
  StepResult step(const float* actions) noexcept AMORPH_NONBLOCKING;  // actions: (limbs())
  // Writes the current tokens: (limbs() x features_per_limb()), row-major.
  void observe(float* tokens) const noexcept AMORPH_NONBLOCKING;
  // Whether the current state satisfies the task's health rules (true for the cheetahs).
  bool healthy() const noexcept AMORPH_NONBLOCKING;

  int episode_steps() const;                     // steps since reset
  double x() const;                              // qpos[0], the torso's forward position [m]
  const mjModel_* model() const;
  const mjData_* data() const;
  mjData_* mutable_data();                       // for tests that place the robot in a state

  ~Env();
  Env(const Env&) = delete;
  Env& operator=(const Env&) = delete;

 private:
  Env();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace amorph::sim
