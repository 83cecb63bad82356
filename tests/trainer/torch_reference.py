#!/usr/bin/python3
"""PyTorch reference values for tests/trainer/torch_parity_test.cpp.

Usage: torch_reference.py IN OUT. Reads the C++ test's arrays (format: tests/trainer/array_file.h),
runs PyTorch 1.13 on the same weights and inputs, writes the results:
  forward:  actor and twin critic outputs for the given tokens (PyTorch's modules, our weights);
  adam:     three torch.optim.Adam steps on given gradients;
  clip:     clip_grad_norm_ over three tensors;
  td3:      K iterations of bench/td3_vs_torch_model.TD3 from the given initial weights, batches
            and smoothing noise: the losses, gradient norms and every network afterwards.
Array names are "<group>/<name>", with our tensor names (schemas/policy.fbs) inside a network.
"""
import math
import os
import sys

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "bench"))
from td3_vs_torch_model import PAPER, TD3, load_named, named  # noqa: E402


def read_arrays(path):
    with open(path, "rb") as f:
        if f.readline() != b"AMORPH-ARRAYS 1\n":
            raise ValueError(path + ": not an array file")
        heads = []
        for line in iter(f.readline, b"END\n"):
            parts = line.split()
            name, ndim = parts[0].decode(), int(parts[1])
            heads.append((name, tuple(int(d) for d in parts[2:2 + ndim])))
        arrays = {}
        for name, shape in heads:
            n = int(np.prod(shape)) if shape else 1
            arrays[name] = np.frombuffer(f.read(4 * n), dtype="<f4").reshape(shape).copy()
        return arrays


def write_arrays(path, arrays):
    with open(path, "wb") as f:
        f.write(b"AMORPH-ARRAYS 1\n")
        items = [(k, np.ascontiguousarray(v, dtype="<f4")) for k, v in sorted(arrays.items())]
        for name, a in items:
            f.write(("%s %d%s\n" % (name, a.ndim, "".join(" %d" % d for d in a.shape))).encode())
        f.write(b"END\n")
        for _, a in items:
            f.write(a.tobytes())


def group(arrays, prefix):
    return {k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}


def t(a):
    return torch.from_numpy(np.asarray(a, dtype=np.float32))


def build_td3(arrays, lr=1e-4, discount=0.99, tau=0.046, policy_freq=2, grad_clip=0.1):
    td3 = TD3(lr=lr, discount=discount, tau=tau, policy_freq=policy_freq, grad_clip=grad_clip,
              model=PAPER)
    load_named(td3.actor.actor, group(arrays, "actor/"))
    load_named(td3.critic.critic1, group(arrays, "critic1/"))
    load_named(td3.critic.critic2, group(arrays, "critic2/"))
    td3.sync_targets()
    return td3


def dump(out, prefix, model):
    for name, v in named(model).items():
        out[prefix + name] = v.detach().numpy()


def main(argv):
    torch.set_num_threads(1)
    arrays = read_arrays(argv[1])
    out = {}

    # Forward of the actor and both critics on our weights.
    td3 = build_td3(arrays)
    for key in sorted(k for k in arrays if k.startswith("forward/tokens_")):
        suffix = key[len("forward/tokens_"):]
        tokens = t(arrays[key])                       # (B, L, 19)
        action = t(arrays["forward/action_" + suffix])  # (B, L)
        with torch.no_grad():
            s = tokens.permute(1, 0, 2)
            out["forward/actor_" + suffix] = td3.actor(s).permute(1, 0, 2).squeeze(-1).numpy()
            q1, q2 = td3.critic(s, action.t().unsqueeze(-1))
            out["forward/q1_" + suffix] = q1.numpy()
            out["forward/q2_" + suffix] = q2.numpy()

    # Adam on given gradients.
    p = torch.nn.Parameter(t(arrays["adam/params"]))
    lr, = arrays["adam/lr"]
    opt = torch.optim.Adam([p], lr=float(lr))
    k = 0
    while "adam/grad%d" % k in arrays:
        p.grad = t(arrays["adam/grad%d" % k])
        opt.step()
        out["adam/params%d" % k] = p.detach().numpy().copy()
        out["adam/exp_avg%d" % k] = opt.state[p]["exp_avg"].numpy().copy()
        out["adam/exp_avg_sq%d" % k] = opt.state[p]["exp_avg_sq"].numpy().copy()
        k += 1

    # clip_grad_norm_ over three tensors.
    params = []
    for i in range(3):
        q = torch.nn.Parameter(torch.zeros(arrays["clip/g%d" % i].shape))
        q.grad = t(arrays["clip/g%d" % i])
        params.append(q)
    max_norm, = arrays["clip/max_norm"]
    out["clip/norm"] = np.array([float(torch.nn.utils.clip_grad_norm_(params, float(max_norm)))])
    for i, q in enumerate(params):
        out["clip/g%d" % i] = q.grad.numpy()

    # TD3 iterations from the given initial networks.
    if "td3/iterations" in arrays:
        td3 = build_td3(arrays)
        n = int(arrays["td3/iterations"][0])
        losses = {key: [] for key in ("critic_loss", "critic_grad_norm", "actor_loss",
                                      "actor_grad_norm")}
        for it in range(n):
            b = group(arrays, "td3/%d/" % it)
            r = td3.iteration(t(b["state"]), t(b["action"]), t(b["reward"]).unsqueeze(-1),
                              t(b["not_done"]).unsqueeze(-1), t(b["next_state"]), t(b["noise"]),
                              it)
            for key in losses:
                losses[key].append(r.get(key, math.nan))
        for key, v in losses.items():
            out["td3/" + key] = np.array(v)
        dump(out, "td3/actor/", td3.actor.actor)
        dump(out, "td3/actor_target/", td3.actor_target.actor)
        dump(out, "td3/critic1/", td3.critic.critic1)
        dump(out, "td3/critic2/", td3.critic.critic2)
        dump(out, "td3/critic1_target/", td3.critic_target.critic1)
        dump(out, "td3/critic2_target/", td3.critic_target.critic2)

    # PyTorch's own initialisation of the same modules: the largest |value| of each tensor, to
    # compare with our bounds.
    torch.manual_seed(0)
    fresh = TD3(model=PAPER)
    for name, v in named(fresh.actor.actor).items():
        out["init_max_abs/" + name] = np.array([float(v.abs().max())])
    write_arrays(argv[2], out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
