#!/usr/bin/python3
"""Time amorph's graph policies (SMP, NerveNet) against PyTorch: same networks, weights and CPU.

In one go, building nothing: makes the two PyTorch actors with their default initialisation,

  SMP       tools/python/smp_torch.py's SmpActor at the paper's size: 19 state features per
            limb, msg_dim 32, up_hidden 64, MLP bases 400-300, max_children 2, messages both ways
            (the reference's ActorGraphPolicy, its plain recursive path);
  NerveNet  tools/python/nervenet_torch.py's NerveNet at the original's default size: hidden 64,
            4 propagation steps, MLPs 64-64, the morphology graph, 19 features per limb;

converts each state_dict with tools/torch_to_amorph.py (--verify), checks that `amorph act
--parents` and PyTorch give the same actions on the walker (-1,0,1,2,0,4,5) with each, then times

  smp b1       SMP, one 7-limb walker per call;
  smp b32      SMP, 32 walkers in one call (ours: one act_batch; PyTorch: batch dimension 32);
  nervenet b1  NerveNet, one walker per call;
  nervenet b32 NerveNet, 32 walkers in one call.

Ours: `amorph bench --json --parents LIST --robots R` (pinned thread, warm-up, every call timed).
PyTorch 1.13 (Debian's python3-torch, run by /usr/bin/python3) in its own process pinned with
`taskset -c CPU`, torch.set_num_threads(1), OPENBLAS/OMP/MKL_NUM_THREADS=1, eval(), no_grad(),
warm-up, every call timed with time.perf_counter_ns. SMP runs eager, as the reference runs it (a
Python recursion over the limbs, one small module call per limb); NerveNet runs eager too, and,
unless --no-jit, also torch.jit.trace'd and torch.jit.freeze'd per batch size (the graph and its
averaging matrix are constants of the trace), as a second PyTorch row. Both sides report
nearest-rank percentiles (cli/percentiles.h).

Each side runs --repeats times and every case keeps its best median (the machine is shared and
noisy), with the p99 of that same run. The ratio column is PyTorch's median over ours.

Prints a table and the goal the issue set (SMP at batch 1 about 30x faster than the reference's
PyTorch); --json FILE writes every number. Exit status: 0 when the run completed (goal met or
not), 1 when something failed (a missing binary, actions that differ), 2 on bad arguments.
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
CONVERTER = os.path.join(ROOT, "tools", "torch_to_amorph.py")
PYTHON = "/usr/bin/python3"  # Debian's interpreter, the one with python3-torch

WALKER = [-1, 0, 1, 2, 0, 4, 5]
FEATURES = 19
ARCHS = ("smp", "nervenet")
# SMP at the paper's size (the reference's defaults; max_children 2 fits the walker).
SMP = dict(msg_dim=32, max_children=2, up_hidden=64, hidden1=400, hidden2=300)
# NerveNet at the original's default size.
NERVENET = dict(hidden_dim=64, propagation_steps=4, mlp_hidden=(64, 64), graph="morphology")
PARITY_TOLERANCE = 1e-4

GOAL_SMP_SPEEDUP = 30.0  # the issue: SMP at batch 1 about 30x faster than PyTorch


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


# --------------------------------------------------------------------------------------------
# The PyTorch side: this same file, run as a worker in its own pinned process.

def torch_models(args):
    """{arch: the eager actor, loaded from its state_dict}; each takes (input, B)."""
    import torch
    sys.path.insert(0, os.path.join(ROOT, "tools", "python"))
    import nervenet_torch
    import smp_torch

    smp = smp_torch.SmpActor(FEATURES, 1, max_action=1.0, messages="both_ways", **SMP)
    nn = nervenet_torch.NerveNet(FEATURES, 1, **NERVENET)
    if args.mode != "make":
        smp.load_state_dict(torch.load(os.path.join(args.work, "smp.pt")))
        nn.load_state_dict(torch.load(os.path.join(args.work, "nervenet.pt")))
    return {"smp": smp.eval(), "nervenet": nn.eval()}


def torch_worker(args):
    import torch  # imported here: the driver never needs torch

    torch.set_num_threads(1)
    if args.mode == "make":
        torch.manual_seed(args.seed)
        models = torch_models(args)
        for arch, model in models.items():
            torch.save(model.state_dict(), os.path.join(args.work, arch + ".pt"))
        return
    models = torch_models(args)
    L = len(WALKER)

    class Fixed(torch.nn.Module):
        """A NerveNet's actions on one fixed body graph: a module of the tokens alone, for
        torch.jit.trace (which takes tensors only; the graph becomes a constant)."""

        def __init__(self, model, parents):
            super().__init__()
            self.model, self.parents = model, list(parents)

        def forward(self, x):
            return self.model.actions(x, self.parents)

    def call_of(arch, batch, jit=False):
        """A no-argument callable that runs one call on a fixed random input of `batch` walkers."""
        gen = torch.Generator().manual_seed(batch)
        model = models[arch]
        if arch == "smp":
            x = torch.randn(batch, L * FEATURES, generator=gen)
            return lambda: model(x, WALKER)
        x = torch.randn(batch, L, FEATURES, generator=gen)
        if not jit:
            return lambda: model.actions(x, WALKER)
        traced = torch.jit.freeze(torch.jit.trace(Fixed(model, WALKER), x).eval())
        return lambda: traced(x)

    def time_calls(call, calls, warmup):
        times = []
        with torch.no_grad():
            for _ in range(warmup):
                call()
            for _ in range(calls):
                t0 = time.perf_counter_ns()
                call()
                times.append((time.perf_counter_ns() - t0) / 1e3)
        return times

    out = []
    if args.mode == "parity":
        tokens = torch.tensor(json.loads(args.tokens), dtype=torch.float32)  # (L, F)
        with torch.no_grad():
            line = {"smp": models["smp"](tokens.reshape(1, -1), WALKER).reshape(-1).tolist(),
                    "nervenet": models["nervenet"].actions(tokens[None], WALKER)
                    .reshape(-1).tolist()}
            if not args.no_jit:
                traced = torch.jit.freeze(torch.jit.trace(Fixed(models["nervenet"], WALKER),
                                                          tokens[None]).eval())
                line["nervenet_jit"] = traced(tokens[None]).reshape(-1).tolist()
        out.append(line)
    elif args.mode == "time":
        for arch in ARCHS:
            for batch, calls in ((1, args.calls), (args.robots, args.batch_calls)):
                for jit in ((False, True) if arch == "nervenet" and not args.no_jit else (False,)):
                    with torch.no_grad():
                        call = call_of(arch, batch, jit)
                    p = percentiles(time_calls(call, calls, max(calls // 10, 20)))
                    out.append(dict(arch=arch, robots=batch, jit=jit, calls=calls, **p))
    out.append({"torch_version": torch.__version__, "threads": torch.get_num_threads()})
    for line in out:
        print(json.dumps(line))


# --------------------------------------------------------------------------------------------
# The driver.

def run(cmd, env=None, input_text=None):
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, input=input_text)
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


def torch_cmd(args, mode, **kw):
    cmd = ["taskset", "-c", str(args.cpu), PYTHON, os.path.abspath(__file__), "--torch-worker",
           "--mode", mode, "--work", args.work]
    if args.no_jit:
        cmd.append("--no-jit")
    for k, v in kw.items():
        cmd += ["--" + k.replace("_", "-"), str(v)]
    return cmd


def check_parity(args, policies):
    """`amorph act --parents` and PyTorch on the same walker's tokens, for each policy timed
    (and the traced NerveNet): the same network, or the timing is moot."""
    import random
    rng = random.Random(3)
    tokens = [[rng.gauss(0.0, 1.0) for _ in range(FEATURES)] for _ in WALKER]
    text = "\n".join(" ".join("%.9g" % v for v in row) for row in tokens) + "\n"
    theirs = json_lines(run(torch_cmd(args, "parity", tokens=json.dumps(tokens)),
                            env=torch_env()))[0]
    worst = {}
    for arch in ARCHS:
        out = run([args.amorph, "act", "--policy", policies[arch], "--tokens", "-",
                   "--parents=" + ",".join(map(str, WALKER))], input_text=text)
        ours = [float(line.split()[0]) for line in out.splitlines() if line.strip()]
        for key in [k for k in theirs if k == arch or k.startswith(arch + "_")]:
            diff = max(abs(a - b) for a, b in zip(ours, theirs[key]))
            if len(ours) != len(theirs[key]) or not diff <= PARITY_TOLERANCE:
                raise BenchError("amorph and PyTorch (%s) disagree on the same tokens (max |diff| "
                                 "%.3g):\nours   %s\ntorch  %s" % (key, diff, ours, theirs[key]))
            worst[key] = diff
    return worst


def main():
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog=__doc__.split("\n\n", 1)[1] + "\nExample (from the repository root, after "
        "building):\n  bench/graph_vs_torch.py --amorph build/cli/amorph --cpu 1 --json "
        "/tmp/graph_vs_torch.json",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--amorph", default=os.path.join(ROOT, "build", "cli", "amorph"),
                    help="the amorph binary to time (default: build/cli/amorph); never built here")
    ap.add_argument("--cpu", type=int, default=1, help="CPU both sides are pinned to (default 1)")
    ap.add_argument("--calls", type=int, default=20000,
                    help="timed calls per batch-1 case, ours (default 20000)")
    ap.add_argument("--batch-calls", type=int, default=2000,
                    help="timed calls per batched case, ours (default 2000)")
    ap.add_argument("--torch-calls", type=int, default=2000,
                    help="timed calls per batch-1 case, PyTorch (default 2000)")
    ap.add_argument("--torch-batch-calls", type=int, default=500,
                    help="timed calls per batched case, PyTorch (default 500)")
    ap.add_argument("--robots", type=int, default=32,
                    help="walkers per call in the batched cases (default 32)")
    ap.add_argument("--repeats", type=int, default=3,
                    help="runs of each side; each case keeps its best median (default 3)")
    ap.add_argument("--kernels", default="auto",
                    help="kernel set for amorph bench: auto, reference, avx2, avx512")
    ap.add_argument("--no-jit", action="store_true",
                    help="leave out the traced NerveNet (PyTorch eager only)")
    ap.add_argument("--seed", type=int, default=0, help="the actors' initialisation seed")
    ap.add_argument("--json", metavar="FILE", help="also write every number to FILE")
    ap.add_argument("--work-dir", help="where the policies and state_dicts go (default: a temp "
                    "dir)")
    # The PyTorch worker (internal).
    ap.add_argument("--torch-worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--mode", help=argparse.SUPPRESS)
    ap.add_argument("--work", help=argparse.SUPPRESS)
    ap.add_argument("--tokens", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.torch_worker:
        torch_worker(args)
        return 0
    for name in ("calls", "batch_calls", "torch_calls", "torch_batch_calls", "repeats"):
        if getattr(args, name) < 1:
            ap.error("--%s must be >= 1" % name.replace("_", "-"))
    if not 2 <= args.robots <= 4096:
        ap.error("--robots must be in 2..4096")
    if args.kernels not in ("auto", "reference", "avx2", "avx512"):
        ap.error("--kernels must be one of auto, reference, avx2, avx512")
    if args.cpu < 0 or args.cpu >= (os.cpu_count() or 1):
        ap.error("--cpu %d: this machine has CPUs 0..%d" % (args.cpu, (os.cpu_count() or 1) - 1))
    try:
        return drive(args)
    except BenchError as e:
        print("graph_vs_torch: " + str(e), file=sys.stderr)
        return 1


def drive(args):
    if not (os.path.isfile(args.amorph) and os.access(args.amorph, os.X_OK)):
        raise BenchError("no amorph binary at %s: build it first (cmake --build build --target "
                         "amorph) or pass --amorph" % args.amorph)
    args.work = args.work_dir or tempfile.mkdtemp(prefix="amorph_graph_vs_torch_")
    os.makedirs(args.work, exist_ok=True)
    commands = []

    def note(cmd):
        commands.append(" ".join(cmd))
        return cmd

    # The PyTorch actors, then the policies made from their state_dicts by the converter.
    run(note(torch_cmd(args, "make", seed=args.seed)), env=torch_env())
    policies = {arch: os.path.join(args.work, arch + ".amorph") for arch in ARCHS}
    run(note([PYTHON, CONVERTER, "--arch", "smp", "--state-dict",
              os.path.join(args.work, "smp.pt"), "--graph", "morphology", "--out",
              policies["smp"], "--verify", "--amorph", args.amorph]))
    run(note([PYTHON, CONVERTER, "--arch", "nervenet", "--state-dict",
              os.path.join(args.work, "nervenet.pt"), "--graph", NERVENET["graph"],
              "--propagation-steps", str(NERVENET["propagation_steps"]), "--out",
              policies["nervenet"], "--verify", "--amorph", args.amorph]))
    parity = check_parity(args, policies)

    def ours(arch, robots, calls):
        cmd = note(["taskset", "-c", str(args.cpu), args.amorph, "bench", "--policy",
                    policies[arch], "--limbs", str(len(WALKER)), "--parents",
                    ",".join(map(str, WALKER)), "--robots", str(robots), "--calls", str(calls),
                    "--warmup", str(max(calls // 10, 100)), "--cpu", str(args.cpu), "--json",
                    "--kernels", args.kernels])
        return json_lines(run(cmd))[-1]

    cases = [(arch, robots) for arch in ARCHS for robots in (1, args.robots)]
    best_ours, best_torch, torch_info = {}, {}, None
    for _ in range(args.repeats):
        for arch, robots in cases:
            line = ours(arch, robots, args.calls if robots == 1 else args.batch_calls)
            key = (arch, robots)
            if key not in best_ours or line["p50_us"] < best_ours[key]["p50_us"]:
                best_ours[key] = line
        lines = json_lines(run(note(torch_cmd(args, "time", calls=args.torch_calls,
                                              batch_calls=args.torch_batch_calls,
                                              robots=args.robots)), env=torch_env()))
        torch_info = lines[-1]
        for line in lines[:-1]:
            key = (line["arch"], line["robots"], line["jit"])
            if key not in best_torch or line["p50_us"] < best_torch[key]["p50_us"]:
                best_torch[key] = line

    rows = []
    for (arch, robots, jit), t in sorted(best_torch.items(),
                                         key=lambda kv: (ARCHS.index(kv[0][0]), kv[0][1],
                                                         kv[0][2])):
        o = best_ours[(arch, robots)]
        rows.append(dict(case="%s b%d" % (arch, robots), arch=arch, robots=robots,
                         limbs=len(WALKER), torch_way="jit-traced" if jit else "eager",
                         ours=o, torch=t, ratio=t["p50_us"] / o["p50_us"]))
    result = {"machine": machine(), "kernels": rows[0]["ours"]["kernels"], "torch": torch_info,
              "parity_max_abs_diff": parity, "walker": WALKER, "smp": SMP,
              "nervenet": dict(NERVENET, mlp_hidden=list(NERVENET["mlp_hidden"])),
              "rows": rows, "commands": commands,
              "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    smp_b1 = next(r for r in rows if r["case"] == "smp b1")
    result["goals"] = [{"goal": "SMP, 7-limb walker, batch 1: >= %gx faster than PyTorch (the "
                                "reference's eager module)" % GOAL_SMP_SPEEDUP,
                        "met": smp_b1["ratio"] >= GOAL_SMP_SPEEDUP,
                        "measured": "%.1fx (%.1f vs %.1f us)" % (
                            smp_b1["ratio"], smp_b1["ours"]["p50_us"],
                            smp_b1["torch"]["p50_us"])}]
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


def report(r):
    mc = r["machine"]
    print("machine: %s, %s CPUs, Linux %s; amorph kernels %s; PyTorch %s, %s thread(s); %s" % (
        mc["cpu"], mc["cpus"], mc["kernel"], r["kernels"], r["torch"]["torch_version"],
        r["torch"]["threads"], r["date_utc"]))
    print("same networks, same weights: max |amorph - torch| over the walker's actions: %s" %
          ", ".join("%s %.2g" % kv for kv in sorted(r["parity_max_abs_diff"].items())))
    print("\nWalker (%s), 7 limbs; bN = N walkers per call (ours: one act_batch). Best median of "
          "the runs, p99 of that run; ratio = torch p50 / ours p50; microseconds per call" %
          ",".join(map(str, r["walker"])))
    print("%-14s %-11s %10s %10s %8s %10s %10s %8s" % ("case", "torch", "ours p50", "ours p99",
                                                       "GFLOP/s", "torch p50", "torch p99",
                                                       "ratio"))
    for row in r["rows"]:
        o, t = row["ours"], row["torch"]
        print("%-14s %-11s %10.1f %10.1f %8.1f %10.1f %10.1f %7.1fx" % (
            row["case"], row["torch_way"], o["p50_us"], o["p99_us"], o["gflops"], t["p50_us"],
            t["p99_us"], row["ratio"]))
    print("\nGoals")
    for g in r["goals"]:
        print("  [%s] %s: %s" % ("met" if g["met"] else "NOT met", g["goal"], g["measured"]))
    print("\nCommands run:")
    for c in sorted(set(r["commands"]), key=r["commands"].index):
        print("  " + c)


if __name__ == "__main__":
    sys.exit(main())
