#!/usr/bin/env bash
# The main job (README quick start): set up, build, then load a policy and benchmark it.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup.sh
tools/build.sh
mkdir -p build/demo
policy=build/demo/reference_actor.amorph
[[ -f $policy ]] || /usr/bin/python3 tools/make_reference_policy.py --out "$policy"
build/cli/amorph inspect "$policy" | head -12
build/cli/amorph bench --policy "$policy" --limbs 4,7,9,13,20 --calls 20000
