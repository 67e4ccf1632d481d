#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""The machine's limits, measured in the same run as a comparison: the float32 FMA peak (GFLOP/s,
2 per FMA) and the memory read bandwidth (GB/s) on 1 and 2 threads, from
BUILD_DIR/bench/compute/bench_limits (bench/compute/bench_limits.cpp says what it runs). A limit is
the best repetition, not the median: whatever disturbs a run only ever lowers it.

  /usr/bin/python3 bench/limits.py BUILD_DIR      (a Release -DADAPT3R_NATIVE=ON build with bench_limits)

The compare_*.py scripts call measure() and report their rates as fractions of these.
"""
import json
import os
import subprocess
import sys

# The /proc/cpuinfo flags that say which SIMD the core has, widest first.
SIMD_FLAGS = ("avx512f", "avx512bw", "avx512vl", "avx512_vnni", "avx512_bf16", "avx512_fp16", "avx2", "fma",
              "avx", "sse4_2", "asimd", "sve", "sve2")


def cpu_description():
    """'<lscpu model name>, <n> CPUs (<SIMD flags>)'."""
    model = "unknown CPU"
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        model = next(line.split(":", 1)[1].strip() for line in out.splitlines() if line.startswith("Model name:"))
    except (OSError, subprocess.CalledProcessError, StopIteration):
        pass
    flags = set()
    with open("/proc/cpuinfo") as f:
        for line in f:
            if line.startswith(("flags", "Features")):
                flags = set(line.split(":", 1)[1].split())
                break
    simd = " ".join(f for f in SIMD_FLAGS if f in flags) or "no SIMD flags found"
    return f"{model}, {os.cpu_count()} CPUs ({simd})"


def build_description(context):
    """The build recorded in a benchmark binary's context (bench/bench_main.cpp)."""
    native = "-march=native" if context.get("march_native") == "yes" else "no -march"
    flags = " ".join(context.get("cxx_flags", "").split())
    return f"{context.get('compiler', 'unknown compiler')}, {context.get('build_type', '?')} {flags}, {native}"


def measure(build_dir, repetitions=5, min_time=0.2):
    """{"fma_gflops": {1: .., 2: ..}, "read_gbs": {1: .., 2: ..}, "cpu": .., "build": .., "kernel": ..}:
    the best of `repetitions` runs of bench_limits per benchmark and thread count."""
    exe = os.path.join(build_dir, "bench", "compute", "bench_limits")
    if not os.path.exists(exe):
        raise SystemExit(f"{exe} does not exist: build the bench_limits target")
    out = subprocess.run([exe, "--benchmark_format=json", f"--benchmark_repetitions={repetitions}",
                          f"--benchmark_min_time={min_time}"], check=True, capture_output=True, text=True)
    data = json.loads(out.stdout)
    res = {"fma_gflops": {}, "read_gbs": {}}
    kernel = ""
    for b in data["benchmarks"]:
        if b.get("run_type") != "iteration":
            continue
        parts = b["run_name"].split("/")
        threads = int(dict(p.split(":") for p in parts if ":" in p)["threads"])
        seconds = b["real_time"] * {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}[b["time_unit"]]
        key, amount = ("fma_gflops", b["GFLOP"]) if parts[0] == "BM_fma_peak" else ("read_gbs", b["GB"])
        res[key][threads] = max(res[key].get(threads, 0.0), amount / seconds)
        if parts[0] == "BM_fma_peak":
            kernel = f"{int(b['vectors'])} independent {int(b['lanes'])}-float vectors"
    res["cpu"] = cpu_description()
    res["build"] = build_description(data.get("context", {}))
    res["kernel"] = kernel
    return res


def loadavg():
    """The 1, 5 and 15 minute load averages (/proc/loadavg)."""
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def print_table(lim, best_gemm=None):
    """The limits as a markdown table; `best_gemm` ({threads: GFLOP/s}) adds the best GEMM measured."""
    extra = best_gemm is not None
    print("| threads | FMA peak GFLOP/s | read bandwidth GB/s |" + (" best GEMM measured GFLOP/s |" if extra else ""))
    print("|---:|---:|---:|" + ("---:|" if extra else ""))
    for t in sorted(lim["fma_gflops"]):
        gemm = f" {best_gemm[t]:.1f} |" if extra and t in best_gemm else (" n/a |" if extra else "")
        print(f"| {t} | {lim['fma_gflops'][t]:.1f} | {lim['read_gbs'].get(t, float('nan')):.1f} |{gemm}")


def main():
    if len(sys.argv) != 2:
        print(__doc__)
        return 2
    before = loadavg()
    lim = measure(sys.argv[1])
    after = loadavg()
    print("## Hardware limits (bench/limits.py)\n")
    print(f"Machine: {lim['cpu']}; build: {lim['build']}; load average (1, 5, 15 min) before {before}, after {after}.\n")
    print(f"bench/compute/bench_limits, best of 5 repetitions. FMA peak: a register-resident loop of {lim['kernel']} "
          "per thread, 2 FLOP per FMA. Read bandwidth: a sum over a 1 GiB float array (DRAM), split between the "
          "threads.\n")
    print_table(lim)
    return 0


if __name__ == "__main__":
    sys.exit(main())
