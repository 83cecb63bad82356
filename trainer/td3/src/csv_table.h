// CSV text of rows that declare their columns once, in a static columns(row, visit) table (as
// RunEvalRow in experiment.h does): the header, every line and the parse all come from that table,
// so a column cannot be written in one order and read in another. RFC 4180 through metrics.h's
// csv_quote and split_csv. Private to amorph_trainer.
//
// Field types: std::string, double (printed "%.9g", as metrics.csv and amorph eval --json print
// it), int, int64_t, uint64_t, and std::optional<double> (an empty field when absent).
// Allocates; not real-time. Errors: parse_table returns false with a message naming the line.
#pragma once

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "amorph/trainer/metrics.h"

namespace amorph::trainer::csv {

inline std::string format_field(const std::string& v) { return csv_quote(v); }
inline std::string format_field(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}
inline std::string format_field(int v) { return std::to_string(v); }
inline std::string format_field(int64_t v) { return std::to_string(v); }
inline std::string format_field(uint64_t v) { return std::to_string(v); }
inline std::string format_field(const std::optional<double>& v) {
  return v ? format_field(*v) : std::string();
}

inline bool parse_field(const std::string& s, std::string* v) {
  *v = s;
  return true;
}
inline bool parse_field(const std::string& s, double* v) {
  char* end = nullptr;
  *v = std::strtod(s.c_str(), &end);
  return !s.empty() && *end == '\0';
}
inline bool parse_field(const std::string& s, int64_t* v) {
  char* end = nullptr;
  errno = 0;
  *v = std::strtoll(s.c_str(), &end, 10);
  return !s.empty() && *end == '\0' && errno == 0;
}
inline bool parse_field(const std::string& s, int* v) {
  int64_t w = 0;
  if (!parse_field(s, &w) || w < INT32_MIN || w > INT32_MAX) return false;
  *v = static_cast<int>(w);
  return true;
}
inline bool parse_field(const std::string& s, uint64_t* v) {
  char* end = nullptr;
  errno = 0;
  *v = std::strtoull(s.c_str(), &end, 10);
  return !s.empty() && s[0] != '-' && *end == '\0' && errno == 0;
}
inline bool parse_field(const std::string& s, std::optional<double>* v) {
  if (s.empty()) {
    v->reset();
    return true;
  }
  double d = 0;
  if (!parse_field(s, &d)) return false;
  *v = d;
  return true;
}

// The header line (no newline): the column names in table order.
template <typename Row>
std::string header() {
  Row row;
  std::string h;
  Row::columns(row,
               [&](const char* name, auto&) { h += (h.empty() ? "" : ",") + std::string(name); });
  return h;
}

// The header line and one line per row, each ending in a newline.
template <typename Row>
std::string table(const std::vector<Row>& rows) {
  std::string text = header<Row>() + "\n";
  for (const Row& r : rows) {
    bool first = true;
    Row::columns(r, [&](const char*, const auto& field) {
      text += (first ? "" : ",") + format_field(field);
      first = false;
    });
    text += "\n";
  }
  return text;
}

// table()'s text back into rows; false and *error when the header differs or a line does not
// fit the columns.
template <typename Row>
bool parse_table(const std::string& text, std::vector<Row>* rows, std::string* error) {
  rows->clear();
  std::istringstream in(text);
  std::string line;
  if (!std::getline(in, line) || line != header<Row>()) {
    *error = "not this kind of CSV (its header differs)";
    return false;
  }
  std::vector<std::string> fields;
  for (int number = 2; std::getline(in, line); ++number) {
    if (line.empty()) continue;
    Row row;
    size_t i = 0;
    bool ok = split_csv(line, &fields);
    Row::columns(row, [&](const char*, auto& field) {
      ok = ok && i < fields.size() && parse_field(fields[i], &field);
      ++i;
    });
    if (!ok || i != fields.size()) {
      *error = "line " + std::to_string(number) + " is not a row of this CSV";
      return false;
    }
    rows->push_back(std::move(row));
  }
  return true;
}

}  // namespace amorph::trainer::csv
