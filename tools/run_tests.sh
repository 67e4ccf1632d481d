#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# The whole test suite (README and CI: .ci/run). Installs what is missing, then runs the stages
# below; each prints one PASS/FAIL line with its time, and a table of all stages ends the run.
#   gcc17     g++ 12, C++17, warnings as errors: every TU compiled; the g++-specific tests, the
#             examples, the soak and the Python/CMake checks built and run (--full: every test)
#   fixtures  the PyTorch/numpy fixtures regenerate identically
#   asan      clang 14, C++17, ASan + UBSan: every test, plus the fuzzers' regression/seed replays
#   fuzz      each libFuzzer target for ADAPT3R_FUZZ_SECONDS from its seed corpus
#   tsan      clang 14, -fsanitize=thread: tests/threads, compute and nn (thread pool users)
#   cxx20     g++ 12 and clang 14 in C++20, warnings as errors: every header and public template
#             (front end), the no-exceptions policy with g++ (--full: everything)
#   cross     cross builds under qemu-user (aarch64, armhf, s390x): a subset (--full: all areas)
#             (default: aarch64 the whole policy at reduced sizes, s390x core/io/model/observation,
#             armhf core/io/model)
# Usage: tools/run_tests.sh [--full]    (docs/ci.md: what each stage proves, times, subsets)
# Environment:
#   ADAPT3R_TEST_FULL=1        same as --full
#   ADAPT3R_TEST_STAGES="..."  run only these stages (space-separated names from the list above)
#   ADAPT3R_FUZZ_SECONDS=N     seconds per fuzz target (default 20)
#   ADAPT3R_TEST_CROSS=all     every area on the three cross targets (also implied by --full)
#   ADAPT3R_TEST_CROSS=none    skip the cross stage
#   ADAPT3R_BUILD_ROOT=dir     where the build trees live (default build/); re-runs are incremental
#   ADAPT3R_TEST_JOBS=N        parallel jobs (default nproc)
set -uo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
full=${ADAPT3R_TEST_FULL:-0}
for arg in "$@"; do
  case "$arg" in
    --full) full=1 ;;
    -h|--help) sed -n '3,23p' "$0"; exit 0 ;;
    *) echo "usage: $0 [--full]" >&2; exit 2 ;;
  esac
done
tools/install_deps.sh test || exit 1
jobs=${ADAPT3R_TEST_JOBS:-$(nproc)}
builds=${ADAPT3R_BUILD_ROOT:-build}
mkdir -p "$builds"
builds=$(cd "$builds" && pwd)
logs="$builds/logs"
mkdir -p "$logs"
fuzz_seconds=${ADAPT3R_FUZZ_SECONDS:-20}
cross=${ADAPT3R_TEST_CROSS:-}
[ "$full" = 1 ] && [ -z "$cross" ] && cross=all
all_stages="gcc17 fixtures asan fuzz tsan cxx20 cross"
stages=${ADAPT3R_TEST_STAGES:-$all_stages}
exec 3>&1  # stage functions print their summary lines to fd 3; everything else goes to the log

note() { echo "    $*" >&3; }

# configure <dir> <cmake args...>; build <dir> [targets...]; run_ctest <dir> [ctest args...];
# run_named_tests <dir> <test names...> (each name must exist: a renamed test fails the stage
# instead of leaving it to run nothing)
configure() { local dir=$1; shift; cmake -S "$root" -B "$dir" "$@"; }
build() {
  local dir=$1; shift
  if [ $# -eq 0 ]; then cmake --build "$dir" -j"$jobs"; return; fi
  # Named targets through one goal (CMakeLists.txt, ADAPT3R_BUILD_SET), so they build in parallel.
  cmake -S "$root" -B "$dir" "-DADAPT3R_BUILD_SET=$(IFS=';'; echo "$*")" >/dev/null &&
    cmake --build "$dir" -j"$jobs" --target adapt3r_build_set
}
run_ctest() {
  local dir=$1; shift
  local out
  out=$(ctest --test-dir "$dir" --output-on-failure --no-tests=error -j"$jobs" "$@" 2>&1)
  local rc=$?
  echo "$out"
  note "$(echo "$out" | grep -E '^[0-9]+% tests passed' | tail -1)"
  return $rc
}

run_named_tests() {
  local dir=$1; shift
  local listed t missing=()
  listed=$(ctest --test-dir "$dir" -N | sed -n 's/^ *Test *#[0-9]*: *//p')
  for t in "$@"; do grep -qx "$t" <<<"$listed" || missing+=("$t"); done
  if [ ${#missing[@]} -gt 0 ]; then
    note "no such test in $dir: ${missing[*]}"
    return 1
  fi
  run_ctest "$dir" -R "^($(IFS='|'; echo "$*"))\$"
}

stage_gcc17() {
  # -O1 without -g: the build is most of this stage's time, and -O2 costs 1.7x as much per TU.
  # The exactness tests (native copies, geometry_exact, sampling_native) still compile at -O2
  # (tests/CMakeLists.txt: adapt3r_build_like_users), as does the cxx20 stage's g++ subset.
  # The fixture checks run in the fixtures stage (all areas at once), not again here.
  # By default the tests whose claims are about g++'s code generation or the production allocator
  # are built and run (the native and exact copies, the allocation counts; the soak, the examples,
  # the Python end-to-end and the consumers are always built); every other test TU and every
  # benchmark is compiled front-end only with -Werror here: all of them run in the asan stage.
  local subset=(-DADAPT3R_TESTS_TO_BUILD="$gcc17_tests" -DADAPT3R_BENCHMARKS_COMPILE_ONLY=ON)
  [ "$full" = 1 ] && subset=(-DADAPT3R_TESTS_TO_BUILD= -DADAPT3R_BENCHMARKS_COMPILE_ONLY=OFF)
  configure "$builds/test" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 \
    -DCMAKE_CXX_COMPILER=g++ -DCMAKE_COMPILE_WARNING_AS_ERROR=ON -DADAPT3R_BUILD_TESTS=ON \
    -DADAPT3R_BUILD_EXAMPLES=ON -DADAPT3R_BUILD_BENCHMARKS=ON "${subset[@]}" && build "$builds/test" &&
    run_ctest "$builds/test" -E '_fixtures_up_to_date$'
}
gcc17_tests="test_geometry_exact;test_sampling_native;test_nn_native;test_heads_native;test_diffusion_native;test_compute_native"
gcc17_tests+=";test_temporal_aggregation_native;test_policy_no_alloc;test_sim;test_sim_closed_loop"

stage_fixtures() {
  local tmp
  tmp=$(mktemp -d) || return 1
  # Byte-identical regeneration for the numpy/PyTorch-exact generators; tolerance-checked for the
  # PyTorch modules (gen_fixtures.py --check, see its docstring).
  (
    set -e
    /usr/bin/python3 tools/fixtures/gen_io_fixtures.py "$tmp/io"
    diff -r "$tmp/io" tests/data/io
    /usr/bin/python3 tools/fixtures/fixtures_geometry.py "$tmp/geometry"
    cmp "$tmp/geometry/geometry_fixture.safetensors" tests/data/geometry/geometry_fixture.safetensors
    /usr/bin/python3 tools/fixtures/make_sample.py "$tmp/sample"
    cmp "$tmp/sample/observation.safetensors" data/sample/observation.safetensors
    /usr/bin/python3 tools/fixtures/gen_fixtures.py --check
  )
  local rc=$?
  rm -rf "$tmp"
  [ $rc -eq 0 ] && note "io, geometry and the bundled sample byte for byte; gen_fixtures.py --check clean"
  return $rc
}

# Compiled at -O0 in the sanitized tree: each runs in seconds under ASan at -O1, and its -O1 build
# costs 4x its -O0 build (clang 14 ASan: test_head_properties 70 s vs 17 s; its run 26 s vs 101 s).
# Built as one executable there (ADAPT3R_MERGED_TESTS, tests/CMakeLists.txt): the tests that
# instantiate the pipeline (policy, encoder, heads) share one instantiation; each keeps its CTest
# test, which runs the cases of its own files.
asan_merged_tests="test_encoder;test_encoder_properties;test_heads;test_diffusion;test_head_properties"
asan_merged_tests+=";test_policy;test_threads"
asan_o0_tests="test_geometry;test_nn;test_io;test_backbone;test_observation"
asan_o0_tests+=";test_model;test_nn_no_alloc;test_camera;test_core;test_temporal_aggregation"
asan_o0_tests+=";test_geometry_noalloc;test_interop"
stage_asan() {
  # -O1 with line tables: sanitizer reports keep file:line, the build is much cheaper than -O2 -g.
  # Python-driven checks and the ci_ checks of the tools ran in the g++ stage; here only the C++
  # tests (and the fuzz replays).
  # A sanitized tree does not build the per-header compile checks, test_sampling_native,
  # test_policy_no_alloc, the soak or no_exceptions_example (tests/CMakeLists.txt, tests/policy):
  # they prove g++-stage claims about the production allocator and code generation, and the same
  # paths run instrumented in test_sampling, test_policy and test_threads.
  configure "$builds/asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -gline-tables-only" \
    -DCMAKE_CXX_COMPILER=clang++ \
    -DCMAKE_COMPILE_WARNING_AS_ERROR=ON -DADAPT3R_SANITIZE=address,undefined -DADAPT3R_BUILD_TESTS=ON \
    -DADAPT3R_BUILD_EXAMPLES=OFF -DADAPT3R_BUILD_BENCHMARKS=OFF -DADAPT3R_BUILD_FUZZERS=ON \
    -DADAPT3R_TESTS_AT_O0="$asan_o0_tests" -DADAPT3R_MERGED_TESTS="$asan_merged_tests" &&
    build "$builds/asan" &&
    ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
      run_ctest "$builds/asan" -E '^consumer_|^ci_|^test_export_checkpoint$|^test_reference_encoder$|_fixtures_up_to_date$'
}

# Fuzz targets and their seed directories (the bundled LIBERO-size sample seeds the observation
# target without a copy). Runs up to $jobs targets at once.
fuzz_seeds() {
  case "$1" in
    fuzz_observation) echo "$root/tests/fuzz/corpus/observation $root/data/sample" ;;
    *) echo "$root/tests/fuzz/corpus/${1#fuzz_}" ;;
  esac
}
fuzz_dict() {
  local d="$root/tests/fuzz/dict/${1#fuzz_}.dict"
  if [ -f "$d" ]; then echo "-dict=$d"; fi
}
stage_fuzz() {
  local targets="fuzz_safetensors fuzz_json fuzz_config fuzz_model_file fuzz_observation"
  local t missing=()
  for t in $targets; do [ -x "$builds/asan/tests/fuzz/$t" ] || missing+=("$t"); done
  if [ ${#missing[@]} -gt 0 ]; then
    configure "$builds/asan" -DCMAKE_CXX_COMPILER=clang++ -DADAPT3R_SANITIZE=address,undefined \
      -DADAPT3R_BUILD_FUZZERS=ON && build "$builds/asan" "${missing[@]}" || return 1
  fi
  local pids=() names=() running=0 rc=0
  for t in $targets; do
    local work="$builds/asan/fuzz-corpus/$t"
    mkdir -p "$work"
    # -timeout: one input slower than this is a finding too (without it, libFuzzer's 1200 s
    # default would let a hanging input outlive the stage's budget).
    # shellcheck disable=SC2046
    ASAN_OPTIONS=detect_leaks=1 "$builds/asan/tests/fuzz/$t" -max_total_time="$fuzz_seconds" -timeout=60 \
      -print_final_stats=1 -artifact_prefix="$builds/asan/$t-" $(fuzz_dict "$t") "$work" $(fuzz_seeds "$t") \
      >"$logs/$t.log" 2>&1 &
    pids+=($!)
    names+=("$t")
    running=$((running + 1))
    if [ $running -ge "$jobs" ]; then wait -n; running=$((running - 1)); fi
  done
  local i
  for i in "${!pids[@]}"; do
    t=${names[$i]}
    if wait "${pids[$i]}"; then
      local execs
      execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$logs/$t.log" | grep -o '[0-9]*$')
      note "$t: ${execs:-?} executions in ${fuzz_seconds} s, no finding"
    else
      rc=1
      fuzz_report "$t" "$logs/$t.log"
    fi
  done
  return $rc
}

# A finding, on the summary (fd 3): the saved input, the replay command and the report's first
# lines (the invariant or sanitizer message and the top of its stack). The input stays in the
# build tree; tests/fuzz/regressions/<name>/ is where it goes once fixed.
fuzz_report() {
  local t=$1 log=$2 unit
  unit=$(grep -o 'Test unit written to .*' "$log" | tail -1 | sed 's/^Test unit written to //')
  note "$t: FINDING — input ${unit:-not saved (see $log)}"
  [ -n "$unit" ] && note "  replay: $builds/asan/tests/fuzz/$t $unit"
  note "  log: $log; first lines of the report:"
  grep -m1 -A12 -E '^(==[0-9]+==ERROR|fuzz invariant violated|.*runtime error:|ALARM: working on the last Unit|==[0-9]+== ERROR: libFuzzer)' "$log" |
    head -14 | sed 's/^/      | /' >&3
}

stage_tsan() {
  # Line tables are all a race report needs for file:line; full debug info only costs build time.
  # -O1, as the asan tree: TSan's documented level, and the build is most of the stage's time.
  configure "$builds/tsan" -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -gline-tables-only" \
    -DCMAKE_CXX_COMPILER=clang++ \
    -DCMAKE_COMPILE_WARNING_AS_ERROR=ON -DADAPT3R_SANITIZE=thread -DADAPT3R_BUILD_TESTS=ON \
    "-DADAPT3R_TEST_AREAS=threads;compute;nn" -DADAPT3R_BUILD_EXAMPLES=OFF -DADAPT3R_BUILD_BENCHMARKS=OFF &&
    build "$builds/tsan" test_threads test_compute test_nn tsan_canary &&
    TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1 \
      run_named_tests "$builds/tsan" test_threads test_compute test_nn tsan_detects_a_deliberate_race
}

# C++20, by default the compiler's diagnostics on every header and every public class template:
# the umbrella without exceptions/RTTI (every public header in one TU) and the explicit
# instantiation of every public class template for float and double (front end only) with both
# compilers; with g++ also the whole no-exceptions ACT policy built at -O2 (where its flow-based
# warnings see the most) and run. --full builds and runs everything in C++20.
cxx20_subset_targets="adapt3r_header_no_exceptions adapt3r_explicit_instantiation"
stage_cxx20() {
  local cxx dir rc=0 crc
  for cxx in g++ clang++; do
    dir="$builds/cxx20-$cxx"
    crc=0  # each compiler's verdict is its own; the stage fails if either does
    # No debug info: these trees exist for the compiler's diagnostics. g++ at -O2, where its
    # flow-based warnings (-Wmaybe-uninitialized, -Warray-bounds) see the most; clang's warnings
    # come from its front end, so its tree builds and runs the tests at -O1.
    local opt=-O2
    [ "$cxx" = clang++ ] && opt=-O1
    local common=(-DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=$opt -DNDEBUG"
                  -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_CXX_STANDARD=20 -DCMAKE_COMPILE_WARNING_AS_ERROR=ON
                  -DADAPT3R_BUILD_TESTS=ON -DADAPT3R_BUILD_EXAMPLES=OFF -DADAPT3R_BUILD_BENCHMARKS=OFF)
    if [ "$full" = 1 ]; then
      configure "$dir" "${common[@]}" -DADAPT3R_BUILD_EXAMPLES=ON -DADAPT3R_BUILD_BENCHMARKS=ON &&
        build "$dir" && run_ctest "$dir" -E '^consumer_|^test_export_checkpoint$' || crc=1
    else
      if [ "$cxx" = g++ ]; then
        configure "$dir" "${common[@]}" -DADAPT3R_TEST_AREAS=core &&
          build "$dir" $cxx20_subset_targets no_exceptions_example &&
          run_named_tests "$dir" no_exceptions_example || crc=1
      else
        configure "$dir" "${common[@]}" -DADAPT3R_TEST_AREAS=core &&
          build "$dir" $cxx20_subset_targets || crc=1
      fi
    fi
    note "$cxx -std=c++20: $([ $crc = 0 ] && echo "warning-free$([ "$cxx" = g++ ] || [ "$full" = 1 ] && echo ', tests pass')" || echo FAILED)"
    [ $crc = 0 ] || rc=1
  done
  return $rc
}

# Default: aarch64, the controllers we target, runs the whole policy: the numeric kernels every
# model runs and their exactness tests (deprojection, FPS, the GEMMs' thread identity), the
# observation reader, the encoder, heads and policy suites (at reduced sizes: cross builds set
# ADAPT3R_TEST_REDUCED, tests/support/reduced.hpp); s390x (big-endian) on the areas that read
# bytes (core, io, model, observation); armhf (32-bit) on core, io and model, and it compiles the
# no-exceptions policy example. ADAPT3R_TEST_CROSS=all (or --full): all three targets, every area.
cross_aarch64_areas="core;camera;geometry;sampling;compute;observation;encoder;heads;policy"
# (test_encoder_properties stays native: its thread-count identity is test_encoder's too, and it
# took 63 s under qemu at reduced sizes. no_exceptions_example, a whole ACT policy at paper size,
# took 48-75 s under qemu-aarch64: test_policy runs whole ACT, BAKU and DP policies there already,
# so it runs natively (gcc17, cxx20) and on aarch64 with --full.)
# The pipeline suites build as one executable (as in the asan stage): one instantiation of the policy.
cross_aarch64_merged="test_encoder test_heads test_diffusion test_head_properties test_policy"
cross_aarch64_tests="test_core test_camera test_geometry test_geometry_exact test_geometry_noalloc
  test_sampling test_sampling_native test_compute test_observation test_encoder test_heads
  test_diffusion test_head_properties test_policy"
stage_cross() {
  export ADAPT3R_BUILD_ROOT="$builds" ADAPT3R_TEST_JOBS="$jobs"
  if [ "$cross" = all ]; then
    tools/ci/run_cross_tests.sh "aarch64 armhf s390x" "" >&3
  else
    local rc=0
    ADAPT3R_CROSS_TESTS="$cross_aarch64_tests" ADAPT3R_CROSS_MERGED="$cross_aarch64_merged" \
      tools/ci/run_cross_tests.sh aarch64 "$cross_aarch64_areas" >&3 || rc=1
    # The whole-policy example takes 150-440 s under qemu-s390x; it runs on aarch64 here and on
    # s390x with --full (the byte-swapping reads it relies on are test_observation's and test_io's),
    # so s390x builds only the tests it runs.
    ADAPT3R_CROSS_TESTS="test_core test_io test_model test_observation" \
      tools/ci/run_cross_tests.sh s390x "core;io;model;observation" >&3 || rc=1
    # armhf also compiles the whole no-exceptions policy (32-bit -Wconversion, -Werror); running it
    # takes 94 s more under qemu-arm (--full runs it, on every target).
    ADAPT3R_CROSS_TESTS="test_core test_io test_model no_exceptions_example" \
      ADAPT3R_CROSS_EXCLUDE='^no_exceptions_example$' \
      tools/ci/run_cross_tests.sh armhf "core;io;model" >&3 || rc=1
    return $rc
  fi
}

results=()
overall=0
start=$(date +%s)
echo "adapt3r tests: stages: $stages$([ "$full" = 1 ] && echo ' (full)'); logs in $logs"
for s in $stages; do
  if ! declare -F "stage_$s" >/dev/null; then echo "unknown stage '$s'" >&2; exit 2; fi
done
# Every stage appears in the table: one not run (ADAPT3R_TEST_STAGES, ADAPT3R_TEST_CROSS=none)
# is SKIP, never PASS, and the run says so at the end.
skipped=0
for s in $all_stages; do
  if ! grep -qw "$s" <<<"$stages" || { [ "$s" = cross ] && [ "$cross" = none ]; }; then
    results+=("$(printf '%-9s %-6s %8s %9s' "$s" SKIP - -)")
    skipped=$((skipped + 1))
    continue
  fi
  echo "--- $s"
  t0=$(date +%s)
  # Wall time, and the CPU time of the stage's processes (user + sys): on a loaded machine the
  # CPU time is the comparable figure (an idle 2-core machine needs about cpu/2 for the builds).
  TIMEFORMAT='%U %S'
  { time "stage_$s" >"$logs/$s.log" 2>&1; } 2>"$logs/$s.time"
  rc=$?
  dt=$(( $(date +%s) - t0 ))
  cpu=$(awk '{printf "%d", $1 + $2}' "$logs/$s.time")
  if [ $rc -eq 0 ]; then
    verdict=PASS
  else
    verdict=FAIL
    overall=1
    echo "    (last lines of $logs/$s.log)"
    tail -30 "$logs/$s.log" | sed 's/^/    | /'
  fi
  echo "$s: $verdict in ${dt} s (cpu ${cpu} s)"
  results+=("$(printf '%-9s %-6s %6d s %7d s' "$s" "$verdict" "$dt" "$cpu")")
done
echo
echo "stage     result     wall       cpu   (load average at the end: $(cut -d' ' -f1-3 /proc/loadavg))"
for r in "${results[@]}"; do echo "$r"; done
echo "total     $([ $overall = 0 ] && echo PASS || echo FAIL)  $(printf '%8d' $(( $(date +%s) - start ))) s$([ $skipped -gt 0 ] && echo " ($skipped stage(s) skipped: not the whole suite)")"
exit $overall
