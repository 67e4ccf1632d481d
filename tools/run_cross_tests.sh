#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Cross-compiles unit tests with Debian's cross toolchains and runs them under qemu-user:
# aarch64 and armhf (the controllers we target) and s390x (big-endian: the tensor reader's byte
# swapping). Usage:
#   tools/run_cross_tests.sh [ARCHES] [AREAS]
#   ARCHES  space-separated subset of "aarch64 armhf s390x"   (default: all three)
#   AREAS   test areas (folders of tests/), ';'-separated       (default: every area)
# Installs the cross toolchains and qemu-user if missing (root). Results are identical to x86 where
# the tests demand exactness: the same assertions run, unchanged.
set -euo pipefail
cd "$(dirname "$0")/.."
arches=${1:-"aarch64 armhf s390x"}
areas=${2:-}
builds=${ADAPT3R_BUILD_ROOT:-build}
declare -A triple=([aarch64]=aarch64-linux-gnu [armhf]=arm-linux-gnueabihf [s390x]=s390x-linux-gnu)
need=(qemu-user)
for a in $arches; do need+=("g++-${triple[$a]}"); done
missing=()
for p in "${need[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "adapt3r: installing missing Debian packages: ${missing[*]}"
  sudo_=(); [ "$(id -u)" -ne 0 ] && sudo_=(sudo)
  DEBIAN_FRONTEND=noninteractive "${sudo_[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
for a in $arches; do
  echo "--- cross: $a (${triple[$a]}, qemu) ---"
  extra=()
  [ -n "$areas" ] && extra+=("-DADAPT3R_TEST_AREAS=$areas")
  cmake -S . -B "$builds/cross-$a" -DCMAKE_TOOLCHAIN_FILE="$PWD/cmake/toolchains/debian-cross.cmake" -DADAPT3R_CROSS_ARCH="$a" \
        -DCMAKE_BUILD_TYPE=RelWithDebInfo -DADAPT3R_BUILD_EXAMPLES=OFF -DADAPT3R_BUILD_BENCHMARKS=OFF \
        -DCMAKE_COMPILE_WARNING_AS_ERROR=ON "${extra[@]}" >/dev/null
  cmake --build "$builds/cross-$a" -j"$(nproc)" >/dev/null
  ctest --test-dir "$builds/cross-$a" --output-on-failure --no-tests=error -j"$(nproc)"
done
