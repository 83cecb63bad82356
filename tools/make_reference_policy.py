#!/usr/bin/python3
"""Make a policy file from a freshly initialised PyTorch reference actor (the paper's config).

For benchmarks and tests when no trained policy is at hand:
  tools/make_reference_policy.py --out /tmp/paper_actor.amorph [--seed 0] [--features 19]
Also writes the state_dict beside it (--state-dict-out) for parity checks.
"""
import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "python"))
import torch  # noqa: E402

import amorpheus_torch  # noqa: E402
import torch_to_amorph  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--features", type=int, default=19)
    ap.add_argument("--state-dict-out")
    args = ap.parse_args()
    torch.manual_seed(args.seed)
    model = amorpheus_torch.paper_actor(args.features)
    state = model.state_dict()
    if args.state_dict_out:
        torch.save(state, args.state_dict_out)
    data = torch_to_amorph.convert(state, heads=2, notes="randomly initialised reference actor, "
                                   "seed %d" % args.seed)
    with open(args.out, "wb") as f:
        f.write(data)
    print("wrote %s (%d bytes)" % (args.out, len(data)))


if __name__ == "__main__":
    main()
