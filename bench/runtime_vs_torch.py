#!/usr/bin/python3
"""Time the amorph runtime against PyTorch on the same network, same weights, same CPU.

In one go, building nothing: makes the paper-sized actor (19 -> 128, 3 post-norm layers, 2 heads,
ff 256, final norm, conditioned decoder, tanh) with tools/make_reference_policy.py, checks that
`amorph act` and PyTorch give the same actions on it, then times

  1. batch 1 at 4, 7, 9, 13 and 20 limbs;
  2. the scaling over 1..32 limbs (batch 1);
  3. 32 robots of mixed limb counts (cycling through 4, 7, 9, 13, 20: 329 tokens) in one
     act_batch call, with GFLOP/s and the fraction of the FMA peak (--peak-gflops).

Ours: `amorph bench --json` (pinned thread, warm-up, every call timed). PyTorch 1.13 (Debian's
python3-torch, run by /usr/bin/python3): torch.jit.trace + torch.jit.freeze per limb count,
eval(), no_grad(), torch.set_num_threads(1), OPENBLAS_NUM_THREADS=1 / OMP_NUM_THREADS=1, in its
own process pinned with `taskset -c CPU` like ours, warm-up, every call timed with
time.perf_counter_ns. Both report nearest-rank percentiles (cli/percentiles.h). For the mixed
batch PyTorch runs (a) one call per limb count with the robots of that count as its batch (the
same arithmetic: there is no mask, robots never attend to each other) and (b) one call per
robot; a step is timed as the sum of its calls.

Each side runs --repeats times and every case keeps its best median (the machine is shared and
noisy: a slow run says more about the neighbours than about the code), with the p99 of that same
run. The ratio column is PyTorch's median over ours.

Prints tables and the goals met; --json FILE writes every number. Exit status: 0 when the run
completed (goals missed or not), 1 when something failed (a missing binary, actions that
differ), 2 on bad arguments.
"""
import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, ".."))
MAKE_POLICY = os.path.join(ROOT, "tools", "make_reference_policy.py")
PYTHON = "/usr/bin/python3"  # Debian's interpreter, the one with python3-torch

BATCH1_LIMBS = [4, 7, 9, 13, 20]
SCALING_LIMBS = list(range(1, 33))
MIXED_CYCLE = [4, 7, 9, 13, 20]
MIXED_ROBOTS = 32
FEATURES = 19

# Goals (issue): 7 limbs median <= 45 us and p99 <= 1.3x median; >= 8x PyTorch at the batch-1
# limb counts; >= 60% of the FMA peak for the mixed batch; cost no worse than linear up to 32.
GOAL_7_LIMB_P50_US = 45.0
GOAL_TAIL_RATIO = 1.3
GOAL_SPEEDUP = 8.0
GOAL_PEAK_FRACTION = 0.60


class BenchError(Exception):
    pass


def percentiles(sample_us):
    """Nearest-rank p50, p99, p99.9, max, as cli/percentiles.h."""
    s = sorted(sample_us)
    n = len(s)

    def rank(q):
        i = int(-(-q * n // 1))  # ceil
        return s[min(n - 1, max(i, 1) - 1)]

    return {"p50_us": rank(0.50), "p99_us": rank(0.99), "p999_us": rank(0.999), "max_us": s[-1]}


def mixed_limbs():
    return [MIXED_CYCLE[r % len(MIXED_CYCLE)] for r in range(MIXED_ROBOTS)]


# --------------------------------------------------------------------------------------------
# The PyTorch side: this same file, run as a worker in its own pinned process.

def torch_worker(args):
    import torch  # noqa: E402  (imported here: the parent process never needs torch)

    sys.path.insert(0, os.path.join(ROOT, "tools", "python"))
    import amorpheus_torch  # noqa: E402

    torch.set_num_threads(1)
    model = amorpheus_torch.paper_actor(FEATURES)
    model.load_state_dict(torch.load(args.state_dict))
    model.eval()
    gen = torch.Generator().manual_seed(1)
    frozen = {}

    def module_for(n, batch):
        key = (n, batch)
        if key not in frozen:
            example = torch.randn(n, batch, FEATURES, generator=gen)
            with torch.no_grad():
                frozen[key] = torch.jit.freeze(torch.jit.trace(model, example))
        return frozen[key]

    def time_calls(calls_of_step, steps, warmup):
        """calls_of_step: list of (module, input); returns per-step microseconds."""
        times = []
        with torch.no_grad():
            for _ in range(warmup):
                for m, x in calls_of_step:
                    m(x)
            for _ in range(steps):
                t0 = time.perf_counter_ns()
                for m, x in calls_of_step:
                    m(x)
                times.append((time.perf_counter_ns() - t0) / 1e3)
        return times

    out = []
    if args.mode == "parity":
        tokens = json.loads(args.tokens)
        x = torch.tensor(tokens, dtype=torch.float32).unsqueeze(1)  # (limbs, 1, F)
        with torch.no_grad():
            y = module_for(x.shape[0], 1)(x)
        out.append({"actions": y.squeeze(1).squeeze(-1).tolist()})
    elif args.mode == "batch1":
        for n in [int(v) for v in args.limbs.split(",")]:
            m = module_for(n, 1)
            x = torch.randn(n, 1, FEATURES, generator=gen)
            p = percentiles(time_calls([(m, x)], args.calls, args.warmup))
            out.append(dict(limbs=n, robots=1, **p))
    elif args.mode == "mixed":
        limbs = mixed_limbs()
        grouped = []
        for n in sorted(set(limbs)):
            batch = limbs.count(n)
            grouped.append((module_for(n, batch), torch.randn(n, batch, FEATURES, generator=gen)))
        per_robot = [(module_for(n, 1), torch.randn(n, 1, FEATURES, generator=gen)) for n in limbs]
        out.append(dict(way="grouped by limb count", calls_per_step=len(grouped),
                        **percentiles(time_calls(grouped, args.calls, args.warmup))))
        out.append(dict(way="one call per robot", calls_per_step=len(per_robot),
                        **percentiles(time_calls(per_robot, args.calls, args.warmup))))
    out.append({"torch_version": torch.__version__, "threads": torch.get_num_threads()})
    for line in out:
        print(json.dumps(line))


# --------------------------------------------------------------------------------------------
# The driver.

def run(cmd, env=None):
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if r.returncode != 0:
        raise BenchError("command failed (%d): %s\n%s%s" % (r.returncode, " ".join(cmd),
                                                           r.stdout, r.stderr))
    return r.stdout


def json_lines(text):
    return [json.loads(line) for line in text.splitlines() if line.startswith("{")]


def torch_env():
    env = dict(os.environ)
    env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return env


def torch_cmd(cpu, state_dict, mode, **kw):
    cmd = ["taskset", "-c", str(cpu), PYTHON, os.path.abspath(__file__), "--torch-worker",
           "--mode", mode, "--state-dict", state_dict]
    for k, v in kw.items():
        cmd += ["--" + k.replace("_", "-"), str(v)]
    return cmd


def best_of(runs, key):
    """Per case (by `key`), the run with the lowest median."""
    best = {}
    for lines in runs:
        for line in lines:
            k = key(line)
            if k not in best or line["p50_us"] < best[k]["p50_us"]:
                best[k] = line
    return best


def check_parity(args, policy, state_dict):
    """`amorph act` and PyTorch on the same tokens: the same network, or the timing is moot."""
    import random
    rng = random.Random(3)
    tokens = [[rng.gauss(0.0, 1.0) for _ in range(FEATURES)] for _ in range(7)]
    text = "\n".join(" ".join("%.9g" % v for v in row) for row in tokens) + "\n"
    r = subprocess.run([args.amorph, "act", "--policy", policy, "--tokens", "-"], input=text,
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise BenchError("amorph act failed: " + r.stderr)
    ours = [float(line.split()[0]) for line in r.stdout.split("\n") if line.strip()]
    theirs = json_lines(run(torch_cmd(args.cpu, state_dict, "parity", tokens=json.dumps(tokens)),
                            env=torch_env()))[0]["actions"]
    worst = max(abs(a - b) for a, b in zip(ours, theirs))
    if len(ours) != len(theirs) or worst > 1e-4:
        raise BenchError("amorph and PyTorch disagree on the same tokens (max |diff| %.3g):\n"
                         "ours   %s\ntorch  %s" % (worst, ours, theirs))
    return worst


def main():
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog=__doc__.split("\n\n", 1)[1] + "\nExample (from the repository root, after "
        "building):\n  bench/runtime_vs_torch.py --amorph build/cli/amorph --cpu 1 --json "
        "/tmp/runtime_vs_torch.json",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--amorph", default=os.path.join(ROOT, "build", "cli", "amorph"),
                    help="the amorph binary to time (default: build/cli/amorph); never built here")
    ap.add_argument("--cpu", type=int, default=1, help="CPU both sides are pinned to (default 1)")
    ap.add_argument("--calls", type=int, default=20000,
                    help="timed calls per batch-1 case, ours (default 20000)")
    ap.add_argument("--torch-calls", type=int, default=3000,
                    help="timed calls per batch-1 case, PyTorch (default 3000)")
    ap.add_argument("--scaling-calls", type=int, default=3000,
                    help="timed calls per limb count in the 1..32 scaling, ours; PyTorch a "
                    "third of it (default 3000)")
    ap.add_argument("--mixed-calls", type=int, default=1000,
                    help="timed steps of the 32-robot batch, ours; PyTorch a fifth (default 1000)")
    ap.add_argument("--repeats", type=int, default=3,
                    help="runs of each side; each case keeps its best median (default 3)")
    ap.add_argument("--peak-gflops", type=float, default=210.0,
                    help="the single-core fp32 FMA peak the mixed batch is measured against "
                    "(default 210, this machine's AVX-512 peak, docs/performance.md)")
    ap.add_argument("--kernels", default="auto",
                    help="kernel set for amorph bench: auto, reference, avx2, avx512")
    ap.add_argument("--seed", type=int, default=0, help="the actor's initialisation seed")
    ap.add_argument("--skip-scaling", action="store_true", help="leave out the 1..32 scaling")
    ap.add_argument("--json", metavar="FILE", help="also write every number to FILE")
    ap.add_argument("--work-dir", help="where the policy and state_dict go (default: a temp dir)")
    # The PyTorch worker (internal).
    ap.add_argument("--torch-worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--mode", help=argparse.SUPPRESS)
    ap.add_argument("--state-dict", help=argparse.SUPPRESS)
    ap.add_argument("--limbs", help=argparse.SUPPRESS)
    ap.add_argument("--warmup", type=int, default=200, help=argparse.SUPPRESS)
    ap.add_argument("--tokens", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.torch_worker:
        torch_worker(args)
        return 0
    for name in ("calls", "torch_calls", "scaling_calls", "mixed_calls", "repeats"):
        if getattr(args, name) < 1:
            ap.error("--%s must be >= 1" % name.replace("_", "-"))
    try:
        return drive(args)
    except BenchError as e:
        print("runtime_vs_torch: " + str(e), file=sys.stderr)
        return 1


def drive(args):
    if not (os.path.isfile(args.amorph) and os.access(args.amorph, os.X_OK)):
        raise BenchError("no amorph binary at %s: build it first (cmake --build build --target "
                         "amorph) or pass --amorph" % args.amorph)
    work = args.work_dir or tempfile.mkdtemp(prefix="amorph_vs_torch_")
    os.makedirs(work, exist_ok=True)
    policy = os.path.join(work, "paper_actor.amorph")
    state_dict = os.path.join(work, "paper_actor.pt")
    commands = []

    def note(cmd):
        commands.append(" ".join(cmd))
        return cmd

    run(note([PYTHON, MAKE_POLICY, "--out", policy, "--state-dict-out", state_dict,
              "--seed", str(args.seed)]))
    parity = check_parity(args, policy, state_dict)

    def ours(limbs, calls, extra=()):
        cmd = note(["taskset", "-c", str(args.cpu), args.amorph, "bench", "--policy", policy,
                    "--limbs", ",".join(map(str, limbs)), "--calls", str(calls),
                    "--warmup", str(max(calls // 10, 100)), "--cpu", str(args.cpu), "--json",
                    "--kernels", args.kernels] + list(extra))
        return json_lines(run(cmd))

    def theirs(mode, calls, **kw):
        cmd = note(torch_cmd(args.cpu, state_dict, mode, calls=calls,
                             warmup=max(calls // 10, 20), **kw))
        return json_lines(run(cmd, env=torch_env()))

    limbs_key = lambda line: line.get("limbs") if not isinstance(line.get("limbs"), list) else -1
    result = {"machine": machine(), "parity_max_abs_diff": parity, "commands": commands}

    # 1. Batch 1.
    our_runs, torch_runs, interrupts = [], [], []
    for _ in range(args.repeats):
        lines = ours(BATCH1_LIMBS, args.calls, ["--interrupts"])
        interrupts.append(lines[0])
        our_runs.append(lines[1:])
        torch_runs.append(theirs("batch1", args.torch_calls,
                                 limbs=",".join(map(str, BATCH1_LIMBS)))[:-1])
    torch_info = theirs("batch1", 10, limbs="4")[-1]
    o, t = best_of(our_runs, limbs_key), best_of(torch_runs, limbs_key)
    result["kernels"] = o[BATCH1_LIMBS[0]]["kernels"]
    result["torch"] = torch_info
    result["interruptions"] = interrupts
    # bound: the ratio a kernel running at the FMA peak would reach (the work over the peak).
    result["batch1"] = [dict(limbs=n, ours=o[n], torch=t[n], ratio=t[n]["p50_us"] / o[n]["p50_us"],
                             bound=t[n]["p50_us"] / (o[n]["gflops"] * o[n]["p50_us"] /
                                                     args.peak_gflops))
                        for n in BATCH1_LIMBS]

    # 2. Scaling.
    if not args.skip_scaling:
        our_runs = [ours(SCALING_LIMBS, args.scaling_calls) for _ in range(args.repeats)]
        torch_runs = [theirs("batch1", max(args.scaling_calls // 3, 50),
                             limbs=",".join(map(str, SCALING_LIMBS)))[:-1]
                      for _ in range(args.repeats)]
        o, t = best_of(our_runs, limbs_key), best_of(torch_runs, limbs_key)
        result["scaling"] = [dict(limbs=n, ours=o[n], torch=t[n],
                                  ratio=t[n]["p50_us"] / o[n]["p50_us"]) for n in SCALING_LIMBS]

    # 3. 32 robots of mixed limb counts in one call.
    mix = mixed_limbs()
    our_runs = [ours(MIXED_CYCLE, args.mixed_calls, ["--robots", str(MIXED_ROBOTS), "--mixed"])
                for _ in range(args.repeats)]
    best = min((line for lines in our_runs for line in lines), key=lambda l: l["p50_us"])
    torch_runs = [theirs("mixed", max(args.mixed_calls // 5, 20))[:-1] for _ in range(args.repeats)]
    tb = best_of(torch_runs, lambda line: line["way"])
    flops = best["gflops"] * best["p50_us"] * 1e3  # amorph's own count of the step's work
    result["mixed"] = {
        "limbs": mix, "tokens": sum(mix), "flops": flops, "ours": best,
        "peak_gflops": args.peak_gflops, "peak_fraction": best["gflops"] / args.peak_gflops,
        "torch": [dict(line, gflops=flops / (line["p50_us"] * 1e3),
                       ratio=line["p50_us"] / best["p50_us"]) for line in tb.values()]}

    result["goals"] = goals(result)
    report(result)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)
        print("\nwrote %s" % args.json)
    return 0


def machine():
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"cpu": model, "cpus": os.cpu_count(), "kernel": platform.release()}


def goals(r):
    g = []
    seven = next(c for c in r["batch1"] if c["limbs"] == 7)["ours"]
    g.append(("7 limbs, batch 1: median <= %g us" % GOAL_7_LIMB_P50_US,
              seven["p50_us"] <= GOAL_7_LIMB_P50_US, "%.1f us" % seven["p50_us"]))
    g.append(("7 limbs, batch 1: p99 <= %.1fx median" % GOAL_TAIL_RATIO,
              seven["p99_us"] <= GOAL_TAIL_RATIO * seven["p50_us"],
              "%.2fx (p99 %.1f us)" % (seven["p99_us"] / seven["p50_us"], seven["p99_us"])))
    for c in r["batch1"]:
        g.append(("batch 1 at %d limbs: >= %gx faster than PyTorch" % (c["limbs"], GOAL_SPEEDUP),
                  c["ratio"] >= GOAL_SPEEDUP, "%.1fx (%.1f vs %.1f us; %.1fx at the FMA peak)" % (
                      c["ratio"], c["ours"]["p50_us"], c["torch"]["p50_us"], c["bound"])))
    m = r["mixed"]
    g.append(("32 mixed robots in one call: >= %d%% of the %g GFLOP/s peak" % (
        100 * GOAL_PEAK_FRACTION, m["peak_gflops"]), m["peak_fraction"] >= GOAL_PEAK_FRACTION,
        "%.0f GFLOP/s = %.0f%%" % (m["ours"]["gflops"], 100 * m["peak_fraction"])))
    if "scaling" in r:
        # No worse than linear: the cost per limb at 24..32 limbs is at most 10% above that at
        # 8..16 (averages over the ranges, so that one noisy case does not decide; below 8 limbs
        # the fixed cost of streaming the weights dominates and the cost per limb falls). The
        # attention's n^2 term is 6% of the work at 32 limbs, so a little rise is inherent.
        per_limb = {c["limbs"]: c["ours"]["p50_us"] / c["limbs"] for c in r["scaling"]}
        mid = sum(per_limb[n] for n in range(8, 17)) / 9
        high = sum(per_limb[n] for n in range(24, 33)) / 9
        g.append(("cost grows no worse than linearly up to 32 limbs (mean us/limb over 24..32 "
                  "<= 1.1x that over 8..16)", high <= 1.10 * mid,
                  "%.2f vs %.2f us/limb: %.2fx" % (high, mid, high / mid)))
    return [{"goal": a, "met": b, "measured": c} for a, b, c in g]


def report(r):
    mc = r["machine"]
    print("machine: %s, %s CPUs, Linux %s; amorph kernels %s; PyTorch %s, %s thread(s)" % (
        mc["cpu"], mc["cpus"], mc["kernel"], r["kernels"], r["torch"]["torch_version"],
        r["torch"]["threads"]))
    print("same network, same weights: max |amorph - torch| over 7 limbs' actions = %.2g" %
          r["parity_max_abs_diff"])
    for i in r["interruptions"]:
        print("interruptions of the pinned CPU (spin probe, 1 s): %.0f/s, median %.1f us, "
              "%.1f%% of the time" % (i["interrupts_per_s"], i["interrupt_p50_us"],
                                      100 * i["stolen_fraction"]))
    print("\nBatch 1 (best median of the runs; p99 of that run); ratio = torch p50 / ours p50;")
    print("at peak = the ratio if ours ran at the %g GFLOP/s FMA peak (the work over the peak)" %
          r["mixed"]["peak_gflops"])
    print("%6s %10s %10s %10s %10s %8s %8s %8s" % ("limbs", "ours p50", "ours p99", "torch p50",
                                                  "torch p99", "ratio", "at peak", "GFLOP/s"))
    for c in r["batch1"]:
        print("%6d %10.1f %10.1f %10.1f %10.1f %7.1fx %7.1fx %8.1f" % (
            c["limbs"], c["ours"]["p50_us"], c["ours"]["p99_us"], c["torch"]["p50_us"],
            c["torch"]["p99_us"], c["ratio"], c["bound"], c["ours"]["gflops"]))
    if "scaling" in r:
        print("\nScaling, batch 1 (microseconds)")
        print("%6s %10s %10s %10s %10s %8s" % ("limbs", "ours p50", "us/limb", "torch p50",
                                              "torch/limb", "ratio"))
        for c in r["scaling"]:
            n = c["limbs"]
            print("%6d %10.1f %10.2f %10.1f %10.2f %7.1fx" % (
                n, c["ours"]["p50_us"], c["ours"]["p50_us"] / n, c["torch"]["p50_us"],
                c["torch"]["p50_us"] / n, c["ratio"]))
    m = r["mixed"]
    print("\n%d robots of mixed limb counts (%s cycling; %d tokens), %.1f MFLOP per step" % (
        len(m["limbs"]), ",".join(map(str, MIXED_CYCLE)), m["tokens"], m["flops"] / 1e6))
    print("  ours, one act_batch call: p50 %.1f us, p99 %.1f us, %.1f GFLOP/s = %.0f%% of %g" % (
        m["ours"]["p50_us"], m["ours"]["p99_us"], m["ours"]["gflops"], 100 * m["peak_fraction"],
        m["peak_gflops"]))
    for t in m["torch"]:
        print("  torch, %s (%d calls per step): p50 %.1f us, p99 %.1f us, %.1f GFLOP/s; "
              "ours is %.1fx faster" % (t["way"], t["calls_per_step"], t["p50_us"], t["p99_us"],
                                        t["gflops"], t["ratio"]))
    print("\nGoals")
    for g in r["goals"]:
        print("  [%s] %s: %s" % ("met" if g["met"] else "NOT met", g["goal"], g["measured"]))
    print("\nCommands run:")
    for c in r["commands"][:1] + sorted(set(r["commands"][1:]), key=r["commands"].index):
        print("  " + c)


if __name__ == "__main__":
    sys.exit(main())
