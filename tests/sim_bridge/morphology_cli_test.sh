#!/bin/sh
# amorph morphologies / amorph xml: output and exit codes (0 ok, 1 failure, 2 usage error).
# usage: morphology_cli_test.sh PATH/TO/amorph
amorph="$1"
fails=0
check() {  # check NAME EXPECTED_RC EXPECTED_SUBSTRING_OF_OUTPUT COMMAND...
  name="$1"; want_rc="$2"; want="$3"; shift 3
  out=$("$@" 2>&1); rc=$?
  if [ "$rc" != "$want_rc" ]; then echo "FAIL $name: exit $rc, expected $want_rc"; echo "$out"; fails=$((fails+1)); return; fi
  case "$out" in *"$want"*) echo "ok   $name" ;; *) echo "FAIL $name: output lacks '$want'"; echo "$out"; fails=$((fails+1)) ;; esac
}
list=$("$amorph" morphologies --suite walker++ --split test)
if [ "$list" = "walker_3_main
walker_6_main" ]; then echo "ok   walker++ test split"; else echo "FAIL walker++ test split: $list"; fails=$((fails+1)); fi
count=$("$amorph" morphologies | wc -l)
if [ "$count" -eq 43 ]; then echo "ok   43 names"; else echo "FAIL names: $count"; fails=$((fails+1)); fi
check "unknown suite" 2 "suites: walker++, humanoid++" "$amorph" morphologies --suite walkers
check "unknown split" 2 "splits: train, test, all" "$amorph" morphologies --suite hopper++ --split dev
check "split without suite" 2 "--split needs --suite" "$amorph" morphologies --split train
check "suite names" 0 "cheetah-walker-humanoid-hopper++" "$amorph" morphologies --suites
check "xml" 0 '<mujoco model="walker_7_main">' "$amorph" xml walker_7_main
check "xml one-line variant" 0 '<body name="fthigh"' "$amorph" xml cheetah:bthigh,fthigh
check "xml summary" 0 "none (all-zero)" "$amorph" xml humanoid_2d_9_full --summary
check "xml unknown name" 1 "did you mean 'nervenet_halfcheetah'" "$amorph" xml nervenet_halfchetah
check "xml unreadable path" 1 "No such file or directory" "$amorph" xml /nonexistent/robot.xml
check "xml bad limb" 1 "no limb 'wing'" "$amorph" xml walker:left1,wing
check "xml no name" 2 "missing argument NAME" "$amorph" xml
# A reference file as shipped (its misc includes absent, the foot at 0.13/2): the summary and
# eval name the rules they took and the tolerances, and the returns equal the named body's.
tmp=$(mktemp -d); mkdir -p "$tmp/xmls"
"$amorph" xml hopper_3 | sed 's|pos="0.065 |pos="0.13/2 |; s|<compiler|<include file="../../misc/skybox.xml"/>\n  <compiler|' >"$tmp/xmls/hopper_3.xml"
check "reference file summary" 0 "rules from   hopper_3 (file name)" "$amorph" xml "$tmp/xmls/hopper_3.xml" --summary
check "reference file note" 0 "0.13/2 as 0.065" "$amorph" xml "$tmp/xmls/hopper_3.xml" --summary
check "xml device" 1 "not a regular file" "$amorph" xml /dev/zero
ev=$("$amorph" eval --random --episodes 3 --envs "hopper_3,$tmp/xmls/hopper_3.xml" 2>/dev/null | tail -n 2 | awk '{print $2, $3, $4}' | uniq | wc -l)
if [ "$ev" -eq 1 ]; then echo "ok   reference file returns equal the named body's"; else echo "FAIL reference file returns differ"; fails=$((fails+1)); fi
rm -rf "$tmp"
exit $fails
