// The amorph program as a user runs it: help on every subcommand, the declared option ranges,
// '-' for standard input and output, inspect, act (file and stdin, and every kind of bad token
// input), bench's JSON lines. Runs the built binary.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <unistd.h>
#include <sstream>

#include "amorph/session.h"
#include "support/random_policy.h"
#include "support/run_command.h"

namespace amorph {
namespace {

using testing::run_command;

const std::string kAmorph = AMORPH_BINARY;

class Cli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // One directory per process: ctest runs each test of this suite as its own process, in
    // parallel, and each writes the suite's files.
    dir_ = new std::string(::testing::TempDir() + "/amorph_cli_test_" + std::to_string(getpid()));
    std::filesystem::create_directories(*dir_);
    bytes_ = new std::vector<uint8_t>(
        amorph::testing::random_policy_bytes(amorph::testing::paper_actor_config(), 3));
    std::ofstream(policy_path(), std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes_->data()), bytes_->size());
  }
  static std::string policy_path() { return *dir_ + "/actor.amorph"; }
  static std::string write(const std::string& name, const std::string& text) {
    std::string path = *dir_ + "/" + name;
    std::ofstream(path) << text;
    return path;
  }
  static std::string* dir_;
  static std::vector<uint8_t>* bytes_;
};
std::string* Cli::dir_ = nullptr;
std::vector<uint8_t>* Cli::bytes_ = nullptr;

std::string token_lines(const std::vector<float>& t, int n, int F) {
  std::ostringstream out;
  out.precision(9);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < F; ++j) out << (j ? " " : "") << t[i * F + j];
    out << "\n";
  }
  return out.str();
}

TEST_F(Cli, HelpForTheProgramAndEverySubcommand) {
  auto top = run_command(kAmorph + " help");
  ASSERT_EQ(top.status, 0) << top.output;
  EXPECT_NE(top.output.find("commands:"), std::string::npos);
  EXPECT_EQ(run_command(kAmorph).status, 2);
  auto unknown = run_command(kAmorph + " frobnicate");
  EXPECT_EQ(unknown.status, 2);
  EXPECT_NE(unknown.output.find("unknown command 'frobnicate'"), std::string::npos);
  // Every command listed answers --help with its usage.
  std::istringstream lines(top.output.substr(top.output.find("commands:")));
  std::string line;
  std::getline(lines, line);
  int commands = 0;
  while (std::getline(lines, line)) {
    std::istringstream words(line);
    std::string name;
    if (!(words >> name)) continue;
    ++commands;
    auto help = run_command(kAmorph + " " + name + " --help");
    EXPECT_EQ(help.status, 0) << name << ": " << help.output;
    EXPECT_NE(help.output.find("usage: amorph " + name), std::string::npos) << help.output;
    auto help_cmd = run_command(kAmorph + " help " + name);  // the same, as git and cargo do
    EXPECT_EQ(help_cmd.status, 0) << name;
    EXPECT_EQ(help_cmd.output, help.output) << name;
    auto bogus = run_command(kAmorph + " " + name + " --no-such-option");
    EXPECT_EQ(bogus.status, 2) << name;
    EXPECT_NE(bogus.output.find("unknown option '--no-such-option'"), std::string::npos)
        << name << ": " << bogus.output;
  }
  EXPECT_GE(commands, 3);
}

// Whether this build has the command (a robot build leaves out those that need MuJoCo).
bool in_this_build(const std::string& command) {
  return run_command(kAmorph + " " + command + " --help").status == 0;
}

// The option parser (cli/args.h, on CLI11) through real commands: both value spellings, the
// declared ranges, flags that take no value, missing values, stray arguments.
TEST_F(Cli, OptionsParseAsDeclared) {
  const std::string inspect = kAmorph + " inspect --json";
  EXPECT_EQ(run_command(inspect + " " + policy_path()).status, 0);
  struct Case {
    std::string args, message;
  };
  std::vector<Case> cases = {{"act --tokens x", "missing required option --policy FILE"}};
  // The ranges each command declares (ArgParser::range): the message names option and range.
  const std::string policy = " --policy " + policy_path();
  cases.push_back({"bench" + policy + " --robots 0", "--robots: must be in 1..4096, got '0'"});
  cases.push_back(
      {"bench" + policy + " --calls x", "--calls: must be a number in 1..1e8, got 'x'"});
  cases.push_back({"bench" + policy + " --limbs 4,5000",
                   "--limbs: every value must be in 1..4096, got '4,5000'"});
  if (in_this_build("serve"))
    cases.push_back({"serve" + policy + " --max-limbs 4097",
                     "--max-limbs: must be in 1..4096, got '4097'"});
  if (in_this_build("replay"))
    cases.push_back({"replay --log x" + policy + " --tolerance -1",
                     "--tolerance: must be in 0..1e30, got '-1'"});
  if (in_this_build("eval"))
    cases.push_back({"eval --random --envs walker_2_main --episodes 0",
                     "--episodes: must be in 1..100000, got '0'"});
#ifdef AMORPH_TEST_SIM  // the commands of sim_bridge (a build without MuJoCo has none of them)
  auto eq = run_command(kAmorph + " morphologies --suite=walker++ --split=test");
  auto spaced = run_command(kAmorph + " morphologies --suite walker++ --split test");
  ASSERT_EQ(eq.status, 0) << eq.output;
  EXPECT_EQ(eq.output, spaced.output);
  EXPECT_NE(eq.output.find("walker_"), std::string::npos) << eq.output;
  cases.insert(cases.end(),
               {{"rollout --env walker_2_main --random --steps -3",
                 "--steps: must be in 0..1e8, got '-3'"},
                {"render --env walker_2_main --random --frames 201 --out x.svg",
                 "--frames: must be in 1..200, got '201'"},
                {"morphologies --suites=1", "option '--suites' takes no value"},
                {"morphologies --suite", "option '--suite' needs a value (S)"},
                {"xml a b", "unexpected argument 'b'"},
                {"xml", "missing argument NAME"}});
#endif
  for (const Case& c : cases) {
    auto r = run_command(kAmorph + " " + c.args);
    EXPECT_EQ(r.status, 2) << c.args << ": " << r.output;
    EXPECT_NE(r.output.find(c.message), std::string::npos) << c.args << ": " << r.output;
  }
#ifdef AMORPH_TEST_SIM
  // The declared range is in the help.
  auto help = run_command(kAmorph + " render --help");
  EXPECT_NE(help.output.find("(1..200; default: 6)"), std::string::npos) << help.output;
#endif
  auto bench_help = run_command(kAmorph + " bench --help");
  EXPECT_NE(bench_help.output.find("(1..1e8; default: 20000)"), std::string::npos)
      << bench_help.output;
  if (in_this_build("serve")) {
    auto serve_help = run_command(kAmorph + " serve --help");
    EXPECT_NE(serve_help.output.find("(0..99; default: 0)"), std::string::npos)
        << serve_help.output;
  }
}

// "-" is standard input for a policy and standard output for what a command writes.
TEST_F(Cli, DashMeansStandardInputAndOutput) {
  auto from_file = run_command(kAmorph + " inspect --json " + policy_path());
  auto from_stdin = run_command(kAmorph + " inspect --json - < " + policy_path());
  ASSERT_EQ(from_stdin.status, 0) << from_stdin.output;
  // The same policy either way; only the "file" field says where it came from.
  auto after_file = [](const std::string& json) { return json.substr(json.find("\"file_bytes\"")); };
  EXPECT_EQ(after_file(from_stdin.output), after_file(from_file.output));
  // upgrade - -: a pipe in and out, the report on stderr, and the result verifies.
  auto piped = run_command("cat " + policy_path() + " | " + kAmorph + " upgrade - - 2>/dev/null | " +
                           kAmorph + " inspect --json - | head -c 200");
  EXPECT_EQ(piped.status, 0) << piped.output;
  EXPECT_NE(piped.output.find("\"format_version\":\"2.0\""), std::string::npos) << piped.output;
  if (in_this_build("render")) {
    auto svg = run_command(kAmorph + " render --env walker_2_main --steps 5 --frames 2 --out - "
                           "2>/dev/null | head -c 5");
    EXPECT_EQ(svg.output, "<svg ") << svg.output;
  }
  auto empty = run_command(kAmorph + " inspect - < /dev/null");
  EXPECT_EQ(empty.status, 1);
  EXPECT_NE(empty.output.find("[not_a_policy_file]"), std::string::npos) << empty.output;
}

// --policy - on the commands that run a policy (act, bench, eval, serve, replay): standard input
// read to its end and verified as the file would be; only one input of a command may be '-'.
TEST_F(Cli, PolicyFromStandardInput) {
  const auto npos = std::string::npos;
  auto tokens = amorph::testing::random_tokens(7, 19, 14);
  const std::string path = write("stdin_tokens.txt", token_lines(tokens, 7, 19));
  const std::string act = kAmorph + " act --tokens " + path;
  auto from_file = run_command(act + " --policy " + policy_path());
  ASSERT_EQ(from_file.status, 0) << from_file.output;
  auto from_stdin = run_command("cat " + policy_path() + " | " + act + " --policy -");
  ASSERT_EQ(from_stdin.status, 0) << from_stdin.output;
  EXPECT_EQ(from_stdin.output, from_file.output);
  auto both = run_command(kAmorph + " act --policy - --tokens - < " + path);
  EXPECT_EQ(both.status, 2) << both.output;
  EXPECT_NE(both.output.find("only one of --policy and --tokens may be '-'"), npos) << both.output;
  auto not_a_policy = run_command(act + " --policy - < /dev/null");
  EXPECT_EQ(not_a_policy.status, 1) << not_a_policy.output;
  EXPECT_NE(not_a_policy.output.find("standard input: "), npos) << not_a_policy.output;
  EXPECT_NE(not_a_policy.output.find("[not_a_policy_file]"), npos) << not_a_policy.output;

  // bench reads standard input once and loads those bytes once per precision.
  auto bench = run_command(kAmorph + " bench --policy - --limbs 3 --calls 5 --warmup 0 --cpu -1 "
                           "--json --precision fp32,bf16 < " + policy_path() +
                           " | /usr/bin/python3 -c 'import json,sys\n"
                           "for l in sys.stdin: d=json.loads(l); print(d[\"limbs\"], "
                           "d[\"precision\"])'");
  EXPECT_EQ(bench.status, 0) << bench.output;
  EXPECT_EQ(bench.output, "3 fp32\n3 bf16\n");

  if (in_this_build("serve")) {
    // serve starts from it (memq://: nothing leaves the process) and stops cleanly on SIGTERM.
    const std::string err = *dir_ + "/serve_stdin.err";
    auto serve = run_command(
        "(" + kAmorph + " serve --policy - --lcm-url memq:// --stats-seconds 0 < " +
        policy_path() + " 2>" + err + " & pid=$!; for i in $(seq 500); do grep -q 'for up to' " +
        err + " && break; sleep 0.01; done; kill -TERM $pid; wait $pid; echo exit $?; cat " + err +
        ")");
    EXPECT_NE(serve.output.find("exit 0"), npos) << serve.output;
    EXPECT_NE(serve.output.find("amorph serve: standard input ("), npos) << serve.output;
    EXPECT_NE(serve.output.find("stopped on SIGTERM"), npos) << serve.output;
  }
  if (in_this_build("replay")) {
    // The policy loads before the log is opened: a missing log is what is reported.
    auto replay = run_command(kAmorph + " replay --log " + *dir_ + "/none.lcm --policy - < " +
                              policy_path());
    EXPECT_EQ(replay.status, 3) << replay.output;
    EXPECT_NE(replay.output.find("log " + *dir_ + "/none.lcm"), npos) << replay.output;
    auto bad = run_command(kAmorph + " replay --log " + *dir_ + "/none.lcm --policy - < /dev/null");
    EXPECT_EQ(bad.status, 3) << bad.output;
    EXPECT_NE(bad.output.find("policy standard input: "), npos) << bad.output;
    auto dash_log = run_command(kAmorph + " replay --log - --policy " + policy_path());
    EXPECT_EQ(dash_log.status, 2) << dash_log.output;
    EXPECT_NE(dash_log.output.find("--log must be a file"), npos) << dash_log.output;
  }
  if (in_this_build("eval")) {
    // The same returns as from the file; only the "policy" field says where it came from.
    const std::string eval =
        " eval --envs walker_2_main --episodes 1 --max-episode-steps 20 --json";
    auto file = run_command("(" + kAmorph + eval + " --policy " + policy_path() + " 2>/dev/null)");
    auto piped = run_command("(cat " + policy_path() + " | " + kAmorph + eval +
                             " --policy - 2>/dev/null)");
    ASSERT_EQ(file.status, 0) << file.output;
    ASSERT_EQ(piped.status, 0) << piped.output;
    EXPECT_NE(piped.output.find("\"policy\":\"-\""), npos) << piped.output;
    auto after_policy = [](const std::string& json) {
      return json.substr(json.find("\"trained_on\""));
    };
    EXPECT_EQ(after_policy(piped.output), after_policy(file.output));
  }
}

TEST_F(Cli, InspectPrintsTheFileAndRefusesCorruptOnes) {
  auto text = run_command(kAmorph + " inspect " + policy_path());
  ASSERT_EQ(text.status, 0) << text.output;
  EXPECT_NE(text.output.find("architecture      transformer"), std::string::npos) << text.output;
  EXPECT_NE(text.output.find("d_model 128, heads 2, ff_dim 256, layers 3"), std::string::npos);
  EXPECT_NE(text.output.find("layers.2.linear2_weight"), std::string::npos);
  EXPECT_NE(text.output.find("400404"), std::string::npos);
  auto json = run_command(kAmorph + " inspect --json " + policy_path() +
                          " | /usr/bin/python3 -c 'import json,sys; d=json.load(sys.stdin); "
                          "print(d[\"config\"][\"d_model\"], len(d[\"tensors\"]), "
                          "d[\"metadata\"][\"role\"])'");
  EXPECT_EQ(json.status, 0) << json.output;
  EXPECT_EQ(json.output, "128 42 actor\n");
  auto corrupt = *bytes_;
  corrupt[corrupt.size() / 2] ^= 0xFF;
  const std::string bad = *dir_ + "/corrupt.amorph";
  std::ofstream(bad, std::ios::binary).write(reinterpret_cast<const char*>(corrupt.data()), corrupt.size());
  auto refused = run_command(kAmorph + " inspect " + bad);
  EXPECT_EQ(refused.status, 1);
  EXPECT_NE(refused.output.find("checksum"), std::string::npos) << refused.output;
  EXPECT_EQ(run_command(kAmorph + " inspect").status, 2);
}

TEST_F(Cli, ActMatchesTheRuntimeFromFileAndStdin) {
  const int n = 7;
  auto tokens = amorph::testing::random_tokens(n, 19, 11);
  const std::string path = write("tokens.txt", "# seven limbs\n\n" + token_lines(tokens, n, 19));
  LoadResult r = Policy::load_buffer(bytes_->data(), bytes_->size());
  auto s = Session::create(r.policy, n);
  // The text round trip rounds tokens to 9 significant digits: feed the runtime the same.
  std::vector<float> parsed;
  std::istringstream in(token_lines(tokens, n, 19));
  for (float v; in >> v;) parsed.push_back(v);
  std::vector<float> expected(n);
  ASSERT_EQ(s.session->act(parsed.data(), n, expected.data()), ActStatus::kOk);
  for (const std::string& cmd : {kAmorph + " act --policy " + policy_path() + " --tokens " + path,
                                 "cat " + path + " | " + kAmorph + " act --policy " +
                                     policy_path() + " --tokens -"}) {
    auto out = run_command(cmd);
    ASSERT_EQ(out.status, 0) << out.output;
    std::istringstream lines(out.output);
    std::vector<float> got;
    for (float v; lines >> v;) got.push_back(v);
    ASSERT_EQ(got.size(), expected.size()) << out.output;
    for (int i = 0; i < n; ++i) EXPECT_NEAR(got[i], expected[i], 1e-8) << cmd;
  }
}

// --parents: a valid graph gives the same actions (the transformer ignores it); a list that is
// not a tree is a usage error, one of another length a failure.
TEST_F(Cli, ActTakesTheBodyGraphAndChecksIt) {
  auto tokens = amorph::testing::random_tokens(7, 19, 12);
  const std::string path = write("walker.txt", token_lines(tokens, 7, 19));
  const std::string act = kAmorph + " act --policy " + policy_path() + " --tokens " + path;
  auto plain = run_command(act);
  ASSERT_EQ(plain.status, 0) << plain.output;
  auto graph = run_command(act + " --parents -1,0,1,2,0,4,5");
  ASSERT_EQ(graph.status, 0) << graph.output;
  EXPECT_EQ(graph.output, plain.output);
  auto not_tree = run_command(act + " --parents -1,0,3,2,0,4,5");
  EXPECT_EQ(not_tree.status, 2);
  EXPECT_NE(not_tree.output.find("--parents: not a tree in pre-order"), std::string::npos)
      << not_tree.output;
  auto wrong_length = run_command(act + " --parents -1,0,1");
  EXPECT_EQ(wrong_length.status, 1);
  EXPECT_NE(wrong_length.output.find("--parents names 3 limbs, the tokens 7"), std::string::npos)
      << wrong_length.output;
}

// A graph policy (SMP on the morphology graph): its actions follow --parents, as Session::act's
// do; without a graph, or with one it has no room for, it says what to give.
TEST_F(Cli, ActRunsAGraphPolicyAlongTheGivenGraph) {
  const NetworkConfig c = amorph::testing::small_smp_config(SmpMessages::kBothWays, false);
  const auto bytes = amorph::testing::random_policy_bytes(c, 3);
  const std::string policy = *dir_ + "/smp.amorph";
  std::ofstream(policy, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  LoadResult r = Policy::load_buffer(bytes.data(), bytes.size());
  ASSERT_TRUE(r.ok()) << r.message;
  auto s = Session::create(r.policy, 7);
  auto tokens = amorph::testing::random_tokens(7, 19, 13);
  const std::string lines = token_lines(tokens, 7, 19);
  const std::string path = write("smp_walker.txt", lines);
  std::vector<float> parsed;
  std::istringstream in(lines);
  for (float v; in >> v;) parsed.push_back(v);
  const std::string act = kAmorph + " act --policy " + policy + " --tokens " + path;
  for (const std::vector<int>& tree :
       {std::vector<int>{-1, 0, 1, 2, 0, 4, 5}, std::vector<int>{-2, 0, 1, 2, 0, 4, 5}}) {
    std::string list;
    for (int p : tree) list += (list.empty() ? "" : ",") + std::to_string(p);
    std::vector<float> expected(7);
    ASSERT_EQ(s.session->act(parsed.data(), tree.data(), 7, expected.data()), ActStatus::kOk);
    auto out = run_command(act + " --parents " + list);
    ASSERT_EQ(out.status, 0) << out.output;
    std::istringstream got_lines(out.output);
    std::vector<float> got;
    for (float v; got_lines >> v;) got.push_back(v);
    ASSERT_EQ(got.size(), 7u) << out.output;
    for (int i = 0; i < 7; ++i) EXPECT_NEAR(got[i], expected[i], 1e-8) << list;
  }
  auto missing = run_command(act);
  EXPECT_EQ(missing.status, 1);
  EXPECT_NE(missing.output.find("missing_graph"), std::string::npos) << missing.output;
  EXPECT_NE(missing.output.find("--parents"), std::string::npos) << missing.output;
  auto wide = run_command(act + " --parents -1,0,0,0,0,0,0");
  EXPECT_EQ(wide.status, 1);
  EXPECT_NE(wide.output.find("too_many_children"), std::string::npos) << wide.output;
  auto shown = run_command(kAmorph + " inspect " + policy);
  EXPECT_NE(shown.output.find("architecture      smp"), std::string::npos) << shown.output;
  EXPECT_NE(shown.output.find("messages both_ways, graph morphology"), std::string::npos)
      << shown.output;
}

TEST_F(Cli, ActRefusesBadTokens) {
  auto tokens = amorph::testing::random_tokens(3, 19, 1);
  std::string good = token_lines(tokens, 3, 19);
  std::string short_line = good.substr(0, good.rfind(' ', good.size() - 2)) + "\n";
  struct Case {
    std::string name, text, expect;
  };
  const Case cases[] = {
      {"short", short_line, "line 3: expected 19 numbers (one limb's token), got 18"},
      {"word", "1 2 x" + std::string(16 * 2, ' ') + "\n", "'x' is not a number"},
      {"nan", std::string("nan") + good.substr(good.find(' ')), "line 1: 'nan' is not a finite"},
      {"inf", std::string("-inf") + good.substr(good.find(' ')), "is not a finite"},
      {"huge", std::string("1e60") + good.substr(good.find(' ')), "out of range"},
      {"empty", "", "no tokens"},
      {"comments_only", "# nothing\n\n", "no tokens"},
  };
  for (const Case& c : cases) {
    const std::string path = write(c.name + ".txt", c.text);
    auto out = run_command(kAmorph + " act --policy " + policy_path() + " --tokens " + path);
    EXPECT_EQ(out.status, 1) << c.name << ": " << out.output;
    EXPECT_NE(out.output.find(c.expect), std::string::npos) << c.name << ": " << out.output;
  }
  auto missing = run_command(kAmorph + " act --policy " + policy_path() + " --tokens /nonexistent");
  EXPECT_EQ(missing.status, 1);
  EXPECT_NE(missing.output.find("tokens file '/nonexistent': No such file or directory"),
            std::string::npos)
      << missing.output;
  // Bounded input: a device is not read at all, an endless line stops at the line limit, and
  // what is echoed back is cut short and escaped.
  auto device = run_command(kAmorph + " act --policy " + policy_path() + " --tokens /dev/zero");
  EXPECT_EQ(device.status, 1);
  EXPECT_NE(device.output.find("not a regular file"), std::string::npos) << device.output;
  auto endless = run_command("head -c 1000000 /dev/zero | " + kAmorph + " act --policy " +
                             policy_path() + " --tokens -");
  EXPECT_EQ(endless.status, 1);
  EXPECT_NE(endless.output.find("line 1 is longer than 65536 characters"), std::string::npos)
      << endless.output;
  auto escaped = run_command("printf '\\033[31m%0100d\\n' 7 | " + kAmorph + " act --policy " +
                             policy_path() + " --tokens -");
  EXPECT_EQ(escaped.status, 1);
  EXPECT_EQ(escaped.output.find('\033'), std::string::npos) << escaped.output;
  EXPECT_NE(escaped.output.find("\\x1b[31m0000"), std::string::npos) << escaped.output;
  EXPECT_LT(escaped.output.size(), 300u) << escaped.output;
  auto no_policy = run_command(kAmorph + " act --policy /nonexistent.amorph --tokens -");
  EXPECT_EQ(no_policy.status, 1);
  EXPECT_NE(no_policy.output.find("/nonexistent.amorph: No such file or directory"), std::string::npos);
  auto no_args = run_command(kAmorph + " act");
  EXPECT_EQ(no_args.status, 2);
  EXPECT_NE(no_args.output.find("missing required option --policy"), std::string::npos);
}

TEST_F(Cli, BenchWritesOneJsonLinePerCase) {
  auto out = run_command(kAmorph + " bench --policy " + policy_path() +
                         " --limbs 2,5 --calls 50 --warmup 5 --json --cpu -1"
                         " | /usr/bin/python3 -c 'import json,sys\n"
                         "for l in sys.stdin:\n"
                         "  d=json.loads(l); k=[\"limbs\",\"robots\",\"p50_us\",\"p99_us\",\"p999_us\",\"max_us\",\"gflops\"]\n"
                         "  assert all(x in d for x in k), d\n"
                         "  assert 0 < d[\"p50_us\"] <= d[\"p99_us\"] <= d[\"p999_us\"] <= d[\"max_us\"], d\n"
                         "  print(d[\"limbs\"], d[\"robots\"])'");
  EXPECT_EQ(out.status, 0) << out.output;
  EXPECT_EQ(out.output, "2 1\n5 1\n");
  auto bad = run_command(kAmorph + " bench --policy " + policy_path() + " --limbs 3,x");
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.output.find("--limbs expects comma-separated integers"), std::string::npos);
  // The body graph: star or a given list; a list that does not fit the cases is refused.
  const std::string bench = kAmorph + " bench --policy " + policy_path() +
                            " --calls 20 --warmup 2 --json --cpu -1";
  EXPECT_EQ(run_command(bench + " --limbs 4 --graph star").status, 0);
  EXPECT_EQ(run_command(bench + " --limbs 7 --parents -1,0,1,2,0,4,5").status, 0);
  auto mismatch = run_command(bench + " --limbs 4,7 --parents -1,0,1,2,0,4,5");
  EXPECT_EQ(mismatch.status, 2);
  EXPECT_NE(mismatch.output.find("--parents needs one --limbs value, its length (7)"),
            std::string::npos)
      << mismatch.output;
  EXPECT_EQ(run_command(bench + " --limbs 4 --graph ring").status, 2);
}

// --precision (act, bench, eval, serve share it): bf16 gives the runtime's bf16 actions, bench
// runs every case in each precision given and says which, and a name outside the table is a
// usage error that lists the table.
TEST_F(Cli, PrecisionOptionRunsTheRuntimesBf16) {
  const int n = 7;
  auto tokens = amorph::testing::random_tokens(n, 19, 13);
  const std::string path = write("tokens_bf16.txt", token_lines(tokens, n, 19));
  std::vector<float> parsed;
  std::istringstream in(token_lines(tokens, n, 19));
  for (float v; in >> v;) parsed.push_back(v);
  std::vector<float> fp32(n), bf16(n);
  for (Precision p : {Precision::kFp32, Precision::kBf16}) {
    LoadOptions o;
    o.precision = p;
    auto s = Session::create(Policy::load_buffer(bytes_->data(), bytes_->size(), o).policy, n);
    ASSERT_TRUE(s.ok());
    ASSERT_EQ(s.session->act(parsed.data(), n, (p == Precision::kBf16 ? bf16 : fp32).data()),
              ActStatus::kOk);
  }
  auto out = run_command(kAmorph + " act --policy " + policy_path() + " --tokens " + path +
                         " --precision bf16");
  ASSERT_EQ(out.status, 0) << out.output;
  std::istringstream lines(out.output);
  std::vector<float> got;
  for (float v; lines >> v;) got.push_back(v);
  ASSERT_EQ(got.size(), bf16.size()) << out.output;
  double apart = 0;
  for (int i = 0; i < n; ++i) {
    EXPECT_NEAR(got[i], bf16[i], 1e-8);
    apart = std::max(apart, static_cast<double>(std::abs(bf16[i] - fp32[i])));
  }
  EXPECT_GT(apart, 1e-6) << "bf16 and fp32 gave the same actions: was bf16 used?";

  auto bad = run_command(kAmorph + " act --policy " + policy_path() + " --tokens " + path +
                         " --precision fp16");
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.output.find("'fp16' is not one of fp32, bf16"), std::string::npos) << bad.output;

  auto bench = run_command(kAmorph + " bench --policy " + policy_path() +
                           " --limbs 2,5 --calls 20 --warmup 2 --json --cpu -1 --precision "
                           "fp32,bf16 | /usr/bin/python3 -c 'import json,sys\n"
                           "for l in sys.stdin: d=json.loads(l); print(d[\"limbs\"], "
                           "d[\"precision\"])'");
  EXPECT_EQ(bench.status, 0) << bench.output;
  EXPECT_EQ(bench.output, "2 fp32\n2 bf16\n5 fp32\n5 bf16\n");
  auto fp32_only = run_command(kAmorph + " bench --policy " + policy_path() +
                               " --calls 5 --warmup 0 --cpu -1 --kernels avx512_bf16");
  EXPECT_EQ(fp32_only.status, 1);
  EXPECT_NE(fp32_only.output.find("bf16 weights only"), std::string::npos) << fp32_only.output;
  EXPECT_EQ(run_command(kAmorph + " bench --policy " + policy_path() +
                        " --calls 5 --warmup 0 --cpu -1 --precision bf16,int8")
                .status,
            2);
}

}  // namespace
}  // namespace amorph
