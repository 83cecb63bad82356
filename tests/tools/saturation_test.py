#!/usr/bin/python3
"""tools/saturation.py against policies whose answer is known by construction.

A reference actor (tools/python/amorpheus_torch.py) with its decoder's weights zeroed and its
bias set to b outputs tanh(b) for every limb at every step, whatever the state: b = 20 puts
every action at the bound (fraction 1.00 on every body), b = 0 none (0.00). The untouched
random actor lies strictly between, on a body where its actions vary. Usage:
  saturation_test.py AMORPH_BINARY SOURCE_DIR
"""
import os
import subprocess
import sys
import tempfile

amorph, source = sys.argv[1], sys.argv[2]
sys.path.insert(0, os.path.join(source, "tools", "python"))
sys.path.insert(0, os.path.join(source, "tools"))
import torch  # noqa: E402

import amorpheus_torch  # noqa: E402
import torch_to_amorph  # noqa: E402

ENVS = "walker_2_main,walker_7_main"


def policy_file(folder, name, bias):
    torch.manual_seed(0)
    state = amorpheus_torch.paper_actor(19).state_dict()
    if bias is not None:
        state["actor.decoder.weight"].zero_()
        state["actor.decoder.bias"].fill_(bias)
    path = os.path.join(folder, name + ".amorph")
    with open(path, "wb") as f:
        f.write(torch_to_amorph.convert(state, heads=2, notes="saturation_test"))
    return path


def fractions(paths, extra=()):
    run = subprocess.run([os.path.join(source, "tools", "saturation.py"), "--amorph", amorph,
                          "--envs", ENVS, "--steps", "60", *extra, *paths],
                         capture_output=True, text=True)
    return run.returncode, run.stdout, run.stderr


failures = []


def check(ok, what):
    if not ok:
        failures.append(what)


with tempfile.TemporaryDirectory() as folder:
    pinned = policy_file(folder, "pinned", 20.0)
    centred = policy_file(folder, "centred", 0.0)
    random = policy_file(folder, "random", None)
    status, out, err = fractions([pinned, centred, random])
    check(status == 0, f"status {status}: {err}")
    rows = {line.split()[0]: [float(x) for x in line.split()[1:]]
            for line in out.splitlines()[1:]}
    check(out.splitlines()[0] == "policy walker_2_main walker_7_main mean", f"header: {out}")
    check(rows.get(pinned) == [1.0, 1.0, 1.0], f"pinned: {rows.get(pinned)}")
    check(rows.get(centred) == [0.0, 0.0, 0.0], f"centred: {rows.get(centred)}")
    # At a threshold below tanh(0.5), a constant action of tanh(0.5) counts as at the bound.
    half = policy_file(folder, "half", 0.5)
    status, out, err = fractions([half], ["--threshold", "0.4"])
    check(status == 0 and out.splitlines()[1].split()[1:] == ["1.00", "1.00", "1.00"],
          f"threshold 0.4: {out} {err}")
    status, out, err = fractions([half], ["--threshold", "0.5"])
    check(status == 0 and out.splitlines()[1].split()[1:] == ["0.00", "0.00", "0.00"],
          f"threshold 0.5: {out} {err}")
    r = rows.get(random, [0.0, 0.0, 0.0])
    check(all(0.0 <= f < 1.0 for f in r), f"random actor: {r}")
    # Bad input: a clear message and status 2, nothing printed as a result.
    status, out, err = fractions([os.path.join(folder, "missing.amorph")])
    check(status == 2 and "no policy file" in err, f"missing file: {status} {err}")
    status, out, err = fractions([pinned], ["--envs", "no_such_body"])
    check(status == 2 and "no_such_body" in err, f"unknown body: {status} {err}")
    status, out, err = fractions([pinned], ["--threshold", "1.5"])
    check(status == 2 and "--threshold" in err, f"bad threshold: {status} {err}")

if failures:
    print("FAILED:\n  " + "\n  ".join(failures))
    sys.exit(1)
print("saturation_test: all checks passed")
