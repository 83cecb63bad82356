// amorph serve: the policy node. Loads a policy and answers observation_t with action_t over LCM
// until SIGINT or SIGTERM, batching the robots whose observations are waiting into one act_batch
// call; stats on stderr. See runtime/node/include/amorph/node/policy_node.h and docs/lcm.md.
// The policy may come from standard input (--policy -), read to its end before serving.
#include <sched.h>
#include <signal.h>
#include <time.h>

#include <cstdio>
#include <string>
#include <vector>

#include "amorph/node/policy_node.h"
#include "args.h"
#include "auth_key.h"
#include "commands.h"
#include "node_text.h"
#include "percentiles.h"
#include "precision_option.h"
#include "stdio_paths.h"

namespace amorph::cli {
namespace {

// The options' ranges (declared with ArgParser::range: in the help, checked by the parser).
// Robot sizes stop where PolicyNode::create does (4096); a CPU must fit the cpu_set_t that
// pin_this_thread fills; SCHED_FIFO priorities are 1..99 on Linux (0: not real-time). The
// periods go far beyond any real choice (a day): they catch typos, not choices.
constexpr double kMaxNodeLimbs = 4096, kMaxNodeRobots = 4096;
constexpr double kNoPin = -1, kMaxCpu = CPU_SETSIZE - 1;
constexpr double kMaxRtPriority = 99;
constexpr double kDaySeconds = 86400, kDayMs = kDaySeconds * 1000;

using node::Drop;
using node::kDropReasons;

// "datagrams 123: other_channel 4, kernel_drops 2": what the node's socket delivered and what
// went no further than the framing (udpm only).
std::string input_summary(const node::UdpmStats& in) {
  std::string s = "datagrams " + std::to_string(in.datagrams);
  std::string reasons;
  auto add = [&](const char* name, uint64_t n) {
    if (n) reasons += (reasons.empty() ? ": " : ", ") + std::string(name) + " " + std::to_string(n);
  };
  add("not_lcm", in.not_lcm);
  add("other_channel", in.other_channel);
  add("too_large", in.too_large);
  add("fragments_dropped", in.fragments_dropped);
  add("kernel_drops", in.kernel_drops);
  return s + reasons;
}

// One stats line covering the samples since the previous line.
void print_stats(node::PolicyNode& n, double period_s, int64_t window_ns, const char* label) {
  std::vector<double> act_us;
  double batch_sum = 0;
  int batch_max = 0;
  node::StepSample s;
  while (n.samples().pop(&s)) {
    act_us.push_back(s.act_us);
    batch_sum += s.robots;
    batch_max = std::max(batch_max, static_cast<int>(s.robots));
  }
  const Percentiles p = percentiles(act_us);
  const node::NodeStats st = n.stats();
  std::string extra;
  if (st.restarts) extra += " | robot restarts " + std::to_string(st.restarts);
  if (st.resyncs) extra += " | resyncs " + std::to_string(st.resyncs);
  if (drops_text(st.action_drops) != "none") extra += " | drops (act): " + drops_text(st.action_drops);
  if (st.publish_failures) extra += " | publish failures " + std::to_string(st.publish_failures);
  if (st.counts_datagrams) extra += " | " + input_summary(st.input);
  std::fprintf(stderr,
               "amorph serve: %s%d robots | %.1f calls/s | batch mean %.2f max %d | act p50 %.1f us "
               "p99 %.1f us max %.1f us | answered %llu | drops (obs): %s | drops (morph): %s%s\n",
               label, n.live_robots(window_ns), period_s > 0 ? act_us.size() / period_s : 0.0,
               act_us.empty() ? 0.0 : batch_sum / act_us.size(), batch_max, p.p50, p.p99, p.max,
               static_cast<unsigned long long>(st.answered), drops_text(st.observation_drops).c_str(),
               drops_text(st.morphology_drops).c_str(), extra.c_str());
  std::fflush(stderr);
}

// How often the main thread looks for another node between stats lines, and how often it says
// so again while the other node goes on.
constexpr double kOtherNodeCheckSeconds = 0.5;
constexpr double kOtherNodeRepeatSeconds = 10;

double monotonic_s() { return monotonic_ns() * 1e-9; }

// Another node's actions on our channel: said at once, and again every kOtherNodeRepeatSeconds
// while it goes on (and at exit if anything new was heard).
struct OtherNodeWarning {
  uint64_t reported = 0;
  double last_s = -1e9;
};
void warn_other_node(const node::NodeStats& st, int64_t own_id, OtherNodeWarning* w,
                     bool at_exit = false) {
  const double now = monotonic_s();
  if (st.other_node_actions == w->reported) return;
  if (!at_exit && now - w->last_s < kOtherNodeRepeatSeconds && w->reported > 0) return;
  w->last_s = now;
  std::fprintf(stderr,
               "amorph serve: WARNING: another policy node (id %016llx%s) answers robots on this "
               "LCM network: %llu of its actions heard so far. Robots follow one node each; two "
               "nodes fight over every robot. This node is %016llx.\n",
               static_cast<unsigned long long>(st.other_node_id),
               st.other_node_authenticated ? ", holding our key" : "",
               static_cast<unsigned long long>(st.other_node_actions),
               static_cast<unsigned long long>(own_id));
  std::fflush(stderr);
  w->reported = st.other_node_actions;
}

}  // namespace

int run_serve(int argc, char** argv) {
  ArgParser args(
      "amorph serve",
      "The policy node: answer every robot's observation_t (channel AMORPH_OBS) with an "
      "action_t\n(AMORPH_ACT) over LCM, batching the robots whose observations are waiting into "
      "one act_batch call.\nRuns until SIGINT or SIGTERM.",
      "Robots of any morphology up to --max-limbs limbs are served, up to --max-robots at once.\n"
      "Malformed, oversized, stale or non-finite messages are dropped and counted by reason.\n"
      "Robot slots go to robots that announce their morphology (morphology_t); a robot that\n"
      "announces a new incarnation (it restarted) is served again at once. Another node's\n"
      "actions on the channel are reported at once (WARNING on stderr).\n"
      "--auth-key FILE: only messages whose MAC verifies under the shared key are taken, and\n"
      "every action is signed (docs/lcm.md, Authenticated control).\n"
      "Stats on stderr every --stats-seconds: robots heard from in that period, act_batch calls\n"
      "per second, batch sizes, act time p50/p99/max, drops by reason (totals since start).\n"
      "Use udpm only with ttl=0 and inside a network namespace with a multicast route on lo\n"
      "(docs/lcm.md).");
  args.option("--policy", "FILE|-",
              "the policy file (an actor: one output per limb; '-': standard input, read to its "
              "end before serving)",
              "", true);
  args.option("--lcm-url", "URL", "LCM provider", node::kDefaultLcmUrl);
  args.option("--max-limbs", "N", "largest robot served", "32");
  args.option("--max-robots", "R", "robots served at once (and the largest batch)", "32");
  args.option("--stats-seconds", "S", "seconds between stats lines (0: only at exit)", "5");
  args.option("--reclaim-ms", "MS", "a robot silent this long gives up its slot", "2000");
  args.option("--cpu", "C", "pin the inference thread to CPU C (-1: do not pin)", "-1");
  args.option("--receive-cpu", "C", "pin the receive thread to CPU C (-1: do not pin)", "-1");
  args.option("--rt-priority", "P", "run every thread SCHED_FIFO at P (root; 0: do not)",
              "0");
  args.option("--channel-prefix", "P",
              "prefix of the three channel names (P + AMORPH_OBS, ...), to share a network", "");
  args.option("--auth-key", "FILE",
              "take only messages signed with this key, sign every action (amorph keygen FILE)",
              "");
  declare_precision_option(args);
  args.range("--max-limbs", 1, kMaxNodeLimbs);
  args.range("--max-robots", 1, kMaxNodeRobots);
  args.range("--stats-seconds", 0, kDaySeconds);
  args.range("--reclaim-ms", 0, kDayMs);
  args.range("--cpu", kNoPin, kMaxCpu);
  args.range("--receive-cpu", kNoPin, kMaxCpu);
  args.range("--rt-priority", 0, kMaxRtPriority);
  if (!args.parse(argc, argv)) return args.exit_code();
  LoadOptions load_options;
  if (!read_precision(args, args.str("--precision"), &load_options.precision)) return 2;
  const long long max_limbs = args.integer("--max-limbs");
  const long long max_robots = args.integer("--max-robots");
  const double stats_s = args.number("--stats-seconds");
  const long long reclaim_ms = args.integer("--reclaim-ms");
  const long long cpu = args.integer("--cpu");
  const long long receive_cpu = args.integer("--receive-cpu");
  const long long rt_priority = args.integer("--rt-priority");
  if (args.failed()) return 2;

  LoadResult loaded = load_policy_path(args.str("--policy"), load_options);
  if (!loaded.ok()) {
    std::fprintf(stderr, "amorph serve: %s [%s]\n", loaded.message.c_str(),
                 to_string(loaded.error));
    return 1;
  }
  // Block the stop signals before any thread starts, so that every thread inherits the mask and
  // only sigtimedwait() below sees them.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
  // Likewise the scheduling policy: set before LCM and the node's threads exist, inherited by all.
  if (rt_priority > 0) {
    const std::string error = node::set_realtime_priority(static_cast<int>(rt_priority));
    if (!error.empty()) {
      std::fprintf(stderr, "amorph serve: %s\n", error.c_str());
      return 1;
    }
  }

  node::NodeOptions o;
  if (!load_auth_key(args.str("--auth-key"), "amorph serve", &o.auth_key)) return 1;
  o.channel_prefix = args.str("--channel-prefix");
  if (const std::string why = node::Channels::check_prefix(o.channel_prefix); !why.empty())
    return args.usage_error("--channel-prefix: " + why);
  o.lcm_url = args.str("--lcm-url");
  o.max_limbs = static_cast<int>(max_limbs);
  o.max_robots = static_cast<int>(max_robots);
  o.reclaim_after_ms = reclaim_ms;
  o.inference_cpu = static_cast<int>(cpu);
  o.receive_cpu = static_cast<int>(receive_cpu);
  node::NodeResult created = node::PolicyNode::create(loaded.policy, o);
  if (!created.ok()) {
    std::fprintf(stderr, "amorph serve: %s\n", created.error.c_str());
    return 1;
  }
  node::PolicyNode& n = *created.node;
  n.start();
  const NetworkConfig& c = loaded.policy->config();
  std::fprintf(stderr,
               "amorph serve: %s (%s kernels, %s, %d features per limb) for up to %lld robots of "
               "up to %lld limbs on %s%s%s%s (node %016llx)\n",
               input_name(args.str("--policy")).c_str(), loaded.policy->kernel_name(),
               to_string(loaded.policy->precision()), c.features_per_token,
               max_robots, max_limbs, o.lcm_url.c_str(),
               o.channel_prefix.empty() ? "" : ", channels ", o.channel_prefix.empty() ? ""
                   : (o.channel_prefix + "AMORPH_*").c_str(),
               o.auth_key ? ", authenticated" : "", static_cast<unsigned long long>(n.node_id()));
  std::fflush(stderr);

  double last = monotonic_s();
  int signal_number = 0;
  OtherNodeWarning other_node;
  while (true) {
    const double until_stats = stats_s > 0 ? std::max(0.0, last + stats_s - monotonic_s()) : 3600.0;
    const double wait_s = std::min(until_stats, kOtherNodeCheckSeconds);
    timespec timeout{static_cast<time_t>(wait_s),
                     static_cast<long>((wait_s - static_cast<time_t>(wait_s)) * 1e9)};
    const int sig = sigtimedwait(&stop_signals, nullptr, &timeout);
    if (sig == SIGINT || sig == SIGTERM) {
      signal_number = sig;
      break;
    }
    warn_other_node(n.stats(), n.node_id(), &other_node);
    const double now = monotonic_s();
    if (stats_s > 0 && now - last >= stats_s) {
      print_stats(n, now - last, static_cast<int64_t>((now - last) * 1e9), "");
      last = now;
    }
  }
  n.stop();
  warn_other_node(n.stats(), n.node_id(), &other_node, true);
  const double now = monotonic_s();
  print_stats(n, now - last, static_cast<int64_t>(std::max(now - last, 1.0) * 1e9), "final: ");
  std::fprintf(stderr, "amorph serve: stopped on %s\n", signal_number == SIGINT ? "SIGINT" : "SIGTERM");
  return 0;
}

}  // namespace amorph::cli
