// Fuzzes the policy file loader: any bytes must give a policy or a typed error with a message,
// never a crash, a hang or undefined behaviour (run under AddressSanitizer and UBSan). Half the
// inputs get their whole-file CRC stamped again first, so that mutations reach the checks
// behind it (configuration ranges, tensor set and shapes, weights) instead of all stopping at
// the checksum. A policy that loads is run on three limbs without a graph, as a chain and as a
// star (graph policies read the graph; a flipped root too). Seeds: every architecture
// (build/tests/runtime/runtime_policy_fuzz_seeds writes them).
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "amorph/policy.h"
#include "amorph/policy_writer.h"
#include "amorph/session.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  std::vector<uint8_t> bytes(data + 1, data + size);
  if (data[0] & 1) amorph::stamp_file_crc32(bytes);
  const amorph::LoadResult r = amorph::Policy::load_buffer(bytes.data(), bytes.size());
  if (!r.ok()) {
    if (r.error == amorph::LoadError::kNone || r.message.empty() || r.message.size() > 4096)
      std::abort();  // every refusal is typed and says why, briefly
    return 0;
  }
  amorph::SessionResult s = amorph::Session::create(r.policy, 3);
  if (!s.ok()) return 0;
  const int F = r.policy->config().features_per_token;
  std::vector<float> tokens(static_cast<size_t>(3 * F), 0.5f);
  std::vector<float> actions(static_cast<size_t>(3 * r.policy->config().outputs_per_token));
  s.session->act(tokens.data(), 3, actions.data());
  const int chain[3] = {-1, 0, 1}, star[3] = {-2, 0, 0};
  s.session->act(tokens.data(), chain, 3, actions.data());
  s.session->act(tokens.data(), star, 3, actions.data());
  return 0;
}
