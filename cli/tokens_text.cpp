#include "tokens_text.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

namespace amorph::cli {

TextTokens read_text_tokens(std::istream& in, int features) {
  TextTokens t;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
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
        t.error = "line " + std::to_string(line_no) + ": '" + word + "' is not a number";
        return t;
      }
      if (!std::isfinite(v) || errno == ERANGE) {
        t.error = "line " + std::to_string(line_no) + ": '" + word +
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
    ++t.limbs;
  }
  if (in.bad()) t.error = "read error";
  else if (t.limbs == 0) t.error = "no tokens: expected one line of numbers per limb";
  return t;
}

}  // namespace amorph::cli
