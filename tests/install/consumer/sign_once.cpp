// sign_once: a robot's side of the LCM messages from an installed amorph::node: the body hash of
// a 3-limb chain and a signed observation that verifies (prints "hash H verified 1").
#include <cstdio>
#include <vector>

#include "amorph/node/messages.h"

int main() {
  using namespace amorph::node;
  const std::vector<std::string> names = {"torso", "thigh", "leg"};
  const std::vector<int32_t> parents = {-1, 0, 1};
  const int64_t hash = morphology_hash(names, parents, 19);
  uint8_t key_bytes[kKeyBytes] = {7};
  auto key = MessageKey::from_bytes(key_bytes).key;
  amorph_lcm::observation_t o{};
  o.n_limbs = 3;
  o.features_per_limb = 19;
  o.n_tokens = 57;
  o.tokens.assign(57, 0.5f);
  o.incarnation = new_run_id();
  o.morphology_hash = hash;
  std::vector<uint8_t> bytes(static_cast<size_t>(o.getEncodedSize()));
  const int size = encode_message(o, bytes.data(), static_cast<int>(bytes.size()), key.get());
  std::printf("hash %lld verified %d\n", static_cast<long long>(hash),
              size > 0 && key->verify(bytes.data(), static_cast<size_t>(size)));
  return 0;
}
