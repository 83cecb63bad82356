// LCM messages as the bytes that go on the wire, for the tests: one encode for every message
// type, and an observation of random tokens. Allocates (test-side only, before any counter is
// armed); not for a hot path.
#pragma once

#include <gtest/gtest.h>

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

// With a key: the message encoded and signed (node::encode_message).
template <typename M>
std::vector<uint8_t> encode_message(const M& m, const node::MessageKey* key) {
  std::vector<uint8_t> b(static_cast<size_t>(m.getEncodedSize()));
  if (node::encode_message(m, b.data(), static_cast<int>(b.size()), key) !=
      static_cast<int>(b.size()))
    b.clear();
  return b;
}

// A test robot's body: a chain of n_limbs limbs ("limb0" the torso, each the next's parent) with
// F features per limb, announced under `incarnation`.
// The announcement of a body of this tree (parents in pre-order), limbs named limb0, limb1, ...
inline amorph_lcm::morphology_t tree_announcement(int32_t robot, const std::vector<int>& parents,
                                                  int F, int64_t incarnation,
                                                  const std::string& name = "tree") {
  amorph_lcm::morphology_t m{};
  m.n_limbs = static_cast<int>(parents.size());
  m.robot_id = robot;
  m.features_per_limb = F;
  m.incarnation = incarnation;
  m.name = name;
  for (size_t i = 0; i < parents.size(); ++i) {
    m.limb_names.push_back("limb" + std::to_string(i));
    m.parents.push_back(parents[i]);
  }
  m.morphology_hash = node::morphology_hash(m.limb_names, m.parents, F);
  return m;
}

inline amorph_lcm::morphology_t chain_announcement(int32_t robot, int n_limbs, int F,
                                                   int64_t incarnation) {
  std::vector<int> chain;
  for (int i = 0; i < n_limbs; ++i) chain.push_back(i - 1);
  return tree_announcement(robot, chain, F, incarnation, "chain_" + std::to_string(n_limbs));
}

// The observation of the announced robot `a` at step `seq` with these tokens (n_limbs x F).
inline amorph_lcm::observation_t observation_of(const amorph_lcm::morphology_t& a, int64_t seq,
                                                const std::vector<float>& tokens) {
  amorph_lcm::observation_t m{};
  m.n_limbs = a.n_limbs;
  m.features_per_limb = a.features_per_limb;
  m.n_tokens = a.n_limbs * a.features_per_limb;
  m.tokens = tokens;
  m.robot_id = a.robot_id;
  m.incarnation = a.incarnation;
  m.sequence = seq;
  m.morphology_hash = a.morphology_hash;
  return m;
}

// For tests that drive an ObservationReceiver directly: announces `robot` to it as a chain of
// n_limbs limbs under `incarnation` (a robot whose body changes is a new incarnation), expecting
// the announcement to be taken, and returns the signed (with a key) bytes of its observation at
// `seq` with these tokens. Allocates: call it before any allocation counter is armed.
template <typename Receiver>
std::vector<uint8_t> announce_to(Receiver& receiver, int32_t robot, int n_limbs, int F,
                                 int64_t incarnation, int64_t seq, const std::vector<float>& tokens,
                                 const node::MessageKey* key = nullptr) {
  const auto body = chain_announcement(robot, n_limbs, F, incarnation);
  const auto a = encode_message(body, key);
  EXPECT_EQ(receiver.on_morphology(a.data(), a.size(), seq), node::Drop::kNone);
  return encode_message(observation_of(body, seq, tokens), key);
}

// Robot `robot`'s observation at step `seq`: n_limbs x features tokens drawn from `seed`, as the
// chain body announced by chain_announcement(robot, n_limbs, features, incarnation).
inline std::vector<uint8_t> random_observation_bytes(int32_t robot, int64_t seq, int n_limbs,
                                                     int features, uint32_t seed,
                                                     int64_t incarnation = 1) {
  return encode_message(
      observation_of(chain_announcement(robot, n_limbs, features, incarnation), seq,
                     random_tokens(n_limbs, features, seed)));
}

}  // namespace amorph::testing
