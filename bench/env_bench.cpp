// env_bench: MuJoCo env steps per second on one pinned core, per family, and the share of the
// token extraction (Env::observe) in the step time.
//
// For each morphology: pin the thread, warm up, then time every step() (frame_skip mj_steps,
// reward, termination) and every observe() separately with random U(-1, 1) actions, resetting
// after done (resets untimed). Reports p50 / p99 per call, steps per second from the mean of
// step + observe, and observe / step at the median (the goal: under 10 %). A second run with
// EnvOptions::recompute_kinematics_after_step shows what consistent kinematics would cost.

#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <vector>

#include "amorph/clock.h"
#include "amorph/sim/env.h"
#include "amorph/sim/rng.h"
#include "args.h"
#include "json.h"
#include "percentiles.h"

namespace {

using amorph::cli::ArgParser;
using amorph::cli::Json;
using amorph::cli::Percentiles;
using amorph::cli::percentiles;
using namespace amorph::sim;

struct Result {
  Percentiles step, observe;
  double steps_per_second = 0;
};

Result measure(const Morphology& morphology, const EnvOptions& options, long steps, long warmup) {
  EnvResult made = Env::create(morphology, 1, options);
  if (!made.ok()) {
    std::fprintf(stderr, "env_bench: %s\n", made.error.c_str());
    std::exit(1);
  }
  Env& env = *made.env;
  std::vector<float> actions(env.limbs()), tokens(env.limbs() * env.features_per_limb());
  Rng rng(7);
  std::vector<double> step_us, observe_us;
  step_us.reserve(steps);
  observe_us.reserve(steps);
  for (long k = 0; k < warmup + steps; ++k) {
    for (float& a : actions) a = static_cast<float>(rng.uniform(-1, 1));
    const double t0 = amorph::monotonic_us();
    const StepResult r = env.step(actions.data());
    const double t1 = amorph::monotonic_us();
    env.observe(tokens.data());
    const double t2 = amorph::monotonic_us();
    if (k >= warmup) {
      step_us.push_back(t1 - t0);
      observe_us.push_back(t2 - t1);
    }
    if (r.done()) env.reset();
  }
  Result res;
  res.step = percentiles(step_us);
  res.observe = percentiles(observe_us);
  res.steps_per_second = 1e6 / (res.step.mean + res.observe.mean);
  return res;
}

}  // namespace

int main(int argc, char** argv) {
  ArgParser args("env_bench",
                 "Env steps per second on one pinned core per family, and the token "
                 "extraction's share of the step time.",
                 "Output: per morphology the step() and observe() latency (p50 / p99 in "
                 "microseconds), steps/s, observe/step at p50, and the extra step cost of "
                 "--recompute-kinematics.");
  args.option("--envs", "NAME[,NAME...]", "morphologies",
              "walker_7_main,hopper_4,humanoid_2d_9_full,cheetah_7_full,nervenet_ostrich,"
              "nervenet_fullcheetah");
  args.option("--steps", "K", "timed steps per morphology", "20000");
  args.option("--warmup", "W", "untimed steps first", "1000");
  args.option("--cpu", "C", "CPU to pin to (-1: do not pin)", "1");
  args.flag("--json", "one JSON line per morphology");
  if (!args.parse(argc, argv)) return args.exit_code();
  const long long steps = args.integer("--steps"), warmup = args.integer("--warmup");
  const long long cpu = args.integer("--cpu");
  if (args.failed()) return 2;
  if (steps < 10) return args.usage_error("--steps must be >= 10");
  if (cpu >= 0 && !amorph::pin_this_thread(static_cast<int>(cpu)))
    std::fprintf(stderr, "env_bench: warning: could not pin to CPU %lld\n", cpu);
  const bool json = args.set("--json");
  if (!json)
    std::printf("%-22s %-20s %5s %17s %17s %9s %8s %10s\n", "morphology", "family", "limbs",
                "step p50/p99 us", "observe p50/p99", "steps/s", "obs/step", "recompute");
  for (const std::string& name : args.string_list("--envs")) {
    std::string error;
    std::optional<Morphology> m = resolve_morphology(name, &error);
    if (!m) {
      std::fprintf(stderr, "env_bench: %s\n", error.c_str());
      return 1;
    }
    const Result base = measure(*m, {}, steps, warmup);
    EnvOptions recompute;
    recompute.recompute_kinematics_after_step = true;
    const Result fresh = measure(*m, recompute, steps, warmup);
    const double share = base.observe.p50 / base.step.p50;
    const double extra = fresh.step.p50 / base.step.p50 - 1;
    const int limbs = static_cast<int>(m->limb_names.size());
    if (json) {
      Json j;
      j.begin_object().field("env", name).field("family", to_string(m->family));
      j.field("limbs", limbs).field("step_p50_us", base.step.p50).field("step_p99_us", base.step.p99);
      j.field("observe_p50_us", base.observe.p50).field("observe_p99_us", base.observe.p99);
      j.field("steps_per_second", base.steps_per_second).field("observe_share", share);
      j.field("recompute_extra", extra).field("steps", steps).end_object();
      std::printf("%s\n", j.str().c_str());
    } else {
      std::printf("%-22s %-20s %5d %8.1f / %6.1f %8.2f / %6.2f %9.0f %7.1f%% %+9.1f%%\n",
                  name.c_str(), to_string(m->family), limbs, base.step.p50, base.step.p99,
                  base.observe.p50, base.observe.p99, base.steps_per_second, 100 * share,
                  100 * extra);
    }
    std::fflush(stdout);
  }
  return 0;
}
