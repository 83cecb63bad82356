// The families, one definition each (families.h). Every number of a model is the reference's:
// its body files compile to the same MuJoCo model (tests/sim_bridge/reference_bodies_test.cpp
// holds them to the reference files' compiled figures); docs/reference.md §4 and §6 describe
// the bodies, docs/morphologies.md lists them.
#include "families.h"

#include <algorithm>
#include <cstdlib>

namespace amorph::sim::detail {
namespace {

Element joint(Attributes a) { return {"joint", std::move(a)}; }
Element geom(Attributes a) { return {"geom", std::move(a)}; }

// The planar root of the global-coordinate families: slide x, slide z, hinge y at `hinge_z`.
// The reference gives rootz ref = hinge height, so qpos[1] starts at the torso's height.
std::vector<Element> global_root(double z) {
  const Attributes free{{"armature", "0"}, {"damping", "0"}, {"limited", "false"}};
  auto with = [&](Attributes extra) {
    Attributes a = free;
    a.insert(a.end(), extra.begin(), extra.end());
    return joint(a);
  };
  return {with({{"axis", "1 0 0"},
                {"name", "rootx"},
                {"pos", "0 0 0"},
                {"stiffness", "0"},
                {"type", "slide"}}),
          with({{"axis", "0 0 1"},
                {"name", "rootz"},
                {"pos", "0 0 0"},
                {"ref", number(z)},
                {"stiffness", "0"},
                {"type", "slide"}}),
          with({{"axis", "0 1 0"},
                {"name", "rooty"},
                {"pos", vec3(0, 0, z)},
                {"stiffness", "0"},
                {"type", "hinge"}})};
}

Element light() {
  return {"light",
          {{"cutoff", "100"},
           {"diffuse", "1 1 1"},
           {"dir", "-0 0 -1.3"},
           {"directional", "true"},
           {"exponent", "1"},
           {"pos", "0 0 1.3"},
           {"specular", ".1 .1 .1"}}};
}

Element floor(const char* size) {
  return geom({{"conaffinity", "1"},
               {"condim", "3"},
               {"name", "floor"},
               {"pos", "0 0 0"},
               {"size", size},
               {"type", "plane"}});
}

Attributes global_compiler() {
  return {{"angle", "degree"}, {"coordinate", "global"}, {"inertiafromgeom", "true"}};
}

MotorSpec motor(const std::string& joint_name, const char* gear) {
  return {joint_name, {{"ctrllimited", "true"}, {"ctrlrange", "-1.0 1.0"}, {"gear", gear}}};
}

// A hinge about -y in global coordinates (every limb joint of the walker-like families).
Element hinge(const std::string& name, double x, double y, double z, const char* range) {
  return joint({{"axis", "0 -1 0"},
                {"name", name},
                {"pos", vec3(x, y, z)},
                {"range", range},
                {"type", "hinge"}});
}

Element capsule(const std::string& name, const std::string& fromto, const char* radius,
                const char* friction, const char* density = nullptr) {
  Attributes a{{"friction", friction},
               {"fromto", fromto},
               {"name", name},
               {"size", radius},
               {"type", "capsule"}};
  if (density) a.push_back({"density", density});
  return geom(a);
}

// ---------------------------------------------------------------------------------------------
// walker (docs/reference.md §4.3): a 0.6 m torso and two 3-segment legs, coincident in the x-z
// plane. Every body frame sits at the top of its geom (the torso's at z 1.6, the shins' at
// 0.52, the feet's at their heel, x 0), as the reference files place them; the root hinge is
// at 1.25. The numbers are written as the reference writes them (0.05600000000000001 is
// Python's 0.07 * 0.8), and the right leg's upper geoms are named "right1", "right2" there.
ModelSpec walker_full() {
  ModelSpec m;
  m.compiler = global_compiler();
  m.defaults = {joint({{"armature", "0.01"}, {"damping", ".1"}, {"limited", "true"}}),
                geom({{"conaffinity", "0"},
                      {"condim", "3"},
                      {"contype", "1"},
                      {"density", "1000"},
                      {"friction", ".7 .1 .1"}})};
  m.option = {{"integrator", "RK4"}, {"timestep", "0.002"}};
  m.world = {light(), floor("40 40 40")};
  BodySpec torso{"torso", "", {{"pos", "0 0 1.6"}}, global_root(1.25)};
  torso.elements.push_back(capsule("torso_geom", "0 0 1.6 0 0 1.0", "0.07", "0.9"));
  m.bodies.push_back(torso);
  struct Segment {
    const char *suffix, *pos, *fromto, *radius;
    double top;  // z of the body frame and its hinge [m]
  };
  const Segment segments[] = {{"1", "0 0 1.0", "0 0 1.0 0 0 0.52", "0.05600000000000001", 1.0},
                              {"2", "0 0 0.52", "0 0 0.52 0 0 0.136", "0.044800000000000006", 0.52},
                              {"3", "0 0 0.136", "0 0 0.136 0.2 0 0.136", "0.06", 0.136}};
  for (const std::string side : {"left", "right"}) {
    std::string parent = "torso";
    for (const Segment& s : segments) {
      const std::string name = side + s.suffix;
      const bool bare_geom_name = side == "right" && name != "right3";
      m.bodies.push_back(
          {name,
           parent,
           {{"pos", s.pos}},
           {capsule(bare_geom_name ? name : name + "_geom", s.fromto, s.radius, "0.9"),
            hinge(name + "_joint", 0, 0, s.top, "-75 75")}});
      parent = name;
    }
  }
  for (size_t i = 1; i < m.bodies.size(); ++i)
    m.motors.push_back(motor(m.bodies[i].name + "_joint", "100"));
  return m;
}

// ---------------------------------------------------------------------------------------------
// cheetah (docs/reference.md §4.4): gym's HalfCheetah geometry in radians and local coordinates,
// without its settotalmass, so masses come from density 1000.
ModelSpec cheetah_full() {
  ModelSpec m;
  m.compiler = {{"angle", "radian"}, {"coordinate", "local"}, {"inertiafromgeom", "true"}};
  m.defaults = {joint({{"armature", ".1"},
                       {"damping", ".01"},
                       {"limited", "true"},
                       {"solimplimit", "0 .8 .03"},
                       {"solreflimit", ".02 1"},
                       {"stiffness", "8"}}),
                geom({{"conaffinity", "0"},
                      {"condim", "3"},
                      {"contype", "1"},
                      {"friction", ".4 .1 .1"},
                      {"solimp", "0.0 0.8 0.01"},
                      {"solref", "0.02 1"}}),
                {"motor", {{"ctrllimited", "true"}, {"ctrlrange", "-1 1"}}}};
  m.option = {{"gravity", "0 0 -9.81"}, {"timestep", "0.01"}};
  m.size = {{"nstack", "300000"}, {"nuser_geom", "1"}};  // gym's: one (zero) user value per geom
  m.world = {light(), floor("40 40 40")};
  const Attributes free{{"armature", "0"},
                        {"damping", "0"},
                        {"limited", "false"},
                        {"pos", "0 0 0"},
                        {"stiffness", "0"}};
  auto root = [&](const char* name, const char* axis, const char* type) {
    Attributes a = free;
    a.insert(a.begin(), Attribute{"axis", axis});
    a.push_back({"name", name});
    a.push_back({"type", type});
    return joint(a);
  };
  m.bodies.push_back({"torso",
                      "",
                      {{"pos", "0 0 .7"}},
                      {root("rootx", "1 0 0", "slide"), root("rootz", "0 0 1", "slide"),
                       root("rooty", "0 1 0", "hinge"),
                       geom({{"fromto", "-.5 0 0 .5 0 0"},
                             {"name", "torso"},
                             {"size", "0.046"},
                             {"type", "capsule"}}),
                       geom({{"axisangle", "0 1 0 .87"},
                             {"name", "head"},
                             {"pos", ".6 0 .1"},
                             {"size", "0.046 .15"},
                             {"type", "capsule"}})}});
  struct Limb {
    const char *name, *parent, *pos, *damping, *range, *stiffness, *geom_axisangle, *geom_pos,
        *half_length, *gear;
  };
  const Limb limbs[] = {
      {"bthigh", "torso", "-.5 0 0", "6", "-.52 1.05", "240", "0 1 0 -3.8", ".1 0 -.13", ".145",
       "120"},
      {"bshin", "bthigh", ".16 0 -.25", "4.5", "-.785 .785", "180", "0 1 0 -2.03", "-.14 0 -.07",
       ".15", "90"},
      {"bfoot", "bshin", "-.28 0 -.14", "3", "-.4 .785", "120", "0 1 0 -.27", ".03 0 -.097", ".094",
       "60"},
      {"fthigh", "torso", ".5 0 0", "4.5", "-1 .7", "180", "0 1 0 .52", "-.07 0 -.12", ".133",
       "120"},
      {"fshin", "fthigh", "-.14 0 -.24", "3", "-1.2 .87", "120", "0 1 0 -.6", ".065 0 -.09", ".106",
       "60"},
      {"ffoot", "fshin", ".13 0 -.18", "1.5", "-.5 .5", "60", "0 1 0 -.6", ".045 0 -.07", ".07",
       "30"},
  };
  for (const Limb& l : limbs) {
    m.bodies.push_back({l.name,
                        l.parent,
                        {{"pos", l.pos}},
                        {joint({{"axis", "0 1 0"},
                                {"damping", l.damping},
                                {"name", l.name},
                                {"pos", "0 0 0"},
                                {"range", l.range},
                                {"stiffness", l.stiffness},
                                {"type", "hinge"}}),
                         geom({{"axisangle", l.geom_axisangle},
                               {"name", l.name},
                               {"pos", l.geom_pos},
                               {"size", std::string("0.046 ") + l.half_length},
                               {"type", "capsule"}})}});
    m.motors.push_back({l.name, {{"gear", l.gear}, {"name", l.name}}});
  }
  return m;
}

// ---------------------------------------------------------------------------------------------
// humanoid_2d (docs/reference.md §4.5): gym's Humanoid made planar; degrees, local coordinates
// (MuJoCo's default, so the reference writes no coordinate attribute). The feet and hands are
// geoms of the shins and lower arms, so 9 bodies. gym's per-joint armatures and stiffnesses, its
// lean of the waist geoms (x -0.01 / -0.02, a 0.23-degree tilt) and the right/left asymmetries
// (hip armature 0.008 / 0.01, knee stiffness 0 / 1) are the reference's, kept as they are.
ModelSpec humanoid_full() {
  ModelSpec m;
  m.compiler = {{"angle", "degree"}, {"inertiafromgeom", "true"}};
  m.defaults = {joint({{"armature", "1"}, {"damping", "1"}, {"limited", "true"}}),
                geom({{"conaffinity", "0"},
                      {"condim", "3"},
                      {"contype", "1"},
                      {"density", "1000"},
                      {"friction", ".7 .1 .1"}}),
                {"motor", {{"ctrllimited", "true"}, {"ctrlrange", "-1 1"}}}};
  m.option = {{"integrator", "RK4"}, {"timestep", "0.002"}};
  m.world = {light(), floor("20 20 .125")};
  const Attributes free{
      {"armature", "0.02"}, {"damping", "0"}, {"limited", "false"}, {"stiffness", "0"}};
  auto root = [&](const char* name, const char* axis, const char* pos, const char* type,
                  const char* ref) {
    Attributes a = free;
    a.insert(a.begin(), Attribute{"axis", axis});
    a.push_back({"name", name});
    a.push_back({"pos", pos});
    if (ref) a.push_back({"ref", ref});
    a.push_back({"type", type});
    return joint(a);
  };
  m.bodies.push_back(
      {"torso",
       "",
       {{"pos", "0 0 1.4"}},
       {root("abdomen_x", "1 0 0", "0 0 0", "slide", nullptr),
        root("abdomen_z", "0 0 1", "0 0 0", "slide", "1.25"),
        root("abdomen_y", "0 1 0", "0 0 1.1", "hinge", nullptr),
        geom({{"fromto", "0 -.07 0 0 .07 0"},
              {"name", "torso1"},
              {"size", "0.07"},
              {"type", "capsule"}}),
        geom({{"name", "head"}, {"pos", "0 0 .19"}, {"size", ".09"}, {"type", "sphere"}}),
        geom({{"fromto", "-.01 -.06 -.12 -.01 .06 -.12"},
              {"name", "uwaist"},
              {"size", "0.06"},
              {"type", "capsule"}}),
        geom({{"fromto", "-.01 -.06 -0.260 -.01 .06 -0.260"},
              {"name", "lwaist"},
              {"quat", "1.000 0 -0.002 0"},
              {"size", "0.06"},
              {"type", "capsule"}}),
        geom({{"fromto", "-.02 -.07 -0.425 -.02 .07 -0.425"},
              {"name", "butt"},
              {"quat", "1.000 0 -0.002 0"},
              {"size", "0.09"},
              {"type", "capsule"}})}});
  // Legs: right at -y, left at +y; gym's 1 cm sideways lean of the thigh is kept.
  for (const std::string side : {"right", "left"}) {
    const bool right = side == "right";
    m.bodies.push_back({side + "_thigh",
                        "torso",
                        {{"pos", right ? "0 -0.1 -0.465" : "0 0.1 -0.465"}},
                        {joint({{"armature", right ? "0.0080" : "0.01"},
                                {"axis", "0 1 0"},
                                {"damping", "5"},
                                {"name", side + "_hip_y"},
                                {"pos", "0 0 0"},
                                {"range", "-110 20"},
                                {"stiffness", "20"},
                                {"type", "hinge"}}),
                         geom({{"fromto", right ? "0 0 0 0 0.01 -.34" : "0 0 0 0 -0.01 -.34"},
                               {"name", side + "_thigh1"},
                               {"size", "0.06"},
                               {"type", "capsule"}})}});
    m.bodies.push_back({side + "_shin",
                        side + "_thigh",
                        {{"pos", right ? "0 0.01 -0.403" : "0 -0.01 -0.403"}},
                        {joint(right ? Attributes{{"armature", "0.0060"},
                                                  {"axis", "0 -1 0"},
                                                  {"name", side + "_knee"},
                                                  {"pos", "0 0 .02"},
                                                  {"range", "-160 -2"},
                                                  {"type", "hinge"}}
                                     : Attributes{{"armature", "0.0060"},
                                                  {"axis", "0 -1 0"},
                                                  {"name", side + "_knee"},
                                                  {"pos", "0 0 .02"},
                                                  {"range", "-160 -2"},
                                                  {"stiffness", "1"},
                                                  {"type", "hinge"}}),
                         geom({{"fromto", "0 0 0 0 0 -.3"},
                               {"name", side + "_shin1"},
                               {"size", "0.049"},
                               {"type", "capsule"}}),
                         geom({{"name", side + "_foot"},
                               {"pos", "0 0 -.35"},
                               {"size", "0.075"},
                               {"type", "sphere"}})}});
  }
  // Arms: gym's geometry; every hinge is about y so the model stays in the x-z plane.
  for (const std::string side : {"right", "left"}) {
    const bool right = side == "right";
    m.bodies.push_back({side + "_upper_arm",
                        "torso",
                        {{"pos", right ? "0 -0.17 0.06" : "0 0.17 0.06"}},
                        {joint({{"armature", "0.0060"},
                                {"axis", "0 -1 0"},
                                {"name", side + "_shoulder1"},
                                {"pos", "0 0 0"},
                                {"range", right ? "-85 60" : "-60 85"},
                                {"stiffness", "1"},
                                {"type", "hinge"}}),
                         geom({{"fromto", right ? "0 0 0 .16 -.16 -.16" : "0 0 0 .16 .16 -.16"},
                               {"name", side + "_uarm1"},
                               {"size", "0.04 0.16"},
                               {"type", "capsule"}})}});
    m.bodies.push_back(
        {side + "_lower_arm",
         side + "_upper_arm",
         {{"pos", right ? ".18 -.18 -.18" : ".18 .18 -.18"}},
         {joint({{"armature", "0.0028"},
                 {"axis", "0 -1 0"},
                 {"name", side + "_elbow"},
                 {"pos", "0 0 0"},
                 {"range", "-90 50"},
                 {"stiffness", "0"},
                 {"type", "hinge"}}),
          geom({{"fromto", right ? "0.01 0.01 0.01 .17 .17 .17" : "0.01 -0.01 0.01 .17 -.17 .17"},
                {"name", side + "_larm"},
                {"size", "0.031"},
                {"type", "capsule"}}),
          geom({{"name", side + "_hand"},
                {"pos", right ? ".18 .18 .18" : ".18 -.18 .18"},
                {"size", "0.04"},
                {"type", "sphere"}})}});
  }
  auto gear_of = [](const std::string& joint_name) {
    if (joint_name.find("hip") != std::string::npos) return "150";
    if (joint_name.find("knee") != std::string::npos) return "100";
    return "12.5";  // shoulder and elbow
  };
  for (size_t i = 1; i < m.bodies.size(); ++i) {
    const Element& j = m.bodies[i].elements.front();
    const std::string name =
        std::find_if(j.attributes.begin(), j.attributes.end(), [](const Attribute& a) {
          return a.key == "name";
        })->value;
    m.motors.push_back({name, {{"gear", gear_of(name)}, {"name", name}}});
  }
  return m;
}

// ---------------------------------------------------------------------------------------------
// hopper (docs/reference.md §4.6): gym's Hopper generalised to any number of shank segments. The
// torso rises 0.5 m per shank beyond the first, so the foot stays at z = 0.1 (hopper_4, hopper_5);
// with no shank (hopper_3) the foot hangs at the thigh's end, 0.6 m up, as in the reference.
bool hopper_model(const std::vector<std::string>& chain, ModelSpec* out, std::string* error) {
  if (chain.size() < 2 || chain.front() != "thigh" || chain.back() != "foot") {
    *error =
        "a hopper's leg chain runs from 'thigh' to 'foot' (e.g. \"thigh leg foot\"), with "
        "any shank segments between";
    return false;
  }
  for (size_t i = 0; i < chain.size(); ++i)
    for (size_t k = i + 1; k < chain.size(); ++k)
      if (chain[i] == chain[k] || chain[i] == "torso") {
        *error = "hopper segment '" + chain[i] + "' listed twice or named 'torso'";
        return false;
      }
  const int shanks = static_cast<int>(chain.size()) - 2;
  const double lift = shanks >= 1 ? 0.5 * (shanks - 1) : 0.0;
  ModelSpec m;
  m.compiler = global_compiler();
  m.defaults = {joint({{"armature", "1"}, {"damping", "1"}, {"limited", "true"}}),
                geom({{"conaffinity", "1"},
                      {"condim", "1"},
                      {"contype", "1"},
                      {"margin", "0.001"},
                      {"solimp", ".8 .8 .01"},
                      {"solref", ".02 1"}}),
                {"motor", {{"ctrllimited", "true"}, {"ctrlrange", "-.4 .4"}}}};
  m.option = {{"integrator", "RK4"}, {"timestep", "0.002"}};
  m.world = {light(), floor("20 20 .125")};
  BodySpec torso{"torso", "", {{"pos", vec3(0, 0, 1.25 + lift)}}, global_root(1.25 + lift)};
  torso.elements.push_back(
      capsule("torso_geom", vec6(0, 0, 1.45 + lift, 0, 0, 1.05 + lift), "0.05", "0.9"));
  m.bodies.push_back(torso);
  double top = 1.05 + lift;
  std::string parent = "torso";
  for (size_t i = 0; i + 1 < chain.size(); ++i) {
    const bool thigh = i == 0;
    const double bottom = top - (thigh ? 0.45 : 0.5);
    const std::string& name = chain[i];
    m.bodies.push_back(
        {name,
         parent,
         {{"pos", vec3(0, 0, thigh ? top : (top + bottom) / 2)}},
         {hinge(name + "_joint", 0, 0, top, "-150 0"),
          capsule(name + "_geom", vec6(0, 0, top, 0, 0, bottom), thigh ? "0.05" : "0.04", "0.9")}});
    m.motors.push_back(motor(name + "_joint", "200.0"));
    parent = name;
    top = bottom;
  }
  m.bodies.push_back({"foot",
                      parent,
                      {{"pos", vec3(0.065, 0, top)}},
                      {hinge("foot_joint", 0, 0, top, "-45 45"),
                       capsule("foot_geom", vec6(-0.13, 0, top, 0.26, 0, top), "0.06", "2.0")}});
  m.motors.push_back(motor("foot_joint", "200.0"));
  *out = std::move(m);
  return true;
}

// ---------------------------------------------------------------------------------------------
// NerveNet walkers (docs/reference.md §6), adapted by AM from NerveNet.
ModelSpec nervenet_base() {
  ModelSpec m;
  m.compiler = global_compiler();
  m.defaults = {joint({{"armature", "0.01"}, {"damping", ".1"}, {"limited", "true"}}),
                geom({{"conaffinity", "0"},
                      {"condim", "3"},
                      {"contype", "1"},
                      {"density", "1000"},
                      {"friction", ".7 .1 .1"}})};
  m.option = {{"integrator", "RK4"}, {"timestep", "0.002"}};
  m.world = {light(), floor("40 40 40")};
  return m;
}

// A hopper-like leg k hanging from (x, y, 1.05): thigh_k, leg_k, foot_k with the thigh at +-50
// degrees. Body frames as in the reference files: thigh at its top, leg and foot at midpoints.
void nervenet_leg(ModelSpec& m, int k, double x, double y, const char* gear) {
  const std::string n = std::to_string(k);
  m.bodies.push_back({"thigh_" + n,
                      "torso",
                      {{"pos", vec3(x, y, 1.05)}},
                      {hinge("thighjoint_" + n, x, y, 1.05, "-50 50"),
                       capsule("thighgeom_" + n, vec6(x, y, 1.05, x, y, 0.6), "0.05", "0.9")}});
  m.bodies.push_back({"leg_" + n,
                      "thigh_" + n,
                      {{"pos", vec3(x, y, 0.35)}},
                      {hinge("legjoint_" + n, x, y, 0.6, "-150 0"),
                       capsule("leggeom_" + n, vec6(x, y, 0.6, x, y, 0.1), "0.04", "0.9")}});
  m.bodies.push_back(
      {"foot_" + n,
       "leg_" + n,
       {{"pos", vec3(x + 0.065, y, 0.1)}},
       {hinge("footjoint_" + n, x, y, 0.1, "-45 45"),
        capsule("footgeom_" + n, vec6(x - 0.13, y, 0.1, x + 0.26, y, 0.1), "0.06", "2.0")}});
  for (const char* part : {"thighjoint_", "legjoint_", "footjoint_"})
    m.motors.push_back(motor(part + n, gear));
}

BodySpec nervenet_torso() { return {"torso", "", {{"pos", "0 0 1.25"}}, global_root(1.25)}; }

Element site(const char* name, const char* pos) {
  return {"site", {{"name", name}, {"pos", pos}, {"size", "0.08 0.08"}}};
}

ModelSpec nervenet_ostrich() {
  ModelSpec m = nervenet_base();
  BodySpec torso = nervenet_torso();
  torso.elements.push_back(capsule("torso_geom", "-0.2 0 1.0 0.1 0 1.1", "0.05", "0.9", "300"));
  m.bodies.push_back(torso);
  m.bodies.push_back({"tail",
                      "torso",
                      {{"pos", "-0.2 0 1.0"}},
                      {hinge("tailjoint", -0.2, 0, 1.0, "-50 50"),
                       capsule("tailgeom", "-0.2 0 1.0 -0.5 0 1.0", "0.05", "0.9", "500")}});
  m.bodies.push_back({"head",
                      "torso",
                      {{"pos", "0.1 0 1.1"}},
                      {hinge("neckjoint", 0.1, 0, 1.1, "-50 50"),
                       capsule("neck", "0.1 0 1.1 0.2 0 1.55", "0.05", "0.9", "200"),
                       capsule("head", "0.2 0 1.55 0.3 0 1.45", "0.05", "0.9", "200"),
                       site("head", "0.2 0 1.55")}});
  nervenet_leg(m, 1, 0, 0, "100");
  nervenet_leg(m, 2, 0, 0, "100");
  m.motors.push_back(motor("tailjoint", "100"));  // the reference lists tail and neck last
  m.motors.push_back(motor("neckjoint", "100"));
  return m;
}

// The cheetahs' trunk: a 1 m spine at z = 1.05 with cross-bars at both ends, density 500. The
// reference names the site at the back end (x = -0.5) "front" and the other "back".
void nervenet_cheetah_trunk(BodySpec& torso) {
  auto trunk = [](const char* name, const char* fromto) {
    return geom({{"density", "500"},
                 {"fromto", fromto},
                 {"name", name},
                 {"size", "0.046"},
                 {"type", "capsule"}});
  };
  torso.elements.push_back(trunk("torso", "-.5 0 1.05 .5 0 1.05"));
  torso.elements.push_back(trunk("torsoFront", ".5 -0.1 1.05 .5 0.1 1.05"));
  torso.elements.push_back(trunk("torsoBack", "-.5 -0.1 1.05 -.5 0.1 1.05"));
  torso.elements.push_back(site("front", "-.5 0 1.05"));
  torso.elements.push_back(site("back", ".5 0 1.05"));
}

// A capsule of the NerveNet cheetahs' trunk, neck and head (density 500).
Element cheetah_head_geom(const char* name, const char* fromto) {
  return geom({{"density", "500"},
               {"fromto", fromto},
               {"name", name},
               {"size", "0.046"},
               {"type", "capsule"}});
}

ModelSpec nervenet_fullcheetah() {
  ModelSpec m = nervenet_base();
  BodySpec torso = nervenet_torso();
  nervenet_cheetah_trunk(torso);
  // The full cheetah's neck and head are rigid parts of the torso.
  torso.elements.insert(torso.elements.begin() + 4,
                        {cheetah_head_geom("neck", ".5 0 1.05 .7 0 1.25"),
                         cheetah_head_geom("head", ".7 0 1.25 .8 0 1.15")});
  m.bodies.push_back(torso);
  nervenet_leg(m, 1, 0.5, 0.1, "100");
  nervenet_leg(m, 2, 0.5, -0.1, "100");
  nervenet_leg(m, 3, -0.5, 0.1, "100");
  nervenet_leg(m, 4, -0.5, -0.1, "100");
  return m;
}

// The half cheetah: the spine alone (no cross-bars), the "front"/"back" sites at its ends, a
// hinged "headbody" with an upright 0.6 m neck whose top carries the "tip" site that must stay
// above 1.2 m, and one leg at each end of the spine.
ModelSpec nervenet_halfcheetah() {
  ModelSpec m = nervenet_base();
  BodySpec torso = nervenet_torso();
  torso.elements.push_back(cheetah_head_geom("torso", "-.5 0 1.05 .5 0 1.05"));
  torso.elements.push_back(site("front", "-.5 0 1.05"));
  torso.elements.push_back(site("back", ".5 0 1.05"));
  m.bodies.push_back(torso);
  m.bodies.push_back(
      {"headbody",
       "torso",
       {{"pos", ".5 0 1.05"}},
       {hinge("neckjoint", 0.5, 0, 1.05, "-50 50"),
        cheetah_head_geom("neck", ".5 0 1.05 .5 0 1.65"),
        cheetah_head_geom("head", ".5 0 1.65 .8 0 1.46"), site("tip", ".5 0 1.65")}});
  nervenet_leg(m, 1, 0.5, 0, "100");
  nervenet_leg(m, 2, -0.5, 0, "100");
  m.motors.push_back(motor("neckjoint", "100"));
  return m;
}

ModelSpec nervenet_hopper() {
  std::string unused;
  ModelSpec m;
  hopper_model({"thigh", "leg", "foot"}, &m, &unused);  // defaults, option, floor, torso
  m.bodies.resize(1);
  m.motors.clear();
  nervenet_leg(m, 1, 0, 0, "200.0");
  return m;
}

// A walker2d with two hopper legs in the plane (28.0 kg in all).
ModelSpec nervenet_halfhumanoid() {
  ModelSpec m = nervenet_base();
  BodySpec torso = nervenet_torso();
  torso.elements.push_back(capsule("torso_geom", "0 0 1.45 0 0 1.05", "0.05", "0.9"));
  m.bodies.push_back(torso);
  nervenet_leg(m, 1, 0, 0, "100");
  nervenet_leg(m, 2, 0, 0, "100");
  return m;
}

// A builder that keeps a subset of one full model (every family but the hopper).
template <ModelSpec (*Full)()>
bool subset_of(const std::vector<std::string>& limbs, ModelSpec* out, std::string* error) {
  if (limbs.empty()) {
    *out = Full();
    return true;
  }
  return keep_bodies(Full(), limbs, out, error);
}

bool hopper_builder(const std::vector<std::string>& chain, ModelSpec* out, std::string* error) {
  return hopper_model(chain.empty() ? std::vector<std::string>{"thigh", "leg", "foot"} : chain, out,
                      error);
}

std::vector<std::string> limbs_of(ModelBuilder build) {
  ModelSpec full;
  std::string error;
  std::vector<std::string> names;
  if (!build({}, &full, &error)) return names;
  for (size_t i = 1; i < full.bodies.size(); ++i) names.push_back(full.bodies[i].name);
  return names;
}

FamilyDefinition named(const char* name, ModelBuilder build) {
  FamilyDefinition f;
  f.name = name;
  f.build = build;
  return f;
}

// The walkers' healthy band: rootz in (0.8, 2.0), |rooty| < 1 (the short named variants lower
// the band, morphology.cpp).
TaskRules walker_like_rules() {
  TaskRules r;  // alive 1, ctrl 1e-3, terminates, 1000 steps
  r.min_height = 0.8;
  r.max_height = 2.0;
  r.max_abs_angle = 1.0;
  return r;
}

const std::vector<LimbTypeRule> kNerveNetLimbTypes = {{"torso", 0}, {"thigh", 1}, {"leg", 2},
                                                      {"foot", 3},  {"head", 4},  {"tail", 5}};
// The NerveNet cheetahs' rules test 'shin', but their shanks are leg_k, and nothing matches
// 'headbody' (docs/reference.md §6): all-zero types there unless the intended rules are asked for.
const std::vector<LimbTypeRule> kNerveNetCheetahLimbTypes = {
    {"torso", 0}, {"thigh", 1}, {"shin", 2}, {"foot", 3}};
const std::vector<LimbTypeRule> kNerveNetCheetahIntendedLimbTypes = {
    {"torso", 0}, {"thigh", 1}, {"leg", 2}, {"foot", 3}, {"head", 4}};

FamilyDefinition walker_family() {
  FamilyDefinition f = named("walker", subset_of<walker_full>);
  f.rules = walker_like_rules();
  f.limb_types = {{"torso", 0}, {"1", 1}, {"2", 2}, {"3", 3}};
  return f;
}

FamilyDefinition cheetah_family() {
  FamilyDefinition f = named("cheetah", subset_of<cheetah_full>);
  f.rules.alive_bonus = 0.0;
  f.rules.ctrl_cost = 0.1;
  f.rules.terminates = false;
  f.limb_types = {{"torso", 0}, {"thigh", 1}, {"shin", 2}, {"foot", 3}};
  f.reset_noise = ResetNoise::kCheetah;
  return f;
}

FamilyDefinition humanoid_family() {
  FamilyDefinition f = named("humanoid_2d", subset_of<humanoid_full>);
  f.rules.min_height = 0.4;
  f.rules.max_height = 2.1;
  f.rules.max_abs_angle = 1.0;
  // The reference's strings are joint names: no humanoid body matches (docs/reference.md §3.1).
  f.limb_types = {{"hip", 0}, {"knee", 1}, {"shoulder", 2}, {"elbow", 3}};
  // The body that carries the hip, knee, shoulder, elbow joint gets that slot; the torso none.
  f.intended_limb_types = {{"thigh", 0}, {"shin", 1}, {"upper_arm", 2}, {"lower_arm", 3}};
  return f;
}

FamilyDefinition hopper_family() {
  FamilyDefinition f = named("hopper", hopper_builder);
  f.rules.require_finite_bounded_state = true;
  f.rules.min_height = 0.6;
  f.rules.max_abs_angle = 1.0;
  f.limb_types = {{"torso", 0}, {"thigh", 1}, {"leg", 2}, {"foot", 3}};
  return f;
}

FamilyDefinition nervenet_family(const char* name, ModelBuilder build) {
  FamilyDefinition f = named(name, build);
  f.type_slots = 6;
  f.limb_types = kNerveNetLimbTypes;
  return f;
}

FamilyDefinition nervenet_ostrich_family() {
  FamilyDefinition f = nervenet_family("nervenet_ostrich", subset_of<nervenet_ostrich>);
  f.rules = walker_like_rules();
  f.rules.site_heights = {{"head", 1.1}};
  return f;
}

// The two NerveNet cheetahs: cheetah-like cost and noise, bounded state, site heights.
FamilyDefinition nervenet_cheetah_family(const char* name, ModelBuilder build,
                                         std::vector<SiteHeightCheck> site_heights) {
  FamilyDefinition f = nervenet_family(name, build);
  f.rules.ctrl_cost = 0.1;
  f.rules.require_finite_bounded_state = true;
  f.rules.site_heights = std::move(site_heights);
  f.limb_types = kNerveNetCheetahLimbTypes;
  f.intended_limb_types = kNerveNetCheetahIntendedLimbTypes;
  f.reset_noise = ResetNoise::kCheetah;
  return f;
}

FamilyDefinition nervenet_halfcheetah_family() {
  return nervenet_cheetah_family("nervenet_halfcheetah", subset_of<nervenet_halfcheetah>,
                                 {{"tip", 1.2}, {"front", 0.7}, {"back", 0.7}});
}

FamilyDefinition nervenet_fullcheetah_family() {
  return nervenet_cheetah_family("nervenet_fullcheetah", subset_of<nervenet_fullcheetah>,
                                 {{"front", 0.7}, {"back", 0.7}});
}

FamilyDefinition nervenet_hopper_family() {
  FamilyDefinition f = nervenet_family("nervenet_hopper", subset_of<nervenet_hopper>);
  f.rules.require_finite_bounded_state = true;
  f.rules.min_height = 0.7;
  f.rules.max_abs_angle = 0.2;
  return f;
}

FamilyDefinition nervenet_halfhumanoid_family() {
  FamilyDefinition f = nervenet_family("nervenet_halfhumanoid", subset_of<nervenet_halfhumanoid>);
  f.rules = walker_like_rules();
  return f;
}

// A user's file of no known family: walker-like rules and the common limb-type words.
FamilyDefinition custom_family() {
  FamilyDefinition f = named("custom", nullptr);
  f.rules = walker_like_rules();
  f.limb_types = {{"torso", 0}, {"thigh", 1}, {"shin", 2}, {"leg", 2}, {"foot", 3}};
  return f;
}

FamilyDefinition with_limbs(FamilyDefinition f) {
  if (f.build) f.limbs = limbs_of(f.build);
  return f;
}

}  // namespace

const FamilyDefinition& family_definition(Family family) {
  switch (family) {
#define AMORPH_FAMILY(value, make)                                 \
  case Family::value: {                                            \
    static const FamilyDefinition definition = with_limbs(make()); \
    return definition;                                             \
  }
    AMORPH_FAMILY(kWalker, walker_family)
    AMORPH_FAMILY(kCheetah, cheetah_family)
    AMORPH_FAMILY(kHumanoid2d, humanoid_family)
    AMORPH_FAMILY(kHopper, hopper_family)
    AMORPH_FAMILY(kNerveNetOstrich, nervenet_ostrich_family)
    AMORPH_FAMILY(kNerveNetHalfCheetah, nervenet_halfcheetah_family)
    AMORPH_FAMILY(kNerveNetFullCheetah, nervenet_fullcheetah_family)
    AMORPH_FAMILY(kNerveNetHopper, nervenet_hopper_family)
    AMORPH_FAMILY(kNerveNetHalfHumanoid, nervenet_halfhumanoid_family)
    AMORPH_FAMILY(kCustom, custom_family)
#undef AMORPH_FAMILY
  }
  std::abort();  // unreachable: `family` holds a value outside the enum
}

}  // namespace amorph::sim::detail
