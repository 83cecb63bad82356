// amorph sim: MuJoCo robots in real time (or lockstep) against a policy node over LCM; a summary
// per robot at the end (a table, or JSON with --json). See sim_bridge/bridge/.../bridge.h.
#include <signal.h>

#include <cmath>
#include <cstdio>
#include <iterator>
#include <string>

#include "amorph/node/policy_node.h"
#include "amorph/sim/bridge.h"
#include "args.h"
#include "auth_key.h"
#include "commands.h"
#include "json.h"
#include "node_text.h"
#include "percentiles.h"

namespace amorph::cli {
namespace {

std::atomic<bool> g_stop{false};
void on_stop_signal(int) { g_stop.store(true); }
constexpr int kExitInterrupted = 130;  // 128 + SIGINT, as shells report it

// The summary's time samples, each with one key for the JSON (KEY_p50_us, KEY_p99_us, ...),
// one heading for the table and one line of --help: the one definition of these columns.
struct RobotSamples {
  const char* key;
  const char* heading;
  bool table_max;  // the table shows the maximum too (it always shows p50 and p99)
  std::vector<double> sim::RobotReport::*samples;
  const char* meaning;
};
constexpr RobotSamples kRobotSamples[] = {
    {"rtt", "rtt", true, &sim::RobotReport::rtt_us,
     "observation published to its answer handled by the sim's loop (thread 0, which\n"
     "    steps robots too: time spent stepping before it looked is included)"},
    {"arrival_rtt", "arrival", false, &sim::RobotReport::arrival_rtt_us,
     "observation published to its answer's arrival at the sim's socket (kernel\n"
     "    timestamp): the network and the node alone"},
    {"step", "step", false, &sim::RobotReport::step_us,
     "the robot's own stepping per control step: take the answer, step MuJoCo, observe,\n"
     "    encode"},
};
// Per control step (BridgeReport), in "all" only.
struct TickSamples {
  const char* key;
  std::vector<double> sim::BridgeReport::*samples;
  const char* meaning;
};
constexpr TickSamples kTickSamples[] = {
    {"tick", &sim::BridgeReport::tick_us,
     "a control step's stepping: its start until the last thread is done with\n"
     "    its robots"},
    {"wake", &sim::BridgeReport::wake_us,
     "a control step's start until the last stepping thread has woken"},
};

std::string samples_help() {
  std::string h;
  for (const RobotSamples& c : kRobotSamples)
    h += std::string("  ") + c.key + "_*: " + c.meaning + "\n";
  for (const TickSamples& c : kTickSamples)
    h += std::string("  ") + c.key + "_* (in \"all\" only): " + c.meaning + "\n";
  return h;
}

// KEY_p50_us, KEY_p99_us, [KEY_p999_us,] KEY_max_us, KEY_samples; null without samples.
void samples_json(Json& j, const std::string& key, const std::vector<double>& samples,
                  bool p999) {
  const Percentiles p = percentiles(samples);
  const double none = std::nan("");
  j.field(key + "_p50_us", p.count ? p.p50 : none).field(key + "_p99_us", p.count ? p.p99 : none);
  if (p999) j.field(key + "_p999_us", p.count ? p.p999 : none);
  j.field(key + "_max_us", p.count ? p.max : none).field(key + "_samples", p.count);
}

std::string cpu_list(const std::vector<int>& cpus) {
  std::string s;
  for (int c : cpus) s += (s.empty() ? "" : ",") + std::to_string(c);
  return s.empty() ? "not pinned" : "CPUs " + s;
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
      "--json: {\"robots\": [{\"env\", \"robot_id\", \"thread\", \"limbs\", \"steps\",\n"
      "\"answered\", \"deadline_misses\", \"rtt_*\", \"arrival_rtt_*\", \"step_*\", \"return\",\n"
      "\"episodes\", \"dropped\", \"node_ids\", \"node_switches\"}], \"control_steps\",\n"
      "\"overruns\", \"sim_threads\", \"cpus\", \"wall_s\", ...}; \"return\" is the sum of rewards\n"
      "over the run; \"all\" pools every robot (steps, deadline_misses, miss_rate, the samples\n"
      "with p999 too, and tick_*, wake_*). Each KEY_* is KEY_p50_us, KEY_p99_us, KEY_max_us,\n"
      "KEY_samples (null without samples):\n" + samples_help() +
      "SIGINT/SIGTERM end the run early with a summary (exit status 130). Exit status 1 when a\n"
      "robot got no answer at all, or when two policy nodes answered one robot (a WARNING on\n"
      "stderr names them).\n"
      "The robots are stepped by --sim-threads threads (run's thread among them), each robot by\n"
      "the same thread all run; thread 0 also reads the answers (docs/lcm.md, \"amorph sim\").\n"
      "Every second a progress line on stderr (steps, misses so far and in the last second, the\n"
      "last second's round trips both ways, step and tick times); --quiet leaves it out.\n"
      "--auth-key FILE: every observation and announcement carries a MAC under the shared key\n"
      "and only actions with a valid MAC are taken (docs/lcm.md, Authenticated control).\n"
      "Use udpm only with ttl=0 inside a network namespace, or with ttl=1 on a link of your own\n"
      "between the sim's host and the node's (docs/lcm.md, Robots on other hosts).");
  args.option("--envs", "A,B,...", "morphology names or MJCF paths, one robot each", "", true);
  args.option("--rate", "HZ", "control steps per second (wall clock)", "500");
  args.option("--seconds", "S", "run length, with --rate the number of steps", "10");
  args.option("--lcm-url", "URL", "LCM provider", node::kDefaultLcmUrl);
  args.option("--policy-timeout-ms", "MS", "lockstep: longest wait for one step's answers", "100");
  args.option("--seed", "N", "robot r's env seed is N + r", "0");
  args.option("--robot-id-base", "ID", "robot id of the first robot", "0");
  args.option("--announce-seconds", "S", "seconds between morphology announcements", "1");
  args.option("--sim-threads", "N",
              "threads stepping the robots; 0: one per CPU this process may use (at most one per "
              "robot)",
              "0");
  args.range("--sim-threads", 0, sim::StepPool::kMaxThreads);
  args.option("--cpu", "C",
              "pin stepping thread i to the i-th CPU this process may use from CPU C on "
              "(-1: do not pin)",
              "0");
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
  o.threads = static_cast<int>(args.integer("--sim-threads"));
  o.lockstep = args.set("--lockstep");
  const long long rt_priority = args.integer("--rt-priority");
  if (args.failed()) return 2;
  if (rt_priority < 0 || rt_priority > 99) return args.usage_error("--rt-priority must be in 0..99");
  if (o.cpu < -1) return args.usage_error("--cpu must be a CPU number, or -1");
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
      auto percent = [](int64_t part, int64_t whole) {
        return whole ? 100.0 * static_cast<double>(part) / static_cast<double>(whole) : 0.0;
      };
      std::fprintf(stderr,
                   "amorph sim: %.0f s | step %lld of %lld | misses %.2f %%, last second %.2f %% | "
                   "rtt p50 %.0f us p99 %.0f us | arrival p50 %.0f us p99 %.0f us | step p50 %.0f "
                   "us p99 %.0f us | tick p50 %.0f us p99 %.0f us (last second, %lld answers)\n",
                   p.wall_s, static_cast<long long>(p.control_steps),
                   static_cast<long long>(p.planned_steps), percent(p.deadline_misses, p.steps),
                   percent(p.period_misses, p.period_steps), p.rtt_p50_us, p.rtt_p99_us,
                   p.arrival_rtt_p50_us, p.arrival_rtt_p99_us, p.step_p50_us, p.step_p99_us,
                   p.tick_p50_us, p.tick_p99_us, static_cast<long long>(p.answers_in_period));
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

  // Every robot's samples pooled: what a fleet sees.
  std::vector<double> pooled[std::size(kRobotSamples)];
  int64_t all_steps = 0, all_misses = 0, all_limbs = 0;
  for (const sim::RobotReport& r : report.robots) {
    for (size_t c = 0; c < std::size(kRobotSamples); ++c) {
      const std::vector<double>& v = r.*kRobotSamples[c].samples;
      pooled[c].insert(pooled[c].end(), v.begin(), v.end());
    }
    all_steps += r.steps;
    all_misses += r.deadline_misses;
    all_limbs += r.limbs;
  }
  if (args.set("--json")) {
    Json j;
    j.begin_object().key("robots").begin_array();
    for (const sim::RobotReport& r : report.robots) {
      j.begin_object();
      j.field("env", r.env).field("robot_id", r.robot_id).field("thread", r.thread);
      j.field("limbs", r.limbs).field("steps", r.steps).field("answered", r.answered);
      j.field("deadline_misses", r.deadline_misses);
      for (const RobotSamples& c : kRobotSamples) samples_json(j, c.key, r.*c.samples, false);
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
    j.key("all").begin_object();
    j.field("steps", all_steps).field("deadline_misses", all_misses);
    j.field("miss_rate", all_steps ? static_cast<double>(all_misses) / all_steps : 0.0);
    for (size_t c = 0; c < std::size(kRobotSamples); ++c)
      samples_json(j, kRobotSamples[c].key, pooled[c], true);
    for (const TickSamples& c : kTickSamples) samples_json(j, c.key, report.*c.samples, true);
    j.end_object();
    j.field("rate_hz", o.rate_hz).field("lockstep", o.lockstep);
    j.field("control_steps", report.control_steps).field("overruns", report.overruns);
    j.field("sim_threads", report.threads).key("cpus").array(report.cpus);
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
    const Percentiles tick = percentiles(report.tick_us), wake = percentiles(report.wake_us);
    std::printf("%lld control steps in %.2f s (%s, %.0f Hz), %lld overruns; %d stepping threads "
                "(%s), tick p50 %.0f us p99 %.0f us, wake p99 %.0f us\n",
                static_cast<long long>(report.control_steps), report.wall_s,
                o.lockstep ? "lockstep" : "real time", o.rate_hz,
                static_cast<long long>(report.overruns), report.threads,
                cpu_list(report.cpus).c_str(), tick.p50, tick.p99, wake.p99);
    std::string heading;
    char cell[64];
    for (const RobotSamples& c : kRobotSamples) {
      for (const char* stat : {"p50", "p99", "max"}) {
        if (std::string(stat) == "max" && !c.table_max) continue;
        std::snprintf(cell, sizeof cell, " %11s", (std::string(c.heading) + " " + stat).c_str());
        heading += cell;
      }
    }
    std::printf("%-26s %6s %5s %7s %7s %7s%s %10s\n", "env", "thread", "limbs", "steps", "misses",
                "miss %", heading.c_str(), "return");
    auto row = [&](const std::string& env, const std::string& thread, long long limbs,
                   long long steps, long long misses, const std::vector<double>* samples,
                   const std::string& ret) {
      std::string cells;
      for (size_t c = 0; c < std::size(kRobotSamples); ++c) {
        const Percentiles p = percentiles(samples[c]);
        std::snprintf(cell, sizeof cell, " %11.1f %11.1f", p.p50, p.p99);
        cells += cell;
        if (kRobotSamples[c].table_max) {
          std::snprintf(cell, sizeof cell, " %11.1f", p.max);
          cells += cell;
        }
      }
      std::printf("%-26s %6s %5lld %7lld %7lld %7.2f%s %10s\n", env.c_str(), thread.c_str(), limbs,
                  steps, misses, steps ? 100.0 * static_cast<double>(misses) / steps : 0.0,
                  cells.c_str(), ret.c_str());
    };
    for (const sim::RobotReport& r : report.robots) {
      std::vector<double> own[std::size(kRobotSamples)];
      for (size_t c = 0; c < std::size(kRobotSamples); ++c) own[c] = r.*kRobotSamples[c].samples;
      std::snprintf(cell, sizeof cell, "%.2f", r.total_return);
      row(r.env, std::to_string(r.thread), r.limbs, r.steps, r.deadline_misses, own, cell);
    }
    if (report.robots.size() > 1)
      row("all", "", all_limbs, all_steps, all_misses, pooled, "");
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
