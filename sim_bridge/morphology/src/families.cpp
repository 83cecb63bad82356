// The families' full models. Numbers are the reference's (facts.md 4.3-4.6 and 6; the hopper and
// three NerveNet files were also read in the reference repositories). Where facts.md is silent
// (walker body frames, humanoid contact flags and elbow axis, the NerveNet HalfCheetah's and
// HalfHumanoid's layout), docs/morphologies.md says what was chosen and why.
#include "families.h"

#include <algorithm>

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
// walker (facts.md 4.3): a 0.6 m torso and two 3-segment legs, coincident in the x-z plane.
// Body frames follow the reference hopper's convention: torso at the root hinge, thigh at its
// top, shin and foot at their geom's midpoint.
ModelSpec walker_full() {
  ModelSpec m;
  m.compiler = global_compiler();
  m.defaults = {joint({{"armature", "0.01"}, {"damping", "0.1"}, {"limited", "true"}}),
                geom({{"conaffinity", "0"},
                      {"condim", "3"},
                      {"contype", "1"},
                      {"density", "1000"},
                      {"friction", "0.7 0.1 0.1"}})};
  m.option = {{"integrator", "RK4"}, {"timestep", "0.002"}};
  m.world = {light(), floor("40 40 40")};
  BodySpec torso{"torso", "", {{"pos", "0 0 1.25"}}, global_root(1.25)};
  torso.elements.push_back(capsule("torso_geom", "0 0 1.6 0 0 1.0", "0.07", "0.9"));
  m.bodies.push_back(torso);
  for (const std::string side : {"left", "right"}) {
    const std::string thigh = side + "1", shin = side + "2", foot = side + "3";
    m.bodies.push_back({thigh,
                        "torso",
                        {{"pos", "0 0 1.0"}},
                        {hinge(thigh + "_joint", 0, 0, 1.0, "-75 75"),
                         capsule(thigh + "_geom", "0 0 1.0 0 0 0.52", "0.056", "0.9")}});
    m.bodies.push_back({shin,
                        thigh,
                        {{"pos", "0 0 0.328"}},
                        {hinge(shin + "_joint", 0, 0, 0.52, "-75 75"),
                         capsule(shin + "_geom", "0 0 0.52 0 0 0.136", "0.0448", "0.9")}});
    m.bodies.push_back({foot,
                        shin,
                        {{"pos", "0.1 0 0.136"}},
                        {hinge(foot + "_joint", 0, 0, 0.136, "-75 75"),
                         capsule(foot + "_geom", "0 0 0.136 0.2 0 0.136", "0.06", "0.9")}});
  }
  for (size_t i = 1; i < m.bodies.size(); ++i)
    m.motors.push_back(motor(m.bodies[i].name + "_joint", "100"));
  return m;
}

// ---------------------------------------------------------------------------------------------
// cheetah (facts.md 4.4): gym's HalfCheetah geometry in radians and local coordinates, without
// its settotalmass, so masses come from density 1000.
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
// humanoid_2d (facts.md 4.5): gym's Humanoid made planar; degrees, local coordinates. The feet
// and hands are geoms of the shins and lower arms, so 9 bodies.
ModelSpec humanoid_full() {
  ModelSpec m;
  m.compiler = {{"angle", "degree"}, {"coordinate", "local"}, {"inertiafromgeom", "true"}};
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
        geom({{"fromto", "0 -.06 -.12 0 .06 -.12"},
              {"name", "uwaist"},
              {"size", "0.06"},
              {"type", "capsule"}}),
        geom({{"fromto", "0 -.06 -.26 0 .06 -.26"},
              {"name", "lwaist"},
              {"size", "0.06"},
              {"type", "capsule"}}),
        geom({{"fromto", "0 -.07 -.425 0 .07 -.425"},
              {"name", "butt"},
              {"size", "0.09"},
              {"type", "capsule"}})}});
  // Legs: right at -y, left at +y; gym's 1 cm sideways lean of the thigh is kept.
  for (const std::string side : {"right", "left"}) {
    const bool right = side == "right";
    m.bodies.push_back({side + "_thigh",
                        "torso",
                        {{"pos", right ? "0 -0.1 -0.465" : "0 0.1 -0.465"}},
                        {joint({{"axis", "0 1 0"},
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
                        {joint({{"axis", "0 -1 0"},
                                {"name", side + "_knee"},
                                {"pos", "0 0 .02"},
                                {"range", "-160 -2"},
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
                        {joint({{"axis", "0 -1 0"},
                                {"name", side + "_shoulder1"},
                                {"pos", "0 0 0"},
                                {"range", right ? "-85 60" : "-60 85"},
                                {"type", "hinge"}}),
                         geom({{"fromto", right ? "0 0 0 .16 -.16 -.16" : "0 0 0 .16 .16 -.16"},
                               {"name", side + "_uarm1"},
                               {"size", "0.04 0.16"},
                               {"type", "capsule"}})}});
    m.bodies.push_back(
        {side + "_lower_arm",
         side + "_upper_arm",
         {{"pos", right ? ".18 -.18 -.18" : ".18 .18 -.18"}},
         {joint({{"axis", "0 -1 0"},
                 {"name", side + "_elbow"},
                 {"pos", "0 0 0"},
                 {"range", "-90 50"},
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
// hopper (facts.md 4.6): gym's Hopper generalised to any number of shank segments. The torso
// rises 0.5 m per shank beyond the first, so the foot stays at z = 0.1 (hopper_4, hopper_5);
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
// NerveNet walkers (facts.md 6), adapted by AM from NerveNet.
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

// Reconstructed (the file is not in the index): the full cheetah's trunk, its neck and head on
// a hinged "headbody" whose "tip" site must stay above 1.2 m, one leg at each end of the spine.
// Total mass 31.4 kg as facts.md infers.
ModelSpec nervenet_halfcheetah() {
  ModelSpec m = nervenet_base();
  BodySpec torso = nervenet_torso();
  nervenet_cheetah_trunk(torso);
  m.bodies.push_back(torso);
  m.bodies.push_back(
      {"headbody",
       "torso",
       {{"pos", ".5 0 1.05"}},
       {hinge("neckjoint", 0.5, 0, 1.05, "-50 50"),
        cheetah_head_geom("neck", ".5 0 1.05 .7 0 1.25"),
        cheetah_head_geom("head", ".7 0 1.25 .8 0 1.15"), site("tip", ".7 0 1.25")}});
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

// Reconstructed (the file is not in the index): a walker2d with two hopper legs in the plane;
// total mass 28.0 kg as facts.md infers.
ModelSpec nervenet_halfhumanoid() {
  ModelSpec m = nervenet_base();
  BodySpec torso = nervenet_torso();
  torso.elements.push_back(capsule("torso_geom", "0 0 1.45 0 0 1.05", "0.05", "0.9"));
  m.bodies.push_back(torso);
  nervenet_leg(m, 1, 0, 0, "100");
  nervenet_leg(m, 2, 0, 0, "100");
  return m;
}

bool full_model(Family family, ModelSpec* out, std::string* error) {
  switch (family) {
    case Family::kWalker: *out = walker_full(); return true;
    case Family::kCheetah: *out = cheetah_full(); return true;
    case Family::kHumanoid2d: *out = humanoid_full(); return true;
    case Family::kHopper: return hopper_model({"thigh", "leg", "foot"}, out, error);
    case Family::kNerveNetOstrich: *out = nervenet_ostrich(); return true;
    case Family::kNerveNetHalfCheetah: *out = nervenet_halfcheetah(); return true;
    case Family::kNerveNetFullCheetah: *out = nervenet_fullcheetah(); return true;
    case Family::kNerveNetHopper: *out = nervenet_hopper(); return true;
    case Family::kNerveNetHalfHumanoid: *out = nervenet_halfhumanoid(); return true;
    case Family::kCustom: break;
  }
  *error = "the custom family has no generated model (load a file instead)";
  return false;
}

}  // namespace

bool build_model(Family family, const std::vector<std::string>& limbs, ModelSpec* out,
                 std::string* error) {
  if (family == Family::kHopper) {
    if (limbs.empty()) return hopper_model({"thigh", "leg", "foot"}, out, error);
    return hopper_model(limbs, out, error);
  }
  ModelSpec full;
  if (!full_model(family, &full, error)) return false;
  if (limbs.empty()) {
    *out = std::move(full);
    return true;
  }
  return keep_bodies(full, limbs, out, error);
}

std::vector<std::string> full_model_limbs(Family family) {
  ModelSpec full;
  std::string error;
  std::vector<std::string> names;
  if (!full_model(family, &full, &error)) return names;
  for (size_t i = 1; i < full.bodies.size(); ++i) names.push_back(full.bodies[i].name);
  return names;
}

TaskRules family_rules(Family family) {
  TaskRules r;  // alive 1, ctrl 1e-3, terminates, 1000 steps
  switch (family) {
    case Family::kWalker:
    case Family::kNerveNetHalfHumanoid:
    case Family::kCustom:
      r.min_height = 0.8;
      r.max_height = 2.0;
      r.max_abs_angle = 1.0;
      break;
    case Family::kNerveNetOstrich:
      r.min_height = 0.8;
      r.max_height = 2.0;
      r.max_abs_angle = 1.0;
      r.site_heights = {{"head", 1.1}};
      break;
    case Family::kCheetah:
      r.alive_bonus = 0.0;
      r.ctrl_cost = 0.1;
      r.terminates = false;
      break;
    case Family::kHumanoid2d:
      r.min_height = 0.4;
      r.max_height = 2.1;
      r.max_abs_angle = 1.0;
      break;
    case Family::kHopper:
      r.require_finite_bounded_state = true;
      r.min_height = 0.6;
      r.max_abs_angle = 1.0;
      break;
    case Family::kNerveNetHopper:
      r.require_finite_bounded_state = true;
      r.min_height = 0.7;
      r.max_abs_angle = 0.2;
      break;
    case Family::kNerveNetHalfCheetah:
      r.ctrl_cost = 0.1;
      r.require_finite_bounded_state = true;
      r.site_heights = {{"tip", 1.2}, {"front", 0.7}, {"back", 0.7}};
      break;
    case Family::kNerveNetFullCheetah:
      r.ctrl_cost = 0.1;
      r.require_finite_bounded_state = true;
      r.site_heights = {{"front", 0.7}, {"back", 0.7}};
      break;
  }
  return r;
}

std::vector<LimbTypeRule> family_limb_types(Family family) {
  switch (family) {
    case Family::kWalker: return {{"torso", 0}, {"1", 1}, {"2", 2}, {"3", 3}};
    case Family::kCheetah: return {{"torso", 0}, {"thigh", 1}, {"shin", 2}, {"foot", 3}};
    case Family::kHopper: return {{"torso", 0}, {"thigh", 1}, {"leg", 2}, {"foot", 3}};
    // The reference's strings are joint names: no humanoid body matches (facts.md 3.1).
    case Family::kHumanoid2d: return {{"hip", 0}, {"knee", 1}, {"shoulder", 2}, {"elbow", 3}};
    case Family::kNerveNetOstrich:
    case Family::kNerveNetHopper:
    case Family::kNerveNetHalfHumanoid:
      return {{"torso", 0}, {"thigh", 1}, {"leg", 2}, {"foot", 3}, {"head", 4}, {"tail", 5}};
    // 'shin' matches no NerveNet body (they are leg_k), nor does anything match 'headbody'.
    case Family::kNerveNetHalfCheetah:
    case Family::kNerveNetFullCheetah:
      return {{"torso", 0}, {"thigh", 1}, {"shin", 2}, {"foot", 3}};
    case Family::kCustom: return {{"torso", 0}, {"thigh", 1}, {"shin", 2}, {"leg", 2}, {"foot", 3}};
  }
  return {};
}

std::vector<LimbTypeRule> family_intended_limb_types(Family family) {
  switch (family) {
    // The body that carries the hip, knee, shoulder, elbow joint gets that slot; the torso none.
    case Family::kHumanoid2d:
      return {{"thigh", 0}, {"shin", 1}, {"upper_arm", 2}, {"lower_arm", 3}};
    case Family::kNerveNetHalfCheetah:
    case Family::kNerveNetFullCheetah:
      return {{"torso", 0}, {"thigh", 1}, {"leg", 2}, {"foot", 3}, {"head", 4}};
    default: return {};
  }
}

int family_type_slots(Family family) {
  switch (family) {
    case Family::kNerveNetOstrich:
    case Family::kNerveNetHalfCheetah:
    case Family::kNerveNetFullCheetah:
    case Family::kNerveNetHopper:
    case Family::kNerveNetHalfHumanoid: return 6;
    default: return 4;
  }
}

ResetNoise family_reset_noise(Family family) {
  switch (family) {
    case Family::kCheetah:
    case Family::kNerveNetHalfCheetah:
    case Family::kNerveNetFullCheetah: return ResetNoise::kCheetah;
    default: return ResetNoise::kUniform;
  }
}

}  // namespace amorph::sim::detail
