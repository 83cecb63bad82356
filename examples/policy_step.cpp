// The smallest use of the runtime: load a policy file, make a session for up to 7 limbs, and
// compute one action per limb for one robot.
//
//   build/examples/policy_step build/demo/reference_actor.amorph
#include <cstdio>
#include <vector>

#include "amorph/session.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: policy_step POLICY_FILE\n");
    return 2;
  }
  // Start-up: load and verify (allocates), then size the scratch memory once.
  amorph::LoadResult loaded = amorph::Policy::load_file(argv[1]);
  if (!loaded.ok()) {
    std::fprintf(stderr, "cannot load: %s\n", loaded.message.c_str());
    return 1;
  }
  amorph::SessionResult made = amorph::Session::create(loaded.policy, /*max_limbs=*/7);
  if (!made.ok()) {
    std::fprintf(stderr, "cannot create a session: %s\n", made.message.c_str());
    return 1;
  }
  amorph::Session& session = *made.session;

  // The control loop: tokens in (n_limbs x features), actions out (n_limbs x outputs). No
  // allocation, locks or system calls in act().
  const int n_limbs = 7;
  const int features = loaded.policy->config().features_per_token;
  std::vector<float> tokens(static_cast<size_t>(n_limbs) * features);
  for (int limb = 0; limb < n_limbs; ++limb)  // any values; a real robot sends its limb tokens
    for (int f = 0; f < features; ++f) tokens[limb * features + f] = 0.1f * (limb - f % 3);
  std::vector<float> actions(n_limbs);
  amorph::ActStatus status = session.act(tokens.data(), n_limbs, actions.data());
  if (status != amorph::ActStatus::kOk) {
    std::fprintf(stderr, "act failed: %s\n", amorph::to_string(status));
    return 1;
  }
  for (int i = 0; i < n_limbs; ++i) std::printf("limb %d: %+.6f\n", i, actions[i]);
  return 0;
}
