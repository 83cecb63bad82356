#!/usr/bin/python3
"""Writes one SMP parity case for tests/tools/torch_converter_test.cpp.

In OUT: model.pt (a state_dict of tools/python/smp_torch's SmpActor or SmpCritic, the
reference's module layout, weights N(0, 1/fan_in) and biases N(0, 0.1^2) so no term is trivially
small), model.amorph (made by tools/torch_to_amorph.py --arch smp, run through its command line
as a user would), and for each robot r of the case: tokens_<r>.f32 (n x F: the limb's state, then
for a critic its action) and expected_<r>.f32 (n x O: PyTorch's per-limb actions, or Q1 Q2 for a
critic), raw little-endian float32, and a line "<r> <n> <parents>" in robots.txt. The robots are
given by their own trees (the walker, its flipped twin, a deeper humanoid with three children at
the torso, stars, a line, a single limb); PyTorch runs on the graph the policy's --graph makes
of them, the runtime makes it itself. Robots the case's max_children cannot take are left out.

Prints "F O" and the SmpConfig the file must hold, as "messages graph msg_dim max_children
up_hidden mlp_hidden1 mlp_hidden2 action_features" (the schema's enum numbers), then its
output_scale.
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

import smp_torch  # noqa: E402
import torch_to_amorph  # noqa: E402

# name: (critic, messages, graph, S, msg_dim, max_children, up_hidden, hidden1, hidden2,
#        outputs (actor), max_action)
CASES = {
    # The reference's sizes: msg_dim 32, up 64, MLPs 400-300; the walkers' and humanoid's
    # max_children 3.
    "actor_both_ways": (False, "both_ways", "morphology", 19, 32, 3, 64, 400, 300, 1, 1.0),
    "actor_bottom_up": (False, "bottom_up", "morphology", 19, 8, 4, 32, 64, 48, 1, 0.5),
    "actor_top_down": (False, "top_down", "morphology", 19, 8, 4, 32, 64, 48, 1, 2.0),
    "actor_none": (False, "none", "morphology", 19, 8, 4, 32, 64, 48, 1, 1.0),
    "critic_both_ways": (True, "both_ways", "morphology", 19, 32, 3, 64, 400, 300, 2, 1.0),
    "critic_bottom_up": (True, "bottom_up", "morphology", 19, 8, 4, 32, 64, 48, 2, 1.0),
    "critic_top_down": (True, "top_down", "morphology", 19, 8, 4, 32, 64, 48, 2, 1.0),
    "critic_none": (True, "none", "morphology", 19, 8, 4, 32, 64, 48, 2, 1.0),
    # The reference's other graphs ("tree", our star, needs a slot per limb; line).
    "actor_both_ways_star": (False, "both_ways", "star", 19, 8, 12, 32, 64, 48, 1, 1.0),
    "critic_both_ways_line": (True, "both_ways", "line", 21, 8, 2, 32, 64, 48, 2, 1.0),
    "actor_top_down_line": (False, "top_down", "line", 19, 8, 1, 32, 64, 48, 1, 1.0),
    # More than one output per limb (the reference asserts one; the format allows O).
    "actor_both_ways_three_outputs": (False, "both_ways", "morphology", 13, 8, 3, 16, 32, 24,
                                      3, 1.0),
}

# The robots, by their own trees in pre-order.
ROBOTS = {
    "walker": [-1, 0, 1, 2, 0, 4, 5],
    "walker_flipped": [-2, 0, 1, 2, 0, 4, 5],
    # torso - waist - pelvis - (two legs of three), and two arms of two at the torso.
    "humanoid": [-1, 0, 1, 2, 3, 4, 2, 6, 7, 0, 9, 0, 11],
    "star": [-1, 0, 0, 0],
    "star_flipped": [-2, 0, 0, 0],
    "line": [-1, 0, 1, 2, 3, 4],
    "single": [-1],
}


def most_children(tree):
    return max(tree[1:].count(i) for i in range(len(tree)))


def randomise(model, gen):
    with torch.no_grad():
        for name, p in model.named_parameters():
            if name.endswith("bias"):
                p.copy_(0.1 * torch.randn(p.shape, generator=gen))
            else:
                p.copy_(torch.randn(p.shape, generator=gen) / p.shape[-1] ** 0.5)


def run(model, critic, S, tokens, tree):
    L = len(tree)
    x = torch.from_numpy(tokens)
    with torch.no_grad():
        if critic:
            qs = model(x[:, :S].reshape(1, L * S), x[:, S].reshape(1, L), tree)
            return torch.stack([q.reshape(L) for q in qs], dim=-1).numpy()
        return model(x[:, :S].reshape(1, L * S), tree).reshape(L, -1).numpy()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", required=True, choices=sorted(CASES))
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    critic, messages, graph, S, M, C, U, H1, H2, O, max_action = CASES[args.case]
    gen = torch.Generator().manual_seed(args.seed)
    common = dict(msg_dim=M, max_children=C, messages=messages, up_hidden=U, hidden1=H1,
                  hidden2=H2)
    if critic:
        model = smp_torch.SmpCritic(S, 1, num_q=O, **common)
    else:
        model = smp_torch.SmpActor(S, O, max_action=max_action, **common)
    randomise(model, gen)
    model.eval()
    os.makedirs(args.out, exist_ok=True)
    torch.save(model.state_dict(), os.path.join(args.out, "model.pt"))
    argv = ["--arch", "smp", "--state-dict", os.path.join(args.out, "model.pt"),
            "--graph", graph, "--out", os.path.join(args.out, "model.amorph")]
    argv += ["--critic"] if critic else ["--max-action", repr(max_action)]
    if messages in ("top_down", "none"):
        argv += ["--msg-dim", str(M), "--max-children", str(C)]  # the shapes do not fix them
    said = io.StringIO()
    with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
        status = torch_to_amorph.main(argv)
    if status != 0:
        sys.exit("torch_to_amorph %s failed:\n%s" % (" ".join(argv), said.getvalue()))

    F = S + (1 if critic else 0)
    rng = np.random.default_rng(args.seed + 1)
    lines = []
    for name, parents in ROBOTS.items():
        tree = smp_torch.graph_parents(parents, graph)
        if most_children(tree) > C:
            continue
        tokens = rng.standard_normal((len(parents), F)).astype(np.float32)
        want = run(model, critic, S, tokens, tree)
        # The case must be able to fail: the flipped mark (top-down variants) and the graph
        # kind (any messages) must change what PyTorch computes, else a runtime ignoring them
        # would pass.
        if parents[0] == -2 and messages in ("both_ways", "top_down") and C > 1:
            plain = run(model, critic, S, tokens, [-1] + tree[1:])
            assert np.max(np.abs(plain - want)) > 1e-3, "the flip changes nothing on " + name
        if graph != "morphology" and messages != "none" and tree != parents:
            as_is = smp_torch.graph_parents(parents, "morphology")
            if most_children(as_is) <= C:
                other = run(model, critic, S, tokens, as_is)
                assert np.max(np.abs(other - want)) > 1e-3, "the graph changes nothing on " + name
        np.asarray(tokens, dtype="<f4").tofile(os.path.join(args.out, "tokens_%s.f32" % name))
        np.asarray(want, dtype="<f4").tofile(os.path.join(args.out, "expected_%s.f32" % name))
        lines.append("%s %d %s\n" % (name, len(parents), ",".join(map(str, parents))))
    with open(os.path.join(args.out, "robots.txt"), "w") as f:
        f.writelines(lines)
    print(F, O)
    print(torch_to_amorph.SMP_MESSAGES[messages], torch_to_amorph.GRAPH_KINDS[graph], M, C,
          U if messages in ("both_ways", "bottom_up") else 64, H1, H2, 1 if critic else 0,
          1.0 if critic else max_action)


if __name__ == "__main__":
    main()
