#!/usr/bin/env python3
"""What `mpirun -n K amorph train` would gain on K hosts: docs/scale.md's cost model.

Inputs are measured on one machine with bench/td3_vs_torch (--json): a one-process run gives
the compute (chunks_ms: every chunk on one thread; update_ms: summing, clipping, Adam and Polyak
for the whole network), a 2-rank run the bytes (received_bytes). The model, per TD3 iteration
(the actor every second one), for K hosts with one rank each and `chunks_per_host` chunks on
each (its threads' worth):

  chunks   = max(chunks of one process, K x chunks_per_host); a host computes c = chunks / K
  compute  = chunks_ms x c / chunks         (its chunks' share of the samples)
             + update_ms / K                (each host sums and steps its pieces)
  transfer = (c + 1) x (K - 1) / K x network bytes / bandwidth
             (its slices of the other hosts' chunks, then the others' stepped pieces)
  latency  = (2 (K - 1) + 3 log2 K) x 1.5 x latency   (point-to-point and gathers, critic and
             half an actor each iteration)

With --large-batch each host computes one whole batch per step on its threads (K batches a
step), and the speed-up counts env steps: K x one process's time / the step's time.

It is optimistic about compute (chunks of fewer samples run less efficiently; the paper batch
of 100 in 16 chunks is 6 samples each) and assumes no overlap of compute and transfer.
"""
import argparse
import json
import math
import sys


def read_json_line(path):
    with open(path) as f:
        for line in f:
            line = line.strip()
            if line.startswith("{"):
                return json.loads(line)
    sys.exit(f"scale_model: no JSON line in {path}")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n", 2)[2])
    p.add_argument("--one", required=True, help="td3_vs_torch --json of one process, 1 thread")
    p.add_argument("--two", required=True, help="td3_vs_torch --json under mpirun -n 2")
    p.add_argument("--gbits", default="10,100", help="network bandwidths, Gb/s (default 10,100)")
    p.add_argument("--latency-us", type=float, default=10.0,
                   help="one message's latency, microseconds (default 10)")
    p.add_argument("--chunks-per-host", type=int, default=1,
                   help="exact mode: chunks each host computes per step (its threads; default 1)")
    p.add_argument("--large-batch", action="store_true",
                   help="the large-batch mode: each host one morphology's whole batch per step "
                        "(--morphologies-per-step K), its chunks on as many threads; the "
                        "speed-up is per env step (K batches a step)")
    p.add_argument("--hosts", default="1,2,4,8,16,32,64", help="K values")
    args = p.parse_args()
    one, two = read_json_line(args.one), read_json_line(args.two)
    if two.get("ranks", 1) != 2 or one.get("ranks", 1) != 1:
        sys.exit("scale_model: --one must be a 1-rank run and --two a 2-rank run")
    if two.get("chunks") != 2:
        sys.exit("scale_model: --two must cut the batch into 2 chunks (batch 100, 1 thread)")
    chunks_1 = one["chunks"]
    # At 2 ranks of one chunk each, a rank receives half of the other's chunk and the other half
    # of the stepped network: the network's bytes once (critic, half an actor, a few doubles).
    network_bytes = two["received_bytes"]
    c = args.chunks_per_host
    print(f"inputs: one process {one['median_ms']:.1f} ms per iteration ({chunks_1} chunks "
          f"{one['chunks_ms']:.1f} ms, update {one['update_ms']:.2f} ms); network "
          f"{network_bytes / 2**20:.2f} MiB per iteration; {c} chunk(s) per host; latency "
          f"{args.latency_us:g} us\n")
    gbits = [float(g) for g in args.gbits.split(",")]
    print("| K hosts | chunks | " +
          " | ".join(f"{g:g} Gb/s: ms per iteration, speed-up" for g in gbits) + " |")
    print("|" + "---|" * (2 + len(gbits)))
    for k in (int(x) for x in args.hosts.split(",")):
        if args.large_batch:
            # A whole batch per host, its chunks_1 chunks on as many threads.
            per_host = chunks_1
            chunks = k * per_host
            compute = one["chunks_ms"] / per_host + one["update_ms"] / k
            batches = k
        else:
            chunks = max(chunks_1, k * c)
            per_host = math.ceil(chunks / k)
            # A chunk's work is its share of the samples.
            compute = one["chunks_ms"] * per_host / chunks + one["update_ms"] / k
            batches = 1
        cells = []
        for g in gbits:
            transfer = (per_host + 1) * (k - 1) / k * network_bytes / (g * 1e9 / 8) * 1e3
            latency = (2 * (k - 1) + 3 * math.log2(k)) * 1.5 * args.latency_us * 1e-3
            t = compute + transfer + latency
            cells.append(f"{t:.1f}, {batches * one['median_ms'] / t:.1f}x")
        print(f"| {k} | {chunks} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
