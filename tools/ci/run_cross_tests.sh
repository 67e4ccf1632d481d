#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Cross-compiles unit tests with Debian's cross toolchains and runs them under qemu-user:
# aarch64 and armhf (the controllers we target) and s390x (big-endian: the tensor reader's byte
# swapping). Usage:
#   tools/ci/run_cross_tests.sh [ARCHES] [AREAS]
#   ARCHES  space-separated subset of "aarch64 armhf s390x"   (default: all three)
#   AREAS   test areas (folders of tests/), ';'-separated       (default: every area)
#   ADAPT3R_CROSS_EXCLUDE=regex  tests not to run (announced in the output), e.g. known failures
#   ADAPT3R_CROSS_TESTS="a b"    build and run only these tests of the areas (each must exist)
#   ADAPT3R_CROSS_MERGED="a b"   of those, the ones built into one executable (ADAPT3R_MERGED_TESTS,
#                                tests/CMakeLists.txt), each still its own test
# Installs the cross toolchains and qemu-user if missing (root). Results are identical to x86 where
# the tests demand exactness: the same assertions run, unchanged. Prints one line per
# architecture (build and test times); the full output is in $ADAPT3R_BUILD_ROOT/logs/cross-<arch>.log.
set -uo pipefail
cd "$(dirname "$0")/../.."
arches=${1:-"aarch64 armhf s390x"}
areas=${2:-}
builds=${ADAPT3R_BUILD_ROOT:-build}
jobs=${ADAPT3R_TEST_JOBS:-$(nproc)}
mkdir -p "$builds/logs"
declare -A triple=([aarch64]=aarch64-linux-gnu [armhf]=arm-linux-gnueabihf [s390x]=s390x-linux-gnu)
need=(qemu-user)
for a in $arches; do
  [ -n "${triple[$a]:-}" ] || { echo "unknown architecture '$a' (aarch64, armhf, s390x)" >&2; exit 2; }
  need+=("g++-${triple[$a]}")
done
missing=()
for p in "${need[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "adapt3r: installing missing Debian packages: ${missing[*]}"
  sudo_=(); [ "$(id -u)" -ne 0 ] && sudo_=(sudo)
  DEBIAN_FRONTEND=noninteractive "${sudo_[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
status=0
for a in $arches; do
  log="$builds/logs/cross-$a.log"
  extra=()
  # An explicit list, also when empty: a re-run with fewer areas must not keep the old cache value.
  if [ -n "$areas" ]; then extra+=("-DADAPT3R_TEST_AREAS=$areas"); else extra+=(-UADAPT3R_TEST_AREAS); fi
  # Named tests build through one goal (CMakeLists.txt, ADAPT3R_BUILD_SET), so they build in parallel.
  set=(-UADAPT3R_BUILD_SET) goal=()
  merged=${ADAPT3R_CROSS_MERGED:-}
  # shellcheck disable=SC2086
  extra+=("-DADAPT3R_MERGED_TESTS=$(printf '%s\n' $merged | paste -sd ';')")
  if [ -n "${ADAPT3R_CROSS_TESTS:-}" ]; then
    # Word splitting turns spaces and newlines alike into one separator each; merged tests build
    # as the one executable they share.
    targets=()
    # shellcheck disable=SC2086
    for t in $ADAPT3R_CROSS_TESTS; do
      if grep -qw -- "$t" <<<"$merged"; then targets+=(adapt3r_merged_tests); else targets+=("$t"); fi
    done
    set=("-DADAPT3R_BUILD_SET=$(printf '%s\n' "${targets[@]}" | sort -u | paste -sd ';')")
    goal=(--target adapt3r_build_set)
  fi
  t0=$(date +%s)
  # -O2 without debug info: the build is most of this stage's time, and a failure is reproduced
  # natively or with this script rather than debugged under qemu.
  {
    cmake -S . -B "$builds/cross-$a" -DCMAKE_TOOLCHAIN_FILE="$PWD/cmake/toolchains/debian-cross.cmake" \
          -DADAPT3R_CROSS_ARCH="$a" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O2 \
          -DADAPT3R_BUILD_EXAMPLES=OFF \
          -DADAPT3R_BUILD_BENCHMARKS=OFF -DCMAKE_COMPILE_WARNING_AS_ERROR=ON "${extra[@]}" "${set[@]}" &&
      cmake --build "$builds/cross-$a" -j"$jobs" "${goal[@]}"
  } >"$log" 2>&1
  rc=$?
  t1=$(date +%s)
  summary="build failed"
  if [ $rc -eq 0 ]; then
    # Only the tests that run a cross-compiled binary under qemu: host-side checks (Python fixture
    # drift, the exporter's tests) already ran in the native stages.
    emulated=$(ctest --test-dir "$builds/cross-$a" --show-only=json-v1 | /usr/bin/python3 -c '
import json, re, sys
tests = json.load(sys.stdin)["tests"]
wanted = sys.argv[1].split()
emulated = [t["name"] for t in tests if "qemu-" in " ".join(t.get("command", [])[:1])]
missing = [w for w in wanted if w not in emulated]
if missing:
    sys.exit("no such emulated test: " + " ".join(missing))
print("|".join(re.escape(n) for n in emulated if not wanted or n in wanted))' "${ADAPT3R_CROSS_TESTS:-}")
    if [ -z "$emulated" ]; then
      echo "    cross $a: the test list names a test that does not exist (see $log)"
      status=1
      continue
    fi
    skip=()
    if [ -n "${ADAPT3R_CROSS_EXCLUDE:-}" ]; then
      skip=(-E "$ADAPT3R_CROSS_EXCLUDE")
      echo "    cross $a: not run here (docs/ci.md, cross stage): tests matching '$ADAPT3R_CROSS_EXCLUDE'"
    fi
    ctest --test-dir "$builds/cross-$a" --output-on-failure --no-tests=error -j"$jobs" -R "^($emulated)\$" "${skip[@]}" \
      >>"$log" 2>&1
    rc=$?
    summary=$(grep -E '^[0-9]+% tests passed' "$log" | tail -1)
  fi
  t2=$(date +%s)
  echo "    cross $a (${areas:-all areas}): $summary; build $((t1 - t0)) s, tests under qemu $((t2 - t1)) s"
  if [ $rc -ne 0 ]; then
    status=1
    grep -E 'error|FAILED|Failed|\*\*\*' "$log" | head -30 | sed 's/^/    | /'
    echo "    (full output: $log)"
  fi
done
exit $status
