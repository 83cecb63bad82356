// amorph sim: MuJoCo robots in real time (or lockstep) against a policy node over LCM; a summary
// per robot at the end (a table, or JSON with --json). See sim_bridge/bridge/.../bridge.h.
#include <signal.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "amorph/node/policy_node.h"
#include "amorph/sim/bridge.h"
#include "args.h"
#include "auth_key.h"
#include "commands.h"
#include "json.h"
#include "percentiles.h"

namespace amorph::cli {
namespace {

std::atomic<bool> g_stop{false};
void on_stop_signal(int) { g_stop.store(true); }
constexpr int kExitInterrupted = 130;  // 128 + SIGINT, as shells report it

std::string node_id_text(int64_t id) {
  char text[20];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(id));
  return text;
}

void drops_json(Json& j, const uint64_t (&drops)[node::kDropReasons]) {
  j.begin_object();
  for (int i = 1; i < node::kDropReasons; ++i)
    if (drops[i]) j.field(node::to_string(static_cast<node::Drop>(i)), drops[i]);
  j.end_object();
}

}  // namespace

int run_sim(int argc, char** argv) {
  ArgParser args(
      "amorph sim",
      "Run robots in MuJoCo under a policy node (amorph serve) over LCM: every control step each "
      "robot\npublishes its observation and applies the action that arrived before the next "
      "step's deadline,\nor holds its last action and counts a deadline miss.",
      "The run is round(rate x seconds) control steps; each advances every robot by its own\n"
      "simulated dt. --lockstep waits for every answer (or --policy-timeout-ms) instead of the\n"
      "wall clock: for evaluation, as fast as the policy allows. Robot r has robot id\n"
      "--robot-id-base + r; its morphology is announced at start and every --announce-seconds.\n"
      "--json: {\"robots\": [{\"env\", \"robot_id\", \"limbs\", \"steps\", \"answered\",\n"
      "\"deadline_misses\", \"rtt_p50_us\", \"rtt_p99_us\", \"rtt_max_us\", \"return\", \"episodes\",\n"
      "\"dropped\", \"node_ids\", \"node_switches\"}], \"control_steps\", \"overruns\", \"wall_s\",\n"
      "...}; \"return\" is the sum of rewards over the run; rtt_* are null when nothing was\n"
      "answered; \"all\" pools every robot\n"
      "(steps, deadline_misses, miss_rate, rtt_p50/p99/p999/max_us). SIGINT/SIGTERM end the run\n"
      "early with a summary (exit status 130). Exit status 1 when a robot got no answer at all, or\n"
      "when two policy nodes answered one robot (a WARNING on stderr names them).\n"
      "Every second a progress line on stderr (steps, misses so far, the last second's round\n"
      "trips); --quiet leaves it out.\n"
      "--auth-key FILE: every observation and announcement carries a MAC under the shared key\n"
      "and only actions with a valid MAC are taken (docs/lcm.md, Authenticated control).\n"
      "Use udpm only with ttl=0 inside a network namespace (docs/lcm.md).");
  args.option("--envs", "A,B,...", "morphology names or MJCF paths, one robot each", "", true);
  args.option("--rate", "HZ", "control steps per second (wall clock)", "500");
  args.option("--seconds", "S", "run length, with --rate the number of steps", "10");
  args.option("--lcm-url", "URL", "LCM provider", node::kDefaultLcmUrl);
  args.option("--policy-timeout-ms", "MS", "lockstep: longest wait for one step's answers", "100");
  args.option("--seed", "N", "robot r's env seed is N + r", "0");
  args.option("--robot-id-base", "ID", "robot id of the first robot", "0");
  args.option("--announce-seconds", "S", "seconds between morphology announcements", "1");
  args.option("--cpu", "C", "pin the loop to CPU C (-1: do not pin)", "-1");
  args.option("--rt-priority", "P", "run SCHED_FIFO at P (1..99, root; 0: do not)", "0");
  args.option("--channel-prefix", "P",
              "prefix of the three channel names (P + AMORPH_OBS, ...), to share a network", "");
  args.option("--auth-key", "FILE",
              "sign every message and take only signed actions (amorph keygen FILE)", "");
  args.flag("--lockstep", "wait for every answer instead of the wall clock");
  args.flag("--json", "the summary as one JSON object on stdout");
  args.flag("--quiet", "no progress line on stderr every second");
  if (!args.parse(argc, argv)) return args.exit_code();
  sim::BridgeOptions o;
  o.envs = args.string_list("--envs");
  o.rate_hz = args.number("--rate");
  o.seconds = args.number("--seconds");
  o.lcm_url = args.str("--lcm-url");
  o.policy_timeout_ms = args.number("--policy-timeout-ms");
  o.seed = static_cast<uint64_t>(args.integer("--seed"));
  o.robot_id_base = static_cast<int32_t>(args.integer("--robot-id-base"));
  o.announce_period_s = args.number("--announce-seconds");
  o.cpu = static_cast<int>(args.integer("--cpu"));
  o.lockstep = args.set("--lockstep");
  const long long rt_priority = args.integer("--rt-priority");
  if (args.failed()) return 2;
  if (rt_priority < 0 || rt_priority > 99) return args.usage_error("--rt-priority must be in 0..99");
  if (o.envs.empty()) return args.usage_error("--envs needs at least one morphology");
  if (!(o.rate_hz > 0 && o.rate_hz <= 100000)) return args.usage_error("--rate must be in (0, 1e5]");
  if (!(o.seconds >= 0 && o.seconds <= 1e6)) return args.usage_error("--seconds must be in [0, 1e6]");
  if (!(o.policy_timeout_ms >= 0)) return args.usage_error("--policy-timeout-ms must be >= 0");
  if (!(o.announce_period_s > 0)) return args.usage_error("--announce-seconds must be > 0");

  if (!load_auth_key(args.str("--auth-key"), "amorph sim", &o.auth_key)) return 1;
  o.channel_prefix = args.str("--channel-prefix");
  if (const std::string why = node::Channels::check_prefix(o.channel_prefix); !why.empty())
    return args.usage_error("--channel-prefix: " + why);
  if (!args.set("--quiet")) {
    o.on_progress = [](const sim::BridgeProgress& p) {
      std::fprintf(stderr,
                   "amorph sim: %.0f s | step %lld of %lld | misses %.2f %% | rtt p50 %.0f us "
                   "p99 %.0f us (last second, %lld answers)\n",
                   p.wall_s, static_cast<long long>(p.control_steps),
                   static_cast<long long>(p.planned_steps),
                   p.steps ? 100.0 * static_cast<double>(p.deadline_misses) / p.steps : 0.0,
                   p.rtt_p50_us, p.rtt_p99_us, static_cast<long long>(p.answers_in_period));
      std::fflush(stderr);
    };
  }
  bool two_nodes = false;
  o.on_warning = [&two_nodes](const std::string& text) {
    two_nodes = true;
    std::fprintf(stderr, "amorph sim: WARNING: %s\n", text.c_str());
    std::fflush(stderr);
  };
  if (rt_priority > 0) {  // before LCM starts its receive thread, which inherits it
    const std::string error = node::set_realtime_priority(static_cast<int>(rt_priority));
    if (!error.empty()) {
      std::fprintf(stderr, "amorph sim: %s\n", error.c_str());
      return 1;
    }
  }
  sim::BridgeResult created = sim::SimBridge::create(o);
  if (!created.ok()) {
    std::fprintf(stderr, "amorph sim: %s\n", created.error.c_str());
    return 1;
  }
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  const sim::BridgeReport report = created.bridge->run(&g_stop);

  if (args.set("--json")) {
    Json j;
    j.begin_object().key("robots").begin_array();
    for (const sim::RobotReport& r : report.robots) {
      const Percentiles p = percentiles(r.rtt_us);
      const double none = std::nan("");
      j.begin_object();
      j.field("env", r.env).field("robot_id", r.robot_id).field("limbs", r.limbs);
      j.field("steps", r.steps).field("answered", r.answered);
      j.field("deadline_misses", r.deadline_misses);
      j.field("rtt_p50_us", p.count ? p.p50 : none).field("rtt_p99_us", p.count ? p.p99 : none);
      j.field("rtt_max_us", p.count ? p.max : none).field("rtt_samples", p.count);
      j.field("return", r.total_return).field("episodes", r.episodes);
      j.key("dropped");
      drops_json(j, r.drops);
      j.key("node_ids").begin_array();
      for (int64_t id : r.node_ids) j.value(node_id_text(id));
      j.end_array();
      j.field("node_switches", r.node_switches);
      j.end_object();
    }
    j.end_array();
    // Every robot's samples pooled: what a fleet sees.
    std::vector<double> all_rtt;
    int64_t all_steps = 0, all_misses = 0;
    for (const sim::RobotReport& r : report.robots) {
      all_rtt.insert(all_rtt.end(), r.rtt_us.begin(), r.rtt_us.end());
      all_steps += r.steps;
      all_misses += r.deadline_misses;
    }
    const Percentiles all = percentiles(all_rtt);
    const double none = std::nan("");
    j.key("all").begin_object();
    j.field("steps", all_steps).field("deadline_misses", all_misses);
    j.field("miss_rate", all_steps ? static_cast<double>(all_misses) / all_steps : 0.0);
    j.field("rtt_p50_us", all.count ? all.p50 : none).field("rtt_p99_us", all.count ? all.p99 : none);
    j.field("rtt_p999_us", all.count ? all.p999 : none);
    j.field("rtt_max_us", all.count ? all.max : none).field("rtt_samples", all.count);
    j.end_object();
    j.field("rate_hz", o.rate_hz).field("lockstep", o.lockstep);
    j.field("control_steps", report.control_steps).field("overruns", report.overruns);
    j.field("wall_s", report.wall_s).field("foreign_actions", report.foreign_actions);
    if (report.counts_datagrams) {
      // What the bridge's socket delivered (udpm): every datagram, and what the framing refused.
      const node::UdpmStats& in = report.input;
      j.key("input").begin_object();
      j.field("datagrams", in.datagrams).field("messages", in.messages);
      j.field("fragments_used", in.fragments_used).field("not_lcm", in.not_lcm);
      j.field("other_channel", in.other_channel).field("too_large", in.too_large);
      j.field("fragments_dropped", in.fragments_dropped).field("kernel_drops", in.kernel_drops);
      j.end_object();
    }
    j.key("dropped");
    drops_json(j, report.drops);
    j.end_object();
    std::printf("%s\n", j.str().c_str());
  } else {
    std::printf("%lld control steps in %.2f s (%s, %.0f Hz), %lld overruns\n",
                static_cast<long long>(report.control_steps), report.wall_s,
                o.lockstep ? "lockstep" : "real time", o.rate_hz,
                static_cast<long long>(report.overruns));
    std::printf("%-26s %5s %7s %7s %7s %9s %9s %9s %10s\n", "env", "limbs", "steps", "misses",
                "miss %", "rtt p50", "rtt p99", "rtt max", "return");
    for (const sim::RobotReport& r : report.robots) {
      const Percentiles p = percentiles(r.rtt_us);
      std::printf("%-26s %5d %7lld %7lld %7.2f %9.1f %9.1f %9.1f %10.2f\n", r.env.c_str(), r.limbs,
                  static_cast<long long>(r.steps), static_cast<long long>(r.deadline_misses),
                  r.steps ? 100.0 * r.deadline_misses / r.steps : 0.0, p.p50, p.p99, p.max,
                  r.total_return);
    }
  }
  // Exit status: 130 after SIGINT/SIGTERM (like `amorph train`), 1 when a robot was never
  // answered (no policy node, or none that serves it), else 0.
  if (g_stop.load()) return kExitInterrupted;
  if (two_nodes) {
    long long contested = 0;
    for (const sim::RobotReport& r : report.robots)
      contested += r.drops[static_cast<int>(node::Drop::kOtherNode)] > 0;
    std::fprintf(stderr,
                 "amorph sim: %lld of %zu robots were answered by two policy nodes at once (the "
                 "warnings above name them): stop one of them\n",
                 contested, report.robots.size());
    return 1;
  }
  long long unanswered = 0;
  // Late answers count as answers here: a loaded machine is not a missing node.
  for (const sim::RobotReport& r : report.robots)
    unanswered += r.steps > 0 && r.answered == 0 && r.rtt_us.empty();
  if (unanswered > 0) {
    std::fprintf(stderr,
                 "amorph sim: %lld of %zu robots got no answer at all: is a policy node "
                 "('amorph serve') running on this LCM URL, serving these bodies?\n",
                 unanswered, report.robots.size());
    return 1;
  }
  return 0;
}

}  // namespace amorph::cli
