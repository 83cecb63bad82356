// amorph act --policy FILE|- --tokens FILE|-: one robot's actions from its tokens, as text.
// Either input may come from standard input ('-'), not both: it holds one stream.
#include <sys/stat.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>

#include "amorph/body_graph.h"
#include "amorph/session.h"
#include "args.h"
#include "commands.h"
#include "precision_option.h"
#include "stdio_paths.h"
#include "tokens_text.h"

namespace amorph::cli {

int run_act(int argc, char** argv) {
  ArgParser args("amorph act",
                 "Run a policy once on one robot's tokens: one limb per input line "
                 "(whitespace-separated numbers, as many as the policy's features per token),\n"
                 "one line per limb out (the policy's outputs for that limb).",
                 "Lines that are blank or start with '#' are skipped. --parents gives the body's\n"
                 "graph (parents[i] of limb i, pre-order, -1 for the torso), which graph policies\n"
                 "need and the transformer checks and ignores. Exit status 1 on bad input.\n"
                 "Either --policy or --tokens may be '-' (standard input), not both.");
  args.option("--policy", "FILE|-", "the policy file ('-': standard input)", "", true);
  args.option("--tokens", "FILE|-", "tokens ('-': standard input)", "", true);
  args.option("--parents", "LIST", "the body graph, e.g. -1,0,1,2,0,4,5 (one per limb)", "");
  declare_precision_option(args);
  if (!args.parse(argc, argv)) return args.exit_code();
  LoadOptions options;
  if (!read_precision(args, args.str("--precision"), &options.precision)) return 2;
  const std::string source = args.str("--tokens");
  if (const std::string why = stdin_conflict({{"--policy", args.str("--policy")},
                                              {"--tokens", source}});
      !why.empty())
    return args.usage_error(why);

  LoadResult loaded = load_policy_path(args.str("--policy"), options);
  if (!loaded.ok()) {
    std::fprintf(stderr, "amorph act: %s [%s]\n", loaded.message.c_str(), to_string(loaded.error));
    return 1;
  }
  const NetworkConfig& c = loaded.policy->config();
  std::vector<int> parents;
  if (!args.str("--parents").empty()) {
    const std::string why = parse_parents(args.str("--parents"), &parents);
    if (!why.empty()) return args.usage_error("--parents: " + why);
  }
  TextTokens tokens;
  if (is_stdio(source)) {
    tokens = read_text_tokens(std::cin, c.features_per_token);
  } else {
    // A regular file (a pipe goes through '-'), opened only after that is known.
    struct stat st {};
    if (::stat(source.c_str(), &st) != 0) {
      std::fprintf(stderr, "amorph act: tokens file '%s': %s\n", source.c_str(),
                   std::strerror(errno));
      return 1;
    }
    if (!S_ISREG(st.st_mode)) {
      std::fprintf(stderr,
                   "amorph act: tokens file '%s': not a regular file (pipe tokens in through "
                   "'--tokens -')\n",
                   source.c_str());
      return 1;
    }
    std::ifstream in(source);
    if (!in) {
      std::fprintf(stderr, "amorph act: cannot open tokens file '%s'\n", source.c_str());
      return 1;
    }
    tokens = read_text_tokens(in, c.features_per_token);
  }
  if (!tokens.error.empty()) {
    std::fprintf(stderr, "amorph act: %s: %s\n", is_stdio(source) ? "stdin" : source.c_str(),
                 tokens.error.c_str());
    return 1;
  }
  SessionResult s = Session::create(loaded.policy, tokens.limbs);
  if (!s.ok()) {
    std::fprintf(stderr, "amorph act: %s\n", s.message.c_str());
    return 1;
  }
  std::vector<float> out(static_cast<size_t>(tokens.limbs) * c.outputs_per_token);
  if (!parents.empty() && static_cast<int>(parents.size()) != tokens.limbs) {
    std::fprintf(stderr, "amorph act: --parents names %zu limbs, the tokens %d\n", parents.size(),
                 tokens.limbs);
    return 1;
  }
  ActStatus st = parents.empty()
                     ? s.session->act(tokens.values.data(), tokens.limbs, out.data())
                     : s.session->act(tokens.values.data(), parents.data(), tokens.limbs,
                                      out.data());
  if (st != ActStatus::kOk) {
    std::string hint;
    if (st == ActStatus::kMissingGraph)
      hint = std::string(" (this ") + c.architecture_name() +
             " policy passes messages along the body's own graph: give it with --parents)";
    else if (st == ActStatus::kTooManyChildren)
      hint = " (a limb has more children than the policy's " +
             std::to_string(c.max_children()) + " message slots)";
    std::fprintf(stderr, "amorph act: act() failed: %s%s\n", to_string(st), hint.c_str());
    return 1;
  }
  for (int i = 0; i < tokens.limbs; ++i) {
    for (int o = 0; o < c.outputs_per_token; ++o)
      std::printf(o ? " %.9g" : "%.9g", out[static_cast<size_t>(i) * c.outputs_per_token + o]);
    std::printf("\n");
  }
  return 0;
}

}  // namespace amorph::cli
