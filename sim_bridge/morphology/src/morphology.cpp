#include "amorph/sim/morphology.h"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "body_tree.h"
#include "families.h"
#include "mjcf_file.h"

namespace amorph::sim {
namespace {

// One line per named variant: the limbs it keeps (space-separated, empty = the full model) and
// the reference's per-variant changes to the family's height bounds.
struct VariantLine {
  std::string name;
  Family family;
  const char* limbs;
  std::optional<double> min_height = std::nullopt, max_height = std::nullopt;
  bool smp_flipped = false;
};

// The reference lowers the walkers' healthy band for short walkers (walker_{2,3}: by 0.26,
// walker_4: by 0.136; the same Python arithmetic here) and gives each hopper its own height.
const std::vector<VariantLine>& variant_lines() {
  static const std::vector<VariantLine> lines = [] {
    std::vector<VariantLine> v;
    const struct {
      int n;
      const char* limbs;
      double drop;
    } walkers[] = {{2, "left1", 0.26},
                   {3, "left1 right1", 0.26},
                   {4, "left1 left2 right1", 0.136},
                   {5, "left1 left2 right1 right2", 0},
                   {6, "left1 left2 left3 right1 right2", 0},
                   {7, "", 0}};
    for (const auto& w : walkers)
      for (const bool flipped : {false, true}) {
        VariantLine line{"walker_" + std::to_string(w.n) + (flipped ? "_flipped" : "_main"),
                         Family::kWalker, w.limbs};
        if (w.drop != 0) {
          line.min_height = 0.8 - w.drop;
          line.max_height = 2.0 - w.drop;
        }
        line.smp_flipped = flipped;
        v.push_back(line);
      }
    const VariantLine rest[] = {
        {"cheetah_2_back", Family::kCheetah, "bthigh"},
        {"cheetah_2_front", Family::kCheetah, "fthigh"},
        {"cheetah_3_back", Family::kCheetah, "bthigh bshin"},
        {"cheetah_3_balanced", Family::kCheetah, "bthigh fthigh"},
        {"cheetah_3_front", Family::kCheetah, "fthigh fshin"},
        {"cheetah_4_allback", Family::kCheetah, "bthigh bshin bfoot"},
        {"cheetah_4_allfront", Family::kCheetah, "fthigh fshin ffoot"},
        {"cheetah_4_back", Family::kCheetah, "bthigh bshin fthigh"},
        {"cheetah_4_front", Family::kCheetah, "bthigh fthigh fshin"},
        {"cheetah_5_back", Family::kCheetah, "bthigh bshin bfoot fthigh"},
        {"cheetah_5_balanced", Family::kCheetah, "bthigh bshin fthigh fshin"},
        {"cheetah_5_front", Family::kCheetah, "bthigh fthigh fshin ffoot"},
        {"cheetah_6_back", Family::kCheetah, "bthigh bshin bfoot fthigh fshin"},
        {"cheetah_6_front", Family::kCheetah, "bthigh bshin fthigh fshin ffoot"},
        {"cheetah_7_full", Family::kCheetah, ""},
        {"humanoid_2d_7_left_arm", Family::kHumanoid2d,
         "right_thigh right_shin left_thigh left_shin right_upper_arm right_lower_arm"},
        {"humanoid_2d_7_left_leg", Family::kHumanoid2d,
         "right_thigh right_shin right_upper_arm right_lower_arm left_upper_arm left_lower_arm"},
        {"humanoid_2d_7_lower_arms", Family::kHumanoid2d,
         "right_thigh right_shin left_thigh left_shin right_upper_arm left_upper_arm"},
        {"humanoid_2d_7_right_arm", Family::kHumanoid2d,
         "right_thigh right_shin left_thigh left_shin left_upper_arm left_lower_arm"},
        {"humanoid_2d_7_right_leg", Family::kHumanoid2d,
         "left_thigh left_shin right_upper_arm right_lower_arm left_upper_arm left_lower_arm"},
        {"humanoid_2d_8_left_knee", Family::kHumanoid2d,
         "right_thigh right_shin left_thigh right_upper_arm right_lower_arm left_upper_arm "
         "left_lower_arm"},
        {"humanoid_2d_8_right_knee", Family::kHumanoid2d,
         "right_thigh left_thigh left_shin right_upper_arm right_lower_arm left_upper_arm "
         "left_lower_arm"},
        {"humanoid_2d_9_full", Family::kHumanoid2d, ""},
        {"hopper_3", Family::kHopper, "thigh foot", 0.45},
        {"hopper_4", Family::kHopper, "thigh leg foot", 0.6},
        {"hopper_5", Family::kHopper, "thigh leg lower_leg foot", 0.95},
        {"nervenet_ostrich", Family::kNerveNetOstrich, ""},
        {"nervenet_halfcheetah", Family::kNerveNetHalfCheetah, ""},
        {"nervenet_fullcheetah", Family::kNerveNetFullCheetah, ""},
        {"nervenet_hopper", Family::kNerveNetHopper, ""},
        {"nervenet_halfhumanoid", Family::kNerveNetHalfHumanoid, ""},
    };
    v.insert(v.end(), std::begin(rest), std::end(rest));
    return v;
  }();
  return lines;
}

std::vector<std::string> split_words(const std::string& text, char separator) {
  std::vector<std::string> words;
  std::string word;
  std::istringstream in(text);
  while (std::getline(in, word, separator)) {
    word.erase(0, word.find_first_not_of(" \t"));
    word.erase(word.find_last_not_of(" \t") + 1);
    if (!word.empty()) words.push_back(word);
  }
  return words;
}

// The rules that come with a family, for a model whose MJCF is already in `m.mjcf`.
bool finish(Morphology& m, Family rules_of, std::string* error) {
  detail::BodyTree tree;
  if (!detail::scan_body_tree(m.mjcf, &tree, error)) return false;
  m.limb_names = std::move(tree.names);
  m.parents = std::move(tree.parents);
  const detail::FamilyDefinition& family = detail::family_definition(rules_of);
  m.type_slots = family.type_slots;
  m.limb_types = family.limb_types;
  m.intended_limb_types = family.intended_limb_types;
  m.rules = family.rules;
  m.reset_noise = family.reset_noise;
  m.frame_skip =
      4;  // every reference env, hard-coded in ModularEnv.__init__ (docs/reference.md §4.2)
  return true;
}

std::optional<Morphology> generate(const std::string& name, Family family,
                                   const std::vector<std::string>& limbs, std::string* error) {
  const detail::FamilyDefinition& definition = detail::family_definition(family);
  if (!definition.build) {
    *error = "the custom family has no generated model (load a file instead)";
    return std::nullopt;
  }
  detail::ModelSpec spec;
  if (!definition.build(limbs, &spec, error)) return std::nullopt;
  Morphology m;
  m.name = name;
  m.family = family;
  m.mjcf = detail::write_mjcf(spec, name);
  if (!finish(m, family, error)) return std::nullopt;
  m.rules_source = std::string("family ") + definition.name;
  return m;
}

size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] != b[j - 1])});
      diagonal = up;
    }
  }
  return row[b.size()];
}

struct Suite {
  const char* name;
  std::vector<std::string> train, test;
};

std::vector<std::string> concat(std::initializer_list<std::vector<std::string>> parts) {
  std::vector<std::string> all;
  for (const auto& p : parts) all.insert(all.end(), p.begin(), p.end());
  return all;
}

// docs/reference.md §4.1: train = the directories AM's scripts pass as --custom_xml, test = the
// files in AM's xmls/ that no training directory holds (its zero-shot set). Hoppers and NerveNet
// have none.
const std::vector<Suite>& suites() {
  static const std::vector<Suite> all = [] {
    const std::vector<std::string> walkers = {"walker_2_main", "walker_4_main", "walker_5_main",
                                              "walker_7_main"};
    const std::vector<std::string> walkers_test = {"walker_3_main", "walker_6_main"};
    const std::vector<std::string> humanoids = {
        "humanoid_2d_7_left_arm",  "humanoid_2d_7_lower_arms", "humanoid_2d_7_right_arm",
        "humanoid_2d_7_right_leg", "humanoid_2d_8_left_knee",  "humanoid_2d_9_full"};
    const std::vector<std::string> humanoids_test = {"humanoid_2d_7_left_leg",
                                                     "humanoid_2d_8_right_knee"};
    const std::vector<std::string> cheetahs = {
        "cheetah_2_back",     "cheetah_2_front",    "cheetah_3_back", "cheetah_3_front",
        "cheetah_4_allback",  "cheetah_4_allfront", "cheetah_4_back", "cheetah_4_front",
        "cheetah_5_balanced", "cheetah_5_front",    "cheetah_6_back", "cheetah_7_full"};
    const std::vector<std::string> cheetahs_test = {"cheetah_3_balanced", "cheetah_5_back",
                                                    "cheetah_6_front"};
    const std::vector<std::string> hoppers = {"hopper_3", "hopper_4", "hopper_5"};
    const std::vector<std::string> nervenet = {"nervenet_ostrich", "nervenet_halfcheetah",
                                               "nervenet_fullcheetah", "nervenet_hopper",
                                               "nervenet_halfhumanoid"};
    return std::vector<Suite>{
        {"walker++", walkers, walkers_test},
        {"humanoid++", humanoids, humanoids_test},
        {"cheetah++", cheetahs, cheetahs_test},
        {"hopper++", hoppers, {}},
        {"walker-humanoid++", concat({walkers, humanoids}), concat({walkers_test, humanoids_test})},
        {"walker-humanoid-hopper++", concat({walkers, humanoids, hoppers}),
         concat({walkers_test, humanoids_test})},
        {"cheetah-walker-humanoid++", concat({cheetahs, walkers, humanoids}),
         concat({cheetahs_test, walkers_test, humanoids_test})},
        {"cheetah-walker-humanoid-hopper++", concat({cheetahs, walkers, humanoids, hoppers}),
         concat({cheetahs_test, walkers_test, humanoids_test})},
        {"nervenet-walkers", nervenet, {}},
    };
  }();
  return all;
}

constexpr Family kAllFamilies[] = {Family::kWalker,
                                   Family::kCheetah,
                                   Family::kHumanoid2d,
                                   Family::kHopper,
                                   Family::kNerveNetOstrich,
                                   Family::kNerveNetHalfCheetah,
                                   Family::kNerveNetFullCheetah,
                                   Family::kNerveNetHopper,
                                   Family::kNerveNetHalfHumanoid,
                                   Family::kCustom};

}  // namespace

const char* to_string(Family family) { return detail::family_definition(family).name; }

std::optional<Family> family_from_string(const std::string& name) {
  for (Family f : kAllFamilies)
    if (name == to_string(f)) return f;
  return std::nullopt;
}

std::optional<Morphology> find_morphology(const std::string& name) {
  for (const VariantLine& line : variant_lines()) {
    if (name != line.name) continue;
    std::string error;
    std::optional<Morphology> m = generate(name, line.family, split_words(line.limbs, ' '), &error);
    if (!m) return std::nullopt;  // unreachable: the table is tested
    if (line.min_height) m->rules.min_height = line.min_height;
    if (line.max_height) m->rules.max_height = line.max_height;
    m->smp_flipped = line.smp_flipped;
    m->rules_source = name;
    return m;
  }
  return std::nullopt;
}

std::vector<std::string> morphology_names() {
  std::vector<std::string> names;
  for (const VariantLine& line : variant_lines()) names.push_back(line.name);
  return names;
}

std::string closest_morphology_name(const std::string& name) {
  std::string best;
  size_t best_distance = std::string::npos;
  for (const VariantLine& line : variant_lines()) {
    const size_t d = edit_distance(name, line.name);
    if (d < best_distance) {
      best_distance = d;
      best = line.name;
    }
  }
  return best;
}

std::optional<Morphology> make_morphology(Family family, const std::vector<std::string>& limbs,
                                          std::string* error) {
  std::string name = std::string(to_string(family)) + ":";
  for (size_t i = 0; i < limbs.size(); ++i) name += (i ? "," : "") + limbs[i];
  std::string why;
  std::optional<Morphology> m = generate(name, family, limbs, &why);
  if (!m && error) *error = "cannot make '" + name + "': " + why;
  return m;
}

std::vector<std::string> family_limbs(Family family) {
  return detail::family_definition(family).limbs;
}

namespace {

// The named morphology whose body tree (names and parents) is `m`'s, or nullopt.
std::optional<Morphology> same_tree(const std::string& name, const Morphology& m) {
  std::optional<Morphology> named = find_morphology(name);
  if (named && named->limb_names == m.limb_names && named->parents == m.parents) return named;
  return std::nullopt;
}

// A family whose full model has every limb of `m` (names only): its rules fit the file.
std::optional<Family> family_by_limbs(const Morphology& m) {
  for (Family f : kAllFamilies) {
    const std::vector<std::string>& limbs = detail::family_definition(f).limbs;
    if (limbs.empty() || m.limb_names.size() < 2 || m.limb_names[0] != "torso") continue;
    bool all = true;
    for (size_t i = 1; i < m.limb_names.size() && all; ++i)
      all = std::find(limbs.begin(), limbs.end(), m.limb_names[i]) != limbs.end();
    if (all) return f;
  }
  return std::nullopt;
}

// Takes the task of `named` (rules, limb types, noise, SMP's flip) for a file of its body.
void adopt_rules(Morphology& m, const Morphology& named, const std::string& why) {
  m.family = named.family;
  m.type_slots = named.type_slots;
  m.limb_types = named.limb_types;
  m.intended_limb_types = named.intended_limb_types;
  m.rules = named.rules;
  m.reset_noise = named.reset_noise;
  m.frame_skip = named.frame_skip;
  m.smp_flipped = named.smp_flipped;
  m.rules_source = named.name + " (" + why + ")";
}

}  // namespace

std::optional<Morphology> load_morphology_file(const std::string& path, std::string* error,
                                               std::optional<Family> like) {
  std::string why;
  auto failed = [&](const std::string& message) -> std::optional<Morphology> {
    if (error) *error = "cannot use MJCF file '" + path + "': " + message;
    return std::nullopt;
  };
  detail::MjcfFile file;
  if (!detail::read_mjcf_file(path, &file, &why)) return failed(why);
  Morphology m;
  m.name = path;
  m.family = like.value_or(Family::kCustom);
  m.mjcf = std::move(file.text);
  if (!file.rewritten) m.source_path = path;
  m.load_notes = std::move(file.notes);
  if (!finish(m, m.family, &why)) return failed(why);
  if (like) {
    m.rules_source = std::string("family ") + to_string(*like) + " (asked for)";
    return m;
  }
  // The task comes from, in order: the named morphology of the file's name when the body trees
  // agree; a named morphology of the same body tree; a family that has all its limbs; custom.
  const std::string stem = std::filesystem::path(path).stem().string();
  if (std::optional<Morphology> named = same_tree(stem, m)) {
    adopt_rules(m, *named, "file name");
    return m;
  }
  if (find_morphology(stem))
    m.load_notes.push_back("the file is named like '" + stem +
                           "' but its body tree differs, so that morphology's rules do not apply");
  for (const std::string& name : morphology_names())
    if (std::optional<Morphology> named = same_tree(name, m)) {
      adopt_rules(m, *named, "same body tree");
      return m;
    }
  if (std::optional<Family> family = family_by_limbs(m)) {
    if (!finish(m, *family, &why)) return failed(why);
    m.family = *family;
    m.rules_source = std::string("family ") + to_string(*family) + " (limb names)";
    return m;
  }
  m.rules_source = "custom (generic walker-like rules)";
  return m;
}

std::string loading_report(const Morphology& m) {
  // A file's rules_source always says why in parentheses; a named or one-line variant's does not.
  if (m.rules_source.find('(') == std::string::npos) return "";
  std::string report = m.name + ": task rules of " + m.rules_source + "\n";
  for (const std::string& note : m.load_notes) report += m.name + ": " + note + "\n";
  return report;
}

std::optional<Morphology> resolve_morphology(const std::string& name_or_path, std::string* error) {
  const std::string& s = name_or_path;
  const bool is_path = s.find('/') != std::string::npos ||
                       (s.size() >= 4 && s.compare(s.size() - 4, 4, ".xml") == 0);
  if (is_path) return load_morphology_file(s, error);
  if (const size_t colon = s.find(':'); colon != std::string::npos) {
    const std::string family_name = s.substr(0, colon);
    const std::optional<Family> family = family_from_string(family_name);
    if (!family || *family == Family::kCustom) {
      std::string valid;
      for (Family f : kAllFamilies)
        if (f != Family::kCustom) valid += std::string(valid.empty() ? "" : ", ") + to_string(f);
      if (error)
        *error = "unknown family '" + family_name + "' in '" + s + "' (families: " + valid + ")";
      return std::nullopt;
    }
    return make_morphology(*family, split_words(s.substr(colon + 1), ','), error);
  }
  if (std::optional<Morphology> m = find_morphology(s)) return m;
  if (error)
    *error = "unknown morphology '" + s + "'; did you mean '" + closest_morphology_name(s) +
             "'? ('amorph morphologies' lists them; a path to an MJCF file also works)";
  return std::nullopt;
}

int limb_type_slot(const std::vector<LimbTypeRule>& rules, const std::string& body_name) {
  for (const LimbTypeRule& r : rules)
    if (body_name.find(r.substring) != std::string::npos) return r.slot;
  return -1;
}

std::vector<std::string> suite_names() {
  std::vector<std::string> names;
  for (const Suite& s : suites()) names.push_back(s.name);
  return names;
}

std::optional<std::vector<std::string>> suite_morphologies(const std::string& suite, Split split) {
  for (const Suite& s : suites()) {
    if (suite != s.name) continue;
    switch (split) {
      case Split::kTrain:
        return s.train;
      case Split::kTest:
        return s.test;
      case Split::kAll:
        return concat({s.train, s.test});
    }
  }
  return std::nullopt;
}

}  // namespace amorph::sim
