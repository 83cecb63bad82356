#!/usr/bin/env bash
# Cross-builds the runtime, the policy node, the command line and their tests for a robot's CPU
# and runs them under qemu-user (docs/arm.md). From a fresh Debian 12 machine; idempotent, and
# incremental when run again.
#   tools/cross_test.sh aarch64 [CTEST_ARGS...]     e.g. tools/cross_test.sh aarch64 -R Kernel
#
#   1. installs what is missing on the build machine: the cross compiler (g++-aarch64-linux-gnu),
#      qemu-user, the programs that generate code (flatc, lcm-gen) and clang-22;
#   2. unpacks Debian's arm64 libraries (flatbuffers, libsodium, LCM and glib, GoogleTest,
#      clang's arm64 RealtimeSanitizer runtime; the headers of Eigen and CLI11) into
#      build-aarch64/deps with `apt-get download` and `dpkg-deb -x`, after `dpkg
#      --add-architecture arm64` where apt does not know arm64 yet. They are not installed as
#      multiarch packages: liblcm-dev and liblcm1 are not Multi-Arch: same, so liblcm-dev:arm64
#      would remove the build machine's LCM, and every :arm64 library pulls libc6:arm64, which
#      must be the very version of the build machine's libc6 (an upgrade of libc6-dev there, and
#      a rebuild of every build tree that depends on its headers);
#   3. configures build-aarch64 with cmake/toolchains/aarch64-linux-gnu.cmake (g++), without
#      MuJoCo, the trainer, the benchmarks, the Python module and the install rules (what a robot
#      builds), builds the tests of the labels runtime, lcm and cli, and runs them with ctest
#      under qemu-aarch64 (CMAKE_CROSSCOMPILING_EMULATOR, also for the programs the tests start):
#      every kernel set of aarch64 (reference and neon) against the reference, the network
#      against the double-precision model, the policy-file checks, the no-allocation proofs, the
#      C API, the policy node, `amorph serve` and `amorph replay` as processes, the command line;
#   4. builds build-aarch64-rtsan with clang-22 and -fsanitize=realtime and runs the sanitizer's
#      tests (ctest -R Realtime; the others ran in 3): Session::act and act_batch for every
#      architecture and kernel set (neon included), the C API's act and the node's inference step
#      abort on any allocation, lock or system call, and a death test proves the sanitizer is live
#      on aarch64 (AMORPH_CROSS_RTSAN=0 leaves this step out).
# Left out under qemu (qemu-user 7.2, Debian 12's), with the reason:
#   - what listens on udpm (UdpmReceiverTest.*, the Processes tests that run `amorph serve` on
#     udpm): qemu does not emulate the socket option SO_RXQ_OVFL (setsockopt: "Protocol not
#     available"), by which the receiver counts the kernel's drops; `amorph serve` refuses to
#     listen without it, as it should on a real kernel (every Linux since 2.6.33 has it);
#   - NodeMemq.RobotSlotsGoToAnnouncedRobotsAndAreReclaimedWhenIdle and
#     NodeMemq.SquattersCannotStarveAnnouncedRobots: they time robots against a reclaim window of
#     300 and 200 ms, which emulation overruns (four answers took 237 ms in the second; the first
#     failed once of four runs, on a loaded machine).
# qemu proves that the code is correct on aarch64 (the instructions, the memory layout, the
# alignment, the libraries), not how fast it is: it translates each instruction, so timings mean
# nothing. Environment: AMORPH_CROSS_JOBS (default: nproc) build and test jobs.
set -euo pipefail
cd "$(dirname "$0")/.."

arch=${1:-}
case "$arch" in
  aarch64) triple=aarch64-linux-gnu deb_arch=arm64 ;;
  *) echo "usage: tools/cross_test.sh aarch64 [CTEST_ARGS...]" >&2; exit 2 ;;
esac
shift
build=build-$arch
deps=$PWD/$build/deps
jobs=${AMORPH_CROSS_JOBS:-$(nproc 2>/dev/null || echo 2)}
rtsan=${AMORPH_CROSS_RTSAN:-1}
clang_version=22
SUDO=""
[[ $(id -u) -eq 0 ]] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
start=$SECONDS
# The tests qemu cannot run (the header says why).
unemulated='^(UdpmReceiverTest\.|Processes\.AnswersMixedRobots|Processes\.TheRoundTripExample'
unemulated+='|Processes\.ServesAPolicyReadFromStandardInput'
unemulated+='|NodeMemq\.RobotSlotsGoToAnnouncedRobotsAndAreReclaimed'
unemulated+='|NodeMemq\.SquattersCannotStarve)'

# 1. The build machine's packages.
host_pkgs=(cmake ninja-build "g++-$triple" qemu-user flatbuffers-compiler liblcm-bin)
((rtsan)) && host_pkgs+=("clang-$clang_version")
missing=()
for p in "${host_pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
updated=0
if ((${#missing[@]})); then
  echo "cross_test: installing ${missing[*]}"
  $SUDO apt-get update -qq
  updated=1
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# 2. The target's libraries, unpacked into $deps. The list is the closure of what the runtime,
# the node and the tests link (liblcm needs glib, glib needs the rest), as Debian 12 has them.
target_pkgs=(libflatbuffers-dev libflatbuffers2 libsodium-dev libsodium23 libgtest-dev
             liblcm-dev liblcm1 libglib2.0-0 libffi8 libpcre2-8-0 libselinux1 libmount1
             libblkid1 zlib1g)
((rtsan)) && target_pkgs+=("libclang-rt-$clang_version-dev")  # the build machine's clang's version
all_pkgs=(libeigen3-dev libcli11-dev)  # Architecture: all (headers only)
want="$deb_arch: ${target_pkgs[*]} all: ${all_pkgs[*]}"
((rtsan)) && want+=" clang: $(dpkg-query -W -f='${Version}' "clang-$clang_version")"
if [[ ! -f $deps/.unpacked || "$(cat "$deps/.unpacked")" != "$want" ]]; then
  if ! dpkg --print-foreign-architectures | grep -qx "$deb_arch"; then
    echo "cross_test: dpkg --add-architecture $deb_arch"
    $SUDO dpkg --add-architecture "$deb_arch"
    updated=0
  fi
  if ((!updated)) && ! apt-cache show "liblcm1:$deb_arch" >/dev/null 2>&1; then
    $SUDO apt-get update -qq
  fi
  echo "cross_test: unpacking $deb_arch libraries into $deps"
  rm -rf "$deps" "$build/debs"
  mkdir -p "$deps" "$build/debs"
  pkgs=()
  for p in "${target_pkgs[@]}"; do
    if [[ $p == libclang-rt-* ]]; then  # exactly the installed clang's version
      pkgs+=("$p:$deb_arch=$(dpkg-query -W -f='${Version}' "clang-$clang_version")")
    else
      pkgs+=("$p:$deb_arch")
    fi
  done
  # As root, apt's download sandbox user cannot write here: download as root then.
  (cd "$build/debs" && apt-get -qq -o APT::Sandbox::User="$(id -un)" download "${pkgs[@]}" \
     "${all_pkgs[@]}")
  for f in "$build"/debs/*.deb; do dpkg-deb -x "$f" "$deps"; done
  echo "$want" > "$deps/.unpacked"
fi

common=(-G Ninja -DCMAKE_BUILD_TYPE=Release
        -DCMAKE_TOOLCHAIN_FILE="$PWD/cmake/toolchains/$triple.cmake" -DAMORPH_CROSS_DEPS="$deps"
        -DAMORPH_BUILD_SIM=OFF -DAMORPH_BUILD_TRAINER=OFF -DAMORPH_BUILD_BENCH=OFF
        -DAMORPH_BUILD_PYTHON=OFF -DAMORPH_INSTALL=OFF)

# 3. g++: configure, build, test under qemu.
echo "== cross build for $arch in $build =="
cmake -S . -B "$build" "${common[@]}" >/dev/null
nice -n 10 cmake --build "$build" -j "$jobs" --target tests_runtime tests_lcm tests_cli
built=$SECONDS
echo "cross_test: set up and built in $((built - start)) s"
echo "== runtime, node and command-line tests under qemu-$arch =="
(cd "$build" && ctest --output-on-failure -j "$jobs" --timeout 900 -L "runtime|lcm|cli" \
   -E "$unemulated" "$@")
tested=$SECONDS
echo "cross_test: tested in $((tested - built)) s"
summary="$build set up and built in $((built - start)) s, tested in $((tested - built)) s"

# 4. clang with the RealtimeSanitizer: its aarch64 runtime beside clang's own headers.
if ((rtsan)); then
  resource=$PWD/$build-rtsan/clang-resource
  clang_lib=$deps/usr/lib/llvm-$clang_version/lib/clang/$clang_version/lib
  host_include=$(clang++-$clang_version -print-resource-dir)/include
  mkdir -p "$resource"
  ln -sfn "$host_include" "$resource/include"
  ln -sfn "$clang_lib" "$resource/lib"
  echo "== RealtimeSanitizer cross build for $arch in $build-rtsan (clang-$clang_version) =="
  cmake -S . -B "$build-rtsan" "${common[@]}" -DAMORPH_CROSS_CLANG="clang++-$clang_version" \
    -DAMORPH_CROSS_CLANG_RESOURCE_DIR="$resource" -DAMORPH_RTSAN=ON \
    >/dev/null
  nice -n 10 cmake --build "$build-rtsan" -j "$jobs" --target runtime_realtime_sanitizer_test \
    tests_realtime
  built=$SECONDS
  echo "cross_test: built in $((built - tested)) s"
  echo "== the RealtimeSanitizer tests under qemu-$arch =="
  (cd "$build-rtsan" && ctest --output-on-failure -j "$jobs" --timeout 900 -R Realtime "$@")
  summary+="; $build-rtsan built in $((built - tested)) s, tested in $((SECONDS - built)) s"
fi
echo "cross_test $arch passed: $summary"
