#include "mjcf_file.h"

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <regex>

#include "amorph/bounded_file.h"

namespace amorph::sim::detail {
namespace {

// The rendering settings the reference's body files include from its misc/ folder: skyboxes,
// materials, visual options. None of them changes the physics.
constexpr const char* kReferenceRenderingFiles[] = {
    "skybox.xml",      "skybox_white.xml", "visual.xml",         "visual_white.xml",
    "visual_copy.xml", "materials.xml",    "materials_white.xml"};

bool is_reference_rendering_file(const std::string& file) {
  const std::string base = std::filesystem::path(file).filename().string();
  for (const char* name : kReferenceRenderingFiles)
    if (base == name) return true;
  return false;
}

// Reads a regular file of at most kMaxMjcfBytes without blocking on a FIFO or reading a device.
bool read_bounded(const std::string& path, std::string* out, std::string* error) {
  BoundedRead r = read_bounded_file(path, kMaxMjcfBytes);
  if (!r.ok) {
    *error = r.error + (r.error.find("-byte limit") != std::string::npos ? " for an MJCF body" : "");
    return false;
  }
  *out = std::move(r.text);
  return true;
}

// The children of an included document's <mujoco> element.
bool mujoco_children(const std::string& text, std::string* inner) {
  static const std::regex open(R"(<mujoco(\s[^>]*)?>)");
  std::smatch m;
  if (!std::regex_search(text, m, open)) return false;
  const size_t begin = static_cast<size_t>(m.position(0) + m.length(0));
  const size_t end = text.rfind("</mujoco>");
  if (end == std::string::npos || end < begin) return false;
  *inner = text.substr(begin, end - begin);
  return true;
}

bool expand_includes(std::string& text, const std::filesystem::path& dir, int depth,
                     bool* dropped_materials, MjcfFile* out, std::string* error) {
  static const std::regex include(R"(<include\s+file\s*=\s*["']([^"']*)["']\s*/>)");
  std::string result;
  size_t last = 0;
  for (auto it = std::sregex_iterator(text.begin(), text.end(), include);
       it != std::sregex_iterator(); ++it) {
    const std::string file = (*it)[1].str();
    const std::filesystem::path target = dir / file;
    result += text.substr(last, static_cast<size_t>(it->position(0)) - last);
    last = static_cast<size_t>(it->position(0) + it->length(0));
    std::error_code ec;
    if (!std::filesystem::exists(target, ec)) {
      if (!is_reference_rendering_file(file)) {
        *error = "included file '" + file + "' not found (looked for " + target.string() + ")";
        return false;
      }
      out->rewritten = true;
      out->notes.push_back("left out <include file=\"" + file +
                           "\">: the reference's rendering settings, not shipped with its bodies");
      if (std::filesystem::path(file).filename().string().rfind("materials", 0) == 0)
        *dropped_materials = true;
      continue;
    }
    if (depth >= kMaxIncludeDepth) {
      *error =
          "includes nested deeper than " + std::to_string(kMaxIncludeDepth) + " at '" + file + "'";
      return false;
    }
    std::string included, why, inner;
    if (!read_bounded(target.string(), &included, &why)) {
      *error = "cannot read included file '" + target.string() + "': " + why;
      return false;
    }
    if (!mujoco_children(included, &inner)) {
      *error = "included file '" + target.string() + "' is not a <mujoco> document";
      return false;
    }
    if (!expand_includes(inner, target.parent_path(), depth + 1, dropped_materials, out, error))
      return false;
    result += inner;
    if (result.size() > kMaxMjcfBytes) {
      *error = "the document with its includes exceeds " + std::to_string(kMaxMjcfBytes) + " bytes";
      return false;
    }
  }
  result += text.substr(last);
  text = std::move(result);
  return true;
}

// The shortest decimal that reads back as `v` (0.065, not 0.065000000000000002).
std::string shortest(double v) {
  char buffer[40];
  for (int digits = 1; digits <= 17; ++digits) {
    std::snprintf(buffer, sizeof buffer, "%.*g", digits, v);
    if (std::strtod(buffer, nullptr) == v) break;
  }
  return buffer;
}

}  // namespace

int rewrite_quotients(std::string& text, std::vector<std::string>* notes) {
  // A number, '/', a number, standing alone between spaces of an attribute value.
  static const std::string numeral = R"((?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)";
  static const std::regex token(R"((^|\s)([-+]?)" + numeral + ")/(" + numeral + R"()(?=\s|$))");
  static const std::regex attribute(R"re((\w+)(\s*=\s*")([^"]*)")re");
  int rewritten = 0;
  std::string result;
  size_t last = 0;
  for (auto it = std::sregex_iterator(text.begin(), text.end(), attribute);
       it != std::sregex_iterator(); ++it) {
    std::string value = (*it)[3].str();
    if (value.find('/') == std::string::npos) continue;
    std::string new_value;
    size_t value_last = 0;
    int here = 0;
    for (auto t = std::sregex_iterator(value.begin(), value.end(), token);
         t != std::sregex_iterator(); ++t) {
      const double numerator = std::strtod((*t)[2].str().c_str(), nullptr);
      const double denominator = std::strtod((*t)[3].str().c_str(), nullptr);
      if (denominator == 0) continue;
      const std::string number = shortest(numerator / denominator);
      new_value += value.substr(value_last, static_cast<size_t>(t->position(0)) - value_last);
      new_value += (*t)[1].str() + number;
      value_last = static_cast<size_t>(t->position(0) + t->length(0));
      if (notes)
        notes->push_back("read " + (*it)[1].str() + "=\"" + value + "\": " + (*t)[2].str() + "/" +
                         (*t)[3].str() + " as " + number + " (MuJoCo 2.2 refuses a quotient)");
      ++here;
    }
    if (here == 0) continue;
    new_value += value.substr(value_last);
    result += text.substr(last, static_cast<size_t>(it->position(0)) - last);
    result += (*it)[1].str() + (*it)[2].str() + new_value + "\"";
    last = static_cast<size_t>(it->position(0) + it->length(0));
    rewritten += here;
  }
  if (rewritten == 0) return 0;
  result += text.substr(last);
  text = std::move(result);
  return rewritten;
}

bool read_mjcf_file(const std::string& path, MjcfFile* out, std::string* error) {
  MjcfFile file;
  if (!read_bounded(path, &file.text, error)) return false;
  bool dropped_materials = false;
  if (!expand_includes(file.text, std::filesystem::path(path).parent_path(), 0, &dropped_materials,
                       &file, error))
    return false;
  if (dropped_materials) {
    static const std::regex material(R"(\s+material\s*=\s*"[^"]*")");
    const std::string before = file.text;
    file.text = std::regex_replace(file.text, material, "");
    if (file.text != before)
      file.notes.push_back("left out the material=\"...\" references to the materials not loaded");
  }
  if (rewrite_quotients(file.text, &file.notes) > 0) file.rewritten = true;
  *out = std::move(file);
  return true;
}

}  // namespace amorph::sim::detail
