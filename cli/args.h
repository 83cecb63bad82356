// Command-line options for the amorph subcommands: declare, parse, read. The one parser the CLI
// uses; the parsing itself is CLI11's (Debian's libcli11-dev: "--name value", "--name=value",
// flags, positionals, required options, range checks), the help text and the typed reads ours
// (tools/cli_docs.py makes the man pages and bash completion from that help). Usage errors
// print a message and exit status 2; --help prints the usage and exits 0.
#pragma once

#include <string>
#include <vector>

namespace CLI {
class ParseError;
}  // namespace CLI

namespace amorph::cli {

class ArgParser {
 public:
  // `command` as typed ("amorph bench"), a one-line summary, and free text for the help's end.
  ArgParser(std::string command, std::string summary, std::string details = "");

  // Declare options before parse(). `metavar` names the value in the help ("FILE").
  void option(const std::string& name, const std::string& metavar, const std::string& help,
              const std::string& default_value = "", bool required = false);
  void flag(const std::string& name, const std::string& help);
  // Positional arguments, in order.
  void positional(const std::string& metavar, const std::string& help, bool required = true);
  // The declared option's value must be a number in [lo, hi]: checked by parse, whose usage
  // error names the option and the range ("--steps: must be in 0..1e8, got '-3'"), and shown in
  // the help as "(lo..hi)", so the man pages and completion carry it too. One number: a list
  // option's elements ("--limbs 4,7,9") are the command's to check.
  void range(const std::string& name, double lo, double hi);

  // Parses argv (argv[0] is the subcommand's name). Returns false when the caller should exit
  // with exit_code(): 0 after --help, 2 after a usage error (already printed on stderr).
  bool parse(int argc, char** argv);
  int exit_code() const { return exit_code_; }

  // Reading an option that was never declared is a bug in the command, not bad input: it
  // aborts with the option's name (a typo must not read as an empty value).
  bool has(const std::string& name) const;  // given on the command line (or a flag set)
  std::string str(const std::string& name) const;
  // Typed reads; a malformed value prints a usage error and sets failed().
  long long integer(const std::string& name);
  double number(const std::string& name);
  std::vector<long long> integer_list(const std::string& name);  // "4,7,9"
  std::vector<std::string> string_list(const std::string& name);  // "a,b,c"
  bool set(const std::string& name) const { return has(name); }  // for flags
  std::string positional_value(size_t i) const;

  // True once a typed read failed; the subcommand should return 2.
  bool failed() const { return failed_; }
  // Prints "amorph bench: <message>" and a pointer to --help on stderr; returns 2.
  int usage_error(const std::string& message);
  std::string help() const;

 private:
  struct Option {
    std::string name, metavar, help, default_value;
    bool required = false, is_flag = false, given = false;
    bool has_range = false;
    double range_lo = 0, range_hi = 0;
    std::string value;
  };
  struct Positional {
    std::string metavar, help;
    bool required = true;
  };
  const Option* find(const std::string& name) const;
  Option* find(const std::string& name);
  const Option& declared(const std::string& name) const;  // find, or abort
  std::string parse_error_text(const CLI::ParseError& e) const;

  std::string command_, summary_, details_;
  std::vector<Option> options_;
  std::vector<Positional> positionals_;
  std::vector<std::string> positional_values_;
  int exit_code_ = 0;
  bool failed_ = false;
};

}  // namespace amorph::cli
