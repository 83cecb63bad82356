// model_figures: writes the compiled figures (tests/support/model_figures.h) of MJCF bodies.
//
//   model_figures NAME_OR_PATH...             figures of each on standard output
//   model_figures --out DIR NAME_OR_PATH...   DIR/<name>.figures per body (<name>: the morphology
//                                             name, or a file's name without ".xml")
//
// tests/data/reference_bodies/ was written with --out from the reference's own files
// (tests/README.md, "The reference bodies"); bodies are loaded as `amorph --env` loads them.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "amorph/sim/env.h"
#include "amorph/sim/morphology.h"
#include "support/model_figures.h"

int main(int argc, char** argv) {
  std::string out_dir;
  int first = 1;
  if (argc > 2 && std::string(argv[1]) == "--out") {
    out_dir = argv[2];
    first = 3;
  }
  if (first >= argc || std::string(argv[1]) == "--help") {
    std::fprintf(stderr, "usage: model_figures [--out DIR] NAME_OR_PATH...\n");
    return 2;
  }
  for (int i = first; i < argc; ++i) {
    std::string error;
    const std::optional<amorph::sim::Morphology> m =
        amorph::sim::resolve_morphology(argv[i], &error);
    if (!m) {
      std::fprintf(stderr, "model_figures: %s\n", error.c_str());
      return 1;
    }
    amorph::sim::EnvResult env = amorph::sim::Env::create(*m, 1);
    if (!env.ok()) {
      std::fprintf(stderr, "model_figures: %s: %s\n", argv[i], env.error.c_str());
      return 1;
    }
    const std::string text =
        amorph::test::figures_text(amorph::test::model_figures(env.env->model()));
    if (out_dir.empty()) {
      std::fputs(text.c_str(), stdout);
      continue;
    }
    const std::string name = std::filesystem::path(argv[i]).stem().string();
    std::ofstream(std::filesystem::path(out_dir) / (name + ".figures")) << text;
  }
  return 0;
}
