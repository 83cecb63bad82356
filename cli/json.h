// A minimal JSON writer for the CLI's machine-readable outputs (--json, --dump). Writes one value
// at a time into a string; no parsing. Non-finite numbers become null (JSON has no NaN).
#pragma once

#include <cmath>
#include <cstdio>
#include <string>
#include <string_view>
#include <vector>

namespace amorph::cli {

class Json {
 public:
  Json& begin_object() { sep(); out_ += '{'; first_ = true; return *this; }
  Json& end_object() { out_ += '}'; first_ = false; return *this; }
  Json& begin_array() { sep(); out_ += '['; first_ = true; return *this; }
  Json& end_array() { out_ += ']'; first_ = false; return *this; }
  Json& key(std::string_view k) { sep(); quote(k); out_ += ':'; first_ = true; return *this; }
  Json& value(std::string_view s) { sep(); quote(s); return *this; }
  Json& value(const char* s) { return value(std::string_view(s)); }
  Json& value(bool b) { sep(); out_ += b ? "true" : "false"; return *this; }
  Json& value(long long v) { sep(); out_ += std::to_string(v); return *this; }
  Json& value(int v) { return value(static_cast<long long>(v)); }
  Json& value(unsigned long long v) { sep(); out_ += std::to_string(v); return *this; }
  Json& value(unsigned v) { return value(static_cast<unsigned long long>(v)); }
  Json& value(unsigned long v) { return value(static_cast<unsigned long long>(v)); }
  Json& value(long v) { return value(static_cast<long long>(v)); }
  Json& value(double v) {
    sep();
    if (!std::isfinite(v)) { out_ += "null"; return *this; }
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.9g", v);
    out_ += buf;
    return *this;
  }
  Json& value(float v) { return value(static_cast<double>(v)); }
  template <typename T>
  Json& array(const T* data, size_t n) {
    begin_array();
    for (size_t i = 0; i < n; ++i) value(data[i]);
    return end_array();
  }
  template <typename T>
  Json& array(const std::vector<T>& v) { return array(v.data(), v.size()); }
  // key(k).value(v) in one call.
  template <typename T>
  Json& field(std::string_view k, const T& v) { key(k); return value(v); }

  const std::string& str() const { return out_; }
  void clear() { out_.clear(); first_ = true; }

 private:
  void sep() {
    if (!first_) out_ += ',';
    first_ = false;
  }
  void quote(std::string_view s) {
    out_ += '"';
    for (char ch : s) {
      switch (ch) {
        case '"': out_ += "\\\""; break;
        case '\\': out_ += "\\\\"; break;
        case '\n': out_ += "\\n"; break;
        case '\t': out_ += "\\t"; break;
        case '\r': out_ += "\\r"; break;
        default:
          if (static_cast<unsigned char>(ch) < 0x20) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", ch);
            out_ += buf;
          } else {
            out_ += ch;
          }
      }
    }
    out_ += '"';
  }
  std::string out_;
  bool first_ = true;
};

}  // namespace amorph::cli
