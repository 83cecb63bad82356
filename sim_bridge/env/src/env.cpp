// Env: compile and check the MJCF, then reset / step / observe on the MuJoCo C API.
//
// How the reference read its observations (mujoco-py 1.50/2.0 under gym's MujocoEnv), and how
// each is reproduced here:
//   get_body_xpos(b)  = data.xpos[b]                    -> d->xpos (body frame origin)
//   get_body_xquat(b) = data.xquat[b]                   -> d->xquat
//   get_body_xvelp(b) = jacp(b) @ qvel, jacp from mj_jacBody (the Jacobian of the body frame
//                       origin xpos, not of the centre of mass xipos that mj_jacBodyCom uses)
//   get_body_xvelr(b) = jacr(b) @ qvel, jacr from mj_jacBody (world-frame angular velocity)
// We call mj_jacBody and multiply by d->qvel, the same arithmetic. mj_objectVelocity would not
// do: with mjOBJ_BODY it reports the velocity at xipos (the centre of mass), and with either type
// it works from d->cvel, which mj_step computed from the qvel of the last substep's start, while
// mujoco-py multiplied by the qvel after the step.
// All of these fields are as mj_step left them: mj_step runs mj_forward and then integrates, so
// xpos/xquat/cdof/subtree_com describe the state of the last forward pass inside the step (for
// Euler the start of the last substep, for RK4 its last stage), while qpos and qvel are the new
// state. mujoco-py read them exactly so, and so does observe() unless
// EnvOptions::recompute_kinematics_after_step asks for consistent fields.
#include "amorph/sim/env.h"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include "amorph/body_graph.h"
#include "amorph/sim/rng.h"
#include "amorph/sim/token_layout.h"

namespace amorph::sim {
namespace {

constexpr double kPi = 3.141592653589793;
constexpr double kDegPerRad = 180.0 / kPi;  // numpy.degrees
constexpr double kXvelpClip = 10.0;
constexpr float kFloat32Eps = 1.1920929e-07f;  // np.finfo(np.float32).eps in quat2expmap

struct ModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct DataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};

std::string body_name(const mjModel* m, int body) {
  const char* name = mj_id2name(m, mjOBJ_BODY, body);
  return name && *name ? "'" + std::string(name) + "'" : "#" + std::to_string(body);
}
std::string joint_name(const mjModel* m, int joint) {
  const char* name = mj_id2name(m, mjOBJ_JOINT, joint);
  return name && *name ? "'" + std::string(name) + "'" : "#" + std::to_string(joint);
}
std::string actuator_name(const mjModel* m, int actuator) {
  const char* name = mj_id2name(m, mjOBJ_ACTUATOR, actuator);
  return name && *name ? "'" + std::string(name) + "'" : "#" + std::to_string(actuator);
}
std::string join(const std::vector<std::string>& items) {
  std::string out = "[";
  for (size_t i = 0; i < items.size(); ++i) out += (i ? ", " : "") + items[i];
  return out + "]";
}
std::string join(const std::vector<int>& items) {
  std::string out = "[";
  for (size_t i = 0; i < items.size(); ++i) out += (i ? ", " : "") + std::to_string(items[i]);
  return out + "]";
}

mjModel* compile_text(const std::string& mjcf, char* message, int message_size);

// MuJoCo compiles from files; a generated document goes in through a one-file virtual file
// system.
// mjVFS is ~2 MB (fixed name tables), so it lives on the heap for the duration of the compile.
std::unique_ptr<mjModel, ModelDeleter> compile_mjcf(const Morphology& morphology,
                                                     std::string* error) {
  char message[1024] = "";
  mjModel* m = nullptr;
  if (!morphology.source_path.empty()) {
    // A user's file: compile it where it lies, so relative <include>s and meshes resolve.
    m = mj_loadXML(morphology.source_path.c_str(), nullptr, message, sizeof message);
  } else {
    m = compile_text(morphology.mjcf, message, sizeof message);
  }
  if (!m) {
    std::string text = message;
    while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
    *error = "MuJoCo could not compile the MJCF: " + (text.empty() ? "no message" : text);
  }
  return std::unique_ptr<mjModel, ModelDeleter>(m);
}

mjModel* compile_text(const std::string& mjcf, char* message, int message_size) {
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  const char* kFile = "amorph_model.xml";
  if (mj_makeEmptyFileVFS(vfs.get(), kFile, static_cast<int>(mjcf.size())) != 0) {
    std::snprintf(message, message_size, "could not stage the MJCF in MuJoCo's file system");
    return nullptr;
  }
  const int index = mj_findFileVFS(vfs.get(), kFile);
  std::memcpy(vfs->filedata[index], mjcf.data(), mjcf.size());
  mjModel* m = mj_loadXML(kFile, vfs.get(), message, message_size);
  mj_deleteVFS(vfs.get());
  return m;
}

// numpy's quat2expmap from SMP's utils.py, operation for operation.
void quat_to_expmap(const mjtNum* q, float* out) {
  const double sin_half = std::sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  const double cos_half = q[0];
  const double scale = 1.0 / (sin_half + static_cast<double>(kFloat32Eps));
  double r0[3] = {q[1] * scale, q[2] * scale, q[3] * scale};
  double theta = 2.0 * std::atan2(sin_half, cos_half);
  theta = std::fmod(theta + 2.0 * kPi, 2.0 * kPi);
  if (theta > kPi) {
    theta = 2.0 * kPi - theta;
    for (double& v : r0) v = -v;
  }
  for (int k = 0; k < 3; ++k) out[k] = static_cast<float>(r0[k] * theta);
}

bool is_motor(const mjModel* m, int a) {
  return m->actuator_dyntype[a] == mjDYN_NONE && m->actuator_gaintype[a] == mjGAIN_FIXED &&
         m->actuator_biastype[a] == mjBIAS_NONE;
}

}  // namespace

const char* to_string(StepStatus status) noexcept {
  switch (status) {
    case StepStatus::kOk: return "ok";
    case StepStatus::kNonFiniteAction: return "non_finite_action";
    case StepStatus::kUnstable: return "unstable";
  }
  return "unknown";
}

struct Env::Impl {
  Morphology morphology;
  EnvOptions options;
  std::unique_ptr<mjModel, ModelDeleter> model;
  std::unique_ptr<mjData, DataDeleter> data;
  std::string token_layout;
  std::vector<std::string> limb_names;
  std::vector<int> parents;
  // Per limb (limb i is MuJoCo body i + 1); the torso's entries are -1 / 0.
  std::vector<int> qpos_adr;         // the limb joint's qpos address
  std::vector<double> lo_deg, hi_deg;  // the limb joint's range [deg]
  std::vector<int> actuator;         // the motor on the limb joint
  std::vector<int> type_slot;        // one-hot slot, -1 for none
  std::vector<int> site_ids;         // rules.site_heights, resolved
  int features = 0;
  double dt = 0;
  int episode_steps = 0;
  Rng rng;
  mutable std::vector<mjtNum> jacp, jacr;  // (3 x nv) scratch for observe()

  std::string check_and_index();
};

std::string Env::Impl::check_and_index() {
  const mjModel* m = model.get();
  const Morphology& morph = morphology;
  if (morph.type_slots < 1 || morph.type_slots > 16)
    return "type_slots must be in 1..16, got " + std::to_string(morph.type_slots);
  if (morph.frame_skip < 1) return "frame_skip must be >= 1";
  if (morph.rules.max_episode_steps < 1) return "max_episode_steps must be >= 1";

  // One root body (the torso) directly under the worldbody, as SMP's getGraphStructure asserts.
  std::vector<std::string> roots;
  for (int b = 1; b < m->nbody; ++b)
    if (m->body_parentid[b] == 0) roots.push_back(body_name(m, b));
  if (roots.size() != 1)
    return "the worldbody must hold exactly one body (the torso), found " +
           std::to_string(roots.size()) + (roots.empty() ? "" : ": " + join(roots));
  const int n = m->nbody - 1;
  for (int b = 1; b < m->nbody; ++b) {
    const char* name = mj_id2name(m, mjOBJ_BODY, b);
    if (!name || !*name) return "body #" + std::to_string(b) + " has no name";
    limb_names.push_back(name);
    parents.push_back(m->body_parentid[b] - 1);
  }
  if (!morph.limb_names.empty() && (morph.limb_names != limb_names || morph.parents != parents))
    return "the morphology lists limbs " + join(morph.limb_names) + " with parents " +
           join(morph.parents) + ", but MuJoCo compiled " + join(limb_names) + " with parents " +
           join(parents);
  // The graph as policies read it: SMP's flipped walkers carry their mark at the root.
  if (morph.smp_flipped) parents[0] = kFlippedRoot;

  // The torso: the planar root (slide x, slide z, hinge y) at qpos[0..3), which the rules read.
  const int torso = 1;
  const int tj = m->body_jntadr[torso];
  const bool planar_root =
      m->body_jntnum[torso] == 3 && tj == 0 && m->jnt_type[0] == mjJNT_SLIDE &&
      m->jnt_type[1] == mjJNT_SLIDE && m->jnt_type[2] == mjJNT_HINGE &&
      m->jnt_qposadr[0] == 0 && m->jnt_qposadr[1] == 1 && m->jnt_qposadr[2] == 2 &&
      std::abs(m->jnt_axis[0] - 1) < 1e-6 && std::abs(m->jnt_axis[5] - 1) < 1e-6 &&
      std::abs(std::abs(m->jnt_axis[7]) - 1) < 1e-6;
  if (!planar_root)
    return "torso " + body_name(m, torso) +
           " must carry the planar root joints first in the model: slide along x, slide along "
           "z, hinge about y (found " + std::to_string(m->body_jntnum[torso]) + " joints)";

  // Limbs: exactly one limited hinge each.
  qpos_adr.assign(n, -1);
  lo_deg.assign(n, 0);
  hi_deg.assign(n, 0);
  actuator.assign(n, -1);
  std::vector<int> joint_limb(m->njnt, -1);
  for (int i = 1; i < n; ++i) {
    const int b = i + 1;
    if (m->body_jntnum[b] != 1)
      return "body " + body_name(m, b) + " has " + std::to_string(m->body_jntnum[b]) +
             " joints; a limb needs exactly one (a hinge)";
    const int j = m->body_jntadr[b];
    if (m->jnt_type[j] != mjJNT_HINGE)
      return "body " + body_name(m, b) + ": joint " + joint_name(m, j) +
             " is not a hinge; a limb's joint must be a hinge";
    if (!m->jnt_limited[j] || !(m->jnt_range[2 * j + 1] > m->jnt_range[2 * j]))
      return "body " + body_name(m, b) + ": joint " + joint_name(m, j) +
             " needs a range (limited, lo < hi): the token normalises the angle by it";
    qpos_adr[i] = m->jnt_qposadr[j];
    lo_deg[i] = m->jnt_range[2 * j] * kDegPerRad;
    hi_deg[i] = m->jnt_range[2 * j + 1] * kDegPerRad;
    joint_limb[j] = i;
  }

  // Actuators: one motor per limb joint, matched by joint (SMP's ModularEnvWrapper), none on
  // the torso.
  for (int a = 0; a < m->nu; ++a) {
    if (m->actuator_trntype[a] != mjTRN_JOINT)
      return "actuator " + actuator_name(m, a) + " does not act on a joint";
    const int j = m->actuator_trnid[2 * a];
    const int owner = m->jnt_bodyid[j];
    if (owner == torso)
      return "torso " + body_name(m, torso) + ": joint " + joint_name(m, j) +
             " has actuator " + actuator_name(m, a) + "; the torso is not actuated";
    const int limb = joint_limb[j];
    if (!is_motor(m, a))
      return "body " + body_name(m, owner) + ": actuator " + actuator_name(m, a) +
             " is not a plain motor (it has dynamics, a gain or a bias)";
    if (actuator[limb] >= 0)
      return "body " + body_name(m, owner) + ": joint " + joint_name(m, j) +
             " has two actuators, " + actuator_name(m, actuator[limb]) + " and " +
             actuator_name(m, a);
    actuator[limb] = a;
  }
  for (int i = 1; i < n; ++i)
    if (actuator[i] < 0)
      return "body " + body_name(m, i + 1) + ": joint " +
             joint_name(m, m->body_jntadr[i + 1]) + " has no motor";

  // Limb types: the first rule whose substring occurs in the body name; the rules the reference
  // meant where EnvOptions asks for them (see there).
  const bool intended =
      !morph.intended_limb_types.empty() &&
      ((options.fixed_humanoid_limb_types && morph.family == Family::kHumanoid2d) ||
       (options.fixed_nervenet_cheetah_limb_types &&
        (morph.family == Family::kNerveNetHalfCheetah ||
         morph.family == Family::kNerveNetFullCheetah)));
  const std::vector<LimbTypeRule>& rules = intended ? morph.intended_limb_types : morph.limb_types;
  for (const LimbTypeRule& rule : rules)
    if (rule.slot < 0 || rule.slot >= morph.type_slots)
      return "limb-type rule '" + rule.substring + "' names slot " + std::to_string(rule.slot) +
             ", outside 0.." + std::to_string(morph.type_slots - 1);
  for (int i = 0; i < n; ++i) type_slot.push_back(limb_type_slot(rules, limb_names[i]));

  for (const SiteHeightCheck& check : morph.rules.site_heights) {
    const int id = mj_name2id(m, mjOBJ_SITE, check.site.c_str());
    if (id < 0) return "the health rules name site '" + check.site + "', which the MJCF lacks";
    site_ids.push_back(id);
  }

  features = morph.features_per_limb();
  token_layout = token_layout_name(morph.type_slots);
  dt = m->opt.timestep * morph.frame_skip;
  jacp.assign(3 * static_cast<size_t>(m->nv), 0);
  jacr.assign(3 * static_cast<size_t>(m->nv), 0);
  return "";
}

Env::Env() : impl_(std::make_unique<Impl>()) {}
Env::~Env() = default;

EnvResult Env::create(const Morphology& morphology, uint64_t seed, const EnvOptions& options) {
  EnvResult result;
  std::unique_ptr<Env> env(new Env());
  Impl& s = *env->impl_;
  s.morphology = morphology;
  s.options = options;
  std::string error;
  s.model = compile_mjcf(morphology, &error);
  if (s.model) error = s.check_and_index();
  if (!error.empty()) {
    result.error = "morphology '" + morphology.name + "': " + error;
    return result;
  }
  s.data.reset(mj_makeData(s.model.get()));
  if (!s.data) {
    result.error = "morphology '" + morphology.name + "': MuJoCo could not allocate its data";
    return result;
  }
  s.rng.reseed(seed);
  env->reset();
  result.env = std::move(env);
  return result;
}

int Env::limbs() const { return static_cast<int>(impl_->limb_names.size()); }
int Env::features_per_limb() const { return impl_->features; }
const char* Env::token_layout() const { return impl_->token_layout.c_str(); }
const std::vector<std::string>& Env::limb_names() const { return impl_->limb_names; }
const std::vector<int>& Env::parents() const { return impl_->parents; }
const Morphology& Env::morphology() const { return impl_->morphology; }
const EnvOptions& Env::options() const { return impl_->options; }
double Env::dt() const { return impl_->dt; }
const std::vector<int>& Env::limb_type_slots() const { return impl_->type_slot; }
int Env::episode_steps() const { return impl_->episode_steps; }
double Env::x() const { return impl_->data->qpos[0]; }
const mjModel_* Env::model() const { return impl_->model.get(); }
const mjData_* Env::data() const { return impl_->data.get(); }
mjData_* Env::mutable_data() { return impl_->data.get(); }

void Env::reset() noexcept {
  Impl& s = *impl_;
  const mjModel* m = s.model.get();
  mjData* d = s.data.get();
  mj_resetData(m, d);
  // gym's reset_model: qpos = init_qpos + noise(nq), then qvel = init_qvel (zero) + noise(nv),
  // drawn in that order; then set_state, which calls mj_forward.
  if (s.morphology.reset_noise == ResetNoise::kCheetah) {
    for (int i = 0; i < m->nq; ++i) d->qpos[i] = m->qpos0[i] + s.rng.uniform(-0.1, 0.1);
    for (int i = 0; i < m->nv; ++i) d->qvel[i] = 0.1 * s.rng.normal();
  } else {
    for (int i = 0; i < m->nq; ++i) d->qpos[i] = m->qpos0[i] + s.rng.uniform(-0.005, 0.005);
    for (int i = 0; i < m->nv; ++i) d->qvel[i] = s.rng.uniform(-0.005, 0.005);
  }
  mj_forward(m, d);
  s.episode_steps = 0;
}

bool Env::healthy() const noexcept {
  const Impl& s = *impl_;
  const TaskRules& r = s.morphology.rules;
  if (!r.terminates) return true;
  const mjModel* m = s.model.get();
  const mjData* d = s.data.get();
  const double height = d->qpos[1], angle = d->qpos[2];
  // Written as !(inside) so that a NaN is unhealthy, as in the reference's `not (...)`.
  if (r.min_height && !(height > *r.min_height)) return false;
  if (r.max_height && !(height < *r.max_height)) return false;
  if (r.max_abs_angle && !(std::abs(angle) < *r.max_abs_angle)) return false;
  if (r.require_finite_bounded_state) {
    // gym's state_vector() = [qpos, qvel]: all finite, and |s[2:]| < 100.
    for (int i = 0; i < m->nq; ++i)
      if (!std::isfinite(d->qpos[i]) || (i >= 2 && !(std::abs(d->qpos[i]) < 100))) return false;
    for (int i = 0; i < m->nv; ++i)
      if (!(std::abs(d->qvel[i]) < 100)) return false;
  }
  for (size_t k = 0; k < s.site_ids.size(); ++k)
    if (!(d->site_xpos[3 * s.site_ids[k] + 2] > r.site_heights[k].min_z)) return false;
  return true;
}

StepResult Env::step(const float* actions) noexcept {
  Impl& s = *impl_;
  const mjModel* m = s.model.get();
  mjData* d = s.data.get();
  StepResult result;
  const int n = limbs();
  for (int i = 1; i < n; ++i) {
    if (!std::isfinite(actions[i])) {
      result.status = StepStatus::kNonFiniteAction;
      return result;
    }
  }
  double control_sq = 0;
  for (int i = 1; i < n; ++i) {
    const int a = s.actuator[i];
    double u = actions[i];
    if (m->actuator_ctrllimited[a])
      u = std::clamp(u, m->actuator_ctrlrange[2 * a], m->actuator_ctrlrange[2 * a + 1]);
    d->ctrl[a] = u;
    control_sq += u * u;
  }
  int warnings_before = 0;
  for (int w = 0; w < mjNWARNING; ++w) warnings_before += d->warning[w].number;

  // gym's do_simulation: x before, frame_skip mj_steps, x after.
  const double x_before = d->qpos[0];
  for (int k = 0; k < s.morphology.frame_skip; ++k) mj_step(m, d);
  if (s.options.recompute_kinematics_after_step) {
    mj_kinematics(m, d);
    mj_comPos(m, d);
  }
  const double x_after = d->qpos[0];
  ++s.episode_steps;

  int warnings_after = 0;
  for (int w = 0; w < mjNWARNING; ++w) warnings_after += d->warning[w].number;
  if (warnings_after != warnings_before) {
    result.status = StepStatus::kUnstable;
    result.terminated = true;
    return result;
  }
  const TaskRules& r = s.morphology.rules;
  result.reward = (x_after - x_before) / s.dt + r.alive_bonus - r.ctrl_cost * control_sq;
  result.terminated = !healthy();
  // gym's TimeLimit: at the limit an episode that did not terminate is truncated.
  result.truncated = !result.terminated && s.episode_steps >= r.max_episode_steps;
  return result;
}

void Env::observe(float* tokens) const noexcept {
  const Impl& s = *impl_;
  const mjModel* m = s.model.get();
  const mjData* d = s.data.get();
  const int n = limbs(), F = s.features, slots = s.morphology.type_slots, nv = m->nv;
  const TokenFields fields{slots};
  const double torso_x = d->xpos[3 * 1 + 0];
  const bool aliasing = s.options.mujoco_py_xpos_aliasing;
  for (int i = 0; i < n; ++i) {
    const int b = i + 1;
    float* t = tokens + static_cast<size_t>(i) * F;
    // With the reference's aliasing (EnvOptions) the torso reads 0 and the rest their world x.
    const double x_offset = aliasing ? (i == 0 ? torso_x : 0.0) : torso_x;
    float* xpos = t + TokenFields::kXpos;
    xpos[0] = static_cast<float>(d->xpos[3 * b] - x_offset);
    xpos[1] = static_cast<float>(d->xpos[3 * b + 1]);
    xpos[2] = static_cast<float>(d->xpos[3 * b + 2]);
    if (aliasing && i == 0) {
      // mj_jacBody at the torso's xpos after the reference zeroed its x in place.
      const mjtNum point[3] = {0.0, d->xpos[3 * b + 1], d->xpos[3 * b + 2]};
      mj_jac(m, d, s.jacp.data(), s.jacr.data(), point, b);
    } else {
      mj_jacBody(m, d, s.jacp.data(), s.jacr.data(), b);
    }
    for (int r = 0; r < 3; ++r) {
      double linear = 0, angular = 0;
      for (int v = 0; v < nv; ++v) {
        linear += s.jacp[r * nv + v] * d->qvel[v];
        angular += s.jacr[r * nv + v] * d->qvel[v];
      }
      t[TokenFields::kXvelp + r] =
          static_cast<float>(std::clamp(linear, -kXvelpClip, kXvelpClip));
      t[TokenFields::kXvelr + r] = static_cast<float>(angular);
    }
    quat_to_expmap(d->xquat + 4 * b, t + TokenFields::kExpmap);
    float* type = t + TokenFields::kLimbType;
    for (int k = 0; k < slots; ++k) type[k] = 0.0f;
    if (s.type_slot[i] >= 0) type[s.type_slot[i]] = 1.0f;
    // The angle and the range follow each other: joint[0] is the angle, joint[1..2] the range.
    static_assert(TokenFields{}.range() == TokenFields{}.angle() + 1);
    float* joint = t + fields.angle();
    if (i == 0) {
      joint[0] = joint[1] = joint[2] = 0.0f;
    } else {
      const double lo = s.lo_deg[i], hi = s.hi_deg[i];
      const double angle = d->qpos[s.qpos_adr[i]] * kDegPerRad;
      joint[0] = static_cast<float>((angle - lo) / (hi - lo));
      joint[1] = static_cast<float>((180.0 + lo) / 360.0);
      joint[2] = static_cast<float>((180.0 + hi) / 360.0);
    }
  }
}

}  // namespace amorph::sim
