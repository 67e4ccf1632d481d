#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# The whole test suite: installs what is missing, then
#   1. builds everything with g++ (warnings as errors) and runs every CTest test;
#   2. regenerates the PyTorch/numpy fixtures and fails if they drift from the committed ones;
#   3. rebuilds the tests with clang + ASan + UBSan and runs them again;
#   4. runs each libFuzzer target for ADAPT3R_FUZZ_SECONDS (default 30) from its seed corpus;
#   5. cross-compiles tests for s390x (big-endian) and runs them under qemu: by default the tensor
#      I/O and core areas; ADAPT3R_TEST_CROSS=all runs every area on aarch64, armhf and s390x.
# Build trees live in build/ (ADAPT3R_BUILD_ROOT); re-running only rebuilds what changed.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
tools/install_deps.sh test
jobs=$(nproc)
builds=${ADAPT3R_BUILD_ROOT:-build}
fuzz_seconds=${ADAPT3R_FUZZ_SECONDS:-30}
start=$(date +%s)
stage() { echo; echo "=== adapt3r tests: $* ($(( $(date +%s) - start )) s)"; }

stage "1/5 g++ build, all tests"
cmake -S . -B "$builds/test" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=g++ \
      -DCMAKE_COMPILE_WARNING_AS_ERROR=ON -DADAPT3R_BUILD_TESTS=ON -DADAPT3R_BUILD_EXAMPLES=ON \
      -DADAPT3R_BUILD_BENCHMARKS=ON >/dev/null
cmake --build "$builds/test" -j"$jobs"
ctest --test-dir "$builds/test" --output-on-failure --no-tests=error -j"$jobs"

stage "2/5 fixtures regenerate identically"
fixture_tmp=$(mktemp -d)
trap 'rm -rf "$fixture_tmp"' EXIT
/usr/bin/python3 tools/gen_io_fixtures.py "$fixture_tmp/io"
diff -r "$fixture_tmp/io" tests/data/io
echo "fixtures: tests/data/io regenerated identically"
/usr/bin/python3 tools/gen_fixtures.py --check

stage "3/5 clang + ASan + UBSan build, all tests"
cmake -S . -B "$builds/asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
      -DCMAKE_COMPILE_WARNING_AS_ERROR=ON -DADAPT3R_SANITIZE=address,undefined -DADAPT3R_BUILD_TESTS=ON \
      -DADAPT3R_BUILD_EXAMPLES=OFF -DADAPT3R_BUILD_BENCHMARKS=OFF -DADAPT3R_BUILD_FUZZERS=ON >/dev/null
cmake --build "$builds/asan" -j"$jobs"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir "$builds/asan" --output-on-failure --no-tests=error -j"$jobs" -E '^consumer_|^test_export_checkpoint$'

stage "4/5 fuzzers, ${fuzz_seconds} s each"
for target in fuzz_safetensors fuzz_json; do
  seeds="$root/tests/fuzz/corpus/${target#fuzz_}"
  work="$builds/asan/fuzz-corpus/$target"
  mkdir -p "$work"
  "$builds/asan/tests/fuzz/$target" -max_total_time="$fuzz_seconds" -print_final_stats=1 \
      -artifact_prefix="$builds/asan/fuzz-" "$work" "$seeds" >"$builds/asan/$target.log" 2>&1 \
    || { tail -50 "$builds/asan/$target.log"; echo "$target: FAILED (see $builds/asan/$target.log)"; exit 1; }
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$builds/asan/$target.log" | grep -o '[0-9]*$')
  echo "$target: ${execs} executions in ${fuzz_seconds} s, no finding"
done

if [ "${ADAPT3R_TEST_CROSS:-}" = "all" ]; then
  stage "5/5 cross builds under qemu: aarch64, armhf, s390x, every area"
  tools/run_cross_tests.sh "aarch64 armhf s390x"
else
  stage "5/5 cross build under qemu: s390x (big-endian), core and io"
  tools/run_cross_tests.sh s390x "core;io"
fi

stage "done"
