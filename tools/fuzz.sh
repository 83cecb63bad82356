#!/usr/bin/env bash
# Builds the fuzz targets (tests/fuzz, libFuzzer + AddressSanitizer + UBSan, clang-22) into
# build-fuzz/ and runs each for a bounded time from its seeds (tests/fuzz/seeds/<target>/).
#   tools/fuzz.sh            every target, 20 s each (what tools/test.sh runs)
#   tools/fuzz.sh 300        every target, 300 s each
#   tools/fuzz.sh 60 policy_file_fuzz
# A crash, a leak, an abort of a harness's own check or a timeout stops it with the reproducer
# in build-fuzz/findings/ (run the target on that file to see it again).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-20}
shift || true
targets=("$@")
((${#targets[@]})) || targets=(policy_file_fuzz mjcf_fuzz tokens_text_fuzz lcm_messages_fuzz)
jobs=$(nproc 2>/dev/null || echo 2)
cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER=clang++-22 \
  -DAMORPH_FUZZ=ON -DAMORPH_BUILD_TRAINER=OFF -DAMORPH_BUILD_BENCH=OFF >/dev/null
cmake --build build-fuzz -j "$jobs" --target "${targets[@]}"
mkdir -p build-fuzz/findings
for t in "${targets[@]}"; do
  name=${t%_fuzz}
  corpus=build-fuzz/corpus/$name
  mkdir -p "$corpus"
  echo "== $t: ${seconds} s"
  build-fuzz/tests/fuzz/"$t" "$corpus" "tests/fuzz/seeds/$name" -max_total_time="$seconds" \
    -timeout=10 -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1 \
    -artifact_prefix=build-fuzz/findings/"$name"- 2>&1 | grep -E "^#[0-9]+ *DONE|stat::number_of_executed_units|ERROR|SUMMARY|Test unit written" || true
  # libFuzzer's own status is lost in the pipe; a finding leaves an artifact behind.
  if ls build-fuzz/findings/"$name"-* >/dev/null 2>&1; then
    echo "fuzz: $t found a failure: $(ls build-fuzz/findings/"$name"-*)"
    exit 1
  fi
done
echo "fuzz: ${#targets[@]} targets, ${seconds} s each, no failure"
