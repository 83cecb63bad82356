// Morphologies: the paper's robot bodies as generated MJCF, with the rules of their task.
//
// What it is for: one place that knows every body amorph can simulate: the parametric families
// (walker, cheetah, humanoid_2d, hopper, the five NerveNet walkers), their named variants (which
// limbs a variant keeps is one line of configuration), the suites with the paper's training and
// zero-shot test lists, and per variant the reward / termination / reset rules and the limb-type
// vocabulary of its tokens (../shared/reference/facts.md sections 3 and 4).
//
// Cost: generating a morphology builds a string (allocates). Not real-time; thread-safe (no
// shared mutable state). No MuJoCo dependency: the env part compiles the MJCF.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace amorph::sim {

enum class Family {
  kWalker,
  kCheetah,
  kHumanoid2d,
  kHopper,
  kNerveNetOstrich,
  kNerveNetHalfCheetah,
  kNerveNetFullCheetah,
  kNerveNetHopper,
  kNerveNetHalfHumanoid,
  kCustom,  // a user's MJCF file: generic rules (see load_morphology_file)
};

const char* to_string(Family family);

// Noise added to the initial state at every reset (facts.md 3.2).
enum class ResetNoise {
  kUniform,  // qpos += U(-0.005, 0.005), qvel += U(-0.005, 0.005)
  kCheetah,  // qpos += U(-0.1, 0.1), qvel += 0.1 * N(0, 1)
};

// A site whose world z must stay above a height for the robot to stay healthy (NerveNet).
struct SiteHeightCheck {
  std::string site;
  double min_z = 0;
};

// How a step is scored and when an episode ends (facts.md 4.7). height = qpos[1] (rootz),
// angle = qpos[2] (rooty), x = qpos[0] (rootx).
struct TaskRules {
  // reward = (x_after - x_before) / dt + alive_bonus - ctrl_cost * sum(a^2)
  double alive_bonus = 1.0;
  double ctrl_cost = 1e-3;
  bool terminates = true;              // false: done is never set (the cheetahs)
  // Healthy while every enabled check holds; unset optionals are not checked.
  std::optional<double> min_height, max_height;  // exclusive bounds on qpos[1]
  std::optional<double> max_abs_angle;           // |qpos[2]| < this
  bool require_finite_bounded_state = false;     // finite, |qpos[2:]| and |qvel| < 100
  std::vector<SiteHeightCheck> site_heights;
  int max_episode_steps = 1000;        // TimeLimit: a timeout truncates, it does not terminate
};

// Limb-type one-hot: the first rule whose substring occurs in the body name sets that slot;
// no match gives the all-zero vector (the reference's behaviour for humanoid limbs).
struct LimbTypeRule {
  std::string substring;
  int slot = 0;
};

struct Morphology {
  std::string name;                    // "walker_7_main", or the file path for a custom MJCF
  Family family = Family::kCustom;
  std::string mjcf;                    // the complete MJCF document
  int type_slots = 4;                  // one-hot width: 4 (SMP) or 6 (NerveNet); features = 15 + slots
  std::vector<LimbTypeRule> limb_types;
  TaskRules rules;
  ResetNoise reset_noise = ResetNoise::kUniform;
  int frame_skip = 4;
  // Filled from the generated MJCF: bodies in XML pre-order, torso first, and their parents (-1
  // for the torso). The env checks these against what MuJoCo compiles.
  std::vector<std::string> limb_names;
  std::vector<int> parents;

  int features_per_limb() const { return 15 + type_slots; }
};

// The named morphology (one of the 38 SMP variants or the 5 NerveNet walkers), or nullopt.
std::optional<Morphology> find_morphology(const std::string& name);
// Every named morphology, in a stable order.
std::vector<std::string> morphology_names();

// A user's MJCF file: family rules guessed from nothing; walker-like generic rules unless
// `like` names a family to borrow rules and limb types from. Returns nullopt and sets `error`
// when the file cannot be read.
std::optional<Morphology> load_morphology_file(const std::string& path, std::string* error,
                                               std::optional<Family> like = std::nullopt);

// A name or a path: a path is anything containing '/' or ending in ".xml".
std::optional<Morphology> resolve_morphology(const std::string& name_or_path, std::string* error);

// Suites (facts.md 4.1): "walker++", "humanoid++", "cheetah++", "hopper++", "walker-humanoid++",
// "walker-humanoid-hopper++", "cheetah-walker-humanoid++", "cheetah-walker-humanoid-hopper++",
// "nervenet-walkers".
enum class Split { kTrain, kTest, kAll };
std::vector<std::string> suite_names();
// The suite's morphologies for a split; nullopt for an unknown suite.
std::optional<std::vector<std::string>> suite_morphologies(const std::string& suite, Split split);

}  // namespace amorph::sim
