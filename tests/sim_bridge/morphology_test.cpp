// Morphology suites (sim_bridge/morphology): every generated model compiled by MuJoCo and
// checked against docs/reference.md (§3, §4, §6), which is the
// independent truth here: the expected body lists, masses, ranges, gears, suites and one-hots
// below are written out by hand from it, not computed by the code under test.
#include <mujoco/mujoco.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "amorph/sim/morphology.h"
#include "support/temp_dir.h"
#include "support/tolerance.h"

namespace amorph::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
double deg(double d) { return d * kPi / 180.0; }

// ---------------------------------------------------------------------------------------------
// MuJoCo fixture: compile from memory through a VFS and collect every warning.

std::vector<std::string>& warnings() {
  static std::vector<std::string> w;
  return w;
}
void record_warning(const char* message) { warnings().push_back(message); }

struct ModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct DataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using ModelPtr = std::unique_ptr<mjModel, ModelDeleter>;
using DataPtr = std::unique_ptr<mjData, DataDeleter>;

struct Compiled {
  ModelPtr model;
  std::string error;  // MuJoCo's error or warning text, empty when clean
};

Compiled compile(const std::string& mjcf) {
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  Compiled c;
  if (mj_makeEmptyFileVFS(vfs.get(), "model.xml", static_cast<int>(mjcf.size())) != 0) {
    c.error = "VFS full";
    return c;
  }
  const int index = mj_findFileVFS(vfs.get(), "model.xml");
  std::memcpy(vfs->filedata[index], mjcf.data(), mjcf.size());
  char error[1024] = "";
  c.model.reset(mj_loadXML("model.xml", vfs.get(), error, sizeof error));
  c.error = error;
  mj_deleteVFS(vfs.get());
  return c;
}

class MorphologyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    warnings().clear();
    previous_ = mju_user_warning;
    mju_user_warning = record_warning;
  }
  void TearDown() override {
    mju_user_warning = previous_;
    EXPECT_TRUE(warnings().empty()) << "MuJoCo warned: " << warnings().front();
  }

  Morphology named(const std::string& name) {
    std::optional<Morphology> m = find_morphology(name);
    EXPECT_TRUE(m.has_value()) << name;
    return m.value_or(Morphology{});
  }
  ModelPtr compiled(const std::string& name) {
    Compiled c = compile(named(name).mjcf);
    EXPECT_TRUE(c.model) << name << ": " << c.error;
    EXPECT_EQ(c.error, "") << name;
    return std::move(c.model);
  }

 private:
  void (*previous_)(const char*) = nullptr;
};

std::string body_name(const mjModel* m, int b) {
  const char* n = mj_id2name(m, mjOBJ_BODY, b);
  return n ? n : "";
}
int body_id(const mjModel* m, const std::string& name) {
  return mj_name2id(m, mjOBJ_BODY, name.c_str());
}
// The one hinge of a limb (docs/reference.md §3.3: every non-torso body has exactly one).
int limb_joint(const mjModel* m, const std::string& body) {
  const int b = body_id(m, body);
  return b < 0 || m->body_jntnum[b] != 1 ? -1 : m->body_jntadr[b];
}
int motor_of_joint(const mjModel* m, int joint) {
  for (int a = 0; a < m->nu; ++a)
    if (m->actuator_trntype[a] == mjTRN_JOINT && m->actuator_trnid[2 * a] == joint) return a;
  return -1;
}

// ---------------------------------------------------------------------------------------------
// The names: 38 SMP variants + 5 NerveNet walkers (docs/reference.md §4.1, 6).

const std::vector<std::string> kSmpNames = {
    "walker_2_main",          "walker_2_flipped",         "walker_3_main",
    "walker_3_flipped",       "walker_4_main",            "walker_4_flipped",
    "walker_5_main",          "walker_5_flipped",         "walker_6_main",
    "walker_6_flipped",       "walker_7_main",            "walker_7_flipped",
    "cheetah_2_back",         "cheetah_2_front",          "cheetah_3_back",
    "cheetah_3_balanced",     "cheetah_3_front",          "cheetah_4_allback",
    "cheetah_4_allfront",     "cheetah_4_back",           "cheetah_4_front",
    "cheetah_5_back",         "cheetah_5_balanced",       "cheetah_5_front",
    "cheetah_6_back",         "cheetah_6_front",          "cheetah_7_full",
    "humanoid_2d_7_left_arm", "humanoid_2d_7_left_leg",   "humanoid_2d_7_lower_arms",
    "humanoid_2d_7_right_arm", "humanoid_2d_7_right_leg", "humanoid_2d_8_left_knee",
    "humanoid_2d_8_right_knee", "humanoid_2d_9_full",     "hopper_3",
    "hopper_4",               "hopper_5"};
const std::vector<std::string> kNerveNetNames = {"nervenet_ostrich", "nervenet_halfcheetah",
                                                 "nervenet_fullcheetah", "nervenet_hopper",
                                                 "nervenet_halfhumanoid"};

TEST_F(MorphologyTest, NamesAreThe38SmpVariantsAndTheFiveNerveNetWalkers) {
  const std::vector<std::string> names = morphology_names();
  EXPECT_EQ(kSmpNames.size(), 38u);
  EXPECT_EQ(names.size(), 43u);
  std::set<std::string> expected(kSmpNames.begin(), kSmpNames.end());
  expected.insert(kNerveNetNames.begin(), kNerveNetNames.end());
  EXPECT_EQ(std::set<std::string>(names.begin(), names.end()), expected);
  EXPECT_FALSE(find_morphology("walker_8_main"));
  EXPECT_FALSE(find_morphology(""));
}

// Every named model compiles without error or warning, its limb list is what MuJoCo compiles
// (pre-order, parents), every limb has one hinge with one motor, and 200 steps at rest stay
// finite and warning-free.
TEST_F(MorphologyTest, EveryMorphologyCompilesCleanlyAndItsLimbListMatchesMuJoCo) {
  for (const std::string& name : morphology_names()) {
    SCOPED_TRACE(name);
    const Morphology morph = named(name);
    Compiled c = compile(morph.mjcf);
    ASSERT_TRUE(c.model) << c.error;
    EXPECT_EQ(c.error, "");
    const mjModel* m = c.model.get();
    ASSERT_EQ(static_cast<size_t>(m->nbody - 1), morph.limb_names.size());
    ASSERT_EQ(morph.parents.size(), morph.limb_names.size());
    for (int b = 1; b < m->nbody; ++b) {
      EXPECT_EQ(body_name(m, b), morph.limb_names[b - 1]);
      EXPECT_EQ(m->body_parentid[b] - 1, morph.parents[b - 1]);
    }
    EXPECT_EQ(m->nu, m->nbody - 2);  // one motor per limb but the torso
    std::set<int> motors;
    for (size_t i = 1; i < morph.limb_names.size(); ++i) {
      const int j = limb_joint(m, morph.limb_names[i]);
      ASSERT_GE(j, 0) << morph.limb_names[i] << " has not exactly one joint";
      EXPECT_EQ(m->jnt_type[j], mjJNT_HINGE);
      const int a = motor_of_joint(m, j);
      EXPECT_GE(a, 0) << morph.limb_names[i] << " has no motor";
      motors.insert(a);
      EXPECT_EQ(m->actuator_ctrllimited[a], 1);
      EXPECT_EQ(m->actuator_ctrlrange[2 * a], -1.0);
      EXPECT_EQ(m->actuator_ctrlrange[2 * a + 1], 1.0);
    }
    EXPECT_EQ(motors.size(), static_cast<size_t>(m->nu));
    // The torso: slide x, slide z, hinge y, in that order (qpos[0..2] = x, height, angle).
    ASSERT_EQ(m->body_jntnum[1], 3);
    EXPECT_EQ(m->jnt_type[0], mjJNT_SLIDE);
    EXPECT_EQ(m->jnt_type[1], mjJNT_SLIDE);
    EXPECT_EQ(m->jnt_type[2], mjJNT_HINGE);
    EXPECT_EQ(morph.frame_skip, 4);

    DataPtr d(mj_makeData(m));
    for (int step = 0; step < 200; ++step) mj_step(m, d.get());
    for (int w = 0; w < mjNWARNING; ++w) EXPECT_EQ(d->warning[w].number, 0) << "warning " << w;
    for (int i = 0; i < m->nq; ++i) EXPECT_TRUE(std::isfinite(d->qpos[i]));
  }
}

// ---------------------------------------------------------------------------------------------
// Body order and parents (docs/reference.md §4.1 and 6).

struct Tree {
  std::vector<std::string> names;
  std::vector<int> parents;
};

const std::map<std::string, Tree>& expected_trees() {
  static const std::map<std::string, Tree> trees = [] {
    std::map<std::string, Tree> t;
    const Tree walkers[] = {
        {{"torso", "left1"}, {-1, 0}},
        {{"torso", "left1", "right1"}, {-1, 0, 0}},
        {{"torso", "left1", "left2", "right1"}, {-1, 0, 1, 0}},
        {{"torso", "left1", "left2", "right1", "right2"}, {-1, 0, 1, 0, 3}},
        {{"torso", "left1", "left2", "left3", "right1", "right2"}, {-1, 0, 1, 2, 0, 4}},
        {{"torso", "left1", "left2", "left3", "right1", "right2", "right3"},
         {-1, 0, 1, 2, 0, 4, 5}}};
    for (int n = 2; n <= 7; ++n) {
      t["walker_" + std::to_string(n) + "_main"] = walkers[n - 2];
      t["walker_" + std::to_string(n) + "_flipped"] = walkers[n - 2];
    }
    t["cheetah_2_back"] = {{"torso", "bthigh"}, {-1, 0}};
    t["cheetah_2_front"] = {{"torso", "fthigh"}, {-1, 0}};
    t["cheetah_3_back"] = {{"torso", "bthigh", "bshin"}, {-1, 0, 1}};
    t["cheetah_3_front"] = {{"torso", "fthigh", "fshin"}, {-1, 0, 1}};
    t["cheetah_3_balanced"] = {{"torso", "bthigh", "fthigh"}, {-1, 0, 0}};
    t["cheetah_4_allback"] = {{"torso", "bthigh", "bshin", "bfoot"}, {-1, 0, 1, 2}};
    t["cheetah_4_allfront"] = {{"torso", "fthigh", "fshin", "ffoot"}, {-1, 0, 1, 2}};
    t["cheetah_4_back"] = {{"torso", "bthigh", "bshin", "fthigh"}, {-1, 0, 1, 0}};
    t["cheetah_4_front"] = {{"torso", "bthigh", "fthigh", "fshin"}, {-1, 0, 0, 2}};
    t["cheetah_5_back"] = {{"torso", "bthigh", "bshin", "bfoot", "fthigh"}, {-1, 0, 1, 2, 0}};
    t["cheetah_5_balanced"] = {{"torso", "bthigh", "bshin", "fthigh", "fshin"}, {-1, 0, 1, 0, 3}};
    t["cheetah_5_front"] = {{"torso", "bthigh", "fthigh", "fshin", "ffoot"}, {-1, 0, 0, 2, 3}};
    t["cheetah_6_back"] = {{"torso", "bthigh", "bshin", "bfoot", "fthigh", "fshin"},
                           {-1, 0, 1, 2, 0, 4}};
    t["cheetah_6_front"] = {{"torso", "bthigh", "bshin", "fthigh", "fshin", "ffoot"},
                            {-1, 0, 1, 0, 3, 4}};
    t["cheetah_7_full"] = {{"torso", "bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"},
                           {-1, 0, 1, 2, 0, 4, 5}};
    const std::vector<std::string> rl = {"right_thigh", "right_shin"};
    const std::vector<std::string> ll = {"left_thigh", "left_shin"};
    const std::vector<std::string> ra = {"right_upper_arm", "right_lower_arm"};
    const std::vector<std::string> la = {"left_upper_arm", "left_lower_arm"};
    auto cat = [](std::initializer_list<std::vector<std::string>> parts) {
      std::vector<std::string> all = {"torso"};
      for (const auto& p : parts) all.insert(all.end(), p.begin(), p.end());
      return all;
    };
    t["humanoid_2d_9_full"] = {cat({rl, ll, ra, la}), {-1, 0, 1, 0, 3, 0, 5, 0, 7}};
    t["humanoid_2d_7_left_arm"] = {cat({rl, ll, ra}), {-1, 0, 1, 0, 3, 0, 5}};
    t["humanoid_2d_7_right_arm"] = {cat({rl, ll, la}), {-1, 0, 1, 0, 3, 0, 5}};
    t["humanoid_2d_7_left_leg"] = {cat({rl, ra, la}), {-1, 0, 1, 0, 3, 0, 5}};
    t["humanoid_2d_7_right_leg"] = {cat({ll, ra, la}), {-1, 0, 1, 0, 3, 0, 5}};
    t["humanoid_2d_7_lower_arms"] = {cat({rl, ll, {"right_upper_arm", "left_upper_arm"}}),
                                     {-1, 0, 1, 0, 3, 0, 0}};
    t["humanoid_2d_8_left_knee"] = {cat({rl, {"left_thigh"}, ra, la}),
                                    {-1, 0, 1, 0, 0, 4, 0, 6}};
    t["humanoid_2d_8_right_knee"] = {cat({{"right_thigh"}, ll, ra, la}),
                                     {-1, 0, 0, 2, 0, 4, 0, 6}};
    t["hopper_3"] = {{"torso", "thigh", "foot"}, {-1, 0, 1}};
    t["hopper_4"] = {{"torso", "thigh", "leg", "foot"}, {-1, 0, 1, 2}};
    t["hopper_5"] = {{"torso", "thigh", "leg", "lower_leg", "foot"}, {-1, 0, 1, 2, 3}};
    t["nervenet_ostrich"] = {{"torso", "tail", "head", "thigh_1", "leg_1", "foot_1", "thigh_2",
                              "leg_2", "foot_2"},
                             {-1, 0, 0, 0, 3, 4, 0, 6, 7}};
    t["nervenet_halfcheetah"] = {
        {"torso", "headbody", "thigh_1", "leg_1", "foot_1", "thigh_2", "leg_2", "foot_2"},
        {-1, 0, 0, 2, 3, 0, 5, 6}};
    Tree full{{"torso"}, {-1}};
    for (int k = 1; k <= 4; ++k) {
      const int base = static_cast<int>(full.names.size());
      for (const char* part : {"thigh_", "leg_", "foot_"})
        full.names.push_back(part + std::to_string(k));
      full.parents.insert(full.parents.end(), {0, base, base + 1});
    }
    t["nervenet_fullcheetah"] = full;
    t["nervenet_hopper"] = {{"torso", "thigh_1", "leg_1", "foot_1"}, {-1, 0, 1, 2}};
    t["nervenet_halfhumanoid"] = {
        {"torso", "thigh_1", "leg_1", "foot_1", "thigh_2", "leg_2", "foot_2"},
        {-1, 0, 1, 2, 0, 4, 5}};
    return t;
  }();
  return trees;
}

TEST_F(MorphologyTest, BodyOrderAndParentsAreTheReferenceLists) {
  ASSERT_EQ(expected_trees().size(), 43u);
  for (const auto& [name, tree] : expected_trees()) {
    SCOPED_TRACE(name);
    const Morphology m = named(name);
    EXPECT_EQ(m.limb_names, tree.names);
    EXPECT_EQ(m.parents, tree.parents);
    ModelPtr model = compiled(name);
    ASSERT_TRUE(model);
    ASSERT_EQ(static_cast<size_t>(model->nbody), tree.names.size() + 1);
    for (size_t i = 0; i < tree.names.size(); ++i) {
      EXPECT_EQ(body_name(model.get(), static_cast<int>(i) + 1), tree.names[i]);
      EXPECT_EQ(model->body_parentid[i + 1] - 1, tree.parents[i]);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Masses (docs/reference.md §4.3-4.6, 6: inferred there as exact capsule/sphere volume x
// density). The tolerance is one unit of the last digit that page shows (0.01 kg for "5.47",
// 0.1 kg for "33.5"): MuJoCo 2.2 computes capsule volume exactly as pi r^2 L + 4/3 pi r^3, but
// the page rounds at least one value up rather than to nearest (the walker thigh, r 0.056 and
// 0.48 m long, is 5.4646 kg by that formula; the page says 5.47), so half a unit would be too
// tight.

void expect_mass(const mjModel* m, const std::string& body, double expected, double unit) {
  const int b = body_id(m, body);
  ASSERT_GE(b, 0) << body;
  EXPECT_NEAR(m->body_mass[b], expected, unit + 1e-9) << body;
}
void expect_total_mass(const mjModel* m, double expected, double unit) {
  double total = 0;
  for (int b = 1; b < m->nbody; ++b) total += m->body_mass[b];
  EXPECT_NEAR(total, expected, unit + 1e-9);
}

TEST_F(MorphologyTest, MassesMatchTheFactsInferredMasses) {
  {
    ModelPtr m = compiled("walker_7_main");
    expect_mass(m.get(), "torso", 10.67, 0.01);
    for (const char* side : {"left", "right"}) {
      expect_mass(m.get(), std::string(side) + "1", 5.47, 0.01);
      expect_mass(m.get(), std::string(side) + "2", 2.80, 0.01);
      expect_mass(m.get(), std::string(side) + "3", 3.17, 0.01);
    }
    expect_total_mass(m.get(), 33.5, 0.1);
  }
  {
    ModelPtr m = compiled("cheetah_7_full");
    const std::pair<const char*, double> masses[] = {{"torso", 9.46}, {"bthigh", 2.34},
                                                     {"bshin", 2.40}, {"bfoot", 1.66},
                                                     {"fthigh", 2.18}, {"fshin", 1.82},
                                                     {"ffoot", 1.34}};
    for (const auto& [body, mass] : masses) expect_mass(m.get(), body, mass, 0.01);
    expect_total_mass(m.get(), 21.2, 0.1);
  }
  {
    ModelPtr m = compiled("humanoid_2d_9_full");
    expect_mass(m.get(), "torso", 17.8, 0.1);
    for (const char* side : {"right", "left"}) {
      expect_mass(m.get(), std::string(side) + "_thigh", 4.75, 0.01);
      expect_mass(m.get(), std::string(side) + "_shin", 4.52, 0.01);
      expect_mass(m.get(), std::string(side) + "_upper_arm", 1.66, 0.01);
      expect_mass(m.get(), std::string(side) + "_lower_arm", 1.23, 0.01);
    }
    expect_total_mass(m.get(), 42.1, 0.1);
  }
  for (const char* name : {"hopper_3", "hopper_4", "hopper_5"}) {
    SCOPED_TRACE(name);
    ModelPtr m = compiled(name);
    expect_mass(m.get(), "torso", 3.67, 0.01);
    expect_mass(m.get(), "thigh", 4.06, 0.01);
    expect_mass(m.get(), "foot", 5.32, 0.01);
    if (body_id(m.get(), "leg") >= 0) expect_mass(m.get(), "leg", 2.78, 0.01);
    if (body_id(m.get(), "lower_leg") >= 0) expect_mass(m.get(), "lower_leg", 2.78, 0.01);
  }
  expect_total_mass(compiled("hopper_4").get(), 15.8, 0.1);
  const std::pair<const char*, double> nervenet[] = {
      {"nervenet_ostrich", 27.8}, {"nervenet_halfcheetah", 31.4}, {"nervenet_fullcheetah", 55.7},
      {"nervenet_hopper", 15.8},  {"nervenet_halfhumanoid", 28.0}};
  for (const auto& [name, mass] : nervenet) {
    SCOPED_TRACE(name);
    expect_total_mass(compiled(name).get(), mass, 0.1);
  }
}

// ---------------------------------------------------------------------------------------------
// Joints, gears and options (docs/reference.md §4.2-4.6, 6).

void expect_hinge(const mjModel* m, const std::string& body, double lo, double hi,
                  double gear) {
  SCOPED_TRACE(body);
  const int j = limb_joint(m, body);
  ASSERT_GE(j, 0);
  EXPECT_EQ(m->jnt_limited[j], 1);
  EXPECT_NEAR(m->jnt_range[2 * j], lo, 1e-12);
  EXPECT_NEAR(m->jnt_range[2 * j + 1], hi, 1e-12);
  const int a = motor_of_joint(m, j);
  ASSERT_GE(a, 0);
  EXPECT_EQ(m->actuator_gear[6 * a], gear);
}
void expect_options(const mjModel* m, double timestep, int integrator) {
  EXPECT_EQ(m->opt.timestep, timestep);
  EXPECT_EQ(m->opt.integrator, integrator);
  EXPECT_EQ(m->opt.gravity[2], -9.81);
}
void expect_dof(const mjModel* m, const std::string& body, double armature, double damping,
                double stiffness) {
  SCOPED_TRACE(body);
  const int j = limb_joint(m, body);
  ASSERT_GE(j, 0);
  EXPECT_EQ(m->dof_armature[m->jnt_dofadr[j]], armature);
  EXPECT_EQ(m->dof_damping[m->jnt_dofadr[j]], damping);
  EXPECT_EQ(m->jnt_stiffness[j], stiffness);
}
// Root joints: no armature (except where noted), damping or limit; qpos[1] starts at `height`.
void expect_root(const mjModel* m, double height, double armature) {
  for (int j = 0; j < 3; ++j) {
    EXPECT_EQ(m->jnt_limited[j], 0);
    EXPECT_EQ(m->dof_armature[j], armature);
    EXPECT_EQ(m->dof_damping[j], 0.0);
  }
  EXPECT_NEAR(m->qpos0[1], height, 1e-12);
}

TEST_F(MorphologyTest, WalkerJointsGearsAndOptions) {
  ModelPtr m = compiled("walker_7_main");
  expect_options(m.get(), 0.002, mjINT_RK4);
  expect_root(m.get(), 1.25, 0.0);
  for (const char* b : {"left1", "left2", "left3", "right1", "right2", "right3"}) {
    expect_hinge(m.get(), b, deg(-75), deg(75), 100);
    expect_dof(m.get(), b, 0.01, 0.1, 0.0);
    const int j = limb_joint(m.get(), b);
    EXPECT_EQ(m->jnt_axis[3 * j + 1], -1.0);
  }
  // Geoms: capsules with the reference's radii, body geoms at friction 0.9, no self-collision.
  const std::pair<const char*, double> radii[] = {
      {"torso", 0.07}, {"left1", 0.056}, {"left2", 0.0448}, {"left3", 0.06}};
  for (const auto& [body, radius] : radii) {
    const int b = body_id(m.get(), body);
    const int g = m->body_geomadr[b];
    EXPECT_EQ(m->geom_type[g], mjGEOM_CAPSULE);
    EXPECT_NEAR(m->geom_size[3 * g], radius, 1e-12);
    EXPECT_EQ(m->geom_friction[3 * g], 0.9);
    EXPECT_EQ(m->geom_contype[g], 1);
    EXPECT_EQ(m->geom_conaffinity[g], 0);
  }
}

TEST_F(MorphologyTest, CheetahJointsGearsAndOptions) {
  ModelPtr m = compiled("cheetah_7_full");
  expect_options(m.get(), 0.01, mjINT_EULER);
  expect_root(m.get(), 0.0, 0.0);  // no ref on rootz: qpos[1] starts at 0
  const struct {
    const char* body;
    double lo, hi, stiffness, damping, gear;
  } joints[] = {{"bthigh", -.52, 1.05, 240, 6, 120},  {"bshin", -.785, .785, 180, 4.5, 90},
                {"bfoot", -.4, .785, 120, 3, 60},     {"fthigh", -1, .7, 180, 4.5, 120},
                {"fshin", -1.2, .87, 120, 3, 60},     {"ffoot", -.5, .5, 60, 1.5, 30}};
  for (const auto& j : joints) {
    expect_hinge(m.get(), j.body, j.lo, j.hi, j.gear);
    expect_dof(m.get(), j.body, 0.1, j.damping, j.stiffness);
  }
  const std::pair<const char*, double> half_lengths[] = {
      {"bthigh", .145}, {"bshin", .15}, {"bfoot", .094},
      {"fthigh", .133}, {"fshin", .106}, {"ffoot", .07}};
  for (const auto& [body, half_length] : half_lengths) {
    const int g = m->body_geomadr[body_id(m.get(), body)];
    EXPECT_NEAR(m->geom_size[3 * g], 0.046, 1e-12) << body;
    EXPECT_NEAR(m->geom_size[3 * g + 1], half_length, 1e-12) << body;
    EXPECT_EQ(m->geom_friction[3 * g], 0.4) << body;
  }
}

TEST_F(MorphologyTest, HumanoidJointsGearsAndOptions) {
  ModelPtr m = compiled("humanoid_2d_9_full");
  expect_options(m.get(), 0.002, mjINT_RK4);
  expect_root(m.get(), 1.25, 0.02);
  for (const char* side : {"right", "left"}) {
    const std::string s = side;
    const bool right = s == "right";
    expect_hinge(m.get(), s + "_thigh", deg(-110), deg(20), 150);
    // gym's per-joint armatures and the reference's right/left asymmetries (hip armature, knee
    // stiffness), which override the default armature 1.
    expect_dof(m.get(), s + "_thigh", right ? 0.008 : 0.01, 5.0, 20.0);
    expect_hinge(m.get(), s + "_shin", deg(-160), deg(-2), 100);
    expect_dof(m.get(), s + "_shin", 0.006, 1.0, right ? 0.0 : 1.0);
    expect_dof(m.get(), s + "_upper_arm", 0.006, 1.0, 1.0);
    expect_hinge(m.get(), s + "_upper_arm", right ? deg(-85) : deg(-60), right ? deg(60) : deg(85),
                 12.5);
    expect_hinge(m.get(), s + "_lower_arm", deg(-90), deg(50), 12.5);
    expect_dof(m.get(), s + "_lower_arm", 0.0028, 1.0, 0.0);
  }
  // Planar: every limb hinge turns about the y axis.
  for (int j = 3; j < m->njnt; ++j) {
    EXPECT_EQ(m->jnt_axis[3 * j], 0.0);
    EXPECT_EQ(std::abs(m->jnt_axis[3 * j + 1]), 1.0);
    EXPECT_EQ(m->jnt_axis[3 * j + 2], 0.0);
  }
}

TEST_F(MorphologyTest, HopperJointsGearsAndOptions) {
  for (const char* name : {"hopper_3", "hopper_4", "hopper_5"}) {
    SCOPED_TRACE(name);
    ModelPtr m = compiled(name);
    expect_options(m.get(), 0.002, mjINT_RK4);
    expect_root(m.get(), std::string(name) == "hopper_5" ? 1.75 : 1.25, 0.0);
    for (const char* b : {"thigh", "leg", "lower_leg"})
      if (body_id(m.get(), b) >= 0) {
        expect_hinge(m.get(), b, deg(-150), 0, 200);
        expect_dof(m.get(), b, 1.0, 1.0, 0.0);
      }
    expect_hinge(m.get(), "foot", deg(-45), deg(45), 200);
    const int foot = m->body_geomadr[body_id(m.get(), "foot")];
    EXPECT_EQ(m->geom_friction[3 * foot], 2.0);
  }
}

TEST_F(MorphologyTest, NerveNetJointsGearsAndOptions) {
  for (const std::string& name : kNerveNetNames) {
    SCOPED_TRACE(name);
    ModelPtr m = compiled(name);
    expect_options(m.get(), 0.002, mjINT_RK4);
    expect_root(m.get(), 1.25, 0.0);
    const bool hopper = name == "nervenet_hopper";
    const double gear = hopper ? 200 : 100;
    for (int b = 2; b < m->nbody; ++b) {
      const std::string limb = body_name(m.get(), b);
      if (limb.rfind("thigh_", 0) == 0) expect_hinge(m.get(), limb, deg(-50), deg(50), gear);
      else if (limb.rfind("leg_", 0) == 0) expect_hinge(m.get(), limb, deg(-150), 0, gear);
      else if (limb.rfind("foot_", 0) == 0) expect_hinge(m.get(), limb, deg(-45), deg(45), gear);
      else expect_hinge(m.get(), limb, deg(-50), deg(50), gear);  // tail, head, headbody
      expect_dof(m.get(), limb, hopper ? 1.0 : 0.01, hopper ? 1.0 : 0.1, 0.0);
    }
  }
  // The sites the NerveNet terminations read (docs/reference.md §6).
  ModelPtr ostrich = compiled("nervenet_ostrich");
  EXPECT_GE(mj_name2id(ostrich.get(), mjOBJ_SITE, "head"), 0);
  ModelPtr half = compiled("nervenet_halfcheetah");
  for (const char* s : {"tip", "front", "back"})
    EXPECT_GE(mj_name2id(half.get(), mjOBJ_SITE, s), 0) << s;
}

TEST_F(MorphologyTest, FrameSkipAndControlTimestep) {
  for (const std::string& name : morphology_names()) {
    SCOPED_TRACE(name);
    const Morphology morph = named(name);
    ModelPtr m = compiled(name);
    const double dt = m->opt.timestep * morph.frame_skip;
    EXPECT_NEAR(dt, morph.family == Family::kCheetah ? 0.04 : 0.008, 1e-15);
  }
}

// ---------------------------------------------------------------------------------------------
// Variants remove limbs only (docs/reference.md §4.1): every kept body, geom, joint and motor has
// the full model's attributes, bit for bit.

void expect_same_body(const mjModel* v, const mjModel* f, int bv, int bf) {
  const std::string name = body_name(v, bv);
  SCOPED_TRACE(name);
  auto same = [](const mjtNum* a, const mjtNum* b, int n) {
    return amorph::testing::all_close(a, b, n, 0.0);
  };
  EXPECT_TRUE(same(v->body_pos + 3 * bv, f->body_pos + 3 * bf, 3));
  EXPECT_TRUE(same(v->body_quat + 4 * bv, f->body_quat + 4 * bf, 4));
  EXPECT_TRUE(same(v->body_ipos + 3 * bv, f->body_ipos + 3 * bf, 3));
  EXPECT_TRUE(same(v->body_iquat + 4 * bv, f->body_iquat + 4 * bf, 4));
  EXPECT_EQ(v->body_mass[bv], f->body_mass[bf]);
  EXPECT_TRUE(same(v->body_inertia + 3 * bv, f->body_inertia + 3 * bf, 3));
  EXPECT_EQ(body_name(v, v->body_parentid[bv]), body_name(f, f->body_parentid[bf]));
  ASSERT_EQ(v->body_geomnum[bv], f->body_geomnum[bf]);
  for (int k = 0; k < v->body_geomnum[bv]; ++k) {
    const int gv = v->body_geomadr[bv] + k, gf = f->body_geomadr[bf] + k;
    EXPECT_EQ(v->geom_type[gv], f->geom_type[gf]);
    EXPECT_EQ(v->geom_contype[gv], f->geom_contype[gf]);
    EXPECT_EQ(v->geom_conaffinity[gv], f->geom_conaffinity[gf]);
    EXPECT_EQ(v->geom_condim[gv], f->geom_condim[gf]);
    EXPECT_EQ(v->geom_margin[gv], f->geom_margin[gf]);
    EXPECT_TRUE(same(v->geom_size + 3 * gv, f->geom_size + 3 * gf, 3));
    EXPECT_TRUE(same(v->geom_pos + 3 * gv, f->geom_pos + 3 * gf, 3));
    EXPECT_TRUE(same(v->geom_quat + 4 * gv, f->geom_quat + 4 * gf, 4));
    EXPECT_TRUE(same(v->geom_friction + 3 * gv, f->geom_friction + 3 * gf, 3));
    EXPECT_TRUE(same(v->geom_solref + mjNREF * gv, f->geom_solref + mjNREF * gf, mjNREF));
    EXPECT_TRUE(same(v->geom_solimp + mjNIMP * gv, f->geom_solimp + mjNIMP * gf, mjNIMP));
  }
  ASSERT_EQ(v->body_jntnum[bv], f->body_jntnum[bf]);
  for (int k = 0; k < v->body_jntnum[bv]; ++k) {
    const int jv = v->body_jntadr[bv] + k, jf = f->body_jntadr[bf] + k;
    EXPECT_STREQ(mj_id2name(v, mjOBJ_JOINT, jv), mj_id2name(f, mjOBJ_JOINT, jf));
    EXPECT_EQ(v->jnt_type[jv], f->jnt_type[jf]);
    EXPECT_EQ(v->jnt_limited[jv], f->jnt_limited[jf]);
    EXPECT_TRUE(same(v->jnt_pos + 3 * jv, f->jnt_pos + 3 * jf, 3));
    EXPECT_TRUE(same(v->jnt_axis + 3 * jv, f->jnt_axis + 3 * jf, 3));
    EXPECT_TRUE(same(v->jnt_range + 2 * jv, f->jnt_range + 2 * jf, 2));
    EXPECT_EQ(v->jnt_stiffness[jv], f->jnt_stiffness[jf]);
    EXPECT_TRUE(same(v->jnt_solref + mjNREF * jv, f->jnt_solref + mjNREF * jf, mjNREF));
    EXPECT_TRUE(same(v->jnt_solimp + mjNIMP * jv, f->jnt_solimp + mjNIMP * jf, mjNIMP));
    EXPECT_EQ(v->qpos0[v->jnt_qposadr[jv]], f->qpos0[f->jnt_qposadr[jf]]);
    EXPECT_EQ(v->dof_armature[v->jnt_dofadr[jv]], f->dof_armature[f->jnt_dofadr[jf]]);
    EXPECT_EQ(v->dof_damping[v->jnt_dofadr[jv]], f->dof_damping[f->jnt_dofadr[jf]]);
    const int av = motor_of_joint(v, jv), af = motor_of_joint(f, jf);
    ASSERT_EQ(av < 0, af < 0);
    if (av < 0) continue;
    EXPECT_TRUE(same(v->actuator_gear + 6 * av, f->actuator_gear + 6 * af, 6));
    EXPECT_TRUE(same(v->actuator_ctrlrange + 2 * av, f->actuator_ctrlrange + 2 * af, 2));
    EXPECT_EQ(v->actuator_ctrllimited[av], f->actuator_ctrllimited[af]);
  }
}

TEST_F(MorphologyTest, VariantsKeepOnlyBodiesOfTheirFullModelWithIdenticalAttributes) {
  const std::map<Family, std::string> full = {{Family::kWalker, "walker_7_main"},
                                              {Family::kCheetah, "cheetah_7_full"},
                                              {Family::kHumanoid2d, "humanoid_2d_9_full"}};
  int variants = 0;
  for (const std::string& name : morphology_names()) {
    const Morphology morph = named(name);
    if (!full.count(morph.family)) continue;
    SCOPED_TRACE(name);
    ++variants;
    ModelPtr v = compiled(name), f = compiled(full.at(morph.family));
    ASSERT_TRUE(v && f);
    EXPECT_EQ(v->opt.timestep, f->opt.timestep);
    EXPECT_EQ(v->opt.integrator, f->opt.integrator);
    for (int b = 1; b < v->nbody; ++b) {
      const int bf = body_id(f.get(), body_name(v.get(), b));
      ASSERT_GE(bf, 1) << body_name(v.get(), b) << " is not a body of " << full.at(morph.family);
      expect_same_body(v.get(), f.get(), b, bf);
    }
  }
  EXPECT_EQ(variants, 12 + 15 + 8);
}

// The hoppers add or remove a segment instead (docs/reference.md §4.6): hopper_5 is hopper_4 raised
// by 0.5 m plus a lower_leg like its leg; hopper_3 has no leg, its foot at the thigh's end.
TEST_F(MorphologyTest, HoppersAddOrRemoveOneSegment) {
  ModelPtr h3 = compiled("hopper_3"), h4 = compiled("hopper_4"), h5 = compiled("hopper_5");
  auto geom_z = [](const mjModel* m, const char* body) {
    DataPtr d(mj_makeData(m));
    mj_kinematics(m, d.get());
    const int g = m->body_geomadr[body_id(m, body)];
    return std::pair<double, double>(d->geom_xpos[3 * g], d->geom_xpos[3 * g + 2]);
  };
  for (const char* body : {"torso", "thigh", "leg"}) {
    EXPECT_NEAR(geom_z(h5.get(), body).second, geom_z(h4.get(), body).second + 0.5, 1e-12) << body;
    EXPECT_NEAR(h5->body_mass[body_id(h5.get(), body)], h4->body_mass[body_id(h4.get(), body)],
                1e-12);
  }
  EXPECT_NEAR(geom_z(h5.get(), "lower_leg").second, geom_z(h4.get(), "leg").second, 1e-12);
  EXPECT_NEAR(h5->body_mass[body_id(h5.get(), "lower_leg")],
              h4->body_mass[body_id(h4.get(), "leg")], 1e-12);
  EXPECT_NEAR(geom_z(h5.get(), "foot").second, 0.1, 1e-12);
  EXPECT_NEAR(geom_z(h4.get(), "foot").second, 0.1, 1e-12);
  EXPECT_NEAR(geom_z(h3.get(), "foot").second, 0.6, 1e-12);
  EXPECT_NEAR(geom_z(h3.get(), "foot").first, geom_z(h4.get(), "foot").first, 1e-12);
  for (const char* body : {"torso", "thigh"})
    EXPECT_NEAR(geom_z(h3.get(), body).second, geom_z(h4.get(), body).second, 1e-12) << body;
}

// ---------------------------------------------------------------------------------------------
// Suites (docs/reference.md §4.1: AM training directories and AM held-out files).

TEST_F(MorphologyTest, SuitesHaveTheListedMembers) {
  const std::vector<std::string> walkers = {"walker_2_main", "walker_4_main", "walker_5_main",
                                            "walker_7_main"};
  const std::vector<std::string> walkers_test = {"walker_3_main", "walker_6_main"};
  const std::vector<std::string> humanoids = {
      "humanoid_2d_7_left_arm", "humanoid_2d_7_lower_arms", "humanoid_2d_7_right_arm",
      "humanoid_2d_7_right_leg", "humanoid_2d_8_left_knee", "humanoid_2d_9_full"};
  const std::vector<std::string> humanoids_test = {"humanoid_2d_7_left_leg",
                                                   "humanoid_2d_8_right_knee"};
  const std::vector<std::string> cheetahs = {
      "cheetah_2_back",    "cheetah_2_front",    "cheetah_3_back",     "cheetah_3_front",
      "cheetah_4_allback", "cheetah_4_allfront", "cheetah_4_back",     "cheetah_4_front",
      "cheetah_5_balanced", "cheetah_5_front",   "cheetah_6_back",     "cheetah_7_full"};
  const std::vector<std::string> cheetahs_test = {"cheetah_3_balanced", "cheetah_5_back",
                                                  "cheetah_6_front"};
  const std::vector<std::string> hoppers = {"hopper_3", "hopper_4", "hopper_5"};
  using Set = std::set<std::string>;
  auto set_of = [](std::initializer_list<std::vector<std::string>> parts) {
    Set s;
    for (const auto& p : parts) s.insert(p.begin(), p.end());
    return s;
  };
  const struct {
    const char* suite;
    Set train, test;
    size_t train_count, test_count;
  } expected[] = {
      {"walker++", set_of({walkers}), set_of({walkers_test}), 4, 2},
      {"humanoid++", set_of({humanoids}), set_of({humanoids_test}), 6, 2},
      {"cheetah++", set_of({cheetahs}), set_of({cheetahs_test}), 12, 3},
      {"hopper++", set_of({hoppers}), {}, 3, 0},
      {"walker-humanoid++", set_of({walkers, humanoids}), set_of({walkers_test, humanoids_test}),
       10, 4},
      {"walker-humanoid-hopper++", set_of({walkers, humanoids, hoppers}),
       set_of({walkers_test, humanoids_test}), 13, 4},
      {"cheetah-walker-humanoid++", set_of({cheetahs, walkers, humanoids}),
       set_of({cheetahs_test, walkers_test, humanoids_test}), 22, 7},
      {"cheetah-walker-humanoid-hopper++", set_of({cheetahs, walkers, humanoids, hoppers}),
       set_of({cheetahs_test, walkers_test, humanoids_test}), 25, 7},
      {"nervenet-walkers", set_of({kNerveNetNames}), {}, 5, 0},
  };
  std::vector<std::string> listed;
  for (const auto& e : expected) {
    SCOPED_TRACE(e.suite);
    listed.push_back(e.suite);
    const auto train = suite_morphologies(e.suite, Split::kTrain);
    const auto test = suite_morphologies(e.suite, Split::kTest);
    const auto all = suite_morphologies(e.suite, Split::kAll);
    ASSERT_TRUE(train && test && all);
    EXPECT_EQ(train->size(), e.train_count);
    EXPECT_EQ(test->size(), e.test_count);
    EXPECT_EQ(Set(train->begin(), train->end()), e.train);
    EXPECT_EQ(Set(test->begin(), test->end()), e.test);
    std::vector<std::string> train_then_test = *train;
    train_then_test.insert(train_then_test.end(), test->begin(), test->end());
    EXPECT_EQ(*all, train_then_test);
    for (const std::string& n : *all) EXPECT_TRUE(find_morphology(n)) << n;
  }
  EXPECT_EQ(suite_names(), listed);
  EXPECT_FALSE(suite_morphologies("walkers", Split::kTrain));
  EXPECT_FALSE(suite_morphologies("", Split::kAll));
}

// ---------------------------------------------------------------------------------------------
// Limb types on the real body names (docs/reference.md §3.1).

TEST_F(MorphologyTest, LimbTypeRulesGiveTheFactsOneHots) {
  // slot per body name, -1 = the all-zero vector; written from docs/reference.md §3.1.
  const std::map<std::string, int> walker = {{"torso", 0}, {"left1", 1},  {"right1", 1},
                                             {"left2", 2}, {"right2", 2}, {"left3", 3},
                                             {"right3", 3}};
  const std::map<std::string, int> cheetah = {{"torso", 0}, {"bthigh", 1}, {"fthigh", 1},
                                              {"bshin", 2}, {"fshin", 2},  {"bfoot", 3},
                                              {"ffoot", 3}};
  const std::map<std::string, int> hopper = {
      {"torso", 0}, {"thigh", 1}, {"leg", 2}, {"lower_leg", 2}, {"foot", 3}};
  const std::map<std::string, int> nervenet_walker = {
      {"torso", 0}, {"thigh_1", 1}, {"thigh_2", 1}, {"leg_1", 2}, {"leg_2", 2},
      {"foot_1", 3}, {"foot_2", 3}, {"head", 4},    {"tail", 5}};
  std::map<std::string, int> nervenet_cheetah = {{"torso", 0}, {"headbody", -1}};
  for (int k = 1; k <= 4; ++k) {
    nervenet_cheetah["thigh_" + std::to_string(k)] = 1;
    nervenet_cheetah["leg_" + std::to_string(k)] = -1;  // the rules test 'shin'
    nervenet_cheetah["foot_" + std::to_string(k)] = 3;
  }
  for (const std::string& name : morphology_names()) {
    SCOPED_TRACE(name);
    const Morphology m = named(name);
    const std::map<std::string, int>* expected = nullptr;
    int slots = 4;
    switch (m.family) {
      case Family::kWalker: expected = &walker; break;
      case Family::kCheetah: expected = &cheetah; break;
      case Family::kHopper: expected = &hopper; break;
      case Family::kHumanoid2d: break;  // every limb all-zero, the torso too
      case Family::kNerveNetOstrich:
      case Family::kNerveNetHopper:
      case Family::kNerveNetHalfHumanoid: expected = &nervenet_walker, slots = 6; break;
      case Family::kNerveNetHalfCheetah:
      case Family::kNerveNetFullCheetah: expected = &nervenet_cheetah, slots = 6; break;
      case Family::kCustom: FAIL();
    }
    EXPECT_EQ(m.type_slots, slots);
    EXPECT_EQ(m.features_per_limb(), 15 + slots);
    for (const std::string& limb : m.limb_names) {
      const int want = expected ? expected->at(limb) : -1;
      EXPECT_EQ(limb_type_slot(m.limb_types, limb), want) << limb;
    }
  }
  // What the humanoid's rules meant: the body carrying the hip / knee / shoulder / elbow joint.
  const Morphology h = named("humanoid_2d_9_full");
  const std::map<std::string, int> intended = {
      {"torso", -1},          {"right_thigh", 0},     {"left_thigh", 0},
      {"right_shin", 1},      {"left_shin", 1},       {"right_upper_arm", 2},
      {"left_upper_arm", 2},  {"right_lower_arm", 3}, {"left_lower_arm", 3}};
  for (const auto& [limb, slot] : intended)
    EXPECT_EQ(limb_type_slot(h.intended_limb_types, limb), slot) << limb;
  EXPECT_TRUE(named("walker_7_main").intended_limb_types.empty());
}

// ---------------------------------------------------------------------------------------------
// Task rules and reset noise (docs/reference.md §3.2, 4.7, 6).

TEST_F(MorphologyTest, TaskRulesAndResetNoise) {
  for (const std::string variant : {"main", "flipped"}) {
    SCOPED_TRACE(variant);
    const double drops[] = {0.26, 0.26, 0.136, 0, 0, 0};
    for (int n = 2; n <= 7; ++n) {
      const Morphology m = named("walker_" + std::to_string(n) + "_" + variant);
      EXPECT_EQ(m.rules.min_height.value_or(-1), 0.8 - drops[n - 2]);
      EXPECT_EQ(m.rules.max_height.value_or(-1), 2.0 - drops[n - 2]);
      EXPECT_EQ(m.rules.max_abs_angle.value_or(-1), 1.0);
      EXPECT_EQ(m.rules.alive_bonus, 1.0);
      EXPECT_EQ(m.rules.ctrl_cost, 1e-3);
      EXPECT_TRUE(m.rules.terminates);
      EXPECT_FALSE(m.rules.require_finite_bounded_state);
      EXPECT_EQ(m.reset_noise, ResetNoise::kUniform);
      EXPECT_EQ(m.smp_flipped, variant == "flipped");
      EXPECT_EQ(m.rules.max_episode_steps, 1000);
    }
    // Flipped XMLs are the main ones (docs/reference.md §3.4); only the model name differs.
    std::string main_xml = named("walker_5_main").mjcf, flipped_xml = named("walker_5_flipped").mjcf;
    main_xml.replace(main_xml.find("walker_5_main"), 13, "walker_5_flipped");
    EXPECT_EQ(main_xml, flipped_xml);
  }
  const Morphology cheetah = named("cheetah_4_front");
  EXPECT_FALSE(cheetah.rules.terminates);
  EXPECT_EQ(cheetah.rules.alive_bonus, 0.0);
  EXPECT_EQ(cheetah.rules.ctrl_cost, 0.1);
  EXPECT_EQ(cheetah.reset_noise, ResetNoise::kCheetah);

  const Morphology humanoid = named("humanoid_2d_8_left_knee");
  EXPECT_EQ(humanoid.rules.min_height.value_or(-1), 0.4);
  EXPECT_EQ(humanoid.rules.max_height.value_or(-1), 2.1);
  EXPECT_EQ(humanoid.rules.max_abs_angle.value_or(-1), 1.0);
  EXPECT_EQ(humanoid.reset_noise, ResetNoise::kUniform);

  const std::pair<const char*, double> hoppers[] = {
      {"hopper_3", 0.45}, {"hopper_4", 0.6}, {"hopper_5", 0.95}};
  for (const auto& [name, height] : hoppers) {
    const Morphology m = named(name);
    EXPECT_EQ(m.rules.min_height.value_or(-1), height) << name;
    EXPECT_FALSE(m.rules.max_height) << name;
    EXPECT_EQ(m.rules.max_abs_angle.value_or(-1), 1.0) << name;
    EXPECT_TRUE(m.rules.require_finite_bounded_state) << name;
    EXPECT_EQ(m.rules.alive_bonus, 1.0);
  }

  const Morphology ostrich = named("nervenet_ostrich");
  EXPECT_EQ(ostrich.rules.min_height.value_or(-1), 0.8);
  EXPECT_EQ(ostrich.rules.max_height.value_or(-1), 2.0);
  EXPECT_EQ(ostrich.rules.max_abs_angle.value_or(-1), 1.0);
  ASSERT_EQ(ostrich.rules.site_heights.size(), 1u);
  EXPECT_EQ(ostrich.rules.site_heights[0].site, "head");
  EXPECT_EQ(ostrich.rules.site_heights[0].min_z, 1.1);
  EXPECT_EQ(ostrich.reset_noise, ResetNoise::kUniform);

  const Morphology half = named("nervenet_halfcheetah");
  EXPECT_TRUE(half.rules.terminates);
  EXPECT_EQ(half.rules.alive_bonus, 1.0);
  EXPECT_EQ(half.rules.ctrl_cost, 0.1);
  EXPECT_TRUE(half.rules.require_finite_bounded_state);
  EXPECT_FALSE(half.rules.min_height || half.rules.max_height || half.rules.max_abs_angle);
  std::map<std::string, double> sites;
  for (const SiteHeightCheck& s : half.rules.site_heights) sites[s.site] = s.min_z;
  EXPECT_EQ(sites, (std::map<std::string, double>{{"tip", 1.2}, {"front", 0.7}, {"back", 0.7}}));
  EXPECT_EQ(half.reset_noise, ResetNoise::kCheetah);

  const Morphology full = named("nervenet_fullcheetah");
  sites.clear();
  for (const SiteHeightCheck& s : full.rules.site_heights) sites[s.site] = s.min_z;
  EXPECT_EQ(sites, (std::map<std::string, double>{{"front", 0.7}, {"back", 0.7}}));
  EXPECT_EQ(full.rules.ctrl_cost, 0.1);
  EXPECT_EQ(full.rules.alive_bonus, 1.0);
  EXPECT_EQ(full.reset_noise, ResetNoise::kCheetah);

  const Morphology nn_hopper = named("nervenet_hopper");
  EXPECT_EQ(nn_hopper.rules.min_height.value_or(-1), 0.7);
  EXPECT_EQ(nn_hopper.rules.max_abs_angle.value_or(-1), 0.2);
  EXPECT_TRUE(nn_hopper.rules.require_finite_bounded_state);

  const Morphology nn_humanoid = named("nervenet_halfhumanoid");
  EXPECT_EQ(nn_humanoid.rules.min_height.value_or(-1), 0.8);
  EXPECT_EQ(nn_humanoid.rules.max_height.value_or(-1), 2.0);
  EXPECT_EQ(nn_humanoid.rules.max_abs_angle.value_or(-1), 1.0);
  EXPECT_TRUE(nn_humanoid.rules.site_heights.empty());
}

// The healthy checks hold in the initial state of every terminating morphology (else every
// episode would end at its first step); site heights read from MuJoCo's kinematics.
TEST_F(MorphologyTest, InitialStateIsHealthy) {
  for (const std::string& name : morphology_names()) {
    SCOPED_TRACE(name);
    const Morphology morph = named(name);
    ModelPtr m = compiled(name);
    DataPtr d(mj_makeData(m.get()));
    mj_kinematics(m.get(), d.get());
    const TaskRules& r = morph.rules;
    if (r.min_height) {
      EXPECT_GT(d->qpos[1], *r.min_height);
    }
    if (r.max_height) {
      EXPECT_LT(d->qpos[1], *r.max_height);
    }
    if (r.max_abs_angle) {
      EXPECT_LT(std::abs(d->qpos[2]), *r.max_abs_angle);
    }
    for (const SiteHeightCheck& s : r.site_heights) {
      const int id = mj_name2id(m.get(), mjOBJ_SITE, s.site.c_str());
      ASSERT_GE(id, 0) << s.site;
      EXPECT_GT(d->site_xpos[3 * id + 2], s.min_z) << s.site;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// One-line variants, user files, names.

TEST_F(MorphologyTest, OneLineVariantEqualsTheNamedVariantWithTheSameLimbs) {
  std::string error;
  std::optional<Morphology> line = resolve_morphology("cheetah:fthigh,bthigh", &error);
  ASSERT_TRUE(line) << error;
  EXPECT_EQ(line->name, "cheetah:fthigh,bthigh");
  EXPECT_EQ(line->family, Family::kCheetah);
  std::string named_xml = named("cheetah_3_balanced").mjcf;
  named_xml.replace(named_xml.find("cheetah_3_balanced"), 18, line->name);
  EXPECT_EQ(line->mjcf, named_xml);
  EXPECT_EQ(line->limb_names, (std::vector<std::string>{"torso", "bthigh", "fthigh"}));

  // A hopper with a third shank: 0.5 m taller again, the foot still at 0.1 m.
  std::optional<Morphology> tall = resolve_morphology("hopper:thigh,leg,lower_leg,shank,foot", &error);
  ASSERT_TRUE(tall) << error;
  Compiled c = compile(tall->mjcf);
  ASSERT_TRUE(c.model) << c.error;
  DataPtr d(mj_makeData(c.model.get()));
  mj_kinematics(c.model.get(), d.get());
  const int foot = c.model->body_geomadr[body_id(c.model.get(), "foot")];
  EXPECT_NEAR(d->geom_xpos[3 * foot + 2], 0.1, 1e-12);
  EXPECT_NEAR(c.model->qpos0[1], 2.25, 1e-12);
  EXPECT_EQ(tall->limb_names.size(), 6u);
}

TEST_F(MorphologyTest, BadOneLineVariantsSayWhatIsWrong) {
  std::string error;
  EXPECT_FALSE(resolve_morphology("cheetah:bthigh,wing", &error));
  EXPECT_NE(error.find("'wing'"), std::string::npos) << error;
  EXPECT_NE(error.find("bshin"), std::string::npos) << error;  // lists the valid limbs
  EXPECT_FALSE(resolve_morphology("cheetah:bshin", &error));   // parent bthigh removed
  EXPECT_NE(error.find("parent 'bthigh'"), std::string::npos) << error;
  EXPECT_FALSE(resolve_morphology("walker:left1,left1", &error));
  EXPECT_NE(error.find("twice"), std::string::npos) << error;
  EXPECT_FALSE(resolve_morphology("walker:torso", &error));
  EXPECT_NE(error.find("torso"), std::string::npos) << error;
  EXPECT_FALSE(resolve_morphology("spider:leg1", &error));
  EXPECT_NE(error.find("unknown family 'spider'"), std::string::npos) << error;
  EXPECT_NE(error.find("humanoid_2d"), std::string::npos) << error;
  EXPECT_FALSE(resolve_morphology("hopper:leg,foot", &error));
  EXPECT_NE(error.find("'thigh' to 'foot'"), std::string::npos) << error;
  EXPECT_FALSE(make_morphology(Family::kCustom, {}, &error));
}

TEST_F(MorphologyTest, UnknownNamesSuggestTheClosest) {
  EXPECT_EQ(closest_morphology_name("cheetah_7_ful"), "cheetah_7_full");
  EXPECT_EQ(closest_morphology_name("hoper_4"), "hopper_4");
  EXPECT_EQ(closest_morphology_name("humanoid_9_full"), "humanoid_2d_9_full");
  std::string error;
  EXPECT_FALSE(resolve_morphology("nervenet_halfchetah", &error));
  EXPECT_NE(error.find("did you mean 'nervenet_halfcheetah'"), std::string::npos) << error;
}

using amorph::testing::TempDir;

TEST_F(MorphologyTest, UserFilesLoadByPathWithGenericOrBorrowedRules) {
  TempDir dir;
  const Morphology walker = named("walker_4_main");
  // A walker_4_main body under another name: no named morphology has the name; the body tree is
  // walker_4_main's, so its rules (with its lowered healthy band) apply.
  const std::string path = dir.write("my_walker.xml", walker.mjcf);
  std::string error;
  std::optional<Morphology> m = resolve_morphology(path, &error);
  ASSERT_TRUE(m) << error;
  EXPECT_EQ(m->family, Family::kWalker);
  EXPECT_EQ(m->rules_source, "walker_4_main (same body tree)");
  EXPECT_EQ(m->name, path);
  EXPECT_EQ(m->source_path, path);
  EXPECT_EQ(m->mjcf, walker.mjcf);
  EXPECT_EQ(m->limb_names, walker.limb_names);
  EXPECT_EQ(m->parents, walker.parents);
  EXPECT_EQ(m->rules.min_height.value_or(-1), walker.rules.min_height.value_or(-2));
  EXPECT_EQ(m->type_slots, 4);
  EXPECT_EQ(limb_type_slot(m->limb_types, "torso"), 0);
  EXPECT_TRUE(m->load_notes.empty());

  // A body of no named morphology and no family: the generic walker-like rules.
  std::string custom_text = walker.mjcf;
  for (const char* limb : {"left1", "left2", "right1"}) {
    const std::string from = std::string("\"") + limb + "\"";
    const std::string to = std::string("\"my_") + limb + "\"";
    for (size_t at = custom_text.find(from); at != std::string::npos;
         at = custom_text.find(from, at + to.size()))
      custom_text.replace(at, from.size(), to);
  }
  const std::string custom_path = dir.write("creature.xml", custom_text);
  m = resolve_morphology(custom_path, &error);
  ASSERT_TRUE(m) << error;
  EXPECT_EQ(m->family, Family::kCustom);
  EXPECT_EQ(m->rules_source, "custom (generic walker-like rules)");
  EXPECT_EQ(m->rules.min_height.value_or(-1), 0.8);

  std::optional<Morphology> like = load_morphology_file(path, &error, Family::kHopper);
  ASSERT_TRUE(like) << error;
  EXPECT_EQ(like->family, Family::kHopper);
  EXPECT_TRUE(like->rules.require_finite_bounded_state);
  EXPECT_EQ(like->limb_types.size(), 4u);
  EXPECT_EQ(limb_type_slot(like->limb_types, "lower_leg"), 2);
}

TEST_F(MorphologyTest, UnusableFilesGiveClearErrors) {
  TempDir dir;
  std::string error;
  EXPECT_FALSE(resolve_morphology(dir.path() + "/missing.xml", &error));
  EXPECT_NE(error.find("missing.xml"), std::string::npos) << error;
  EXPECT_NE(error.find("No such file"), std::string::npos) << error;
  EXPECT_FALSE(load_morphology_file(dir.path(), &error));
  EXPECT_NE(error.find("directory"), std::string::npos) << error;

  const struct {
    const char* xml;
    const char* says;
  } bad[] = {
      {"", "found 0"},
      {"<mujoco><worldbody><body name='a'></body><body name='b'/></worldbody></mujoco>",
       "found 2"},
      {"<mujoco><worldbody><body name='a'><body pos='0 0 0'/></body></worldbody></mujoco>",
       "no name"},
      {"<mujoco><worldbody><body name='a'><body name='a'/></body></worldbody></mujoco>",
       "two bodies are named 'a'"},
      {"<mujoco><worldbody><body name='a'></worldbody></mujoco>", "</worldbody> closes <body>"},
      {"<mujoco><worldbody><body name='a'>", "never closed"},
      {"<mujoco><!-- <body name='x'> --><worldbody><body name=\"t", "unterminated value"},
      {"<mujoco><worldbody><body name=t/></worldbody></mujoco>", "not quoted"},
  };
  for (const auto& b : bad) {
    SCOPED_TRACE(b.xml);
    const std::string path = dir.write("bad.xml", b.xml);
    EXPECT_FALSE(load_morphology_file(path, &error));
    EXPECT_NE(error.find(b.says), std::string::npos) << error;
    EXPECT_NE(error.find(path), std::string::npos) << error;
  }
}

// The body scan sees through comments, CDATA, processing instructions, '>' inside quoted
// values and self-closing bodies, as MuJoCo does.
TEST_F(MorphologyTest, BodyScanAgreesWithMuJoCoOnTrickyXml) {
  const std::string xml = R"(<?xml version="1.0"?>
<!-- a comment with <body name="ghost"> in it -->
<mujoco model='tricky'>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 1"/>
    <body name='torso' pos="0 0 1">
      <joint name="free" type="free"/>
      <geom type="sphere" size=".1"/>
      <body name="a" pos="0 0 -.2"><joint type="hinge"/><geom type="sphere" size=".05"/></body>
      <!-- <body name="ghost2"/> -->
      <body name="b>c" pos="0 0 .2">
        <joint type="hinge"/><geom type="sphere" size=".05"/>
        <body name="d" pos="0 0 .2"><geom type="sphere" size=".05"/></body>
      </body>
    </body>
  </worldbody>
</mujoco>
)";
  TempDir dir;
  std::string error;
  std::optional<Morphology> m = load_morphology_file(dir.write("tricky.xml", xml), &error);
  ASSERT_TRUE(m) << error;
  Compiled c = compile(xml);
  ASSERT_TRUE(c.model) << c.error;
  ASSERT_EQ(static_cast<size_t>(c.model->nbody - 1), m->limb_names.size());
  for (int b = 1; b < c.model->nbody; ++b) {
    EXPECT_EQ(body_name(c.model.get(), b), m->limb_names[b - 1]);
    EXPECT_EQ(c.model->body_parentid[b] - 1, m->parents[b - 1]);
  }
  EXPECT_EQ(m->limb_names, (std::vector<std::string>{"torso", "a", "b>c", "d"}));
}

TEST_F(MorphologyTest, FamiliesRoundTripTheirNames) {
  for (Family f : {Family::kWalker, Family::kCheetah, Family::kHumanoid2d, Family::kHopper,
                   Family::kNerveNetOstrich, Family::kNerveNetHalfCheetah,
                   Family::kNerveNetFullCheetah, Family::kNerveNetHopper,
                   Family::kNerveNetHalfHumanoid, Family::kCustom})
    EXPECT_EQ(family_from_string(to_string(f)), f) << to_string(f);
  EXPECT_FALSE(family_from_string("Walker"));
  EXPECT_EQ(family_limbs(Family::kCheetah),
            (std::vector<std::string>{"bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"}));
  EXPECT_EQ(family_limbs(Family::kHopper), (std::vector<std::string>{"thigh", "leg", "foot"}));
  EXPECT_TRUE(family_limbs(Family::kCustom).empty());
}

}  // namespace
}  // namespace amorph::sim
