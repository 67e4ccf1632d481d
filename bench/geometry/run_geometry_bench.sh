#!/bin/sh
# SPDX-License-Identifier: MIT
# Reproduces every geometry figure with one command:
#   bench/geometry/run_geometry_bench.sh [build-root]    (default: ./build-bench-geometry)
# Builds bench_geometry twice in Release (portable x86-64 / SSE2, and -march=native via
# ADAPT3R_NATIVE=ON), runs each with 5 repetitions, and prints the median CPU time per case with
# the machine load before and after. Timings taken with a load average above ~0.5 are noisy.
set -eu
SRC=$(cd "$(dirname "$0")/../.." && pwd)
ROOT=${1:-"$SRC/build-bench-geometry"}
JOBS=${JOBS:-2}
for variant in portable native; do
  native=OFF
  [ "$variant" = native ] && native=ON
  cmake -S "$SRC" -B "$ROOT/$variant" -DCMAKE_BUILD_TYPE=Release -DADAPT3R_BUILD_BENCHMARKS=ON \
        -DADAPT3R_BUILD_TESTS=OFF -DADAPT3R_BUILD_EXAMPLES=OFF -DADAPT3R_NATIVE=$native > /dev/null
  cmake --build "$ROOT/$variant" --target bench_geometry -j "$JOBS" > /dev/null
done
for variant in portable native; do
  echo "== $variant   load before: $(cut -d' ' -f1-3 /proc/loadavg)"
  "$ROOT/$variant/bench/geometry/bench_geometry" --benchmark_repetitions=5 \
      --benchmark_report_aggregates_only=true --benchmark_out="$ROOT/$variant/bench_geometry.json" \
      --benchmark_out_format=json > "$ROOT/$variant/bench_geometry.txt" 2>&1
  echo "   load after:  $(cut -d' ' -f1-3 /proc/loadavg)   (full output: $ROOT/$variant/bench_geometry.txt)"
  python3 - "$ROOT/$variant/bench_geometry.json" <<'PY'
import json, sys
data = json.load(open(sys.argv[1]))
ctx = data["context"]
print("   %s, %s, eigen_simd=%s, march_native=%s" % (ctx.get("compiler", "?"), ctx.get("build_type", "?"),
                                                   ctx.get("eigen_simd", "?"), ctx.get("march_native", "?")))
for b in data["benchmarks"]:
    if b.get("aggregate_name") != "median":
        continue
    label = (" " + b["label"]) if b.get("label") else ""
    print("   %-48s %12.1f us%s" % (b["run_name"], b["cpu_time"] / 1000.0 if b["time_unit"] == "ns" else b["cpu_time"], label))
PY
done
