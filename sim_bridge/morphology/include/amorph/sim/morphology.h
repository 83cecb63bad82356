// Morphologies: the paper's robot bodies as generated MJCF, with the rules of their task.
//
// What it is for: one place that knows every body amorph can simulate: the parametric families
// (walker, cheetah, humanoid_2d, hopper, the five NerveNet walkers), their named variants (which
// limbs a variant keeps is one line of configuration), the suites with the paper's training and
// zero-shot test lists, and per variant the reward / termination / reset rules and the limb-type
// vocabulary of its tokens (docs/reference.md §3 and §4). docs/morphologies.md
// lists the families, their limbs, the suites, and where we had to choose what the reference leaves
// open.
//
// Ownership: every function returns values (a Morphology owns its MJCF text); nothing refers to
// internal storage.
// Cost: generating a morphology builds a string (allocates, tens of microseconds). Not real-time;
// thread-safe (no shared mutable state). No MuJoCo dependency: the env part compiles the MJCF.
// Failure: lookups return nullopt; the functions that take `error` set it to a message that names
// what is wrong (the unknown limb and the valid ones, the unreadable path and why).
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

// "walker", "cheetah", "humanoid_2d", "hopper", "nervenet_ostrich", ..., "custom".
const char* to_string(Family family);
std::optional<Family> family_from_string(const std::string& name);

// Noise added to the initial state at every reset (docs/reference.md §3.2).
enum class ResetNoise {
  kUniform,  // qpos += U(-0.005, 0.005), qvel += U(-0.005, 0.005)
  kCheetah,  // qpos += U(-0.1, 0.1), qvel += 0.1 * N(0, 1)
};

// A site whose world z must stay above a height for the robot to stay healthy (NerveNet).
struct SiteHeightCheck {
  std::string site;
  double min_z = 0;  // [m], exclusive
};

// How a step is scored and when an episode ends (docs/reference.md §4.7).
// height = qpos[1] (rootz), angle = qpos[2] (rooty), x = qpos[0] (rootx).
struct TaskRules {
  // reward = (x_after - x_before) / dt + alive_bonus - ctrl_cost * sum(a^2)
  double alive_bonus = 1.0;
  double ctrl_cost = 1e-3;
  bool terminates = true;  // false: done is never set (the cheetahs)
  // Healthy while every enabled check holds; unset optionals are not checked.
  std::optional<double> min_height, max_height;  // exclusive bounds on qpos[1] [m]
  std::optional<double> max_abs_angle;           // |qpos[2]| < this [rad]
  bool require_finite_bounded_state = false;     // finite, |qpos[2:]| and |qvel| < 100
  std::vector<SiteHeightCheck> site_heights;
  int max_episode_steps = 1000;  // TimeLimit: a timeout truncates, it does not terminate
};

// Limb-type one-hot: the first rule whose substring occurs in the body name sets that slot;
// no match gives the all-zero vector (the reference's behaviour for humanoid limbs).
struct LimbTypeRule {
  std::string substring;
  int slot = 0;
};

struct Morphology {
  std::string name;  // "walker_7_main", the file path, or "walker:left1,right1"
  Family family = Family::kCustom;
  std::string mjcf;         // the complete MJCF document
  std::string source_path;  // a user's file: compile from here so relative
                            // <include>s and meshes resolve; empty when generated
  int type_slots = 4;       // one-hot width: 4 (SMP) or 6 (NerveNet); features = 15 + slots
  std::vector<LimbTypeRule> limb_types;  // the reference's rules, quirks included
  // What the reference's rules meant where they match no body (humanoid_2d: the joint names it
  // tests are mapped to the bodies that carry them; NerveNet cheetahs: leg_k and headbody).
  // Empty when limb_types already work. For EnvOptions::fixed_humanoid_limb_types.
  std::vector<LimbTypeRule> intended_limb_types;
  TaskRules rules;
  ResetNoise reset_noise = ResetNoise::kUniform;
  int frame_skip = 4;
  // SMP treats walker_*_flipped specially (parents[0] = -2: the root's child-slot order is
  // reversed, docs/reference.md §3.4); its MJCF is the main variant's, so only this flag tells them
  // apart.
  bool smp_flipped = false;
  // Filled from the generated MJCF: bodies in XML pre-order, torso first, and their parents (-1
  // for the torso). The env checks these against what MuJoCo compiles.
  std::vector<std::string> limb_names;
  std::vector<int> parents;
  // Where the task rules came from: "walker_7_main", "walker_7_main (file name)", "family
  // cheetah (limb names)", "custom (generic walker-like rules)", ...
  std::string rules_source;
  // A file's tolerances, one line each (an include left out, "0.13/2" read as 0.065); else empty.
  std::vector<std::string> load_notes;

  int features_per_limb() const { return 15 + type_slots; }
};

// The named morphology (one of the 38 SMP variants or the 5 NerveNet walkers), or nullopt.
std::optional<Morphology> find_morphology(const std::string& name);
// Every named morphology, in a stable order (walkers, cheetahs, humanoids, hoppers, NerveNet).
std::vector<std::string> morphology_names();
// The named morphology closest to `name` by edit distance, for "did you mean" messages.
std::string closest_morphology_name(const std::string& name);

// A new variant from one line of configuration: the family's full model keeping only `limbs`
// (any order, the torso always kept); for the hopper family `limbs` is the leg chain from the hip
// down: "thigh", any shank segments, "foot". Task rules are the family's full-model ones (the
// reference's lowered thresholds belong to its named variants). Fails with a message naming the
// unknown limb and the valid ones, or the kept limb whose parent is missing.
std::optional<Morphology> make_morphology(Family family, const std::vector<std::string>& limbs,
                                          std::string* error);
// The limbs of a family's full model, pre-order, torso excluded (hopper: hopper_4's chain).
std::vector<std::string> family_limbs(Family family);

// A user's MJCF file, or one of the reference's as it ships (its missing rendering includes left
// out, "0.13/2" read as 0.065: docs/morphologies.md). The task rules are `like`'s family's when
// given; else the named morphology's whose name the file has (when the body trees agree), else
// that of a named morphology with the same body tree, else a family that has all its limbs, else
// generic walker-like ones; rules_source says which, load_notes what was tolerated. Returns
// nullopt and sets `error` when the file is not a readable regular file of at most 16 MiB, an
// include is missing, or its body tree is unusable (no single torso, unnamed bodies).
std::optional<Morphology> load_morphology_file(const std::string& path, std::string* error,
                                               std::optional<Family> like = std::nullopt);

// For a morphology loaded from a file: where its task rules came from, then each tolerance the
// loader applied, one line each, every line ending in '\n'; "" for a named or generated one.
std::string loading_report(const Morphology& m);

// A name, a path, or a one-line variant: a path is anything containing '/' or ending in ".xml";
// "FAMILY:LIMB,LIMB,..." (e.g. "cheetah:bthigh,fthigh,fshin") is make_morphology's line.
// An unknown name's error carries a "did you mean" suggestion.
std::optional<Morphology> resolve_morphology(const std::string& name_or_path, std::string* error);

// The slot the rules give `body_name` (first matching substring), or -1 for the all-zero type.
int limb_type_slot(const std::vector<LimbTypeRule>& rules, const std::string& body_name);

// Suites (docs/reference.md §4.1): "walker++", "humanoid++", "cheetah++", "hopper++",
// "walker-humanoid++", "walker-humanoid-hopper++", "cheetah-walker-humanoid++",
// "cheetah-walker-humanoid-hopper++", "nervenet-walkers". Train = AM's training directories, test =
// AM's held-out files.
enum class Split { kTrain, kTest, kAll };
std::vector<std::string> suite_names();
// The suite's morphologies for a split (kAll: train then test); nullopt for an unknown suite.
std::optional<std::vector<std::string>> suite_morphologies(const std::string& suite, Split split);

}  // namespace amorph::sim
