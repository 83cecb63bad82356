#!/usr/bin/env bash
# The paper's experiments (docs/results.md), one command each: an `amorph experiment` grid with
# the paper's methods, seeds and protocol, resumable, and its summary copied into results/.
#
# Usage: tools/paper.sh EXPERIMENT [--budget here|paper] [--minutes M] [--jobs J] [--steps N]
#                       [--out DIR] [--summary-episodes K] [--launcher CMD]
#   EXPERIMENT   one of the names below (tools/paper.sh --list)
#   --budget     here (default): the small presets at a budget a 2-core machine finishes in hours;
#                paper: the paper's networks and 10 million steps per run (a cluster's job; run
#                it under mpirun as docs/scale.md shows, or with many --jobs)
#   --minutes M  stop after M minutes (every run keeps a clean checkpoint); the same command
#                continues. Default: no limit.
#   --jobs J     runs at a time (default: the cores of this process)
#   --steps N    env steps per run instead of the budget's (e.g. to extend a finished grid)
#   --out DIR    where the runs live (default: runs/paper; checkpoints are large, keep it out
#                of the repository)
#   --summary-episodes K  deterministic episodes per body in the tables (default: 100, the
#                paper's Table 3 protocol)
#   --launcher CMD  what starts the grid, e.g. "mpirun -n 8 --map-by ppr:1:node --bind-to none"
#                (each rank takes its share of the runs; --out must be on a file system every
#                host sees)
# What a run writes is docs/training.md's; what is copied into results/EXPERIMENT/ is the grid,
# the summary (curves, tables) and each run's config.json, eval.csv and final_eval.csv.
set -euo pipefail
cd "$(dirname "$0")/.."

# name | suites | methods | extra train options (both budgets) | the findings' pictures
# (experiment --summary-figures: name=methods;...)
vs_smp="amorpheus-vs-smp=transformer,smp"
conditioning="conditioning=transformer,transformer-no-conditioning,smp"
smp_graphs="smp-graphs=smp,smp-star,smp-line"
experiments=(
  "walker++|walker++|transformer,smp,transformer-no-conditioning,smp-star,smp-line||$vs_smp;$smp_graphs;$conditioning"
  "walker++-aliasing|walker++|transformer,smp|--mujoco-py-xpos-aliasing 1|"
  "nervenet-walkers|nervenet-walkers|transformer,nervenet,nervenet-star,nervenet-line,nervenet-full||nervenet-graphs=nervenet,nervenet-star,nervenet-line,nervenet-full;amorpheus-vs-nervenet=transformer,nervenet"
  "humanoid++|humanoid++|transformer,smp,transformer-no-conditioning,smp-star,smp-line||$vs_smp;$smp_graphs;$conditioning"
  "cheetah++|cheetah++|transformer,smp,transformer-no-conditioning||$vs_smp;$conditioning"
  "hopper++|hopper++|transformer,smp||"
  "walker-humanoid-hopper++|walker-humanoid-hopper++|transformer,smp||"
  "cheetah-walker-humanoid-hopper++|cheetah-walker-humanoid-hopper++|transformer,smp||"
)
# Budgets: preset, steps per run, evaluation and checkpoint intervals.
here_budget=(small 300000 10000 25000)
paper_budget=(paper 10000000 100000 250000)

usage() { sed -n '2,23p' "$0" | sed 's/^# \{0,1\}//'; }
list() { for e in "${experiments[@]}"; do IFS='|' read -r n s m x _ <<<"$e"; echo "$n: $s x {$m}${x:+ ($x)}"; done; }

[[ $# -ge 1 ]] || { usage >&2; exit 2; }
case $1 in
  -h | --help) usage; exit 0 ;;
  --list) list; exit 0 ;;
esac
name=$1; shift
budget=here minutes=0 jobs=$(nproc) steps="" out=runs/paper summary_episodes=100 launcher=""
while [[ $# -gt 0 ]]; do
  [[ $# -ge 2 ]] || { echo "paper.sh: $1 needs a value" >&2; exit 2; }
  case $1 in
    --budget) budget=$2 ;;
    --minutes) minutes=$2 ;;
    --jobs) jobs=$2 ;;
    --steps) steps=$2 ;;
    --out) out=$2 ;;
    --summary-episodes) summary_episodes=$2 ;;
    --launcher) launcher=$2 ;;
    *) echo "paper.sh: unknown option $1 (--help)" >&2; exit 2 ;;
  esac
  shift 2
done
row=""
for e in "${experiments[@]}"; do [[ ${e%%|*} == "$name" ]] && row=$e; done
[[ -n $row ]] || { echo "paper.sh: unknown experiment '$name'; experiments:" >&2; list >&2; exit 2; }
IFS='|' read -r _ suites methods extra figures <<<"$row"
case $budget in
  here) b=("${here_budget[@]}") ;;
  paper) b=("${paper_budget[@]}") ;;
  *) echo "paper.sh: --budget is here or paper, not '$budget'" >&2; exit 2 ;;
esac
# The paper's budget is another experiment: its own runs and results.
suffix=""
[[ $budget == paper ]] && suffix=-paper
dir=$out/$name$suffix

amorph=build/cli/amorph
[[ -x $amorph ]] || { echo "paper.sh: no $amorph: build first (tools/build.sh)" >&2; exit 2; }
read -ra extra_args <<<"$extra"
read -ra launch <<<"$launcher"
figure_args=()
[[ -n $figures ]] && figure_args=(--summary-figures "$figures")
set +e
"${launch[@]}" "$amorph" experiment --suites "$suites" --methods "$methods" --seeds 1,2,3 \
  --steps "${steps:-${b[1]}}" --config "${b[0]}" --jobs "$jobs" --threads 1 \
  --eval-every "${b[2]}" --eval-episodes 5 --checkpoint-every "${b[3]}" --keep-policies 1 \
  --minutes "$minutes" --summary-episodes "$summary_episodes" --progress-seconds 300 \
  "${extra_args[@]}" "${figure_args[@]}" --out "$dir"
status=$?
set -e

# What the repository keeps: the summary and each run's small files, not its checkpoints.
keep=results/$name$suffix
if [[ -d $dir/summary ]]; then
  mkdir -p "$keep"
  cp "$dir/grid.txt" "$keep/"
  rm -rf "$keep/summary" && cp -r "$dir/summary" "$keep/summary"
  for run in "$dir"/*/*/seed*; do
    [[ -f $run/config.json ]] || continue
    to=$keep/runs/${run#"$dir"/}
    mkdir -p "$to"
    for f in config.json eval.csv final_eval.csv; do [[ -f $run/$f ]] && cp "$run/$f" "$to/"; done
  done
  echo "paper.sh: $name: summary and run files in $keep/ (runs in $dir/)" >&2
fi

# The attention analysis (paper section 5.2) of every finished AMORPHEUS run of a walker grid,
# on walker_7_main as in the paper: each seed's final policy, and the evolution over its kept
# checkpoints. The repository keeps the pictures and the per-layer numbers (the per-step CSVs
# stay with the runs).
if [[ $suites == walker++ ]]; then
  # The runs' own tokens: the reference's aliasing when the grid trained with it.
  token_args=()
  [[ $extra == *"--mujoco-py-xpos-aliasing 1"* ]] && token_args=(--xpos-aliasing)
  for run in "$dir"/walker++/transformer/seed*; do
    [[ -f $run/policy.amorph ]] || continue
    seed=${run##*/}
    analysis=$dir/attention/$seed
    "$amorph" attention --policy "$run/policy.amorph" --env walker_7_main --steps 1000 \
      "${token_args[@]}" --out "$analysis/final" >/dev/null
    kept=$(find "$run/policies" -name 'policy_*.amorph' 2>/dev/null | sort | paste -sd, -)
    [[ -n $kept ]] && "$amorph" attention --policies "$kept" --env walker_7_main --steps 1000 \
      "${token_args[@]}" --out "$analysis/evolution" >/dev/null
    to=$keep/attention/$seed
    mkdir -p "$to"
    cp "$analysis"/final/*.svg "$analysis"/final/attention_layers.csv "$to/"
    [[ -d $analysis/evolution ]] && cp "$analysis"/evolution/attention_evolution{.csv,.svg,_curves.svg} "$to/"
  done
  [[ -d $keep/attention ]] && echo "paper.sh: $name: attention analysis in $keep/attention/" >&2
fi
exit $status
