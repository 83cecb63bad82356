#include "tokens_text.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "amorph/printable.h"

namespace amorph::cli {

namespace {

// A word from the input, fit for a message: 32 characters at most, escaped.
std::string shown(const std::string& word) { return printable(word, 32); }

// One line of at most kMaxTokenLineChars characters; false at the end of input. A longer line
// sets *too_long and stops reading there (so /dev/zero cannot fill the memory).
bool bounded_line(std::istream& in, std::string& line, bool* too_long) {
  line.clear();
  *too_long = false;
  std::streambuf* buf = in.rdbuf();
  for (;;) {
    const int c = buf->sbumpc();
    if (c == std::char_traits<char>::eof()) return !line.empty();
    if (c == '\n') return true;
    if (line.size() >= kMaxTokenLineChars) {
      *too_long = true;
      return true;
    }
    line += static_cast<char>(c);
  }
}

}  // namespace

TextTokens read_text_tokens(std::istream& in, int features) {
  TextTokens t;
  std::string line;
  int line_no = 0;
  bool too_long = false;
  while (bounded_line(in, line, &too_long)) {
    ++line_no;
    if (too_long) {
      t.error = "line " + std::to_string(line_no) + " is longer than " +
                std::to_string(kMaxTokenLineChars) + " characters";
      return t;
    }
    size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream fields(line);
    std::string word;
    int count = 0;
    while (fields >> word) {
      ++count;
      errno = 0;
      char* end = nullptr;
      float v = std::strtof(word.c_str(), &end);
      if (*end != '\0' || end == word.c_str()) {
        t.error = "line " + std::to_string(line_no) + ": '" + shown(word) + "' is not a number";
        return t;
      }
      if (!std::isfinite(v) || errno == ERANGE) {
        t.error = "line " + std::to_string(line_no) + ": '" + shown(word) +
                  "' is not a finite float (NaN, infinity or out of range)";
        return t;
      }
      t.values.push_back(v);
    }
    if (count != features) {
      t.error = "line " + std::to_string(line_no) + ": expected " + std::to_string(features) +
                " numbers (one limb's token), got " + std::to_string(count);
      return t;
    }
    if (++t.limbs > kMaxTokenLimbs) {
      t.error = "more than " + std::to_string(kMaxTokenLimbs) + " limbs (lines of numbers)";
      return t;
    }
  }
  if (in.bad()) t.error = "read error";
  else if (t.limbs == 0) t.error = "no tokens: expected one line of numbers per limb";
  return t;
}

}  // namespace amorph::cli
