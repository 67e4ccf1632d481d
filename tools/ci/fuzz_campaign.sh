#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# The long fuzz campaign (docs/ci.md, "Fuzz campaign"): each libFuzzer target for a fixed number
# of executions, two at a time, resuming from the corpus the last campaign left; then, with
# --merge, the campaign's inputs that reach coverage the committed seeds do not are added to
# tests/fuzz/corpus/<name>/ (libFuzzer -merge=1), so CI's 30-second stage starts from what the
# long runs learned.
# Usage: tools/ci/fuzz_campaign.sh [--merge] [target ...]     (default: all five targets)
# Environment:
#   ADAPT3R_FUZZ_RUNS_<TARGET>=N   executions for one target (e.g. ADAPT3R_FUZZ_RUNS_FUZZ_JSON=1000)
#   ADAPT3R_FUZZ_SCALE=F           multiplies every default count (0.01 for a quick check)
#   ADAPT3R_BUILD_ROOT=dir         build trees (default build/); the ASan tree is <dir>/asan
#   ADAPT3R_TEST_JOBS=N            targets at once (default 2)
# A finding stops that target: the input is saved as <dir>/asan/campaign-<target>-crash-*
# (or -timeout-, -oom-, -slow-unit-), the log as <dir>/logs/campaign-<target>.log; replay with
# <dir>/asan/tests/fuzz/<target> <input>. Exit status: 0 when no target found anything.
set -uo pipefail
cd "$(dirname "$0")/../.."
root=$(pwd)
merge=0
targets=()
for arg in "$@"; do
  case "$arg" in
    --merge) merge=1 ;;
    fuzz_*) targets+=("$arg") ;;
    -h|--help) sed -n '3,16p' "$0"; exit 0 ;;
    *) echo "usage: $0 [--merge] [fuzz_target ...]" >&2; exit 2 ;;
  esac
done
[ ${#targets[@]} -eq 0 ] && targets=(fuzz_safetensors fuzz_json fuzz_config fuzz_model_file fuzz_observation)
builds=${ADAPT3R_BUILD_ROOT:-build}
mkdir -p "$builds/logs"
builds=$(cd "$builds" && pwd)
jobs=${ADAPT3R_TEST_JOBS:-2}
scale=${ADAPT3R_FUZZ_SCALE:-1}

# The counts issue 22 set: far beyond CI's 30 s (which reaches 1.7e6, 1.3e6, 2.7e5, 7e4, 2e4).
default_runs() {
  case "$1" in
    fuzz_safetensors|fuzz_json) echo 10000000 ;;
    fuzz_config) echo 5000000 ;;
    *) echo 1000000 ;;
  esac
}
runs_for() {
  local var="ADAPT3R_FUZZ_RUNS_$(echo "$1" | tr '[:lower:]' '[:upper:]')"
  if [ -n "${!var:-}" ]; then echo "${!var}"; else awk -v n="$(default_runs "$1")" -v s="$scale" 'BEGIN{printf "%d", n*s}'; fi
}

tools/install_deps.sh test || exit 1
missing=()
for t in "${targets[@]}"; do [ -x "$builds/asan/tests/fuzz/$t" ] || missing+=("$t"); done
if [ ${#missing[@]} -gt 0 ]; then
  cmake -S "$root" -B "$builds/asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -gline-tables-only" -DCMAKE_CXX_COMPILER=clang++ \
    -DADAPT3R_SANITIZE=address,undefined -DADAPT3R_BUILD_FUZZERS=ON >/dev/null &&
    cmake --build "$builds/asan" -j"$(nproc)" --target "${missing[@]}" >/dev/null || exit 1
fi

seeds() {
  local d="$root/tests/fuzz/corpus/${1#fuzz_}"
  [ "$1" = fuzz_observation ] && d="$d $root/data/sample"
  echo "$d"
}
dict() { local d="$root/tests/fuzz/dict/${1#fuzz_}.dict"; [ -f "$d" ] && echo "-dict=$d"; }

run_one() {
  local t=$1 n work log
  n=$(runs_for "$t")
  work="$builds/asan/fuzz-campaign/$t"
  log="$builds/logs/campaign-$t.log"
  mkdir -p "$work"
  local t0=$SECONDS
  # -timeout: an input slower than this is a finding (CI's stage runs 30 s in all).
  # shellcheck disable=SC2046
  ASAN_OPTIONS=detect_leaks=1 "$builds/asan/tests/fuzz/$t" -runs="$n" -timeout=20 -print_final_stats=1 \
    -artifact_prefix="$builds/asan/campaign-$t-" $(dict "$t") "$work" $(seeds "$t") >"$log" 2>&1
  local rc=$?
  local execs
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$')
  if [ $rc -eq 0 ]; then
    echo "$t: ${execs:-?} executions in $((SECONDS - t0)) s, no finding; corpus $(find "$work" -type f | wc -l) inputs"
  elif grep -q 'libFuzzer: run interrupted' "$log" && ! grep -q 'Test unit written to' "$log"; then
    echo "$t: interrupted after ${execs:-?} executions in $((SECONDS - t0)) s, no finding"
  else
    echo "$t: FINDING after $((SECONDS - t0)) s (log $log)"
    grep -m1 -E 'Test unit written to|fuzz invariant violated|ERROR: ' "$log" | sed 's/^/    /'
    grep -o 'Test unit written to .*' "$log" | sed 's/^/    /'
  fi
  return $rc
}

merge_one() {
  local t=$1 name=${1#fuzz_}
  local committed="$root/tests/fuzz/corpus/$name" out
  out=$(mktemp -d)
  # Every committed seed stays (make_seeds.py writes the named ones); the campaign's inputs are
  # added only where they reach coverage the seeds do not (libFuzzer -merge=1 into a copy).
  cp "$committed"/* "$out"/
  local before
  before=$(find "$committed" -type f | wc -l)
  ASAN_OPTIONS=detect_leaks=0 "$builds/asan/tests/fuzz/$t" -merge=1 "$out" "$builds/asan/fuzz-campaign/$t" \
    >"$builds/logs/campaign-$t-merge.log" 2>&1 || { rm -rf "$out"; return 1; }
  cp -n "$out"/* "$committed"/
  rm -rf "$out"
  echo "$t: merged corpus $before -> $(find "$committed" -type f | wc -l) inputs"
}

pids=() names=() rc=0
for t in "${targets[@]}"; do
  run_one "$t" &
  pids+=($!) names+=("$t")
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n; done
done
for i in "${!pids[@]}"; do wait "${pids[$i]}" || rc=1; done
if [ $merge = 1 ]; then
  for t in "${targets[@]}"; do merge_one "$t" || rc=1; done
fi
exit $rc
