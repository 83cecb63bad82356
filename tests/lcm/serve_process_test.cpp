// `amorph serve` as a robot runs it: a separate process on udpm inside a network namespace this
// test makes (netns.h), driven by a test robot that publishes observations made from random
// tokens. Answers must equal Session::act on the same tokens; faults are dropped and counted;
// SIGTERM stops it cleanly with final stats.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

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

class ServeProcess : public ::testing::Test {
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

  // Publishes until the node answers (it needs a moment to start); returns the next sequence.
  int64_t wait_until_serving(RobotClient& client, int32_t robot) {
    auto tokens = testing::random_tokens(3, kF, 1);
    for (int64_t seq = 1; seq < 200; ++seq) {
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

TEST_F(ServeProcess, AnswersMixedRobotsLikeSessionActAndStopsCleanly) {
  ChildProcess serve;
  start_serve(serve);
  lcm::LCM lcm(testing::kNamespacedUdpm);
  ASSERT_TRUE(lcm.good());
  RobotClient client(&lcm, /*own_thread=*/true);
  int64_t seq = wait_until_serving(client, 99);
  ASSERT_GT(seq, 0);

  const std::vector<int> limbs = {4, 7, 9, 13, 1, 20};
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
  auto tokens = testing::random_tokens(7, kF, 6);
  client.observe(0, seq, 7, kF, tokens);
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

TEST_F(ServeProcess, RefusesABadPolicyFileAndAnUnusableUrl) {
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
  {
    ChildProcess p;
    ASSERT_TRUE(p.start({kAmorph, "serve", "--policy", dir_ + "/actor.amorph", "--max-limbs",
                         "0"},
                        dir_ + "/o", dir_ + "/e"));
    EXPECT_EQ(p.wait(5000ms), 2);
  }
}

}  // namespace
}  // namespace amorph
