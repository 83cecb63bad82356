#!/usr/bin/python3
"""PyTorch reference values for tests/trainer/torch_parity_smp_test.cpp (SMP).

Usage: torch_reference_smp.py IN OUT. Reads the C++ test's arrays (format: tests/trainer/
array_file.h), runs PyTorch 1.13 on the same weights and inputs with the reference's SMP modules
(tools/python/smp_torch.py: ActorGraphPolicy and CriticGraphPolicy), writes the results:
  forward:       the actor's actions and the critic's two Q heads per limb for given tokens
                 (forward/actor_<s>, forward/q1_<s>, forward/q2_<s>);
  <case>/...:    K TD3 iterations of bench/td3_vs_torch_model.SmpTD3 from the case's initial
                 networks (<case>/init/actor/, <case>/init/critic/), batches, smoothing noise and
                 bodies: the losses, pre-clip gradient norms (computed even without clipping),
                 and the four networks afterwards (<case>/actor/, <case>/actor_target/,
                 <case>/critic/, <case>/critic_target/);
  init_max_abs:  the largest |value| of each tensor of PyTorch's own initialisation.
A case's settings are <case>/config: lr, discount, tau, policy_freq, grad_clip, max_action,
iterations, msg_dim, max_children, up_hidden, mlp_hidden1, mlp_hidden2 (in that order).
Tensor names inside a network are ours (schemas/policy.fbs, SmpConfig: the reference's with its
".0" dropped).
"""
import math
import os
import sys

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "..", "bench"))
from td3_vs_torch_model import SmpTD3, load_smp_named, smp_named  # noqa: E402
from torch_reference import group, read_arrays, t, write_arrays  # noqa: E402

CONFIG_KEYS = ("lr", "discount", "tau", "policy_freq", "grad_clip", "max_action", "iterations",
               "msg_dim", "max_children", "up_hidden", "mlp_hidden1", "mlp_hidden2")


def case_config(arrays, case):
    values = arrays[case + "/config"]
    if len(values) != len(CONFIG_KEYS):
        raise ValueError("%s/config has %d values, expected %d" % (case, len(values),
                                                                   len(CONFIG_KEYS)))
    return {k: float(v) for k, v in zip(CONFIG_KEYS, values)}


def build(arrays, case, report_norms=True):
    c = case_config(arrays, case)
    model = dict(msg_dim=int(c["msg_dim"]), max_children=int(c["max_children"]),
                 up_hidden=int(c["up_hidden"]), hidden1=int(c["mlp_hidden1"]),
                 hidden2=int(c["mlp_hidden2"]), messages="both_ways")
    td3 = SmpTD3(lr=c["lr"], discount=c["discount"], tau=c["tau"],
                 policy_freq=int(c["policy_freq"]), grad_clip=c["grad_clip"],
                 max_action=c["max_action"], model=model, report_norms=report_norms)
    load_smp_named(td3.actor, group(arrays, case + "/init/actor/"))
    load_smp_named(td3.critic, group(arrays, case + "/init/critic/"))
    td3.sync_targets()
    return td3, c, model


def dump(out, prefix, model):
    for name, v in smp_named(model).items():
        out[prefix + name] = v.detach().numpy().copy()


def parents_of(a):
    return [int(round(float(p))) for p in a]


def main(argv):
    torch.set_num_threads(1)
    arrays = read_arrays(argv[1])
    out = {}
    cases = sorted(k[:-len("/config")] for k in arrays if k.endswith("/config"))
    if not cases:
        raise ValueError("no case (<case>/config) in " + argv[1])

    # Forward of the actor and the critic's two heads on the first case's initial networks.
    td3, _, model = build(arrays, cases[0])
    for key in sorted(k for k in arrays if k.startswith("forward/tokens_")):
        suffix = key[len("forward/tokens_"):]
        tokens = t(arrays[key])                           # (B, L, S)
        action = t(arrays["forward/action_" + suffix])    # (B, L)
        parents = parents_of(arrays["forward/parents_" + suffix])
        B, L, S = tokens.shape
        with torch.no_grad():
            s = tokens.reshape(B, L * S)
            out["forward/actor_" + suffix] = td3.actor(s, parents).numpy()
            q1, q2 = td3.critic(s, action, parents)
            out["forward/q1_" + suffix] = q1.numpy()
            out["forward/q2_" + suffix] = q2.numpy()

    # TD3 iterations, case by case, from each case's initial networks.
    for case in cases:
        td3, c, _ = build(arrays, case)
        losses = {key: [] for key in ("critic_loss", "critic_grad_norm", "actor_loss",
                                      "actor_grad_norm")}
        for it in range(int(c["iterations"])):
            b = group(arrays, "%s/%d/" % (case, it))
            r = td3.iteration(t(b["state"]), t(b["action"]), t(b["reward"]).unsqueeze(-1),
                              t(b["not_done"]).unsqueeze(-1), t(b["next_state"]), t(b["noise"]),
                              it, parents=parents_of(b["parents"]))
            for key in losses:
                losses[key].append(r.get(key, math.nan))
        for key, v in losses.items():
            out["%s/%s" % (case, key)] = np.array(v)
        dump(out, case + "/actor/", td3.actor)
        dump(out, case + "/actor_target/", td3.actor_target)
        dump(out, case + "/critic/", td3.critic)
        dump(out, case + "/critic_target/", td3.critic_target)

    # PyTorch's own initialisation of the same modules (nn.Linear's default everywhere): the
    # largest |value| of each tensor, to compare with ours.
    torch.manual_seed(0)
    fresh = SmpTD3(model=model)
    for net, module in (("actor", fresh.actor), ("critic", fresh.critic)):
        for name, v in smp_named(module).items():
            out["init_max_abs/%s/%s" % (net, name)] = np.array([float(v.abs().max())])
    write_arrays(argv[2], out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
