// One robot in MuJoCo as amorph sees it: pick a morphology by name, make an Env, read the limb
// tokens, step it with one action per limb, read the reward.
//
//   build/examples/env_step [walker_7_main]
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "amorph/sim/env.h"
#include "amorph/sim/morphology.h"

int main(int argc, char** argv) {
  const std::string name = argc > 1 ? argv[1] : "walker_7_main";
  std::string error;
  std::optional<amorph::sim::Morphology> morphology =
      amorph::sim::resolve_morphology(name, &error);  // a name, "FAMILY:LIMBS", or an MJCF path
  if (!morphology) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 1;
  }
  amorph::sim::EnvResult made = amorph::sim::Env::create(*morphology, /*seed=*/1);
  if (!made.ok()) {
    std::fprintf(stderr, "%s\n", made.error.c_str());
    return 1;
  }
  amorph::sim::Env& env = *made.env;
  const int limbs = env.limbs(), features = env.features_per_limb();
  std::printf("%s: %d limbs, %d features per limb, dt %.3f s\n", name.c_str(), limbs, features,
              env.dt());
  for (int i = 0; i < limbs; ++i)
    std::printf("  limb %d %-12s parent %d\n", i, env.limb_names()[i].c_str(), env.parents()[i]);

  std::vector<float> tokens(static_cast<size_t>(limbs) * features);  // (limbs x features)
  std::vector<float> actions(limbs);                                 // one per limb, torso's ignored
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
  env.reset();
  double episode_return = 0;
  for (int step = 0; step < 100; ++step) {
    env.observe(tokens.data());
    for (float& a : actions) a = uniform(rng);  // a policy would map tokens to actions here
    amorph::sim::StepResult r = env.step(actions.data());
    episode_return += r.reward;
    if (r.done()) {
      std::printf("episode ended after %d steps (%s), return %.1f\n", step + 1,
                  r.terminated ? "terminated" : "time limit", episode_return);
      env.reset();
      episode_return = 0;
    }
  }
  env.observe(tokens.data());
  std::printf("torso token: x %.3f (relative), z %.3f, vx %.3f\n", tokens[0], tokens[2], tokens[3]);
  return 0;
}
