#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# The test command's fuzz stage fails on a finding and says where the input is and how to replay
# it (issue 22). Runs the real stage against stand-in fuzzers: four that find nothing, one that
# reports a crash as libFuzzer does.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/asan/tests/fuzz"
for t in fuzz_safetensors fuzz_json fuzz_config fuzz_observation; do
  printf '#!/bin/sh\necho "stat::number_of_executed_units: 1234"\n' >"$tmp/asan/tests/fuzz/$t"
done
cat >"$tmp/asan/tests/fuzz/fuzz_model_file" <<'STUB'
#!/bin/sh
for a in "$@"; do case "$a" in -artifact_prefix=*) p=${a#-artifact_prefix=} ;; esac; done
echo "fuzz invariant violated: normalised lowdim finite"
echo "==7== ERROR: libFuzzer: deadly signal"
echo "artifact_prefix='$p'; Test unit written to ${p}crash-0123"
touch "${p}crash-0123"
exit 1
STUB
chmod +x "$tmp"/asan/tests/fuzz/*
set +e
out=$(ADAPT3R_BUILD_ROOT="$tmp" ADAPT3R_TEST_STAGES=fuzz ADAPT3R_FUZZ_SECONDS=1 "$root/tools/run_tests.sh" 2>&1)
rc=$?
set -e
echo "$out"
fail() { echo "FAIL: $*"; exit 1; }
[ $rc -ne 0 ] || fail "the stage passed with a finding"
grep -q '^fuzz: FAIL' <<<"$out" || fail "no 'fuzz: FAIL' line"
grep -qF "fuzz_model_file: FINDING — input $tmp/asan/fuzz_model_file-crash-0123" <<<"$out" || fail "no input path"
grep -qF "replay: $tmp/asan/tests/fuzz/fuzz_model_file $tmp/asan/fuzz_model_file-crash-0123" <<<"$out" || fail "no replay command"
grep -qF '| fuzz invariant violated: normalised lowdim finite' <<<"$out" || fail "no report lines"
[ -f "$tmp/asan/fuzz_model_file-crash-0123" ] || fail "the input was not left in the build tree"
grep -qF 'fuzz_json: 1234 executions in 1 s, no finding' <<<"$out" || fail "the other targets' lines are missing"
echo "PASS: the fuzz stage fails on a finding and reports it"
