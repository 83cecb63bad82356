#!/usr/bin/env bash
# The test command (README quick start, .ci/run): set up, build, run every test.
#   1. installs missing Debian packages (tools/setup.sh);
#   2. builds build/ and runs its ctest suite (unit, parity with PyTorch, CLI, LCM in a namespace);
#   3. builds build-rtsan/ (clang-22 -fsanitize=realtime) and runs the tests that put the
#      real-time code under the sanitizer: the runtime's (Session::act, every kernel set), the
#      policy node's inference step and the MuJoCo env's step (labels runtime, realtime);
#   4. builds build-fuzz/ (clang-22, libFuzzer, ASan, UBSan) and runs each fuzz target for
#      AMORPH_FUZZ_SECONDS (default 20) from its seeds (tools/fuzz.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc 2>/dev/null || echo 2)
tools/setup.sh
tools/build.sh
(cd build && ctest --output-on-failure -j "$jobs" --timeout 900)
echo "== RealtimeSanitizer build (runtime, policy node, env) =="
cmake -S . -B build-rtsan -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER=clang++-22 \
  -DAMORPH_RTSAN=ON -DAMORPH_BUILD_TRAINER=OFF -DAMORPH_BUILD_BENCH=OFF >/dev/null
cmake --build build-rtsan -j "$jobs" --target tests_runtime tests_realtime
(cd build-rtsan && ctest --output-on-failure -j "$jobs" -L "runtime|realtime" --timeout 900)
echo "== fuzzers (libFuzzer + ASan + UBSan): policy files, MJCF text, tokens, LCM messages =="
tools/fuzz.sh "${AMORPH_FUZZ_SECONDS:-20}"
echo "all tests passed"
