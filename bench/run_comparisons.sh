#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Builds the native Release benchmarks and runs every comparison against PyTorch in one sequence,
# each script timing adapt3r and the peer on the same inputs in the same run, with the GEMM peak
# of that run:  bench/run_comparisons.sh [BUILD_DIR] [encoder heads diffusion policy backbone pooling compute fps]
# Run it on an otherwise idle machine; each script prints the load average it saw.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/install_deps.sh bench
build=${1:-build/bench-native}
shift || true
which=${*:-encoder heads diffusion policy}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DADAPT3R_NATIVE=ON -DADAPT3R_BUILD_TESTS=OFF \
      -DADAPT3R_BUILD_BENCHMARKS=ON -DADAPT3R_BUILD_EXAMPLES=ON >/dev/null
cmake --build "$build" -j"$(nproc)" >/dev/null
for w in $which; do
  echo "## compare_$w ($(date -u +%H:%M:%S) UTC, load $(cut -d' ' -f1 /proc/loadavg))"
  /usr/bin/python3 "bench/compare_$w.py" "$build"
  echo
done
