#!/usr/bin/env bash
# The LCM round-trip benchmark: amorph serve and amorph sim as two processes inside a network
# namespace made here (only lo, a multicast route on it, udpm with ttl=0: nothing leaves it),
# for 1, 4, 16 and 32 mixed robots at 500 Hz. Per case: the pooled round trip (publish of the
# observation to handling of the action, in amorph sim) p50 / p99 / p99.9 / max, the deadline-miss
# rate, and the node's act_batch time and batch sizes; first the transport alone (lcm_pingpong).
#
#   bench/lcm_roundtrip.sh [--build DIR] [--seconds S] [--rate HZ] [--policy FILE]
#                          [--robots "1 4 16 32"] [--kernels auto|reference|avx2|avx512]
#                          [--rt-priority P] [--no-pin] [--keep-awake]
#                          [--bodies "walker_7_main hopper_3 ..."] [--auth]
#                          [--flood RATE] [--flood-kind garbage|forged] [--flood-cpu C]
#                          [--flood-rt P] [--sim-threads "0 1 2"] [--serve-rt-priority P]
#                          [--serve-cpu C]
#
# The robots cycle through --bodies (default: eight mixed bodies of 3..9 limbs, most of them RK4
# walkers and humanoids at ~60-130 us per env step; "cheetah_7_full cheetah_4_front" are ~25 us
# Euler bodies, for a run where the simulator's own cost does not set the limit).
#
# --rt-priority P runs both processes SCHED_FIFO at priority P (their --rt-priority; chrt for
# lcm_pingpong; root): what a robot would do, and the way to keep other load on a shared machine
# from stealing the deadlines.
#
# --keep-awake runs a busy loop at SCHED_IDLE on every CPU for the whole run, so that no CPU ever
# goes idle: on a VM, an idle vCPU halts, and waking it for the next packet or timer can take
# milliseconds. SCHED_IDLE yields at once to anything else that wants the CPU (the node and the
# sim, at any policy); it costs only power. A real-time host gets the same from idle=poll or a
# cpuidle latency limit; this is the recipe for a VM.
#
# --sim-threads "N ..." runs each case once per stepping-thread count of amorph sim (its
# --sim-threads; 0, the default, is one per CPU, at most one per robot). The sim's threads are
# pinned from CPU 0 on (its --cpu 0), the node's inference thread to CPU 1. Each row then also
# shows the round trip until the answer's arrival at the sim's socket (arr), the robots' own step
# times (step) and the control step's stepping (tick), p50 / p99 [us].
#
# --serve-rt-priority P runs the node at another SCHED_FIFO priority than the sim (default: the
# same, --rt-priority): above it, the node's short bursts preempt the sim's long steps.
# --serve-cpu C pins the node's inference thread to CPU C (default 1; -1: not pinned, so that
# the scheduler puts it wherever a sim thread can give way). --no-pin pins nothing anywhere.
#
# --auth gives both processes one new key (amorph keygen; --auth-key): every message is signed and
# checked, so the rows show what authenticated control costs.
#
# --flood RATE runs bench/lcm_flood beside each case: RATE hostile messages per second on
# AMORPH_OBS (--flood-kind garbage: random bytes; forged: well-formed observations for the real
# robot ids under made-up incarnations and MACs) for the whole run, pinned to --flood-cpu
# (default: not pinned) and, with --flood-rt P, at SCHED_FIFO priority P: above the robots' P it
# takes the CPU whenever it wants, as a NIC flood's interrupts would (on loopback the receive
# work of every datagram runs in the sender). Each row then also says how many were sent, how many the node counted
# as dropped (by reason) and how many the kernel dropped at the node's socket (its
# "kernel_drops"); what is in none of them is printed as "uncounted".
set -euo pipefail
cd "$(dirname "$0")/.."
build=build-lcm seconds=10 rate=500 policy="" robots="1 4 16 32" kernels=auto rt=0 pin=1 awake=0
auth=0 flood=0 flood_kind=garbage flood_cpu=-1 flood_rt=0 sim_threads=0 serve_rt= serve_cpu=1
bodies="walker_7_main humanoid_2d_9_full cheetah_4_front hopper_3 walker_4_flipped cheetah_7_full
humanoid_2d_7_left_leg hopper_5"
while (($#)); do
  case "$1" in
    --build) build=$2; shift 2 ;;
    --seconds) seconds=$2; shift 2 ;;
    --rate) rate=$2; shift 2 ;;
    --policy) policy=$2; shift 2 ;;
    --robots) robots=$2; shift 2 ;;
    --kernels) kernels=$2; shift 2 ;;
    --rt-priority) rt=$2; shift 2 ;;
    --no-pin) pin=0; shift ;;
    --keep-awake) awake=1; shift ;;
    --bodies) bodies=$2; shift 2 ;;
    --auth) auth=1; shift ;;
    --flood) flood=$2; shift 2 ;;
    --flood-kind) flood_kind=$2; shift 2 ;;
    --flood-cpu) flood_cpu=$2; shift 2 ;;
    --flood-rt) flood_rt=$2; shift 2 ;;
    --sim-threads) sim_threads=$2; shift 2 ;;
    --serve-rt-priority) serve_rt=$2; shift 2 ;;
    --serve-cpu) serve_cpu=$2; shift 2 ;;
    *) echo "usage: see the header of $0" >&2; exit 2 ;;
  esac
done
amorph=$build/cli/amorph
pingpong=$build/bench/lcm_pingpong
flooder=$build/bench/lcm_flood
[[ -x $amorph && -x $pingpong ]] || { echo "build $amorph and $pingpong first" >&2; exit 1; }
[[ $flood == 0 || -x $flooder ]] || { echo "build $flooder first" >&2; exit 1; }

if [[ -z "${AMORPH_IN_BENCH_NETNS:-}" ]]; then
  # Re-enter this script inside a private network namespace.
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' EXIT
  if [[ -z $policy ]]; then
    policy=$tmp/paper_actor.amorph
    /usr/bin/python3 tools/make_reference_policy.py --out "$policy" >/dev/null
  fi
  export AMORPH_IN_BENCH_NETNS=1 BENCH_TMP=$tmp
  exec unshare -n sh -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec "$0" "$@"' \
    "$0" --build "$build" --seconds "$seconds" --rate "$rate" --policy "$policy" \
    --robots "$robots" --kernels "$kernels" --rt-priority "$rt" --bodies "$bodies" \
    --flood "$flood" --flood-kind "$flood_kind" --flood-cpu "$flood_cpu" --flood-rt "$flood_rt" \
    --sim-threads "$sim_threads" ${serve_rt:+--serve-rt-priority "$serve_rt"} --serve-cpu "$serve_cpu" \
    $([[ $pin == 0 ]] && echo --no-pin) $([[ $awake == 1 ]] && echo --keep-awake) \
    $([[ $auth == 1 ]] && echo --auth)
fi

# Inside the namespace from here on.
[[ $(ip -o link | grep -vc ': lo:') == 0 ]] || { echo "not in a private namespace" >&2; exit 1; }
url='udpm://239.255.76.67:7667?ttl=0'
[[ $kernels == auto ]] || export AMORPH_KERNELS=$kernels
serve_pin=() sim_pin=(--cpu -1) echo_pin=() ping_pin=()
if [[ $pin == 1 ]]; then
  serve_pin=(--cpu "$serve_cpu") sim_pin=(--cpu 0) echo_pin=(--cpu 1) ping_pin=(--cpu 0)
fi
rt_cmd=() rt_opt=() serve_rt_opt=()
[[ $rt == 0 ]] || rt_cmd=(chrt -f "$rt") rt_opt=(--rt-priority "$rt")
serve_rt_opt=("${rt_opt[@]}")
[[ -z $serve_rt || $serve_rt == 0 ]] || serve_rt_opt=(--rt-priority "$serve_rt")
auth_opt=()
if [[ $auth == 1 ]]; then
  rm -f "$BENCH_TMP/key"
  "$amorph" keygen "$BENCH_TMP/key" >/dev/null
  auth_opt=(--auth-key "$BENCH_TMP/key")
fi
read -r -a bodies <<<"$(echo $bodies)"
tmp=$BENCH_TMP
awake_pids=()
if [[ $awake == 1 ]]; then
  for ((c = 0; c < $(nproc); ++c)); do
    chrt --idle 0 taskset -c "$c" sh -c 'while :; do :; done' & awake_pids+=($!)
  done
  trap 'kill "${awake_pids[@]}" 2>/dev/null' EXIT
fi

echo "# $(date -u +%FT%TZ), $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)," \
     "kernels=$kernels, rt-priority=$rt, pinned=$pin (node's CPU $serve_cpu), keep-awake=$awake, ${seconds} s per case," \
     "auth=$auth, flood=$flood/s ($flood_kind, rt $flood_rt), serve rt-priority=${serve_rt:-$rt}," \
     "bodies: ${bodies[*]}"
"${rt_cmd[@]}" "$pingpong" --echo --url "$url" "${echo_pin[@]}" & echo_pid=$!
sleep 0.3
echo -n "transport (lcm_pingpong, 580 B at $rate Hz): "
"${rt_cmd[@]}" "$pingpong" --url "$url" --rate "$rate" --count $((${rate%.*} * 4)) "${ping_pin[@]}"
kill $echo_pid; wait $echo_pid 2>/dev/null || true

printf '%-7s %-7s %-6s %8s %9s %9s %9s %9s %8s %10s %9s %9s %7s %13s %13s %13s\n' robots threads \
  limbs steps/s rtt_p50 rtt_p99 rtt_p999 rtt_max misses miss_rate act_p50 act_p99 batch \
  arr_p50/p99 step_p50/p99 tick_p50/p99
for n in $robots; do
for threads in $sim_threads; do
  envs=()
  for ((i = 0; i < n; ++i)); do envs+=("${bodies[i % ${#bodies[@]}]}"); done
  list=$(IFS=,; echo "${envs[*]}")
  "$amorph" serve --policy "$policy" --lcm-url "$url" --stats-seconds 0 \
    "${serve_pin[@]}" "${serve_rt_opt[@]}" "${auth_opt[@]}" 2>"$tmp/serve.err" & serve_pid=$!
  for _ in $(seq 100); do grep -q "for up to" "$tmp/serve.err" && break; sleep 0.05; done
  echo '{"sent": 0}' >"$tmp/flood.json"
  if [[ $flood != 0 ]]; then
    flood_cmd=()
    [[ $flood_rt == 0 ]] || flood_cmd=(chrt -f "$flood_rt")
    "${flood_cmd[@]}" "$flooder" --url "$url" --rate "$flood" --seconds "$((${seconds%.*} + 1))" --kind "$flood_kind" \
      --robots "$n" --cpu "$flood_cpu" >"$tmp/flood.json" & flood_pid=$!
  fi
  "$amorph" sim --envs "$list" --rate "$rate" --seconds "$seconds" --lcm-url "$url" \
    --json --quiet --sim-threads "$threads" "${sim_pin[@]}" "${rt_opt[@]}" "${auth_opt[@]}" \
    >"$tmp/sim.json"
  [[ $flood == 0 ]] || wait $flood_pid
  sleep 0.2  # let the node handle what is still queued
  kill -TERM $serve_pid; wait $serve_pid || true
  /usr/bin/python3 - "$tmp/sim.json" "$tmp/serve.err" "$n" "$tmp/flood.json" <<'PY'
import json, re, sys
sim = json.load(open(sys.argv[1]))
flood = json.load(open(sys.argv[4]))
final = [l for l in open(sys.argv[2]) if "final:" in l][-1]
act = re.search(r"act p50 ([0-9.]+) us p99 ([0-9.]+) us", final)
batch = re.search(r"batch mean ([0-9.]+)", final)
a = sim["all"]
limbs = sum(r["limbs"] for r in sim["robots"])
f = lambda v: "-" if v is None else "%.0f" % v
pair = lambda key: "%s/%s" % (f(a[key + "_p50_us"]), f(a[key + "_p99_us"]))
print("%-7s %-7d %-6d %8.0f %9s %9s %9s %9s %8d %9.3f%% %9s %9s %7s %13s %13s %13s" % (
    sys.argv[3], sim["sim_threads"], limbs, sim["control_steps"] / sim["wall_s"],
    f(a["rtt_p50_us"]), f(a["rtt_p99_us"]), f(a["rtt_p999_us"]),
    f(a["rtt_max_us"]), a["deadline_misses"], 100.0 * a["miss_rate"], act.group(1), act.group(2),
    batch.group(1), pair("arrival_rtt"), pair("step"), pair("tick")))
if sim["overruns"]:
    print("        (stepping the robots overran the 1/rate slot in %d of %d steps)" % (
        sim["overruns"], sim["control_steps"]))
if flood["sent"]:
    obs = re.search(r"drops \(obs\): ([^|]*)", final).group(1)
    counted = {k: int(v) for k, v in re.findall(r"([a-z_]+) ([0-9]+)", obs)}
    # Drops of the robots' own observations are not the flood's: superseded, act_failed.
    flood_counted = sum(v for k, v in counted.items() if k not in ("superseded", "act_failed"))
    kernel = re.search(r"kernel_drops ([0-9]+)", final)
    kernel_drops = int(kernel.group(1)) if kernel else 0
    print("        flood: %d sent (%.0f/s); node counted %d (%s); kernel dropped %d at the "
          "node's socket; uncounted %d" % (
              flood["sent"], flood["rate"], flood_counted, obs.strip(), kernel_drops,
              max(0, flood["sent"] - flood_counted - kernel_drops)))
    sim_in = sim.get("input", {})
    if sim_in:
        print("        sim's socket: %d datagrams, %d other channels, %d kernel drops" % (
            sim_in["datagrams"], sim_in["other_channel"], sim_in["kernel_drops"]))
PY
done
done
