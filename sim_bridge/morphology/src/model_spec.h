// ModelSpec: a robot as plain data (bodies with their joints, geoms and sites, and the motors),
// from which the MJCF text is written. Internal to the morphology part.
//
// Why data and not templates: a variant is the full model with some bodies removed, so every
// kept body keeps exactly the attributes it has in the full model (docs/reference.md §4.1,
// "variants remove limbs only"), and the writer is the only place that knows MJCF syntax.
#pragma once

#include <string>
#include <vector>

namespace amorph::sim::detail {

struct Attribute {
  std::string key, value;
};
using Attributes = std::vector<Attribute>;

// One MJCF element without children: <joint .../>, <geom .../>, <site .../>, <light .../>.
struct Element {
  std::string tag;
  Attributes attributes;
};

struct BodySpec {
  std::string name;
  std::string parent;             // empty for the torso (the one body under <worldbody>)
  Attributes attributes;          // besides name: pos, ...
  std::vector<Element> elements;  // joints, geoms, sites, in document order
};

// <motor joint="..." .../>: the joint names a body's hinge (one motor per limb, docs/reference.md
// §3.3).
struct MotorSpec {
  std::string joint;
  Attributes attributes;  // besides joint: gear, ctrlrange, ...
};

struct ModelSpec {
  Attributes compiler;
  std::vector<Element> defaults;  // children of the top-level <default>
  Attributes option;
  Attributes size;                // <size .../>: memory and user-data sizes; empty: none written
  std::vector<Element> world;     // <worldbody> elements before the torso: light, floor
  std::vector<BodySpec> bodies;   // pre-order, torso first; parents name earlier bodies
  std::vector<MotorSpec> motors;  // <actuator> children in order
};

// The MJCF document; `model_name` goes into <mujoco model="...">.
std::string write_mjcf(const ModelSpec& spec, const std::string& model_name);

// The full model with only the torso and the named bodies left (and the motors of their
// joints). Fails (returns false, sets *error) on an unknown name, a repeated name, or a kept body
// whose parent is removed.
bool keep_bodies(const ModelSpec& full, const std::vector<std::string>& kept, ModelSpec* out,
                 std::string* error);

// "%.12g": computed coordinates print as the short decimals a person would write (1.55, not
// 1.5500000000000000444), so MuJoCo parses them to the same doubles as the reference's text.
std::string number(double v);
std::string vec3(double x, double y, double z);
std::string vec6(double x0, double y0, double z0, double x1, double y1, double z1);

}  // namespace amorph::sim::detail
