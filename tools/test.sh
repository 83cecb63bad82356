#!/usr/bin/env bash
# The test command (README quick start, .ci/run): set up, build, run every test.
#   1. installs missing Debian packages (tools/setup.sh);
#   2. builds build/ and runs its ctest suite (unit, parity with PyTorch, CLI, LCM in a namespace);
#   3. cross-builds the runtime, the policy node and the CLI for aarch64 and runs their tests
#      under qemu, the NEON kernels against the reference, and the RealtimeSanitizer's tests there
#      (tools/cross_test.sh aarch64, docs/arm.md; about 8 min from scratch, 2 min when built;
#      AMORPH_CROSS_TEST=0 skips it);
#   4. builds build-rtsan/ (clang-22 -fsanitize=realtime) and runs the tests that put the
#      real-time code under the sanitizer: the runtime's (Session::act, every kernel set), the
#      policy node's inference step, the MuJoCo env's step and the sim bridge's stepping
#      threads (labels runtime, realtime);
#   5. builds build-fuzz/ (clang-22, libFuzzer, ASan, UBSan) and runs each fuzz target for
#      AMORPH_FUZZ_SECONDS (default 20) from its seeds (tools/fuzz.sh);
#   6. builds build-nompi/ (-DAMORPH_WITH_MPI=OFF; the CLI without LCM) and checks that
#      `amorph train` trains alone there and refuses to run under an MPI launcher (build/ has MPI
#      and its tests run mpirun; AMORPH_NOMPI_TEST=0 skips this).
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc 2>/dev/null || echo 2)
tools/setup.sh
tools/build.sh
(cd build && ctest --output-on-failure -j "$jobs" --timeout 900)
if [[ "${AMORPH_CROSS_TEST:-1}" != 0 ]]; then
  echo "== aarch64 cross build under qemu (runtime, policy node, CLI; NEON; RealtimeSanitizer) =="
  tools/cross_test.sh aarch64
fi
echo "== RealtimeSanitizer build (runtime, policy node, env, sim bridge) =="
cmake -S . -B build-rtsan -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER=clang++-22 \
  -DAMORPH_RTSAN=ON -DAMORPH_BUILD_TRAINER=OFF -DAMORPH_BUILD_BENCH=OFF >/dev/null
cmake --build build-rtsan -j "$jobs" --target tests_runtime tests_realtime
(cd build-rtsan && ctest --output-on-failure -j "$jobs" -L "runtime|realtime" --timeout 900)
echo "== fuzzers (libFuzzer + ASan + UBSan): policy files, MJCF text, tokens, LCM messages =="
tools/fuzz.sh "${AMORPH_FUZZ_SECONDS:-20}"
if [[ "${AMORPH_NOMPI_TEST:-1}" != 0 ]]; then
  echo "== a build without MPI: amorph train alone, and refused under a launcher =="
  cmake -S . -B build-nompi -G Ninja -DCMAKE_BUILD_TYPE=Release -DAMORPH_WITH_MPI=OFF \
    -DAMORPH_BUILD_LCM=OFF -DAMORPH_BUILD_TESTS=OFF -DAMORPH_BUILD_BENCH=OFF \
    -DAMORPH_BUILD_PYTHON=OFF >/dev/null
  cmake --build build-nompi -j "$jobs" --target amorph
  out=$(mktemp -d)
  tiny=(--envs walker_2_main --config small --d-model 16 --layers 1 --ff-dim 16 --batch-size 8
        --start-timesteps 25 --max-episode-steps 30 --steps 100 --threads 1 --quiet)
  build-nompi/cli/amorph train "${tiny[@]}" --out "$out/alone"
  set +e
  OMPI_COMM_WORLD_SIZE=2 build-nompi/cli/amorph train "${tiny[@]}" --out "$out/launched" 2>"$out/err"
  status=$?
  set -e
  if [[ $status != 2 ]] || ! grep -q "has no MPI" "$out/err"; then
    echo "a build without MPI ran under a launcher (status $status): $(cat "$out/err")"; exit 1
  fi
  rm -rf "$out"
fi
echo "all tests passed"
