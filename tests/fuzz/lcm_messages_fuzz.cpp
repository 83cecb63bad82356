// Fuzzes the LCM receivers' decoders: observation, action and announcement bytes from the
// network. Any bytes give a decoded message or one drop reason, never a crash or a read outside
// the buffer (AddressSanitizer, UBSan); a decoded message keeps the limits it was checked for.
#include <cstdint>
#include <cstdlib>

#include "amorph/node/messages.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace amorph::node;
  if (size < 1) return 0;
  const uint8_t kind = data[0] % 3;
  const uint8_t* bytes = data + 1;
  const size_t n = size - 1;
  static amorph_lcm::observation_t observation;
  static amorph_lcm::action_t action;
  static bool reserved = false;
  if (!reserved) {
    reserve_observation(&observation, 64 * 19);
    reserve_action(&action, 64);
    reserved = true;
  }
  if (kind == 0) {
    const ObservationLimits limits{19, 64};
    if (decode_observation(bytes, n, limits, &observation) == Drop::kNone &&
        (observation.n_limbs < 1 || observation.n_limbs > 64 ||
         observation.tokens.size() != static_cast<size_t>(observation.n_limbs) * 19))
      std::abort();
  } else if (kind == 1) {
    if (decode_action(bytes, n, 64, &action) == Drop::kNone &&
        (action.n_limbs < 1 || action.n_limbs > 64))
      std::abort();
  } else {
    amorph_lcm::morphology_t morphology;
    decode_morphology(bytes, n, &morphology);
  }
  return 0;
}
