#!/usr/bin/python3
"""How often a policy's actions sit at the bound, per body: a saturated actor.

A deterministic TD3 actor ends in `output_scale * tanh(.)`. When its pre-activations grow past
a few units, tanh is flat there, the actor's gradient vanishes, and the policy stops learning
whatever the critic says: every limb pinned at +1 or -1, the same episode every time. This runs
`amorph rollout` (deterministic, the env's reset noise only) with each policy on each body and
prints the fraction of actions with |a| >= --threshold * output bound.

  tools/saturation.py --envs nervenet_hopper,nervenet_ostrich runs/x/seed1/policy.amorph ...
  tools/saturation.py --envs walker_2_main runs/x/seed1/policies/*.amorph   # over training

Prints one line per policy: the fraction per body, then their mean. Exit status 2 on bad
input (a missing file, a rollout that fails).
"""
import argparse
import json
import os
import subprocess
import sys


def saturated_fraction(amorph, policy, env, steps, threshold):
    """The fraction of a rollout's actions at the bound (the runtime's actions lie in [-1, 1])."""
    run = subprocess.run([amorph, "rollout", "--env", env, "--policy", policy, "--steps",
                          str(steps), "--dump", "-"], capture_output=True, text=True)
    if run.returncode != 0:
        raise RuntimeError(f"amorph rollout --env {env} --policy {policy}: {run.stderr.strip()}")
    actions = at_bound = 0
    for line in run.stdout.splitlines():
        step = json.loads(line)
        for a in step.get("action", ()):
            actions += 1
            at_bound += abs(a) >= threshold
    if actions == 0:
        raise RuntimeError(f"amorph rollout --env {env}: no actions in {steps} steps")
    return at_bound / actions


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="\n\n".join(__doc__.split("\n\n")[1:]))
    parser.add_argument("policies", nargs="+", help="policy files (.amorph)")
    parser.add_argument("--envs", required=True, help="bodies, comma-separated")
    parser.add_argument("--steps", type=int, default=1000, help="env steps per rollout (1000)")
    parser.add_argument("--threshold", type=float, default=0.999,
                        help="|a| at or above this counts as at the bound (0.999)")
    parser.add_argument("--amorph", default="build/cli/amorph", help="the amorph binary")
    args = parser.parse_args()
    if not 0 < args.threshold <= 1 or args.steps < 1:
        parser.error("--threshold must be in (0, 1] and --steps >= 1")
    if not os.access(args.amorph, os.X_OK):
        parser.error(f"no {args.amorph}: build first (tools/build.sh) or pass --amorph")
    envs = [e for e in args.envs.split(",") if e]
    print("policy " + " ".join(envs) + " mean")
    try:
        for policy in args.policies:
            if not os.path.isfile(policy):
                raise RuntimeError(f"no policy file {policy}")
            fractions = [saturated_fraction(args.amorph, policy, e, args.steps, args.threshold)
                         for e in envs]
            print(policy, " ".join(f"{f:.2f}" for f in fractions),
                  f"{sum(fractions) / len(fractions):.2f}", flush=True)
    except (RuntimeError, json.JSONDecodeError) as e:
        print(f"saturation.py: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
