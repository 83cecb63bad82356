// A policy node on one host serving a sim on another, over LCM udpm with ttl=1 (docs/lcm.md,
// "Robots on other hosts"). Two network namespaces of the test's own stand for the two hosts:
// the test process moves into a new one (the sim's host), starts `amorph serve` in another
// (`unshare --net`, the node's host), and joins them by a veth pair it creates, with a
// link-local address at each end and the multicast route (224.0.0.0/4) on the veth. Each
// namespace holds nothing but lo and its end of the pair, which both sides check before any
// traffic; the machine's own network is never touched, and everything vanishes with the two
// processes (a namespace goes with its last process, a veth pair with either end). The truth that
// the traffic crossed the link is the link's own packet counters, and ttl=0 (which never leaves a
// host) reaches no node at all. Needs root or CAP_SYS_ADMIN and iproute2's `ip`; skips without.
#include <gtest/gtest.h>
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "lcm/child_process.h"
#include "support/run_command.h"

namespace amorph {
namespace {

using namespace std::chrono_literals;
using testing::ChildProcess;
using testing::run_command;

// ttl=1: multicast goes out of the host onto its link, and no router passes it on.
const std::string kLinkUdpm = "udpm://239.255.76.67:7667?ttl=1";
const std::string kHostUdpm = "udpm://239.255.76.67:7667?ttl=0";  // never leaves a host
// Link-local addresses (RFC 3927: valid on one link, never routed), one per end of the veth.
constexpr const char* kSimAddress = "169.254.77.1/30";
constexpr const char* kNodeAddress = "169.254.77.2/30";
constexpr const char* kSimLink = "amorph_sim0";
constexpr const char* kNodeLink = "amorph_node0";

std::string find_ip() {
  for (const char* p : {"/usr/sbin/ip", "/sbin/ip", "/usr/bin/ip", "/bin/ip"})
    if (access(p, X_OK) == 0) return p;
  return "";
}

std::string find_unshare() {
  for (const char* p : {"/usr/bin/unshare", "/bin/unshare"})
    if (access(p, X_OK) == 0) return p;
  return "";
}

// Packets through an interface of this process's namespace (/proc/self/net/dev).
struct LinkCounts {
  long long rx_packets = -1, tx_packets = -1;
};
LinkCounts link_counts(const std::string& name) {
  std::ifstream in("/proc/self/net/dev");
  std::string line;
  LinkCounts c;
  while (std::getline(in, line)) {
    const size_t colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::string ifname = line.substr(0, colon);
    ifname.erase(0, ifname.find_first_not_of(' '));
    if (ifname != name) continue;
    std::istringstream fields(line.substr(colon + 1));
    long long v[10] = {};
    for (long long& x : v) fields >> x;
    c.rx_packets = v[1];  // bytes, packets, errs, drop, fifo, frame, compressed, multicast
    c.tx_packets = v[9];  // then bytes, packets, ...
  }
  return c;
}

// The interfaces of this process's namespace, by name, sorted.
std::vector<std::string> interfaces() {
  std::ifstream in("/proc/self/net/dev");
  std::string line;
  std::vector<std::string> names;
  while (std::getline(in, line)) {
    const size_t colon = line.find(':');
    if (colon == std::string::npos) continue;  // the two heading lines
    std::string name = line.substr(0, colon);
    name.erase(0, name.find_first_not_of(' '));
    names.push_back(name);
  }
  std::sort(names.begin(), names.end());
  return names;
}

// The network namespace of a process, as the kernel names it ("net:[4026532281]").
std::string netns_of(const std::string& pid) {
  std::error_code ec;
  return std::filesystem::read_symlink("/proc/" + pid + "/ns/net", ec).string();
}

class TwoHosts : public ::testing::Test {
 protected:
  void SetUp() override {
    ip_ = find_ip();
    unshare_ = find_unshare();
    if (ip_.empty() || unshare_.empty())
      GTEST_SKIP() << "needs iproute2's ip and util-linux's unshare to make the two hosts";
    // The sim's host: a namespace of our own, from now on for this process and its children.
    if (::unshare(CLONE_NEWNET) != 0)
      GTEST_SKIP() << "unshare(CLONE_NEWNET) failed: " << std::strerror(errno)
                   << " (this test makes two network namespaces: it needs root or "
                      "CAP_SYS_ADMIN)";
    ASSERT_EQ(sh(ip_ + " link set lo up"), 0);
    dir_ = ::testing::TempDir() + "/amorph_hosts_test_" + std::to_string(getpid());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override {
    if (!dir_.empty()) std::filesystem::remove_all(dir_);
  }

  int sh(const std::string& command) {
    const testing::CommandResult r = run_command(command);
    if (r.status != 0) ADD_FAILURE() << command << ": " << r.output;
    return r.status;
  }

  // The node's host: `amorph serve` in a new namespace, which waits for its end of the veth,
  // brings it up with its address and the multicast route, checks that it has nothing else, and
  // only then starts serving. Then this host's end. Returns when the node is serving.
  void start_node_host(ChildProcess& serve) {
    const std::string script =
        "ip=$1; shift; i=0\n"
        "while ! $ip link show " + std::string(kNodeLink) + " >/dev/null 2>&1; do\n"
        "  i=$((i + 1)); [ $i -lt 1000 ] || { echo 'no veth end arrived' >&2; exit 97; }\n"
        "  sleep 0.01\n"
        "done\n"
        "$ip link set lo up && $ip addr add " + kNodeAddress + " dev " + kNodeLink +
        " && $ip link set " + kNodeLink + " up && $ip route add 224.0.0.0/4 dev " + kNodeLink +
        " || exit 98\n"
        "n=$($ip -o link | wc -l)\n"
        "[ \"$n\" = 2 ] || { echo \"the node's namespace has $n interfaces\" >&2; exit 99; }\n"
        "exec \"$@\"\n";
    ASSERT_TRUE(serve.start({unshare_, "--net", "/bin/sh", "-c", script, "sh", ip_, AMORPH_BINARY,
                             "serve", "--policy", AMORPH_POLICY, "--lcm-url", kLinkUdpm,
                             "--stats-seconds", "0"},
                            dir_ + "/serve.out", dir_ + "/serve.err"));
    // Its pid names the node's namespace once unshare(1) has made it: wait for that (before, the
    // veth end would land in this namespace).
    const std::string pid = std::to_string(serve.pid()), own = netns_of("self");
    for (int i = 0; i < 500 && netns_of(pid) == own; ++i) std::this_thread::sleep_for(10ms);
    const std::string theirs = netns_of(pid);
    ASSERT_FALSE(theirs.empty()) << serve.err();
    ASSERT_NE(theirs, own) << "the node's host never got a namespace of its own";
    const testing::CommandResult veth = run_command(ip_ + " link add " + kSimLink +
                                                    " type veth peer name " + kNodeLink +
                                                    " netns " + pid);
    if (veth.status != 0 && (veth.output.find("not supported") != std::string::npos ||
                             veth.output.find("Unknown device type") != std::string::npos))
      GTEST_SKIP() << "this kernel makes no veth pairs: " << veth.output;
    ASSERT_EQ(veth.status, 0) << veth.output;
    ASSERT_EQ(sh(ip_ + " addr add " + kSimAddress + " dev " + kSimLink + " && " + ip_ +
                 " link set " + kSimLink + " up && " + ip_ + " route add 224.0.0.0/4 dev " +
                 kSimLink),
              0);
    ASSERT_EQ(interfaces(), (std::vector<std::string>{kSimLink, "lo"}))
        << "refusing udpm: the sim's namespace has more than lo and its veth end";
    for (int i = 0; i < 500 && serve.err().find("for up to") == std::string::npos; ++i) {
      ASSERT_EQ(serve.wait(0ms), -1) << "amorph serve (or its setup) exited: " << serve.err();
      std::this_thread::sleep_for(10ms);
    }
    ASSERT_NE(serve.err().find("for up to"), std::string::npos) << serve.err();
  }

  // amorph sim here, on `url`; returns its exit status, its stdout in *out.
  int run_sim(const std::string& url, const std::vector<std::string>& extra, std::string* out,
              std::string* err = nullptr) {
    ChildProcess sim;
    std::vector<std::string> argv = {AMORPH_BINARY, "sim", "--lcm-url", url, "--json", "--quiet"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    EXPECT_TRUE(sim.start(argv, dir_ + "/sim.out", dir_ + "/sim.err"));
    const int status = sim.wait(60000ms);
    *out = sim.out();
    if (err) *err = sim.err();
    return status;
  }

  std::string ip_, unshare_, dir_;
};

double json_number(const std::string& text, const std::string& key, size_t from = 0) {
  std::smatch m;
  const std::string rest = text.substr(from);
  if (!std::regex_search(rest, m, std::regex("\"" + key + "\":(-?[0-9.eE+-]+)"))) {
    ADD_FAILURE() << "no " << key << " in " << rest;
    return -1;
  }
  return std::stod(m[1]);
}

TEST_F(TwoHosts, ANodeOnOneHostServesASimOnAnother) {
  ChildProcess serve;
  start_node_host(serve);
  if (IsSkipped() || HasFatalFailure()) return;  // the helper's skip or failure ends the test
  const LinkCounts before = link_counts(kSimLink);
  ASSERT_GE(before.tx_packets, 0);
  // Lockstep: every step answered across the link, by two stepping threads.
  std::string out, err;
  ASSERT_EQ(run_sim(kLinkUdpm,
                    {"--envs", "walker_7_main,hopper_3,cheetah_4_front,humanoid_2d_9_full",
                     "--rate", "100", "--seconds", "1", "--lockstep", "--policy-timeout-ms",
                     "2000", "--sim-threads", "2"},
                    &out, &err),
            0)
      << err;
  const size_t all = out.find("\"all\":");
  ASSERT_NE(all, std::string::npos) << out;
  EXPECT_EQ(json_number(out, "steps", all), 400);
  EXPECT_EQ(json_number(out, "deadline_misses", all), 0);
  EXPECT_EQ(json_number(out, "sim_threads"), 2);
  // The round trip is timed on the sim's host alone (publish and answer on one clock), so the
  // two hosts need no common clock; the answer's arrival comes before its handling.
  EXPECT_LE(json_number(out, "arrival_rtt_p50_us", all), json_number(out, "rtt_p50_us", all));
  // Every observation went out on the link, every answer came in on it.
  const LinkCounts after = link_counts(kSimLink);
  EXPECT_GE(after.tx_packets - before.tx_packets, 400) << "observations sent over the veth";
  EXPECT_GE(after.rx_packets - before.rx_packets, 400) << "answers received over the veth";
  // Real time at 100 Hz: every step ends answered or missed, and the node answered.
  ASSERT_EQ(run_sim(kLinkUdpm, {"--envs", "walker_7_main,hopper_3", "--rate", "100", "--seconds",
                                "1"},
                    &out, &err),
            0)
      << err;
  const size_t all_rt = out.find("\"all\":");
  ASSERT_NE(all_rt, std::string::npos);
  EXPECT_EQ(json_number(out, "steps", all_rt), 200);
  EXPECT_GT(json_number(out, "rtt_samples", all_rt), 0);
  serve.signal(SIGTERM);
  ASSERT_EQ(serve.wait(3000ms), 0) << serve.err();
  std::smatch m;
  const std::string serve_err = serve.err();
  ASSERT_TRUE(std::regex_search(serve_err, m, std::regex("final: .*answered ([0-9]+)"))) << serve_err;
  EXPECT_GE(std::stoll(m[1]), 400) << serve_err;
}

TEST_F(TwoHosts, TtlZeroNeverLeavesTheSimsHost) {
  ChildProcess serve;
  start_node_host(serve);
  if (IsSkipped() || HasFatalFailure()) return;  // the helper's skip or failure ends the test
  // The node is serving on the link, but ttl=0 keeps every datagram on the sim's own host: the
  // sim hears no answer at all, and says so.
  std::string out, err;
  EXPECT_EQ(run_sim(kHostUdpm, {"--envs", "hopper_3", "--rate", "100", "--seconds", "0.3"}, &out,
                    &err),
            1);
  EXPECT_NE(err.find("1 of 1 robots got no answer at all"), std::string::npos) << err;
  serve.signal(SIGTERM);
  EXPECT_EQ(serve.wait(3000ms), 0);
  EXPECT_NE(serve.err().find("answered 0"), std::string::npos) << serve.err();
}

}  // namespace
}  // namespace amorph
