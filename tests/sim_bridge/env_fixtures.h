// Small hand-written robots for the env tests: a planar three-limb walker whose geometry is easy
// to compute by hand, and the rules of each family as docs/reference.md §4.7 states them.
#pragma once

#include <string>

#include "amorph/sim/morphology.h"

namespace amorph::sim::testing {

// torso (frame at z 1.25, root joints at its origin) -> thigh1 (0.3 below the torso origin,
// hinge about -y, range -75..75 deg) -> shin2 (0.45 below the thigh origin, hinge about -y,
// range -150..0 deg). The motors are declared shin first, so limb order != actuator order.
inline const char* kPlanarMjcf = R"(<mujoco model="planar3">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option timestep="0.002" integrator="RK4"/>
  <default>
    <joint limited="true" damping="0.1" armature="0.01"/>
    <geom density="1000" friction="0.9 0.1 0.1" contype="1" conaffinity="0"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" pos="0 0 0" size="40 40 0.1" conaffinity="1" rgba="0.8 0.9 0.8 1"/>
    <body name="torso" pos="0 0 1.25">
      <joint name="rootx" type="slide" axis="1 0 0" limited="false" armature="0" damping="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" limited="false" armature="0" damping="0" ref="1.25"/>
      <joint name="rooty" type="hinge" axis="0 1 0" limited="false" armature="0" damping="0"/>
      <geom name="torso_geom" type="capsule" fromto="0 0 0.3 0 0 -0.3" size="0.07"/>
      <site name="head" pos="0 0 0.3"/>
      <body name="thigh1" pos="0 0 -0.3">
        <joint name="thigh1_joint" type="hinge" axis="0 -1 0" range="-75 75"/>
        <geom name="thigh1_geom" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.05"/>
        <body name="shin2" pos="0 0 -0.45">
          <joint name="shin2_joint" type="hinge" axis="0 -1 0" range="-150 0"/>
          <geom name="shin2_geom" type="capsule" fromto="0 0 0 0 0 -0.4" size="0.04"/>
          <geom name="foot_ball" type="sphere" pos="0 0 -0.42" size="0.06"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shin2_motor" joint="shin2_joint" gear="50" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="thigh1_motor" joint="thigh1_joint" gear="100" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
)";

// The walker's rules (docs/reference.md §4.7) and limb types (docs/reference.md §3.1).
inline Morphology planar_morphology(std::string mjcf = kPlanarMjcf) {
  Morphology m;
  m.name = "planar3";
  m.family = Family::kWalker;
  m.mjcf = std::move(mjcf);
  m.type_slots = 4;
  m.limb_types = {{"torso", 0}, {"1", 1}, {"2", 2}, {"3", 3}};
  m.rules.alive_bonus = 1.0;
  m.rules.ctrl_cost = 1e-3;
  m.rules.min_height = 0.8;
  m.rules.max_height = 2.0;
  m.rules.max_abs_angle = 1.0;
  m.reset_noise = ResetNoise::kUniform;
  m.frame_skip = 4;
  m.limb_names = {"torso", "thigh1", "shin2"};
  m.parents = {-1, 0, 1};
  return m;
}

// Replaces the first occurrence of `from` (which must occur) in the planar MJCF.
inline std::string planar_with(const std::string& from, const std::string& to) {
  std::string s = kPlanarMjcf;
  const size_t at = s.find(from);
  if (at == std::string::npos) return "<not found: " + from + ">";
  return s.replace(at, from.size(), to);
}

// Replaces every occurrence of `from` in the planar MJCF.
inline std::string planar_replace_all(const std::string& from, const std::string& to) {
  std::string s = kPlanarMjcf;
  for (size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size()))
    s.replace(at, from.size(), to);
  return s;
}

}  // namespace amorph::sim::testing
