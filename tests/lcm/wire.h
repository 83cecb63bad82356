// LCM messages as the bytes that go on the wire, for the tests: one encode for every message
// type, and an observation of random tokens. Allocates (test-side only, before any counter is
// armed); not for a hot path.
#pragma once

#include <cstdint>
#include <vector>

#include "amorph/node/messages.h"
#include "support/random_policy.h"

namespace amorph::testing {

// The message's encoding into a buffer of exactly its encoded size; empty if encode failed.
template <typename M>
std::vector<uint8_t> encode_message(const M& m) {
  std::vector<uint8_t> b(static_cast<size_t>(m.getEncodedSize()));
  if (m.encode(b.data(), 0, static_cast<int>(b.size())) != static_cast<int>(b.size())) b.clear();
  return b;
}

// Robot `robot`'s observation at step `seq`: n_limbs x features tokens drawn from `seed`.
inline std::vector<uint8_t> random_observation_bytes(int32_t robot, int64_t seq, int n_limbs,
                                                     int features, uint32_t seed) {
  amorph_lcm::observation_t m{};
  m.n_limbs = n_limbs;
  m.features_per_limb = features;
  m.n_tokens = n_limbs * features;
  m.tokens = random_tokens(n_limbs, features, seed);
  m.robot_id = robot;
  m.sequence = seq;
  return encode_message(m);
}

}  // namespace amorph::testing
