// Fuzzes `amorph act`'s token reader: any text gives tokens of the asked width or an error that
// says where, bounded in size (AddressSanitizer, UBSan).
#include <cstdint>
#include <cstdlib>
#include <sstream>
#include <string>

#include "tokens_text.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const int features = 1 + data[0] % 24;
  std::istringstream in(std::string(reinterpret_cast<const char*>(data) + 1, size - 1));
  const amorph::cli::TextTokens t = amorph::cli::read_text_tokens(in, features);
  if (t.error.empty() && t.values.size() != static_cast<size_t>(t.limbs) * features) std::abort();
  if (t.error.size() > 512) std::abort();  // messages stay short whatever the input
  return 0;
}
