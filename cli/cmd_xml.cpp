// amorph xml NAME [--summary]: the generated MJCF of a morphology (or a one-line variant such as
// "cheetah:bthigh,fthigh", or a user's file), to read, diff or load in a MuJoCo viewer.
#include <cstdio>
#include <string>

#include "amorph/sim/morphology.h"
#include "args.h"
#include "commands.h"

namespace amorph::cli {
namespace {

void print_summary(const sim::Morphology& m) {
  std::printf("name         %s\nfamily       %s\nlimbs        %zu\n", m.name.c_str(),
              sim::to_string(m.family), m.limb_names.size());
  if (!m.rules_source.empty()) std::printf("rules from   %s\n", m.rules_source.c_str());
  for (const std::string& note : m.load_notes) std::printf("file note    %s\n", note.c_str());
  std::printf("features     %d per limb (%d type slots)\nframe skip   %d\n", m.features_per_limb(),
              m.type_slots, m.frame_skip);
  const sim::TaskRules& r = m.rules;
  std::printf("reward       dx/dt + %g - %g * sum(a^2)\n", r.alive_bonus, r.ctrl_cost);
  if (!r.terminates) {
    std::printf("healthy      always (no termination)\n");
  } else {
    std::printf("healthy      while");
    if (r.min_height) std::printf(" height > %g", *r.min_height);
    if (r.max_height) std::printf(" height < %g", *r.max_height);
    if (r.max_abs_angle) std::printf(" |angle| < %g", *r.max_abs_angle);
    if (r.require_finite_bounded_state) std::printf(" state finite and |qpos[2:]|,|qvel| < 100");
    for (const sim::SiteHeightCheck& s : r.site_heights)
      std::printf(" site '%s' z > %g", s.site.c_str(), s.min_z);
    std::printf("\n");
  }
  std::printf("time limit   %d steps\nreset noise  %s\n", r.max_episode_steps,
              m.reset_noise == sim::ResetNoise::kCheetah ? "qpos U(-0.1,0.1), qvel 0.1*N(0,1)"
                                                         : "qpos, qvel U(-0.005,0.005)");
  std::printf("\n  #  limb                parent  type slot\n");
  for (size_t i = 0; i < m.limb_names.size(); ++i) {
    const int slot = sim::limb_type_slot(m.limb_types, m.limb_names[i]);
    std::printf("%3zu  %-18s %7d  %s\n", i, m.limb_names[i].c_str(), m.parents[i],
                slot < 0 ? "none (all-zero)" : std::to_string(slot).c_str());
  }
}

}  // namespace

int run_xml(int argc, char** argv) {
  ArgParser args("amorph xml",
                 "Print the MJCF of a morphology: a name from 'amorph morphologies', a one-line "
                 "variant FAMILY:LIMB,LIMB,... (e.g. cheetah:bthigh,fthigh), or a path to an "
                 "MJCF file.");
  args.positional("NAME", "morphology name, FAMILY:LIMBS line, or MJCF path");
  args.flag("--summary", "print limbs, parents, limb types and task rules instead of the MJCF");
  if (!args.parse(argc, argv)) return args.exit_code();
  std::string error;
  std::optional<sim::Morphology> m = sim::resolve_morphology(args.positional_value(0), &error);
  if (!m) {
    std::fprintf(stderr, "amorph xml: %s\n", error.c_str());
    return 1;
  }
  if (args.set("--summary"))
    print_summary(*m);
  else
    std::fputs(m->mjcf.c_str(), stdout);
  return 0;
}

}  // namespace amorph::cli
