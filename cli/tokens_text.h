// Tokens as text: one limb per line, whitespace-separated numbers; blank lines and lines starting
// with '#' are skipped. Used by `amorph act`.
#pragma once

#include <istream>
#include <string>
#include <vector>

namespace amorph::cli {

struct TextTokens {
  std::vector<float> values;  // (limbs x features)
  int limbs = 0;
  std::string error;          // empty on success: "line 3: expected 19 numbers, got 18"
};

inline constexpr size_t kMaxTokenLineChars = 1 << 16;  // one limb's line
inline constexpr int kMaxTokenLimbs = 4096;             // lines of numbers in all

// Reads every line; each must hold exactly `features` finite numbers. Bounded: a line over
// kMaxTokenLineChars or more than kMaxTokenLimbs limbs is an error, read no further; words in
// messages are cut to 32 characters with non-printable bytes escaped.
TextTokens read_text_tokens(std::istream& in, int features);

}  // namespace amorph::cli
