#include "model_spec.h"

#include <algorithm>
#include <cstdio>
#include <set>

namespace amorph::sim::detail {
namespace {

void append_attributes(std::string& out, const Attributes& attributes) {
  for (const Attribute& a : attributes) {
    out += ' ';
    out += a.key;
    out += "=\"";
    out += a.value;
    out += '"';
  }
}

void append_element(std::string& out, const Element& e, int indent) {
  out.append(indent, ' ');
  out += '<';
  out += e.tag;
  append_attributes(out, e.attributes);
  out += "/>\n";
}

// Writes body `index` and, nested inside it, every body whose parent it is (pre-order).
void append_body(std::string& out, const ModelSpec& spec, size_t index, int indent) {
  const BodySpec& b = spec.bodies[index];
  out.append(indent, ' ');
  out += "<body name=\"" + b.name + '"';
  append_attributes(out, b.attributes);
  out += ">\n";
  for (const Element& e : b.elements) append_element(out, e, indent + 2);
  for (size_t c = index + 1; c < spec.bodies.size(); ++c)
    if (spec.bodies[c].parent == b.name) append_body(out, spec, c, indent + 2);
  out.append(indent, ' ');
  out += "</body>\n";
}

}  // namespace

std::string number(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.12g", v == 0 ? 0.0 : v);  // no "-0"
  return buffer;
}

std::string vec3(double x, double y, double z) {
  return number(x) + " " + number(y) + " " + number(z);
}

std::string vec6(double x0, double y0, double z0, double x1, double y1, double z1) {
  return vec3(x0, y0, z0) + " " + vec3(x1, y1, z1);
}

std::string write_mjcf(const ModelSpec& spec, const std::string& model_name) {
  std::string out;
  out.reserve(8192);
  out += "<mujoco model=\"" + model_name + "\">\n";
  out += "  <compiler";
  append_attributes(out, spec.compiler);
  out += "/>\n";
  if (!spec.defaults.empty()) {
    out += "  <default>\n";
    for (const Element& e : spec.defaults) append_element(out, e, 4);
    out += "  </default>\n";
  }
  out += "  <option";
  append_attributes(out, spec.option);
  out += "/>\n";
  if (!spec.size.empty()) {
    out += "  <size";
    append_attributes(out, spec.size);
    out += "/>\n";
  }
  out += "  <worldbody>\n";
  for (const Element& e : spec.world) append_element(out, e, 4);
  for (size_t i = 0; i < spec.bodies.size(); ++i)
    if (spec.bodies[i].parent.empty()) append_body(out, spec, i, 4);
  out += "  </worldbody>\n";
  if (!spec.motors.empty()) {
    out += "  <actuator>\n";
    for (const MotorSpec& m : spec.motors) {
      out += "    <motor joint=\"" + m.joint + '"';
      append_attributes(out, m.attributes);
      out += "/>\n";
    }
    out += "  </actuator>\n";
  }
  out += "</mujoco>\n";
  return out;
}

bool keep_bodies(const ModelSpec& full, const std::vector<std::string>& kept, ModelSpec* out,
                 std::string* error) {
  std::set<std::string> keep;
  for (const std::string& name : kept) {
    const bool known = std::any_of(full.bodies.begin(), full.bodies.end(),
                                   [&](const BodySpec& b) { return b.name == name; });
    if (!known) {
      std::string valid;
      for (size_t i = 1; i < full.bodies.size(); ++i)
        valid += (i > 1 ? ", " : "") + full.bodies[i].name;
      *error = "no limb '" + name + "' in this family (limbs: " + valid + ")";
      return false;
    }
    if (name == full.bodies.front().name) {
      *error = "'" + name + "' is the torso, which every variant keeps: list the other limbs";
      return false;
    }
    if (!keep.insert(name).second) {
      *error = "limb '" + name + "' listed twice";
      return false;
    }
  }
  ModelSpec result = full;
  result.bodies.clear();
  result.motors.clear();
  std::set<std::string> kept_joints;
  for (size_t i = 0; i < full.bodies.size(); ++i) {
    const BodySpec& b = full.bodies[i];
    if (i != 0 && !keep.count(b.name)) continue;
    if (i != 0 && b.parent != full.bodies.front().name && !keep.count(b.parent)) {
      *error = "limb '" + b.name + "' is kept but its parent '" + b.parent + "' is not";
      return false;
    }
    result.bodies.push_back(b);
    for (const Element& e : b.elements)
      if (e.tag == "joint")
        for (const Attribute& a : e.attributes)
          if (a.key == "name") kept_joints.insert(a.value);
  }
  for (const MotorSpec& m : full.motors)
    if (kept_joints.count(m.joint)) result.motors.push_back(m);
  *out = std::move(result);
  return true;
}

}  // namespace amorph::sim::detail
