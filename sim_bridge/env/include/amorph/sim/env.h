// Env: one robot of one morphology simulated with the MuJoCo C API, seen as limb tokens.
//
// What it is for: the trainer's collection loop and the LCM bridge step robots through it. It
// owns an mjModel and an mjData; tokens follow facts.md 3.1 (19 features per limb, 21 for the
// NerveNet walkers), actions are one per limb with the torso's ignored (facts.md 3.3).
//
// Determinism: the same morphology, seed and actions give the same trajectory bit for bit.
// Cost: create() compiles the MJCF (milliseconds, allocates); reset/step/observe allocate nothing.
// Thread safety: one Env per thread; independent Envs may run in parallel.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "amorph/sim/morphology.h"

struct mjModel_;
struct mjData_;

namespace amorph::sim {

// Departures from the reference, each off by default (the reference's behaviour).
struct EnvOptions {
  // The reference matches humanoid limb types against joint names, so every humanoid limb gets
  // an all-zero type vector. true: torso/thigh/shin/upper_arm/lower_arm get slots instead.
  bool fixed_humanoid_limb_types = false;
};

struct StepResult {
  double reward = 0;
  bool terminated = false;  // unhealthy: the episode ends and the value is not bootstrapped
  bool truncated = false;   // the time limit: the episode ends but is not terminal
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
  static EnvResult create(const Morphology& morphology, uint64_t seed,
                          const EnvOptions& options = {});

  int limbs() const;                             // bodies except the world, torso first
  int features_per_limb() const;                 // 19 or 21
  const std::vector<std::string>& limb_names() const;
  const std::vector<int>& parents() const;       // -1 for the torso
  const Morphology& morphology() const;
  double dt() const;                             // timestep * frame_skip

  // A new episode: the initial state plus reset noise from the env's random stream.
  void reset();
  // Applies actions (limbs() values, the torso's ignored, clipped to the control range), steps
  // frame_skip times, scores and checks termination and the time limit.
  StepResult step(const float* actions);
  // Writes the current tokens (limbs() x features_per_limb()).
  void observe(float* tokens) const;

  int episode_steps() const;                     // steps since reset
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
