#!/usr/bin/python3
"""Writes one PyTorch parity case for tests/tools/torch_converter_test.cpp.

In OUT: model.pt (a state_dict of tools/python/amorpheus_torch.TransformerModel, every parameter
randomised so no term is trivially zero or one), model.amorph (made by running
tools/torch_to_amorph.py as a user would), and for each limb count n: tokens_<n>.f32 (n x F) and
expected_<n>.f32 (n x O), PyTorch's output in eval mode, as raw little-endian float32.
"""
import argparse
import os
import subprocess
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
sys.path.insert(0, os.path.join(ROOT, "tools", "python"))
import numpy as np  # noqa: E402
import torch  # noqa: E402

import amorpheus_torch  # noqa: E402

CASES = {
    # name: (features, outputs, d_model, heads, ff, layers, final_norm, condition, norm_first, critic)
    "paper_actor": (19, 1, 128, 2, 256, 3, True, True, False, False),
    "paper_critic": (20, 1, 128, 2, 256, 3, True, True, False, True),
    "small_four_heads_plain": (19, 1, 32, 4, 48, 2, False, False, False, False),
    "pre_norm": (21, 2, 24, 3, 40, 2, True, True, True, False),
    "one_layer_wide_out": (19, 3, 64, 1, 64, 1, False, True, False, True),
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", required=True, choices=sorted(CASES))
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--limbs", default="1,3,7,13,24")
    args = ap.parse_args()
    F, O, D, H, FF, L, final_norm, condition, norm_first, critic = CASES[args.case]
    torch.manual_seed(args.seed)
    model = amorpheus_torch.TransformerModel(F, O, d_model=D, heads=H, ff_dim=FF, layers=L,
                                             final_norm=final_norm, condition_decoder=condition,
                                             norm_first=norm_first)
    with torch.no_grad():
        for name, p in model.named_parameters():
            if "norm" in name and name.endswith("weight"):
                p.copy_(1.0 + 0.2 * torch.randn_like(p))
            elif name.endswith("bias"):
                p.copy_(0.1 * torch.randn_like(p))
            else:
                p.copy_(torch.randn_like(p) / p.shape[-1] ** 0.5)
    model.eval()
    os.makedirs(args.out, exist_ok=True)
    torch.save(model.state_dict(), os.path.join(args.out, "model.pt"))
    cmd = [sys.executable, os.path.join(ROOT, "tools", "torch_to_amorph.py"),
           "--state-dict", os.path.join(args.out, "model.pt"), "--heads", str(H),
           "--out", os.path.join(args.out, "model.amorph")]
    if critic:
        cmd.append("--critic")
    if norm_first:
        cmd.append("--pre-norm")
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    gen = torch.Generator().manual_seed(args.seed + 1)
    for n in [int(s) for s in args.limbs.split(",")]:
        tokens = torch.randn(n, 1, F, generator=gen)
        with torch.no_grad():
            y = model(tokens)
            if not critic:
                y = torch.tanh(y)
        np.asarray(tokens.squeeze(1), dtype="<f4").tofile(os.path.join(args.out, "tokens_%d.f32" % n))
        np.asarray(y.squeeze(1), dtype="<f4").tofile(os.path.join(args.out, "expected_%d.f32" % n))
    print(" ".join(str(v) for v in (F, O)))


if __name__ == "__main__":
    main()
