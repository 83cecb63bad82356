// amorph bench: act() latency on a pinned thread, after warm-up, with percentiles and GFLOP/s.
// Everything a case needs (session, tokens, actions, the timing array) is allocated before its
// timed loop; the loop itself calls only act_batch and the vDSO clock.
#include <sched.h>

#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "amorph/body_graph.h"
#include "amorph/clock.h"
#include "amorph/session.h"
#include "args.h"
#include "commands.h"
#include "json.h"
#include "percentiles.h"
#include "precision_option.h"
#include "stdio_paths.h"

namespace amorph::cli {
namespace {

// The options' ranges (declared with ArgParser::range: in the help, checked by the parser).
// Limb and robot counts stop at 4096, as the policy node's do (PolicyNode::create); the call
// counts go far beyond any real run (they catch typos; the timing array of --calls doubles is
// allocated up front); a CPU must fit the cpu_set_t that pin_this_thread fills.
constexpr double kMaxLimbs = 4096, kMaxRobots = 4096, kMaxCalls = 1e8;
constexpr double kNoPin = -1, kMaxCpu = CPU_SETSIZE - 1;

// Tokens in the range real robots produce (positions ~1, velocities ~1-10, one-hots, [0,1]).
std::vector<float> bench_tokens(size_t count, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<float> t(count);
  for (float& v : t) v = g(rng);
  return t;
}

// What the machine takes from a pinned thread that wants to run: spins on the clock for
// `seconds` and records every gap over 2 us (timer ticks, host interrupts, other threads). On a
// busy or virtual machine these set the tail: a call of t us meets a gap with probability about
// rate · t.
struct Interruptions {
  double per_second = 0, p50_us = 0, max_us = 0, stolen_fraction = 0;
};

Interruptions probe_interruptions(double seconds) {
  std::vector<double> gaps;
  gaps.reserve(200000);
  const double start = monotonic_us(), end = start + seconds * 1e6;
  double last = start, stolen = 0;
  while (last < end) {
    const double t = monotonic_us();
    if (t - last > 2.0 && gaps.size() < gaps.capacity()) {
      gaps.push_back(t - last);
      stolen += t - last;
    }
    last = t;
  }
  Interruptions r;
  const Percentiles p = percentiles(gaps);
  r.per_second = gaps.size() / seconds;
  r.p50_us = p.p50;
  r.max_us = p.max;
  r.stolen_fraction = stolen / (seconds * 1e6);
  return r;
}

}  // namespace

int run_bench(int argc, char** argv) {
  ArgParser args(
      "amorph bench",
      "Measure Session::act latency: pins the thread, warms up, then times every call.\n"
      "Each case runs `robots` robots in one act_batch call; with --mixed the robots cycle "
      "through the --limbs list in one case instead of one case per limb count.",
      "Output: p50, p99, p99.9 and max in microseconds per call, and GFLOP/s at the median.\n"
      "With --json: one line per case with keys limbs, robots, p50_us, p99_us, p999_us,\n"
      "max_us, gflops (plus mean_us, calls, kernels, precision); with --interrupts first one\n"
      "line with keys interrupts_per_s, interrupt_p50_us, interrupt_max_us, stolen_fraction.\n"
      "--precision fp32,bf16 loads the policy once per precision and runs each case in every\n"
      "precision, one after the other (the comparison in one process, on one machine state).\n"
      "GFLOP/s counts multiply-adds as 2 (NetworkConfig::flops), whatever the precision.");
  args.option("--policy", "FILE|-", "the policy file ('-': standard input, read once)", "",
              true);
  const std::string limbs_range = "1.." + std::to_string(static_cast<int>(kMaxLimbs));
  args.option("--limbs", "N[,N...]", "limb counts, one case each (each in " + limbs_range + ")",
              "7");
  args.option("--robots", "R", "robots per call", "1");
  args.option("--calls", "K", "timed calls per case", "20000");
  args.option("--warmup", "W", "untimed calls before timing", "2000");
  args.option("--cpu", "C", "CPU to pin to (-1: do not pin)", "1");
  args.option("--kernels", "NAME", "kernel set: " + kernel_choice_names(), "auto");
  declare_precision_option(args, /*list=*/true);
  args.flag("--mixed", "one case: R robots cycling through the --limbs list");
  args.option("--graph", "KIND", "every robot's body graph: line (a chain) or star", "line");
  args.option("--parents", "LIST",
              "one body graph for every robot instead (-1,0,1,...; --limbs is then its length)", "");
  args.flag("--interrupts",
            "first spin 1 s on the pinned CPU and report how often and how long the machine "
            "interrupts it (what sets the tail percentiles on a shared or virtual machine)");
  args.flag("--json", "one JSON line per case");
  args.range("--robots", 1, kMaxRobots);
  args.range("--calls", 1, kMaxCalls);
  args.range("--warmup", 0, kMaxCalls);
  args.range("--cpu", kNoPin, kMaxCpu);
  if (!args.parse(argc, argv)) return args.exit_code();
  const auto limbs_list = args.integer_list("--limbs");
  const long long robots = args.integer("--robots");
  const long long calls = args.integer("--calls");
  const long long warmup = args.integer("--warmup");
  const long long cpu = args.integer("--cpu");
  if (args.failed()) return 2;
  // A list: each value's range by hand (ArgParser::range checks one number).
  for (long long n : limbs_list)
    if (n < 1 || n > kMaxLimbs)
      return args.usage_error("--limbs: every value must be in " + limbs_range + ", got '" +
                              args.str("--limbs") + "'");
  const std::string graph = args.str("--graph");
  if (graph != "line" && graph != "star") return args.usage_error("--graph must be line or star");
  std::vector<int> given_parents;
  if (!args.str("--parents").empty()) {
    const std::string why = parse_parents(args.str("--parents"), &given_parents);
    if (!why.empty()) return args.usage_error("--parents: " + why);
    if (args.set("--mixed") || limbs_list.size() != 1 ||
        limbs_list[0] != static_cast<long long>(given_parents.size()))
      return args.usage_error("--parents needs one --limbs value, its length (" +
                              std::to_string(given_parents.size()) + "), and no --mixed");
  }

  LoadOptions options;
  if (!parse_kernel_choice(args.str("--kernels"), &options.kernels))
    return args.usage_error("--kernels must be one of " + kernel_choice_names());
  std::vector<Precision> precisions;
  for (const std::string& name : args.string_list("--precision")) {
    Precision p;
    if (!read_precision(args, name, &p)) return 2;
    precisions.push_back(p);
  }
  if (precisions.empty()) return args.usage_error("--precision names no precision");

  // One policy per precision, all loaded before anything is timed (standard input read once).
  PolicySource source(args.str("--policy"));
  std::vector<std::shared_ptr<const Policy>> policies;
  for (Precision p : precisions) {
    options.precision = p;
    LoadResult loaded = source.load(options);
    if (!loaded.ok()) {
      std::fprintf(stderr, "amorph bench: %s [%s]\n", loaded.message.c_str(),
                   to_string(loaded.error));
      return 1;
    }
    policies.push_back(loaded.policy);
  }
  if (cpu >= 0 && !pin_this_thread(static_cast<int>(cpu)))
    std::fprintf(stderr, "amorph bench: warning: could not pin to CPU %lld\n", cpu);
  const NetworkConfig& c = policies[0]->config();
  const bool json = args.set("--json");
  if (!json) {
    std::string sets;
    for (const auto& p : policies)
      sets += (sets.empty() ? "" : ", ") + std::string(p->kernel_name()) + " " +
              to_string(p->precision());
    std::printf("%s: kernels %s, pinned to CPU %lld, %lld calls per case after %lld warm-up\n",
                input_name(args.str("--policy")).c_str(), sets.c_str(), cpu, calls, warmup);
  }

  if (args.set("--interrupts")) {
    const Interruptions in = probe_interruptions(1.0);
    if (json) {
      Json j;
      j.begin_object().field("interrupts_per_s", in.per_second);
      j.field("interrupt_p50_us", in.p50_us).field("interrupt_max_us", in.max_us);
      j.field("stolen_fraction", in.stolen_fraction).end_object();
      std::printf("%s\n", j.str().c_str());
    } else {
      std::printf("interruptions of CPU %lld: %.0f/s, median %.1f us, max %.1f us, %.1f%% of "
                  "the time\n",
                  cpu, in.per_second, in.p50_us, in.max_us, 100.0 * in.stolen_fraction);
    }
  }

  std::vector<std::vector<int>> cases;
  if (args.set("--mixed")) {
    std::vector<int> mix;
    for (long long r = 0; r < robots; ++r)
      mix.push_back(static_cast<int>(limbs_list[r % limbs_list.size()]));
    cases.push_back(mix);
  } else {
    for (long long n : limbs_list) cases.push_back(std::vector<int>(robots, static_cast<int>(n)));
  }

  // Every case in every precision, the precisions of one case one after the other.
  struct Run {
    std::vector<int> limbs;
    std::shared_ptr<const Policy> policy;
  };
  std::vector<Run> runs;
  for (const std::vector<int>& limbs : cases)
    for (const std::shared_ptr<const Policy>& policy : policies) runs.push_back({limbs, policy});

  std::vector<double> times(static_cast<size_t>(calls));
  for (const Run& run : runs) {
    const std::vector<int>& limbs = run.limbs;
    const std::shared_ptr<const Policy>& policy = run.policy;
    int max_limbs = 0, total = 0;
    for (int n : limbs) max_limbs = std::max(max_limbs, n), total += n;
    SessionResult s = Session::create(policy, max_limbs, static_cast<int>(limbs.size()));
    if (!s.ok()) {
      std::fprintf(stderr, "amorph bench: %s\n", s.message.c_str());
      return 1;
    }
    auto tokens = bench_tokens(static_cast<size_t>(total) * c.features_per_token, 1);
    std::vector<float> actions(static_cast<size_t>(total) * c.outputs_per_token);
    std::vector<int> parents;  // every robot's graph, one after another
    for (int n : limbs) {
      const std::vector<int> p = !given_parents.empty() ? given_parents
                                 : graph == "star"      ? star_graph(n)
                                                        : line_graph(n);
      parents.insert(parents.end(), p.begin(), p.end());
    }
    const int n_robots = static_cast<int>(limbs.size());
    for (long long i = 0; i < warmup; ++i)
      s.session->act_batch(tokens.data(), parents.data(), limbs.data(), n_robots, actions.data());
    for (long long i = 0; i < calls; ++i) {
      const double t0 = monotonic_us();
      ActStatus st = s.session->act_batch(tokens.data(), parents.data(), limbs.data(), n_robots,
                                          actions.data());
      times[i] = monotonic_us() - t0;
      if (st != ActStatus::kOk) {
        std::fprintf(stderr, "amorph bench: act failed: %s\n", to_string(st));
        return 1;
      }
    }
    double flops = 0;
    for (int n : limbs) flops += c.flops(n);
    Percentiles p = percentiles(times);
    const double gflops = flops / (p.p50 * 1e3);
    if (json) {
      Json j;
      j.begin_object();
      if (args.set("--mixed")) j.key("limbs").array(limbs);
      else j.field("limbs", limbs[0]);
      j.field("robots", n_robots).field("p50_us", p.p50).field("p99_us", p.p99);
      j.field("p999_us", p.p999).field("max_us", p.max).field("gflops", gflops);
      j.field("mean_us", p.mean).field("calls", calls).field("kernels", policy->kernel_name());
      j.field("precision", to_string(policy->precision()));
      j.end_object();
      std::printf("%s\n", j.str().c_str());
    } else {
      std::string label = args.set("--mixed") ? std::to_string(total) + " limbs (mixed)"
                                               : std::to_string(limbs[0]) + " limbs";
      std::printf("%-18s x %3d robots %s: p50 %8.2f us  p99 %8.2f  p99.9 %8.2f  max %8.2f  "
                  "%6.1f GFLOP/s\n",
                  label.c_str(), n_robots, to_string(policy->precision()), p.p50, p.p99, p.p999,
                  p.max, gflops);
    }
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace amorph::cli
