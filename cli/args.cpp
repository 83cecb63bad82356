#include "args.h"

#include <CLI/CLI.hpp>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

namespace amorph::cli {

namespace {

// A number as people write it: 64, 0.5, 1e8 (%g without its "+0" exponent padding).
std::string number_text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  std::string out = buf;
  if (const size_t e = out.find('e'); e != std::string::npos) {
    size_t digits = e + 1;
    const bool negative = digits < out.size() && out[digits] == '-';
    if (digits < out.size() && (out[digits] == '+' || negative)) ++digits;
    while (digits + 1 < out.size() && out[digits] == '0') ++digits;
    out = out.substr(0, e + 1) + (negative ? "-" : "") + out.substr(digits);
  }
  return out;
}

std::string range_text(double lo, double hi) { return number_text(lo) + ".." + number_text(hi); }

// CLI11's name for positional k (any name without a leading dash; never shown).
std::string positional_id(size_t k) { return "positional" + std::to_string(k); }

}  // namespace

ArgParser::ArgParser(std::string command, std::string summary, std::string details)
    : command_(std::move(command)), summary_(std::move(summary)), details_(std::move(details)) {}

void ArgParser::option(const std::string& name, const std::string& metavar,
                       const std::string& help, const std::string& default_value,
                       bool required) {
  Option o;
  o.name = name;
  o.metavar = metavar;
  o.help = help;
  o.default_value = default_value;
  o.required = required;
  options_.push_back(o);
}

void ArgParser::flag(const std::string& name, const std::string& help) {
  Option o;
  o.name = name;
  o.help = help;
  o.is_flag = true;
  options_.push_back(o);
}

void ArgParser::positional(const std::string& metavar, const std::string& help, bool required) {
  positionals_.push_back({metavar, help, required});
}

const ArgParser::Option* ArgParser::find(const std::string& name) const {
  for (const Option& o : options_)
    if (o.name == name) return &o;
  return nullptr;
}

ArgParser::Option* ArgParser::find(const std::string& name) {
  for (Option& o : options_)
    if (o.name == name) return &o;
  return nullptr;
}

std::string ArgParser::help() const {
  std::ostringstream out;
  out << "usage: " << command_;
  for (const Positional& p : positionals_) out << (p.required ? " " : " [") << p.metavar << (p.required ? "" : "]");
  for (const Option& o : options_) {
    out << (o.required ? " " : " [") << o.name;
    if (!o.is_flag) out << " " << o.metavar;
    if (!o.required) out << "]";
  }
  out << "\n\n" << summary_ << "\n";
  if (!positionals_.empty() || !options_.empty()) out << "\n";
  for (const Positional& p : positionals_) {
    std::string left = "  " + p.metavar;
    out << left << std::string(left.size() < 24 ? 24 - left.size() : 1, ' ') << p.help << "\n";
  }
  for (const Option& o : options_) {
    std::string left = "  " + o.name + (o.is_flag ? "" : " " + o.metavar);
    out << left << std::string(left.size() < 24 ? 24 - left.size() : 1, ' ') << o.help;
    std::string notes;
    if (o.has_range) notes = range_text(o.range_lo, o.range_hi);
    if (o.required) notes += (notes.empty() ? "" : "; ") + std::string("required");
    else if (!o.default_value.empty())
      notes += (notes.empty() ? "" : "; ") + std::string("default: ") + o.default_value;
    if (!notes.empty()) out << " (" << notes << ")";
    out << "\n";
  }
  out << "  --help                print this help\n";
  if (!details_.empty()) out << "\n" << details_ << "\n";
  return out.str();
}

int ArgParser::usage_error(const std::string& message) {
  std::fprintf(stderr, "%s: %s\n(see '%s --help')\n", command_.c_str(), message.c_str(),
               command_.c_str());
  failed_ = true;
  exit_code_ = 2;
  return 2;
}

bool ArgParser::parse(int argc, char** argv) {
  // --help first, in our format (the man pages and completion are generated from it).
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--") break;
    if (arg == "--help" || arg == "-h") {
      std::fputs(help().c_str(), stdout);
      exit_code_ = 0;
      return false;
    }
  }
  // CLI11 does the parsing: "--name value", "--name=value", flags, positionals, required
  // options, "--" before positionals that start with a dash, and the declared checks.
  CLI::App app{summary_, command_};
  app.set_help_flag();
  std::vector<char> flag_values(options_.size(), 0);  // CLI11 writes bools; vector<bool> is not
  std::vector<std::string> positional_store(positionals_.size());
  for (size_t k = 0; k < options_.size(); ++k) {
    Option& o = options_[k];
    CLI::Option* added = nullptr;
    if (o.is_flag) {
      added = app.add_flag_function(
          o.name, [&flag_values, k](int64_t) { flag_values[k] = 1; }, o.help);
      added->disable_flag_override();
    } else {
      added = app.add_option(o.name, o.value, o.help)->type_name(o.metavar);
      if (o.has_range) {
        const double lo = o.range_lo, hi = o.range_hi;
        const std::string name = o.name;
        added->check(CLI::Validator(
            [lo, hi, name](std::string& value) -> std::string {
              errno = 0;
              char* end = nullptr;
              const double v = std::strtod(value.c_str(), &end);
              // CLI11 puts the option's name in front: "--steps: must be in 0..1e8, got '-3'".
              if (value.empty() || *end != '\0')
                return "must be a number in " + range_text(lo, hi) + ", got '" + value + "'";
              if (errno != 0 || !(v >= lo && v <= hi))  // ERANGE: beyond a double
                return "must be in " + range_text(lo, hi) + ", got '" + value + "'";
              return "";
            },
            "RANGE " + range_text(lo, hi), ""));
      }
    }
  }
  // Required options and positionals are checked below, after CLI11 has reported unknown
  // options (a typo in a required option's name should be reported as the typo).
  for (size_t k = 0; k < positionals_.size(); ++k)
    app.add_option(positional_id(k), positional_store[k], positionals_[k].help);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    usage_error(parse_error_text(e));
    return false;
  }
  for (size_t k = 0; k < options_.size(); ++k) {
    Option& o = options_[k];
    o.given = o.is_flag ? flag_values[k] != 0 : app.get_option(o.name)->count() > 0;
  }
  for (size_t k = 0; k < positionals_.size(); ++k)
    if (app.get_option(positional_id(k))->count() > 0)
      positional_values_.push_back(positional_store[k]);
  for (const Option& o : options_)
    if (o.required && !o.given) {
      usage_error("missing required option " + o.name + " " + o.metavar);
      return false;
    }
  for (size_t k = positional_values_.size(); k < positionals_.size(); ++k)
    if (positionals_[k].required) {
      usage_error("missing argument " + positionals_[k].metavar);
      return false;
    }
  return true;
}

// CLI11's errors in our words, naming the option as declared ("unknown option '--x'",
// "option '--x' needs a value (N)", "option '--x' takes no value").
std::string ArgParser::parse_error_text(const CLI::ParseError& e) const {
  const std::string what = e.what();
  if (dynamic_cast<const CLI::ExtrasError*>(&e)) {
    const std::string marker = "not expected: ";
    const size_t at = what.find(marker);
    const std::string extra = at == std::string::npos ? what : what.substr(at + marker.size());
    return extra.rfind("-", 0) == 0 ? "unknown option '" + extra + "'"
                                    : "unexpected argument '" + extra + "'";
  }
  if (dynamic_cast<const CLI::ArgumentMismatch*>(&e))
    for (const Option& o : options_) {
      // CLI11 names the option "--x: ..." (a missing value) or "x ..." (a flag given one).
      const std::string bare = o.name.substr(2);
      if (what.rfind(o.name + ":", 0) == 0)
        return "option '" + o.name + "' needs a value (" + o.metavar + ")";
      if (o.is_flag && what.rfind(bare + " ", 0) == 0)
        return "option '" + o.name + "' takes no value";
    }
  return what;
}

void ArgParser::range(const std::string& name, double lo, double hi) {
  Option* o = find(name);
  if (!o || o->is_flag) {
    std::fprintf(stderr, "%s: internal error: range for %s, which is no declared option\n",
                 command_.c_str(), name.c_str());
    std::abort();
  }
  o->has_range = true;
  o->range_lo = lo;
  o->range_hi = hi;
}

const ArgParser::Option& ArgParser::declared(const std::string& name) const {
  const Option* o = find(name);
  if (!o) {
    std::fprintf(stderr, "%s: internal error: option %s read but never declared\n",
                 command_.c_str(), name.c_str());
    std::abort();
  }
  return *o;
}

bool ArgParser::has(const std::string& name) const { return declared(name).given; }

std::string ArgParser::str(const std::string& name) const {
  const Option& o = declared(name);
  return o.given ? o.value : o.default_value;
}

std::string ArgParser::positional_value(size_t i) const {
  return i < positional_values_.size() ? positional_values_[i] : "";
}

long long ArgParser::integer(const std::string& name) {
  const std::string s = str(name);
  errno = 0;
  char* end = nullptr;
  long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || errno != 0 || *end != '\0') {
    usage_error(name + " expects an integer, got '" + s + "'");
    return 0;
  }
  return v;
}

double ArgParser::number(const std::string& name) {
  const std::string s = str(name);
  errno = 0;
  char* end = nullptr;
  double v = std::strtod(s.c_str(), &end);
  if (s.empty() || errno != 0 || *end != '\0' || !std::isfinite(v)) {
    usage_error(name + " expects a number, got '" + s + "'");
    return 0;
  }
  return v;
}

std::vector<std::string> ArgParser::string_list(const std::string& name) {
  std::vector<std::string> out;
  std::stringstream ss(str(name));
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

std::vector<long long> ArgParser::integer_list(const std::string& name) {
  std::vector<long long> out;
  for (const std::string& item : string_list(name)) {
    errno = 0;
    char* end = nullptr;
    long long v = std::strtoll(item.c_str(), &end, 10);
    if (errno != 0 || *end != '\0') {
      usage_error(name + " expects comma-separated integers, got '" + str(name) + "'");
      return {};
    }
    out.push_back(v);
  }
  if (out.empty()) usage_error(name + " expects comma-separated integers, got '" + str(name) + "'");
  return out;
}

}  // namespace amorph::cli
