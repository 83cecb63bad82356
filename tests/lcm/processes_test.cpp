// `amorph serve` and `amorph sim` as separate processes on udpm inside a network namespace this
// test makes (netns.h). serve, driven by a test robot that publishes observations made from
// random tokens: answers equal Session::act on the same tokens, faults are dropped and counted,
// SIGTERM stops it cleanly with final stats. sim against serve with several bodies (--json),
// serve killed (SIGKILL) and restarted mid-run while sim keeps stepping, two nodes on one network
// (reported by the sim and by both nodes), authenticated control with `amorph keygen` keys, a
// policy read from standard input (--policy -), and examples/lcm_round_trip as a robot's
// controller would run it.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <regex>
#include <set>

#include <lcm/lcm-cpp.hpp>

#include "amorph/node/messages.h"
#include "amorph/session.h"
#include "lcm/child_process.h"
#include "lcm/netns.h"
#include "lcm/robot_client.h"
#include "support/random_policy.h"
#include "support/tolerance.h"

namespace amorph {
namespace {

using namespace std::chrono_literals;
using testing::ChildProcess;
using testing::RobotClient;

const std::string kAmorph = AMORPH_BINARY;
constexpr int kF = 19;

class Processes : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string netns = testing::enter_private_network_namespace();
    ASSERT_EQ(netns, "") << netns;
    ASSERT_TRUE(testing::only_loopback()) << "refusing udpm outside a private namespace";
    dir_ = ::testing::TempDir() + "/amorph_serve_test_" + std::to_string(getpid());
    std::filesystem::create_directories(dir_);
    bytes_ = testing::random_policy_bytes(testing::paper_actor_config(), 21);
    std::ofstream(dir_ + "/actor.amorph", std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes_.data()), bytes_.size());
    policy_ = Policy::load_buffer(bytes_.data(), bytes_.size()).policy;
    ASSERT_TRUE(policy_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  void start_serve(ChildProcess& p, const std::vector<std::string>& extra = {}) {
    std::vector<std::string> argv = {kAmorph, "serve", "--policy", dir_ + "/actor.amorph",
                                     "--lcm-url", testing::kNamespacedUdpm, "--stats-seconds",
                                     "0.5"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    ASSERT_TRUE(p.start(argv, dir_ + "/serve.out", dir_ + "/serve.err"));
  }

  // Waits until serve says it is serving (its subscriptions exist from then on).
  void wait_until_started(ChildProcess& p) {
    for (int i = 0; i < 500 && p.err().find("for up to") == std::string::npos; ++i)
      std::this_thread::sleep_for(10ms);
    ASSERT_NE(p.err().find("for up to"), std::string::npos) << p.err();
  }
  void start_sim(ChildProcess& p, const std::vector<std::string>& extra) {
    std::vector<std::string> argv = {kAmorph, "sim", "--lcm-url", testing::kNamespacedUdpm,
                                     "--json"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    ASSERT_TRUE(p.start(argv, dir_ + "/sim.out", dir_ + "/sim.err"));
  }

  // Announces and publishes until the node answers (it needs a moment to start); returns the
  // next sequence.
  int64_t wait_until_serving(RobotClient& client, int32_t robot) {
    auto tokens = testing::random_tokens(3, kF, 1);
    for (int64_t seq = 1; seq < 200; ++seq) {
      client.announce(robot, 3, kF);
      client.observe(robot, seq, 3, kF, tokens);
      if (client.wait_for(robot, seq, 50ms)) return seq + 1;
    }
    ADD_FAILURE() << "amorph serve never answered";
    return 0;
  }

  std::vector<float> direct_act(const std::vector<float>& t, int n) {
    auto s = Session::create(policy_, n);
    std::vector<float> a(static_cast<size_t>(n));
    EXPECT_EQ(s.session->act(t.data(), n, a.data()), ActStatus::kOk);
    return a;
  }

  std::string dir_;
  std::vector<uint8_t> bytes_;
  std::shared_ptr<const Policy> policy_;
};

TEST_F(Processes, AnswersMixedRobotsLikeSessionActAndStopsCleanly) {
  ChildProcess serve;
  start_serve(serve);
  lcm::LCM lcm(testing::kNamespacedUdpm);
  ASSERT_TRUE(lcm.good());
  RobotClient client(&lcm, /*own_thread=*/true);
  int64_t seq = wait_until_serving(client, 99);
  ASSERT_GT(seq, 0);

  const std::vector<int> limbs = {4, 7, 9, 13, 1, 20};
  for (size_t r = 0; r < limbs.size(); ++r) client.announce(static_cast<int32_t>(r), limbs[r], kF);
  for (int step = 0; step < 40; ++step, ++seq) {
    std::vector<std::vector<float>> tokens;
    for (size_t r = 0; r < limbs.size(); ++r) {
      tokens.push_back(testing::random_tokens(limbs[r], kF, 1000 * step + r));
      client.observe(static_cast<int32_t>(r), seq, limbs[r], kF, tokens.back());
    }
    for (size_t r = 0; r < limbs.size(); ++r) {
      auto a = client.wait_for(static_cast<int32_t>(r), seq, 2000ms);
      ASSERT_TRUE(a.has_value()) << "robot " << r << " step " << step;
      auto want = direct_act(tokens[r], limbs[r]);
      ASSERT_TRUE(testing::all_close(a->actions, want, want.size(), 1e-5, 1e-5)) << r;
    }
  }
  // Faults over the wire: garbage, a wrong type, NaN tokens, too many limbs, a stale sequence.
  std::mt19937 rng(1);
  for (int i = 0; i < 20; ++i) {
    std::vector<uint8_t> g(1 + rng() % 200);
    for (auto& x : g) x = static_cast<uint8_t>(rng());
    client.publish_raw(node::kObservationChannel, g);
  }
  auto nan_tokens = testing::random_tokens(4, kF, 3);
  nan_tokens[5] = NAN;
  client.observe(0, seq++, 4, kF, nan_tokens);
  client.observe(0, seq++, 40, kF, testing::random_tokens(40, kF, 4));
  client.observe(0, 1, 4, kF, testing::random_tokens(4, kF, 5));  // stale
  auto tokens = testing::random_tokens(4, kF, 6);
  client.observe(0, seq, 4, kF, tokens);
  auto a = client.wait_for(0, seq, 2000ms);
  ASSERT_TRUE(a.has_value()) << "the node stopped answering after the faults";
  EXPECT_EQ(client.count(0, seq - 1), 0);
  EXPECT_EQ(client.count(0, seq - 2), 0);

  serve.signal(SIGTERM);
  ASSERT_EQ(serve.wait(3000ms), 0) << serve.err();
  const std::string err = serve.err();
  EXPECT_NE(err.find("final:"), std::string::npos) << err;
  EXPECT_NE(err.find("stopped on SIGTERM"), std::string::npos) << err;
  EXPECT_NE(err.find("non_finite 1"), std::string::npos) << err;
  EXPECT_NE(err.find("too_many_limbs 1"), std::string::npos) << err;
  EXPECT_NE(err.find("stale 1"), std::string::npos) << err;
  EXPECT_NE(err.find("wrong_type"), std::string::npos) << err;
  EXPECT_NE(err.find("calls/s"), std::string::npos) << err;
}

// --policy -: the policy read from standard input answers as the file does.
TEST_F(Processes, ServesAPolicyReadFromStandardInput) {
  ChildProcess serve;
  // A shell only to connect standard input to the file; exec leaves serve itself as the child.
  ASSERT_TRUE(serve.start({"/bin/sh", "-c",
                           "exec \"$0\" serve --policy - --lcm-url \"$1\" --stats-seconds 0.5 "
                           "< \"$2\"",
                           kAmorph, testing::kNamespacedUdpm, dir_ + "/actor.amorph"},
                          dir_ + "/serve.out", dir_ + "/serve.err"));
  wait_until_started(serve);
  EXPECT_NE(serve.err().find("amorph serve: standard input ("), std::string::npos) << serve.err();
  lcm::LCM lcm(testing::kNamespacedUdpm);
  ASSERT_TRUE(lcm.good());
  RobotClient client(&lcm, /*own_thread=*/true);
  int64_t seq = wait_until_serving(client, 99);
  ASSERT_GT(seq, 0);
  const int limbs = 7;
  client.announce(1, limbs, kF);
  auto tokens = testing::random_tokens(limbs, kF, 31);
  client.observe(1, seq, limbs, kF, tokens);
  auto a = client.wait_for(1, seq, 2000ms);
  ASSERT_TRUE(a.has_value());
  auto want = direct_act(tokens, limbs);
  EXPECT_TRUE(testing::all_close(a->actions, want, want.size(), 1e-5, 1e-5));
  serve.signal(SIGTERM);
  EXPECT_EQ(serve.wait(3000ms), 0) << serve.err();
  EXPECT_NE(serve.err().find("stopped on SIGTERM"), std::string::npos) << serve.err();
}

#ifdef AMORPH_EXAMPLE_ROUND_TRIP
TEST_F(Processes, TheRoundTripExampleIsAnswered) {
  ChildProcess serve;
  start_serve(serve);
  wait_until_started(serve);
  ChildProcess example;
  ASSERT_TRUE(example.start({AMORPH_EXAMPLE_ROUND_TRIP}, dir_ + "/ex.out", dir_ + "/ex.err"));
  ASSERT_EQ(example.wait(10000ms), 0) << example.err();
  EXPECT_NE(example.out().find("answered in"), std::string::npos) << example.out();
  EXPECT_NE(example.out().find("limb 6:"), std::string::npos) << example.out();
  serve.signal(SIGTERM);
  EXPECT_EQ(serve.wait(3000ms), 0);
}
#endif

TEST_F(Processes, RefusesABadPolicyFileAndAnUnusableUrl) {
  {
    std::ofstream(dir_ + "/bad.amorph") << "not a policy";
    ChildProcess p;
    ASSERT_TRUE(p.start({kAmorph, "serve", "--policy", dir_ + "/bad.amorph", "--lcm-url",
                         testing::kNamespacedUdpm},
                        dir_ + "/o", dir_ + "/e"));
    EXPECT_EQ(p.wait(5000ms), 1);
    EXPECT_NE(p.err().find("not_a_policy_file"), std::string::npos) << p.err();
  }
  {
    ChildProcess p;
    ASSERT_TRUE(p.start({kAmorph, "serve", "--policy", dir_ + "/actor.amorph", "--lcm-url",
                         "nosuchprovider://x"},
                        dir_ + "/o", dir_ + "/e"));
    EXPECT_EQ(p.wait(5000ms), 1);
    EXPECT_NE(p.err().find("LCM did not start"), std::string::npos) << p.err();
  }
  for (const char* bad : {"--max-limbs=0", "--max-robots=0", "--rt-priority=100"}) {
    const std::string arg = bad;
    const size_t eq = arg.find('=');
    ChildProcess p;
    ASSERT_TRUE(p.start({kAmorph, "serve", "--policy", dir_ + "/actor.amorph", arg.substr(0, eq),
                         arg.substr(eq + 1)},
                        dir_ + "/o", dir_ + "/e"));
    EXPECT_EQ(p.wait(5000ms), 2) << bad;
  }
}

#ifdef AMORPH_TEST_SIM
// One robot's object from amorph sim --json, read field by field.
struct SimRobot {
  std::string env;
  double steps = -1, answered = -1, misses = -1, rtt_p50 = -1, rtt_p99 = -1, rtt_max = -1;
  double arrival_p50 = -1, arrival_max = -1, step_samples = -1;
  int thread = -1;
  bool rtt_null = false;
};

double json_number(const std::string& obj, const std::string& key, bool* is_null = nullptr) {
  std::smatch m;
  if (!std::regex_search(obj, m, std::regex("\"" + key + "\":(null|-?[0-9.eE+-]+)"))) {
    ADD_FAILURE() << "no " << key << " in " << obj;
    return -1;
  }
  if (m[1] == "null") {
    if (is_null) *is_null = true;
    return -1;
  }
  return std::stod(m[1]);
}

std::vector<SimRobot> parse_sim_json(const std::string& out) {
  std::vector<SimRobot> robots;
  const std::regex env_re("\\{\"env\":\"([^\"]*)\"");
  auto begin = std::sregex_iterator(out.begin(), out.end(), env_re);
  std::vector<std::pair<size_t, std::string>> starts;
  for (auto it = begin; it != std::sregex_iterator(); ++it)
    starts.emplace_back(static_cast<size_t>(it->position()), (*it)[1]);
  for (size_t i = 0; i < starts.size(); ++i) {
    const size_t end = i + 1 < starts.size() ? starts[i + 1].first : out.size();
    const std::string obj = out.substr(starts[i].first, end - starts[i].first);
    SimRobot r;
    r.env = starts[i].second;
    r.steps = json_number(obj, "steps");
    r.answered = json_number(obj, "answered");
    r.misses = json_number(obj, "deadline_misses");
    r.rtt_p50 = json_number(obj, "rtt_p50_us", &r.rtt_null);
    r.rtt_p99 = json_number(obj, "rtt_p99_us");
    r.rtt_max = json_number(obj, "rtt_max_us");
    if (!r.rtt_null) {
      r.arrival_p50 = json_number(obj, "arrival_rtt_p50_us");
      r.arrival_max = json_number(obj, "arrival_rtt_max_us");
    }
    r.step_samples = json_number(obj, "step_samples");
    r.thread = static_cast<int>(json_number(obj, "thread"));
    json_number(obj, "return");
    robots.push_back(r);
  }
  return robots;
}

const std::vector<std::string> kBodies = {"walker_7_main", "humanoid_2d_9_full",
                                          "cheetah_4_front", "hopper_3", "walker_2_main"};

std::string joined(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ",") + x;
  return s;
}

TEST_F(Processes, SimJsonAgainstServeWithSeveralBodies) {
  ChildProcess serve;
  start_serve(serve);
  wait_until_started(serve);
  {
    // Lockstep: every step answered, whatever the machine's load.
    ChildProcess sim;
    start_sim(sim, {"--envs", joined(kBodies), "--rate", "200", "--seconds", "1", "--lockstep",
                    "--policy-timeout-ms", "2000", "--sim-threads", "2"});
    ASSERT_EQ(sim.wait(60000ms), 0) << sim.err();
    const auto robots = parse_sim_json(sim.out());
    ASSERT_EQ(robots.size(), kBodies.size()) << sim.out();
    EXPECT_EQ(json_number(sim.out(), "sim_threads"), 2);
    std::set<int> threads;
    for (size_t i = 0; i < robots.size(); ++i) {
      EXPECT_EQ(robots[i].env, kBodies[i]);
      EXPECT_EQ(robots[i].steps, 200) << robots[i].env;
      EXPECT_EQ(robots[i].answered, 200) << robots[i].env;
      EXPECT_EQ(robots[i].misses, 0) << robots[i].env;
      EXPECT_GT(robots[i].rtt_p50, 0) << robots[i].env;
      EXPECT_LE(robots[i].rtt_p50, robots[i].rtt_p99);
      EXPECT_LE(robots[i].rtt_p99, robots[i].rtt_max);
      // Each answer arrives at the socket before the loop handles it, so every order statistic
      // of the arrival times is at most the handling one's.
      EXPECT_LE(robots[i].arrival_p50, robots[i].rtt_p50) << robots[i].env;
      EXPECT_LE(robots[i].arrival_max, robots[i].rtt_max) << robots[i].env;
      EXPECT_EQ(robots[i].step_samples, 200) << robots[i].env;
      threads.insert(robots[i].thread);
    }
    EXPECT_EQ(threads, (std::set<int>{0, 1})) << "both stepping threads had robots";
  }
  {
    // Real time at 200 Hz: the summary adds up; most steps are answered in time even on a
    // loaded 2-core machine (the benchmark, not this test, measures how many). A 2.5 s run
    // prints two progress lines on stderr.
    ChildProcess sim;
    start_sim(sim, {"--envs", joined(kBodies), "--rate", "200", "--seconds", "2.5"});
    ASSERT_EQ(sim.wait(60000ms), 0) << sim.err();
    EXPECT_NE(sim.err().find("amorph sim: 1 s | step "), std::string::npos) << sim.err();
    EXPECT_NE(sim.err().find("amorph sim: 2 s | step "), std::string::npos) << sim.err();
    EXPECT_NE(sim.err().find(" of 500 | misses "), std::string::npos) << sim.err();
    EXPECT_NE(sim.err().find(", last second "), std::string::npos) << sim.err();
    EXPECT_NE(sim.err().find(" | arrival p50 "), std::string::npos) << sim.err();
    const auto robots = parse_sim_json(sim.out());
    ASSERT_EQ(robots.size(), kBodies.size()) << sim.out();
    for (const SimRobot& r : robots) {
      EXPECT_EQ(r.steps, 500) << r.env;
      EXPECT_EQ(r.answered + r.misses, r.steps) << r.env;
      EXPECT_GE(r.answered, 250) << r.env;
    }
  }
  serve.signal(SIGTERM);
  EXPECT_EQ(serve.wait(3000ms), 0);
  EXPECT_NE(serve.err().find("5 robots"), std::string::npos) << serve.err();
}

// Every policy shipped in policies/ (the transformer and the graph policies the demo can run:
// tools/demo.sh POLICY) serves the demo's walkers, trained and unseen, over LCM: every step of
// a lockstep run answered, nothing refused for its graph.
TEST_F(Processes, EveryShippedPolicyServesTheDemoWalkers) {
  int policies = 0;
  for (const auto& entry : std::filesystem::directory_iterator(AMORPH_POLICIES_DIR)) {
    if (entry.path().extension() != ".amorph") continue;
    ++policies;
    SCOPED_TRACE(entry.path().string());
    ChildProcess serve;
    ASSERT_TRUE(serve.start({kAmorph, "serve", "--policy", entry.path().string(), "--lcm-url",
                             testing::kNamespacedUdpm, "--stats-seconds", "0"},
                            dir_ + "/serve.out", dir_ + "/serve.err"));
    wait_until_started(serve);
    ChildProcess sim;
    start_sim(sim, {"--envs", "walker_2_main,walker_7_main,walker_3_main,walker_6_main", "--rate",
                    "100", "--seconds", "0.5", "--lockstep", "--policy-timeout-ms", "2000"});
    ASSERT_EQ(sim.wait(60000ms), 0) << sim.err();
    const auto robots = parse_sim_json(sim.out());
    ASSERT_EQ(robots.size(), 4u) << sim.out();
    for (const SimRobot& r : robots) {
      EXPECT_EQ(r.answered, 50) << r.env;
      EXPECT_EQ(r.misses, 0) << r.env;
    }
    serve.signal(SIGTERM);
    EXPECT_EQ(serve.wait(3000ms), 0);
    EXPECT_NE(serve.err().find("4 robots"), std::string::npos) << serve.err();
    EXPECT_EQ(serve.err().find("unsupported_graph"), std::string::npos) << serve.err();
  }
  EXPECT_GE(policies, 1);
}

TEST_F(Processes, ServeKilledAndRestartedWhileSimKeepsStepping) {
  ChildProcess serve;
  start_serve(serve);
  wait_until_started(serve);
  ChildProcess sim;
  // 300 steps at 100 Hz; announcements every 0.2 s so that the new node learns the bodies.
  start_sim(sim, {"--envs", "walker_7_main,hopper_3,humanoid_2d_9_full", "--rate", "100",
                  "--seconds", "3", "--announce-seconds", "0.2"});
  std::this_thread::sleep_for(800ms);
  serve.signal(SIGKILL);
  EXPECT_EQ(serve.wait(2000ms), 128 + SIGKILL);
  std::this_thread::sleep_for(800ms);
  ChildProcess again;
  start_serve(again);
  wait_until_started(again);
  ASSERT_EQ(sim.wait(30000ms), 0) << sim.err();
  const auto robots = parse_sim_json(sim.out());
  ASSERT_EQ(robots.size(), 3u) << sim.out();
  for (const SimRobot& r : robots) {
    EXPECT_EQ(r.steps, 300) << r.env;
    EXPECT_EQ(r.answered + r.misses, r.steps) << r.env;
    // ~80 steps without a node (plus the restart): misses, not a crash or a hang...
    EXPECT_GE(r.misses, 60) << r.env;
    // ...and control came back for most of the ~130 steps after the restart.
    EXPECT_GE(r.answered, 120) << r.env;
  }
  again.signal(SIGTERM);
  ASSERT_EQ(again.wait(3000ms), 0);
  // The restarted node answered the robots it learnt about.
  std::smatch m;
  const std::string err = again.err();
  ASSERT_TRUE(std::regex_search(err, m, std::regex("final: .*answered ([0-9]+)"))) << err;
  EXPECT_GE(std::stoi(m[1]), 3 * 120) << err;
}

TEST_F(Processes, TwoNodesOnOneNetworkAreReportedByTheSimAndByBothNodes) {
  ChildProcess first, second;
  start_serve(first);
  wait_until_started(first);
  std::vector<std::string> argv = {kAmorph, "serve", "--policy", dir_ + "/actor.amorph",
                                   "--lcm-url", testing::kNamespacedUdpm, "--stats-seconds", "0.5"};
  ASSERT_TRUE(second.start(argv, dir_ + "/serve2.out", dir_ + "/serve2.err"));
  wait_until_started(second);
  ChildProcess sim;
  start_sim(sim, {"--envs", "walker_7_main,hopper_3", "--rate", "100", "--seconds", "1",
                  "--lockstep", "--policy-timeout-ms", "2000"});
  EXPECT_EQ(sim.wait(30000ms), 1) << sim.err();
  EXPECT_NE(sim.err().find("WARNING: robot 0 (walker_7_main) is answered by two policy nodes"),
            std::string::npos)
      << sim.err();
  EXPECT_NE(sim.err().find("2 of 2 robots were answered by two policy nodes"), std::string::npos)
      << sim.err();
  // Each robot still followed one node: every step answered once, the other node's refused.
  const auto robots = parse_sim_json(sim.out());
  ASSERT_EQ(robots.size(), 2u) << sim.out();
  for (const SimRobot& r : robots) EXPECT_EQ(r.answered, 100) << r.env;
  EXPECT_NE(sim.out().find("\"other_node\":"), std::string::npos) << sim.out();
  for (ChildProcess* node : {&first, &second}) {
    node->signal(SIGTERM);
    EXPECT_EQ(node->wait(3000ms), 0);
    EXPECT_NE(node->err().find("WARNING: another policy node"), std::string::npos) << node->err();
  }
}

TEST_F(Processes, AuthenticatedControlTakesOnlyMessagesUnderTheSharedKey) {
  const std::string key = dir_ + "/key", other = dir_ + "/other";
  for (const std::string& k : {key, other}) {
    ChildProcess keygen;
    ASSERT_TRUE(keygen.start({kAmorph, "keygen", k}, dir_ + "/kg.out", dir_ + "/kg.err"));
    ASSERT_EQ(keygen.wait(5000ms), 0) << keygen.err();
  }
  {
    ChildProcess keygen;  // never over an existing key
    ASSERT_TRUE(keygen.start({kAmorph, "keygen", key}, dir_ + "/kg.out", dir_ + "/kg.err"));
    EXPECT_EQ(keygen.wait(5000ms), 1);
    EXPECT_NE(keygen.err().find("never overwritten"), std::string::npos) << keygen.err();
  }
  {
    const std::string open_key = dir_ + "/open_key";
    std::filesystem::copy_file(key, open_key);
    std::filesystem::permissions(open_key, std::filesystem::perms::others_read,
                                 std::filesystem::perm_options::add);
    ChildProcess refused;
    start_serve(refused, {"--auth-key", open_key});
    EXPECT_EQ(refused.wait(5000ms), 1);
    EXPECT_NE(refused.err().find("chmod 600"), std::string::npos) << refused.err();
  }
  ChildProcess serve;
  start_serve(serve, {"--auth-key", key});
  wait_until_started(serve);
  EXPECT_NE(serve.err().find("authenticated"), std::string::npos) << serve.err();
  {
    ChildProcess sim;
    start_sim(sim, {"--envs", "walker_7_main,hopper_3", "--rate", "100", "--seconds", "1",
                    "--lockstep", "--policy-timeout-ms", "2000", "--auth-key", key});
    ASSERT_EQ(sim.wait(30000ms), 0) << sim.err();
    for (const SimRobot& r : parse_sim_json(sim.out())) EXPECT_EQ(r.answered, 100) << r.env;
  }
  // A robot without the key, or with another key, is not served; the node counts why.
  for (const std::vector<std::string>& auth :
       {std::vector<std::string>{}, std::vector<std::string>{"--auth-key", other}}) {
    ChildProcess sim;
    std::vector<std::string> args = {"--envs", "hopper_3", "--rate", "100", "--seconds", "0.3"};
    args.insert(args.end(), auth.begin(), auth.end());
    start_sim(sim, args);
    EXPECT_EQ(sim.wait(30000ms), 1) << sim.err();
    EXPECT_NE(sim.err().find("1 of 1 robots got no answer at all"), std::string::npos)
        << sim.err();
  }
  serve.signal(SIGTERM);
  ASSERT_EQ(serve.wait(3000ms), 0);
  std::smatch m;
  const std::string err = serve.err();
  ASSERT_TRUE(std::regex_search(err, m, std::regex("final: .*drops \\(obs\\): [^|]*bad_mac ([0-9]+)")))
      << err;
  EXPECT_GE(std::stoi(m[1]), 2 * 25) << "both keyless and wrong-key robots' observations";
  EXPECT_EQ(err.find("WARNING"), std::string::npos) << err;
}

// --channel-prefix: two fleets share one network without hearing each other.
TEST_F(Processes, ChannelPrefixesKeepFleetsApart) {
  ChildProcess serve;
  start_serve(serve, {"--channel-prefix", "ARM_"});
  wait_until_started(serve);
  EXPECT_NE(serve.err().find("channels ARM_AMORPH_*"), std::string::npos) << serve.err();
  {
    ChildProcess sim;
    start_sim(sim, {"--envs", "hopper_3", "--rate", "100", "--seconds", "0.5", "--lockstep",
                    "--policy-timeout-ms", "2000", "--channel-prefix", "ARM_"});
    ASSERT_EQ(sim.wait(30000ms), 0) << sim.err();
    const auto robots = parse_sim_json(sim.out());
    ASSERT_EQ(robots.size(), 1u);
    EXPECT_EQ(robots[0].answered, 50);
  }
  {
    ChildProcess sim;  // the plain channel names: another fleet, nobody serves it
    start_sim(sim, {"--envs", "hopper_3", "--rate", "100", "--seconds", "0.3"});
    EXPECT_EQ(sim.wait(30000ms), 1) << sim.err();
  }
  {
    ChildProcess sim;
    start_sim(sim, {"--envs", "hopper_3", "--channel-prefix", "arm-1"});
    EXPECT_EQ(sim.wait(30000ms), 2);
    EXPECT_NE(sim.err().find("letters, digits and '_' only"), std::string::npos) << sim.err();
  }
  serve.signal(SIGTERM);
  EXPECT_EQ(serve.wait(3000ms), 0);
}

TEST_F(Processes, SimWithNoNodeAnsweringSaysSoAndFails) {
  ChildProcess sim;
  start_sim(sim, {"--envs", "hopper_3,walker_2_main", "--rate", "100", "--seconds", "0.3"});
  EXPECT_EQ(sim.wait(10000ms), 1) << sim.err();
  EXPECT_NE(sim.err().find("2 of 2 robots got no answer at all"), std::string::npos) << sim.err();
}

TEST_F(Processes, SimRefusesBadArgumentsAndStopsEarlyOnSigint) {
  {
    ChildProcess sim;
    start_sim(sim, {"--envs", "walker_7_main,no_such_body"});
    EXPECT_EQ(sim.wait(10000ms), 1);
    EXPECT_NE(sim.err().find("no_such_body"), std::string::npos) << sim.err();
  }
  for (const char* rate_or_prio : {"--rate", "--rt-priority"}) {
    ChildProcess sim;
    start_sim(sim, {"--envs", "hopper_3", rate_or_prio, std::string(rate_or_prio) == "--rate" ? "0" : "-1"});
    EXPECT_EQ(sim.wait(10000ms), 2) << rate_or_prio;
  }
  for (const std::vector<std::string> bad :
       {std::vector<std::string>{"--sim-threads", "257"}, {"--sim-threads", "-1"}, {"--cpu", "-2"}}) {
    ChildProcess sim;
    std::vector<std::string> args = {"--envs", "hopper_3"};
    args.insert(args.end(), bad.begin(), bad.end());
    start_sim(sim, args);
    EXPECT_EQ(sim.wait(10000ms), 2) << bad[0] << " " << bad[1];
  }
  {
    ChildProcess sim;
    start_sim(sim, {"--envs", "hopper_3", "--sim-threads", "300"});
    sim.wait(10000ms);
    EXPECT_NE(sim.err().find("must be in 0..256"), std::string::npos) << sim.err();
  }
  {
    ChildProcess sim;
    start_sim(sim, {"--envs", "hopper_3", "--rate", "100", "--seconds", "30"});
    std::this_thread::sleep_for(500ms);
    sim.signal(SIGINT);
    ASSERT_EQ(sim.wait(5000ms), 130) << sim.err();  // as `amorph train` after a signal
    const auto robots = parse_sim_json(sim.out());
    ASSERT_EQ(robots.size(), 1u) << sim.out();
    EXPECT_GT(robots[0].steps, 0);
    EXPECT_LT(robots[0].steps, 3000);
    EXPECT_EQ(robots[0].misses, robots[0].steps) << "no node ran";
    EXPECT_TRUE(robots[0].rtt_null);
  }
}

#endif  // AMORPH_TEST_SIM

}  // namespace
}  // namespace amorph
