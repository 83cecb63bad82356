#include "amorph/sim/morphology.h"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "body_tree.h"
#include "families.h"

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
  m.type_slots = detail::family_type_slots(rules_of);
  m.limb_types = detail::family_limb_types(rules_of);
  m.intended_limb_types = detail::family_intended_limb_types(rules_of);
  m.rules = detail::family_rules(rules_of);
  m.reset_noise = detail::family_reset_noise(rules_of);
  m.frame_skip = 4;  // every reference env, hard-coded in ModularEnv.__init__ (facts.md 4.2)
  return true;
}

std::optional<Morphology> generate(const std::string& name, Family family,
                                   const std::vector<std::string>& limbs, std::string* error) {
  detail::ModelSpec spec;
  if (!detail::build_model(family, limbs, &spec, error)) return std::nullopt;
  Morphology m;
  m.name = name;
  m.family = family;
  m.mjcf = detail::write_mjcf(spec, name);
  if (!finish(m, family, error)) return std::nullopt;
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

// facts.md 4.1: train = the directories AM's scripts pass as --custom_xml, test = the files in
// AM's xmls/ that no training directory holds (its zero-shot set). Hoppers and NerveNet have none.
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

const char* to_string(Family family) {
  switch (family) {
    case Family::kWalker: return "walker";
    case Family::kCheetah: return "cheetah";
    case Family::kHumanoid2d: return "humanoid_2d";
    case Family::kHopper: return "hopper";
    case Family::kNerveNetOstrich: return "nervenet_ostrich";
    case Family::kNerveNetHalfCheetah: return "nervenet_halfcheetah";
    case Family::kNerveNetFullCheetah: return "nervenet_fullcheetah";
    case Family::kNerveNetHopper: return "nervenet_hopper";
    case Family::kNerveNetHalfHumanoid: return "nervenet_halfhumanoid";
    case Family::kCustom: return "custom";
  }
  return "unknown";
}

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

std::vector<std::string> family_limbs(Family family) { return detail::full_model_limbs(family); }

std::optional<Morphology> load_morphology_file(const std::string& path, std::string* error,
                                               std::optional<Family> like) {
  std::string why;
  auto failed = [&](const std::string& message) -> std::optional<Morphology> {
    if (error) *error = "cannot use MJCF file '" + path + "': " + message;
    return std::nullopt;
  };
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return failed("it is a directory");
  std::ifstream in(path, std::ios::binary);
  if (!in) return failed(std::strerror(errno));
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return failed("read error");
  Morphology m;
  m.name = path;
  m.family = like.value_or(Family::kCustom);
  m.mjcf = text.str();
  m.source_path = path;
  if (!finish(m, m.family, &why)) return failed(why);
  return m;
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
      case Split::kTrain: return s.train;
      case Split::kTest: return s.test;
      case Split::kAll: return concat({s.train, s.test});
    }
  }
  return std::nullopt;
}

}  // namespace amorph::sim
