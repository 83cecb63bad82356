// The figures of a compiled MuJoCo model, to hold two models against each other without either
// one's source: every physics array of mjModel (MuJoCo's own list, MJMODEL_POINTERS in
// mjxmacro.h, less the arrays that only rendering reads), the model sizes and options, the names
// of bodies, joints, geoms, sites and actuators, and a trajectory: qpos after 100, 200 and 300
// control steps (4 substeps each, as every env runs) from qpos0 under fixed actions.
//
// Text form, one figure a line: "<key> <count> <value> ..." with numbers in %.17g (exact doubles)
// and names as words. tests/data/reference_bodies/*.figures hold the reference files' figures;
// tests/sim_bridge/model_figures_main.cpp writes them (tests/README.md says how).
// Test support only; allocates freely.
#pragma once

#include <mujoco/mjxmacro.h>
#include <mujoco/mujoco.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

namespace amorph::test {

struct ModelFigures {
  std::map<std::string, std::vector<double>> numbers;
  std::map<std::string, std::vector<std::string>> names;
};

constexpr int kFigureControlSteps = 300;  // control steps of the trajectory
constexpr int kFigureRecordEvery = 100;   // qpos is recorded every this many steps
constexpr int kFigureSubsteps = 4;        // mj_step calls per control step (frame skip)

// The fixed action of actuator `i` at control step `t`: a sweep over each control range.
inline double figure_action(int i, int t) { return 0.9 * std::sin(0.1 * t + 0.7 * i); }

// Rendering-only arrays: materials, textures, cameras, lights, skins, colours, name tables.
inline bool rendering_only(const char* name) {
  static const char* const kPrefixes[] = {"cam_", "light_", "mat_", "tex_", "skin_", "name_"};
  for (const char* p : kPrefixes)
    if (std::strncmp(name, p, std::strlen(p)) == 0) return true;
  static const char* const kNames[] = {"names",     "geom_matid",   "geom_rgba",  "site_matid",
                                       "site_rgba", "tendon_matid", "tendon_rgba"};
  for (const char* n : kNames)
    if (std::strcmp(name, n) == 0) return true;
  return false;
}

inline ModelFigures model_figures(const mjModel* m) {
  ModelFigures f;
#define AMORPH_SIZE(n) f.numbers["size_" #n] = {static_cast<double>(m->n)};
  AMORPH_SIZE(nq)
  AMORPH_SIZE(nv) AMORPH_SIZE(nu) AMORPH_SIZE(na) AMORPH_SIZE(nbody) AMORPH_SIZE(njnt)
      AMORPH_SIZE(ngeom) AMORPH_SIZE(nsite) AMORPH_SIZE(neq) AMORPH_SIZE(ntendon)
          AMORPH_SIZE(nsensor) AMORPH_SIZE(npair) AMORPH_SIZE(nexclude) AMORPH_SIZE(nmesh)
              AMORPH_SIZE(nhfield)
#undef AMORPH_SIZE
#define X(type, name) f.numbers["opt_" #name] = {static_cast<double>(m->opt.name)};
                  MJOPTION_FLOATS MJOPTION_INTS
#undef X
#define X(name, n) \
  for (int k = 0; k < n; ++k) f.numbers["opt_" #name].push_back(m->opt.name[k]);
                      MJOPTION_VECTORS
#undef X
                      MJMODEL_POINTERS_PREAMBLE(m)
#define X(type, name, nr, nc)                                                      \
  if (!rendering_only(#name)) {                                                    \
    std::vector<double>& v = f.numbers[#name];                                     \
    const long count = static_cast<long>(m->nr) * static_cast<long>(nc);           \
    for (long k = 0; k < count; ++k) v.push_back(static_cast<double>(m->name[k])); \
  }
                          MJMODEL_POINTERS
#undef X
      const struct {
    const char* key;
    mjtObj type;
    int count;
  } kinds[] = {{"body_names", mjOBJ_BODY, m->nbody},
               {"joint_names", mjOBJ_JOINT, m->njnt},
               {"geom_names", mjOBJ_GEOM, m->ngeom},
               {"site_names", mjOBJ_SITE, m->nsite},
               {"actuator_names", mjOBJ_ACTUATOR, m->nu}};
  for (const auto& kind : kinds)
    for (int i = 0; i < kind.count; ++i) {
      const char* n = mj_id2name(m, kind.type, i);
      f.names[kind.key].push_back(n && *n ? n : "-");
    }
  std::unique_ptr<mjData, void (*)(mjData*)> d(mj_makeData(m), mj_deleteData);
  for (int t = 1; t <= kFigureControlSteps; ++t) {
    for (int i = 0; i < m->nu; ++i) d->ctrl[i] = figure_action(i, t);
    for (int s = 0; s < kFigureSubsteps; ++s) mj_step(m, d.get());
    if (t % kFigureRecordEvery == 0) {
      std::vector<double>& v = f.numbers["trajectory_qpos_" + std::to_string(t)];
      v.assign(d->qpos, d->qpos + m->nq);
    }
  }
  return f;
}

inline std::string figures_text(const ModelFigures& f) {
  std::string out;
  char buffer[40];
  for (const auto& [key, values] : f.numbers) {
    out += key + " " + std::to_string(values.size());
    for (double v : values) {
      std::snprintf(buffer, sizeof buffer, " %.17g", v);
      out += buffer;
    }
    out += '\n';
  }
  for (const auto& [key, words] : f.names) {
    out += key + " " + std::to_string(words.size());
    for (const std::string& w : words) out += " " + w;
    out += '\n';
  }
  return out;
}

inline bool parse_figures(const std::string& text, ModelFigures* out, std::string* error) {
  std::istringstream lines(text);
  std::string line;
  int number = 0;
  while (std::getline(lines, line)) {
    ++number;
    if (line.empty()) continue;
    std::istringstream in(line);
    std::string key;
    size_t count = 0;
    if (!(in >> key >> count)) {
      *error = "line " + std::to_string(number) + ": expected '<key> <count> ...'";
      return false;
    }
    const bool is_names = key.size() > 6 && key.compare(key.size() - 6, 6, "_names") == 0;
    for (size_t k = 0; k < count; ++k) {
      std::string word;
      if (!(in >> word)) {
        *error = "line " + std::to_string(number) + " (" + key + "): fewer than " +
                 std::to_string(count) + " values";
        return false;
      }
      if (is_names) {
        out->names[key].push_back(word);
      } else {
        out->numbers[key].push_back(std::strtod(word.c_str(), nullptr));
      }
    }
    if (count == 0 && !is_names) out->numbers[key];
  }
  return true;
}

// Every difference between `expected` and `actual`, one line each ("" when they agree): a
// missing or extra key, a different count, a name, or a number off by more than `relative` of
// the larger magnitude (with 1e-300 for zeros).
inline std::string compare_figures(const ModelFigures& expected, const ModelFigures& actual,
                                   double relative) {
  std::ostringstream diff;
  for (const auto& [key, want] : expected.numbers) {
    auto it = actual.numbers.find(key);
    if (it == actual.numbers.end()) {
      diff << key << ": missing\n";
      continue;
    }
    const std::vector<double>& got = it->second;
    if (got.size() != want.size()) {
      diff << key << ": " << got.size() << " values, expected " << want.size() << "\n";
      continue;
    }
    for (size_t k = 0; k < want.size(); ++k) {
      const double scale = std::fmax(std::fabs(want[k]), std::fabs(got[k]));
      if (!(std::fabs(want[k] - got[k]) <= relative * scale + 1e-300)) {
        diff.precision(17);
        diff << key << "[" << k << "]: " << got[k] << ", expected " << want[k] << "\n";
      }
    }
  }
  for (const auto& [key, want] : expected.names) {
    auto it = actual.names.find(key);
    if (it == actual.names.end() || it->second != want) {
      diff << key << ":";
      if (it != actual.names.end())
        for (const std::string& w : it->second) diff << " " << w;
      diff << ", expected";
      for (const std::string& w : want) diff << " " << w;
      diff << "\n";
    }
  }
  for (const auto& [key, values] : actual.numbers)
    if (!expected.numbers.count(key)) diff << key << ": not in the expected figures\n";
  return diff.str();
}

}  // namespace amorph::test
