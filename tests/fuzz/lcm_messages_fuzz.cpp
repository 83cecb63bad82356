// Fuzzes the LCM receivers' decoders: observation, action and announcement bytes from the
// network, without a key and with one (the MAC check sits between the shape checks and the
// decoder). Any bytes give a decoded message or one drop reason, never a crash or a read outside
// the buffer (AddressSanitizer, UBSan); a decoded message keeps the limits it was checked for.
// The first byte picks the decoder: 0..2 without a key, 3..5 with kFuzzKey (the seeds of kinds
// 3..5 are signed with it, so that mutations start from messages that verify).
#include <cstdint>
#include <cstdlib>

#include "amorph/node/messages.h"

namespace {
constexpr uint8_t kFuzzKey[amorph::node::kKeyBytes] = {'a', 'm', 'o', 'r', 'p', 'h', '-',
                                                       'f', 'u', 'z', 'z'};
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace amorph::node;
  if (size < 1) return 0;
  const uint8_t kind = data[0] % 6;
  const uint8_t* bytes = data + 1;
  const size_t n = size - 1;
  static amorph_lcm::observation_t observation;
  static amorph_lcm::action_t action;
  static std::shared_ptr<const MessageKey> key;
  if (!key) {
    reserve_observation(&observation, 64 * 19);
    reserve_action(&action, 64);
    key = MessageKey::from_bytes(kFuzzKey).key;
    if (!key) std::abort();
  }
  const MessageKey* k = kind >= 3 ? key.get() : nullptr;
  switch (kind % 3) {
    case 0: {
      const ObservationLimits limits{19, 64};
      if (decode_observation(bytes, n, limits, &observation, k) == Drop::kNone &&
          (observation.n_limbs < 1 || observation.n_limbs > 64 ||
           observation.tokens.size() != static_cast<size_t>(observation.n_limbs) * 19 ||
           (k && !k->verify(bytes, n))))
        std::abort();
      break;
    }
    case 1:
      if (decode_action(bytes, n, 64, &action, k) == Drop::kNone &&
          (action.n_limbs < 1 || action.n_limbs > 64 || (k && !k->verify(bytes, n))))
        std::abort();
      break;
    default: {
      amorph_lcm::morphology_t morphology;
      if (decode_morphology(bytes, n, &morphology, k) == Drop::kNone &&
          (morphology.incarnation == 0 || (k && !k->verify(bytes, n))))
        std::abort();
    }
  }
  return 0;
}
