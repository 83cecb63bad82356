// act_once POLICY N: the actions of POLICY for a robot of N limbs whose tokens are all zero, one
// per line, as `amorph act` prints them.
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "amorph/session.h"

int main(int argc, char** argv) {
  if (argc != 3) return 2;
  const int n = std::atoi(argv[2]);
  amorph::LoadResult r = amorph::Policy::load_file(argv[1]);
  if (!r.ok()) {
    std::fprintf(stderr, "%s\n", r.message.c_str());
    return 1;
  }
  amorph::SessionResult s = amorph::Session::create(r.policy, n);
  if (!s.ok()) return 1;
  std::vector<float> tokens(static_cast<size_t>(n) * r.policy->config().features_per_token, 0.0f);
  std::vector<float> actions(static_cast<size_t>(n));
  if (s.session->act(tokens.data(), n, actions.data()) != amorph::ActStatus::kOk) return 1;
  for (float a : actions) std::printf("%.9g\n", a);
  return 0;
}
