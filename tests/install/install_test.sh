#!/usr/bin/env bash
# amorph as an installed package: `cmake --install` into a fresh prefix, then a user's project
# (tests/install/consumer) built against it with find_package(amorph) and, separately, with
# pkg-config only; the installed libraries must give the installed `amorph act`'s actions. Last,
# amorph as a subproject of a user's project (tests/install/parent): nothing may leak into it,
# and that reduced build's `amorph` names the commands it left out.
#   tests/install/install_test.sh BUILD_DIR POLICY
set -euo pipefail
build=$1 policy=$2
here=$(cd "$(dirname "$0")" && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cmake --install "$build" --prefix "$tmp/prefix" >/dev/null
prefix=$tmp/prefix
for f in bin/amorph include/amorph/session.h lib/libamorph_runtime.a \
         lib/cmake/amorph/amorphConfig.cmake lib/pkgconfig/amorph.pc \
         share/amorph/schemas/policy.fbs; do
  [[ -e $prefix/$f ]] || { echo "not installed: $f"; exit 1; }
done

# What the installed CLI says for zero tokens of 7 limbs.
features=$("$prefix/bin/amorph" inspect "$policy" --json |
           /usr/bin/python3 -c 'import json,sys; print(json.load(sys.stdin)["config"]["features_per_token"])')
/usr/bin/python3 -c "import sys; [print(' '.join(['0'] * $features)) for _ in range(7)]" >"$tmp/zeros.txt"
"$prefix/bin/amorph" act --policy "$policy" --tokens "$tmp/zeros.txt" >"$tmp/cli.txt"

# find_package(amorph), nothing else on the path.
cmake -S "$here/consumer" -B "$tmp/consumer" -DCMAKE_PREFIX_PATH="$prefix" >/dev/null
cmake --build "$tmp/consumer" >/dev/null
"$tmp/consumer/act_once" "$policy" 7 >"$tmp/cmake.txt"
diff "$tmp/cli.txt" "$tmp/cmake.txt" || { echo "find_package consumer: other actions"; exit 1; }
if [[ -x $tmp/consumer/sign_once ]]; then
  "$tmp/consumer/sign_once" | grep -q "verified 1" || { echo "amorph::node consumer failed"; exit 1; }
fi

# pkg-config alone.
export PKG_CONFIG_PATH=$prefix/lib/pkgconfig
c++ -std=c++20 "$here/consumer/act_once.cpp" $(pkg-config --cflags --libs amorph) -o "$tmp/pc_act"
"$tmp/pc_act" "$policy" 7 >"$tmp/pc.txt"
diff "$tmp/cli.txt" "$tmp/pc.txt" || { echo "pkg-config consumer: other actions"; exit 1; }
if pkg-config --exists amorph-node; then
  c++ -std=c++20 "$here/consumer/sign_once.cpp" $(pkg-config --cflags --libs amorph-node amorph) \
    -o "$tmp/pc_sign"
  "$tmp/pc_sign" | grep -q "verified 1" || { echo "amorph-node pkg-config consumer failed"; exit 1; }
fi

# As a subproject: configure checks what must not leak; the runtime then builds and agrees.
cmake -S "$here/parent" -B "$tmp/parent" -DAMORPH_SOURCE_DIR="$here/../.." >/dev/null
cmake --build "$tmp/parent" --target act_once -j "$(nproc)" >/dev/null
"$tmp/parent/act_once" "$policy" 7 >"$tmp/sub.txt"
diff "$tmp/cli.txt" "$tmp/sub.txt" || { echo "subproject consumer: other actions"; exit 1; }
# That build is a robot's (no MuJoCo, no LCM): its amorph says what it left out.
cmake --build "$tmp/parent" --target amorph -j "$(nproc)" >/dev/null
for cmd in sim serve train; do
  set +e
  msg=$("$tmp/parent/amorph/cli/amorph" "$cmd" 2>&1)
  status=$?
  set -e
  [[ $status == 2 && $msg == *"'$cmd' is not in this build: it needs"* ]] ||
    { echo "reduced build, amorph $cmd: status $status: $msg"; exit 1; }
done
echo "installed package: find_package and pkg-config consumers agree with amorph act;" \
     "as a subproject nothing leaks"
