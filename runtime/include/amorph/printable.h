// Text from outside (a file, a pipe, the network) made fit for a message: cut to `max`
// characters with its full length said, every byte outside printable ASCII written as \xNN, so
// that nothing a file holds reaches a terminal as a control sequence. Allocates; not real-time.
#pragma once

#include <cstdio>
#include <string>
#include <string_view>

namespace amorph {

inline std::string printable(std::string_view text, size_t max = 64) {
  std::string out;
  for (size_t i = 0; i < text.size(); ++i) {
    if (i >= max) return out + "...(" + std::to_string(text.size()) + " bytes)";
    const unsigned char ch = static_cast<unsigned char>(text[i]);
    if (ch >= 32 && ch < 127) {
      out += static_cast<char>(ch);
    } else {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02x", ch);
      out += hex;
    }
  }
  return out;
}

}  // namespace amorph
