// amorph morphologies [--suite S] [--split train|test|all] [--suites]: the named morphologies,
// one per line, so scripts can loop over a suite.
#include <cstdio>
#include <string>
#include <vector>

#include "amorph/sim/morphology.h"
#include "args.h"
#include "commands.h"

namespace amorph::cli {
namespace {

std::string joined(const std::vector<std::string>& items) {
  std::string s;
  for (const std::string& item : items) s += (s.empty() ? "" : ", ") + item;
  return s;
}

}  // namespace

int run_morphologies(int argc, char** argv) {
  ArgParser args("amorph morphologies",
                 "List the named morphologies, one per line: all of them, or a suite's split.",
                 "Suites take the paper's (AMORPHEUS) training sets; 'test' is its zero-shot set.\n"
                 "docs/morphologies.md lists the families and how to add a body in one line.");
  args.option("--suite", "S", "a suite, e.g. walker++ (see --suites)");
  args.option("--split", "SPLIT", "train, test or all (with --suite)", "all");
  args.flag("--suites", "list the suite names instead");
  if (!args.parse(argc, argv)) return args.exit_code();

  const std::vector<std::string> suites = sim::suite_names();
  if (args.set("--suites")) {
    if (args.has("--suite") || args.has("--split"))
      return args.usage_error("--suites takes no --suite or --split");
    for (const std::string& s : suites) std::printf("%s\n", s.c_str());
    return 0;
  }
  const std::string split_name = args.str("--split");
  sim::Split split;
  if (split_name == "train")
    split = sim::Split::kTrain;
  else if (split_name == "test")
    split = sim::Split::kTest;
  else if (split_name == "all")
    split = sim::Split::kAll;
  else
    return args.usage_error("unknown split '" + split_name + "' (splits: train, test, all)");

  std::vector<std::string> names;
  if (!args.has("--suite")) {
    if (args.has("--split")) return args.usage_error("--split needs --suite");
    names = sim::morphology_names();
  } else {
    const std::string suite = args.str("--suite");
    std::optional<std::vector<std::string>> members = sim::suite_morphologies(suite, split);
    if (!members)
      return args.usage_error("unknown suite '" + suite + "' (suites: " + joined(suites) + ")");
    names = std::move(*members);
  }
  for (const std::string& n : names) std::printf("%s\n", n.c_str());
  return 0;
}

}  // namespace amorph::cli
