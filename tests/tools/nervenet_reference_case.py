#!/usr/bin/python3
"""Writes the NerveNet parity cases for tests/tools/torch_converter_test.cpp, all in one process.

--cases OUT: for every case c in CASES, in OUT/c: model.pt (a state_dict of
tools/python/nervenet_torch's NerveNet, weights N(0, 1/fan_in) and biases N(0, 0.1^2) so no
term is trivially small), model.amorph (made by tools/torch_to_amorph.py --arch nervenet, through
its command line's main() as a user would run it), and for each robot r: tokens_<r>.f32 (n x F:
the limb's state, then for a critic its action) and expected_<r>.f32 (n x O: PyTorch's per-limb
actions, output_scale * tanh(.), or a critic's raw outputs), raw little-endian float32, and a
line "<r> <n> <parents>" in robots.txt. The robots are given by their own trees; PyTorch runs on
the graph the case's --graph makes of them, the runtime makes it itself. Prints one line per
case: "<case> F O graph hidden_dim propagation_steps critic output_scale n_hidden widths...",
graph as the schema's enum number.

--cli OUT --amorph PATH: the converter's refusals and --verify, each a call of its main() in this
one process (torch loads once); prints one line per call, "<name> <status> <what it said>".
"""
import argparse
import contextlib
import io
import os
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
sys.path.insert(0, os.path.join(ROOT, "tools", "python"))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import numpy as np  # noqa: E402
import torch  # noqa: E402

import nervenet_torch  # noqa: E402
import torch_to_amorph  # noqa: E402

# name: (critic, graph, F, hidden_dim, propagation_steps, mlp_hidden, outputs, max_action)
CASES = {
    # The original's default size: hidden 64, 4 steps, MLPs 64-64, on the morphology.
    "actor_morphology": (False, "morphology", 19, 64, 4, (64, 64), 1, 1.0),
    "actor_star": (False, "star", 19, 32, 3, (48,), 1, 0.5),
    "actor_line": (False, "line", 21, 24, 2, (16, 40, 8), 1, 2.0),
    "actor_full_two_outputs": (False, "full", 19, 40, 5, (32, 32), 2, 1.0),
    "actor_no_propagation": (False, "morphology", 19, 32, 0, (32,), 1, 1.0),
    # Critics: tokens are the limb's state and action, outputs the raw per-limb value.
    "critic_morphology": (True, "morphology", 20, 64, 4, (64, 64), 1, 1.0),
    "critic_star_no_hidden": (True, "star", 20, 16, 2, (), 1, 1.0),
    "critic_line_two_outputs": (True, "line", 22, 32, 1, (24,), 2, 1.0),
    "critic_full": (True, "full", 20, 48, 3, (64, 32), 1, 1.0),
}

# The robots, by their own trees in pre-order.
ROBOTS = {
    "walker": [-1, 0, 1, 2, 0, 4, 5],
    "walker_flipped": [-2, 0, 1, 2, 0, 4, 5],
    # torso - waist - pelvis - (two legs of three), and two arms of two: three children at the
    # torso, two at the pelvis.
    "humanoid": [-1, 0, 1, 2, 3, 4, 2, 6, 7, 0, 9, 0, 11],
    "star": [-1, 0, 0, 0, 0],
    "single": [-1],
}


def randomise(model, gen):
    with torch.no_grad():
        for name, p in model.named_parameters():
            if name.endswith("bias") or name.startswith("gru.bias"):
                p.copy_(0.1 * torch.randn(p.shape, generator=gen))
            else:
                p.copy_(torch.randn(p.shape, generator=gen) / p.shape[-1] ** 0.5)


def converter(argv):
    """torch_to_amorph's main(argv): (status, everything it printed)."""
    said = io.StringIO()
    with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
        try:
            status = torch_to_amorph.main(argv)
        except SystemExit as e:  # argparse's usage errors
            status = e.code
    return status, said.getvalue()


def make_model(critic, graph, F, H, T, widths, O, seed):
    model = nervenet_torch.NerveNet(F, O, hidden_dim=H, propagation_steps=T, mlp_hidden=widths,
                                    graph=graph)
    randomise(model, torch.Generator().manual_seed(seed))
    return model.eval()


def run(model, critic, max_action, tokens, parents, graph=None):
    with torch.no_grad():
        y = model(torch.from_numpy(tokens), parents, graph)
        return (y if critic else nervenet_torch.actor_output(y, max_action)).numpy()


def write_cases(out, seed):
    for c, (name, spec) in enumerate(CASES.items()):
        critic, graph, F, H, T, widths, O, max_action = spec
        model = make_model(critic, graph, F, H, T, widths, O, seed + c)
        d = os.path.join(out, name)
        os.makedirs(d, exist_ok=True)
        torch.save(model.state_dict(), os.path.join(d, "model.pt"))
        argv = ["--arch", "nervenet", "--state-dict", os.path.join(d, "model.pt"), "--graph",
                graph, "--propagation-steps", str(T), "--out", os.path.join(d, "model.amorph")]
        argv += ["--critic"] if critic else ["--max-action", repr(max_action)]
        status, said = converter(argv)
        if status != 0:
            sys.exit("torch_to_amorph %s failed:\n%s" % (" ".join(argv), said))
        rng = np.random.default_rng(seed + 100 + c)
        lines = []
        for robot, parents in ROBOTS.items():
            tokens = rng.standard_normal((len(parents), F)).astype(np.float32)
            want = run(model, critic, max_action, tokens, parents)
            # The case must be able to fail: with messages, the graph kind must change what
            # PyTorch computes on a walker, else a runtime ignoring it would pass.
            if T > 0 and robot == "walker":
                other = "line" if graph == "morphology" else "morphology"
                diff = np.max(np.abs(run(model, critic, max_action, tokens, parents, other) -
                                     want))
                assert diff > 1e-3, "%s: the graph changes nothing (%.3g)" % (name, diff)
            np.asarray(tokens, dtype="<f4").tofile(os.path.join(d, "tokens_%s.f32" % robot))
            np.asarray(want, dtype="<f4").tofile(os.path.join(d, "expected_%s.f32" % robot))
            lines.append("%s %d %s\n" % (robot, len(parents), ",".join(map(str, parents))))
        with open(os.path.join(d, "robots.txt"), "w") as f:
            f.writelines(lines)
        print(name, F, O, torch_to_amorph.NERVENET_GRAPH_KINDS[graph], H, T, int(critic),
              1.0 if critic else max_action, len(widths), *widths)


def cli_cases(out, amorph):
    """The converter's refusals and --verify."""
    os.makedirs(out, exist_ok=True)
    model = make_model(False, "star", 19, 24, 3, (32, 16), 1, 7)
    path = lambda name: os.path.join(out, name)  # noqa: E731
    torch.save(model, path("saved.pt"))  # the whole module: it knows its steps and graph
    state = model.state_dict()
    torch.save(state, path("state.pt"))

    def twin(s):
        both = {p + k: v for p in ("actor.", "critic.") for k, v in s.items()}
        s.clear()
        s.update(both)

    def edited(name, change):
        s = {k: v.clone() for k, v in state.items()}
        change(s)
        torch.save(s, path(name + ".pt"))
        return path(name + ".pt")

    broken = {
        "missing": edited("missing", lambda s: s.pop("gru.bias_hh")),
        "gru_shape": edited("gru_shape",
                            lambda s: s.update({"gru.weight_hh": torch.zeros(72, 23)})),
        "message_end": edited("message_end", lambda s: s.update(
            {"message.2.weight": torch.zeros(20, 16), "message.2.bias": torch.zeros(20)})),
        "output_widths": edited("output_widths", lambda s: s.update(
            {"output.0.weight": torch.zeros(30, 24), "output.0.bias": torch.zeros(30),
             "output.1.weight": torch.zeros(16, 30)})),
        "depths": edited("depths", lambda s: [s.pop("output.2.weight"), s.pop("output.2.bias")]),
        "extra": edited("extra", lambda s: s.update({"gru.extra": torch.zeros(1)})),
        "nan": edited("nan", lambda s: s["input.bias"].__setitem__(3, float("nan"))),
        "twin": edited("twin", twin),  # a whole TD3 checkpoint: two NerveNets
    }
    base = ["--arch", "nervenet", "--out", path("x.amorph")]  # a later --arch or --out wins
    calls = [
        ("no_steps", ["--state-dict", path("state.pt")]),
        ("heads", ["--state-dict", path("state.pt"), "--propagation-steps", "3", "--heads", "2"]),
        ("msg_dim", ["--state-dict", path("state.pt"), "--propagation-steps", "3",
                     "--msg-dim", "8"]),
        ("steps_range", ["--state-dict", path("state.pt"), "--propagation-steps", "17"]),
        ("smp_full", ["--state-dict", path("state.pt"), "--arch", "smp", "--graph", "full"]),
        ("smp_steps", ["--state-dict", path("state.pt"), "--arch", "smp",
                       "--propagation-steps", "3"]),
        ("not_nervenet", ["--state-dict", path("state.pt"), "--arch", "smp"]),
    ]
    calls += [(name, ["--state-dict", f, "--propagation-steps", "3", "--graph", "star"])
              for name, f in broken.items()]
    calls += [
        ("twin_chosen", ["--state-dict", broken["twin"], "--propagation-steps", "3",
                         "--prefix", "critic.", "--critic", "--out", path("twin.amorph")]),
        # A saved module knows its own steps and graph.
        ("saved_steps", ["--state-dict", path("saved.pt"), "--propagation-steps", "2",
                         "--graph", "star"]),
        ("saved_graph", ["--state-dict", path("saved.pt"), "--propagation-steps", "3"]),
        ("verify_saved", ["--state-dict", path("saved.pt"), "--propagation-steps", "3",
                          "--graph", "star", "--max-action", "0.5", "--verify", "--amorph",
                          amorph, "--out", path("saved.amorph")]),
        # A bare state_dict runs in nervenet_torch's module built with the flags; a wrong graph
        # is then not caught (as a wrong --heads with a bare transformer state_dict), but the
        # file must still be exactly that module.
        ("verify_bare_full", ["--state-dict", path("state.pt"), "--propagation-steps", "1",
                              "--graph", "full", "--critic", "--verify", "--amorph", amorph,
                              "--out", path("bare.amorph")]),
    ]
    for name, argv in calls:
        status, said = converter(base + argv)
        print(name, status, " ".join(said.split()))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", metavar="OUT", help="write every parity case under OUT")
    ap.add_argument("--cli", metavar="OUT", help="run the converter's refusals and --verify")
    ap.add_argument("--amorph", help="the amorph program (--cli)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if bool(args.cases) == bool(args.cli) or (args.cli and not args.amorph):
        ap.error("give --cases OUT, or --cli OUT --amorph PATH")
    if args.cases:
        write_cases(args.cases, args.seed)
    else:
        cli_cases(args.cli, args.amorph)


if __name__ == "__main__":
    main()
