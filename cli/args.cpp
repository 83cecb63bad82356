#include "args.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

namespace amorph::cli {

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
    if (o.required) out << " (required)";
    else if (!o.default_value.empty()) out << " (default: " << o.default_value << ")";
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
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      std::fputs(help().c_str(), stdout);
      exit_code_ = 0;
      return false;
    }
    if (arg.rfind("--", 0) == 0 && arg.size() > 2) {
      std::string name = arg, value;
      bool inline_value = false;
      if (size_t eq = arg.find('='); eq != std::string::npos) {
        name = arg.substr(0, eq);
        value = arg.substr(eq + 1);
        inline_value = true;
      }
      Option* o = find(name);
      if (!o) {
        usage_error("unknown option '" + name + "'");
        return false;
      }
      if (o->is_flag) {
        if (inline_value) {
          usage_error("option '" + name + "' takes no value");
          return false;
        }
      } else if (!inline_value) {
        if (i + 1 >= argc) {
          usage_error("option '" + name + "' needs a value (" + o->metavar + ")");
          return false;
        }
        value = argv[++i];
      }
      o->given = true;
      o->value = value;
      continue;
    }
    if (positional_values_.size() >= positionals_.size()) {
      usage_error("unexpected argument '" + arg + "'");
      return false;
    }
    positional_values_.push_back(arg);
  }
  for (const Option& o : options_)
    if (o.required && !o.given) {
      usage_error("missing required option " + o.name + " " + o.metavar);
      return false;
    }
  for (size_t i = positional_values_.size(); i < positionals_.size(); ++i)
    if (positionals_[i].required) {
      usage_error("missing argument " + positionals_[i].metavar);
      return false;
    }
  return true;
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
