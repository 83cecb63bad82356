#!/usr/bin/env bash
# Installs what amorph needs from Debian's packages, skipping what is already there. Idempotent.
#   tools/setup.sh            everything: build, tests, PyTorch reference, RealtimeSanitizer
#   tools/setup.sh --build    only what building and running amorph needs
set -euo pipefail
build_pkgs=(cmake ninja-build g++ pkg-config libmujoco-dev libeigen3-dev liblcm-dev liblcm-bin libsodium-dev
            libflatbuffers-dev flatbuffers-compiler flatbuffers-compiler-dev libcli11-dev
            libgtest-dev libgmock-dev libbenchmark-dev iproute2 util-linux
            pybind11-dev python3-dev python3-numpy libopenmpi-dev openmpi-bin)
# libopenmpi-dev, openmpi-bin: training over MPI ranks (mpirun -n K amorph train; docs/scale.md);
# the build goes without them when they are missing (AMORPH_WITH_MPI=AUTO).
# liblcm-java: lcm.jar, against which the build compiles amorph_lcm_types.jar (for lcm-spy) and
# which lcm_types_test runs it with.
test_pkgs=(python3-torch python3-flatbuffers libopenblas0-pthread groff-base
           clang-22 libclang-rt-22-dev liblcm-java)
pkgs=("${build_pkgs[@]}")
[[ "${1:-}" == "--build" ]] || pkgs+=("${test_pkgs[@]}")

missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]} == 0)); then
  echo "setup: all ${#pkgs[@]} packages present"
  exit 0
fi
echo "setup: installing ${missing[*]}"
SUDO=""
[[ $(id -u) -eq 0 ]] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "setup: done"
