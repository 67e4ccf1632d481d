#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""One command for the attention-pooling figures (issue 6, "Must show"): our AttentionExtractor
at the reference size (512 points x 180 channels, hidden 256, 4 heads, out 256) beside the same
module in PyTorch CPU, and its GFLOP/s as a fraction of the FMA peak and of the best GEMM measured
in the same run, on 1 and 2 threads.

  /usr/bin/python3 bench/compare_pooling.py BUILD_DIR      # an existing Release -DADAPT3R_NATIVE=ON build
  /usr/bin/python3 bench/compare_pooling.py                # configures + builds build-pool-native
  /usr/bin/python3 bench/compare_pooling.py --build-dir DIR --no-build

Builds (unless --no-build or BUILD_DIR) `bench_pooling`, `bench_gemm` and `bench_limits` in a
Release + ADAPT3R_NATIVE=ON tree, runs them with repetitions (median of real time), runs PyTorch's
module (tools/reference/authors_format.py, fp32, no_grad) in every configuration of
bench/peer_torch.py, each in its own process (1 thread; 2 threads with OMP_WAIT_POLICY unset and
PASSIVE; the environment set before torch loads), and prints a markdown section: time per forward
of each, speed ratio (fastest PyTorch configuration / our faster time; >= 1 means not slower), our
GFLOP/s as a fraction of the float32 FMA peak measured by bench_limits and of the best GEMM measured
(best of ours / Eigen / OpenBLAS at 1024^3 from bench_gemm, same threads). The load average is
printed before and after; figures taken with a 1-minute load >= 0.5 are marked as noisy.
Needs Debian's python3-torch and Google Benchmark (libbenchmark-dev).
"""
import argparse
import os
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

import gbench  # noqa: E402
import peer_torch  # noqa: E402

IN, HIDDEN, HEADS, OUT, POINTS = 180, 256, 4, 256, 512
FLOPS = 2.0 * POINTS * (2 * IN * HIDDEN + 6 * HIDDEN * HIDDEN) + 4.0 * HEADS * POINTS * HIDDEN + 2.0 * HEADS * HIDDEN * OUT


def torch_worker(min_time, repetitions):
    """Runs in a child process: times the PyTorch module, replies the median seconds per forward."""
    torch = peer_torch.worker_torch()
    sys.path.insert(0, os.path.join(ROOT, "tools"))
    from reference import authors_format as af
    torch.manual_seed(0)
    m = af.AttentionExtractor(IN, OUT, False, "none", HIDDEN, HEADS).eval()
    x = torch.randn(1, 1, POINTS, IN)
    mask = (torch.arange(POINTS) % 4 != 0)[None, None]
    with torch.no_grad():
        for _ in range(10):
            m(x, mask)
        per_iter = []
        for _ in range(repetitions):
            n, t0 = 0, time.perf_counter()
            while True:
                m(x, mask)
                n += 1
                dt = time.perf_counter() - t0
                if dt >= min_time:
                    break
            per_iter.append(dt / n)
    peer_torch.reply(statistics.median(per_iter))


def run_bench(binary, flt, min_time, repetitions):
    return {b["run_name"]: b for b in gbench.median_records(binary, repetitions, flt,
                                                             args=[f"--benchmark_min_time={min_time}"])}


def seconds(b):
    return gbench.real_ms(b) * 1e-3


def main():
    if peer_torch.is_worker():
        return torch_worker(float(sys.argv[2]), int(sys.argv[3]))
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build", nargs="?", help="an existing build directory (implies --no-build)")
    ap.add_argument("--build-dir", default=os.path.join(ROOT, "build-pool-native"))
    ap.add_argument("--no-build", action="store_true")
    ap.add_argument("--min-time", type=float, default=1.0)
    ap.add_argument("--repetitions", type=int, default=5)
    args = ap.parse_args()

    b = args.build or args.build_dir
    if not args.no_build and not args.build:
        subprocess.run(["cmake", "-S", ROOT, "-B", b, "-DCMAKE_BUILD_TYPE=Release", "-DADAPT3R_NATIVE=ON",
                        "-DADAPT3R_BUILD_BENCHMARKS=ON", "-DADAPT3R_BUILD_TESTS=OFF", "-DADAPT3R_BUILD_EXAMPLES=OFF"],
                       check=True, stdout=subprocess.DEVNULL)
        subprocess.run(["cmake", "--build", b, "--target", "bench_pooling", "bench_gemm", "bench_limits", "-j2"],
                       check=True, stdout=subprocess.DEVNULL)
    report = peer_torch.Report("Attention pooling (reference size): adapt3r vs PyTorch", b)
    ours = run_bench(os.path.join(b, "bench", "encoder", "bench_pooling"), "BM_pooling_reference<float>",
                     args.min_time, args.repetitions)
    gemm = run_bench(os.path.join(b, "bench", "compute", "bench_gemm"), "<float>/M:1024/N:1024/K:1024/",
                     args.min_time, args.repetitions)
    torch_runs = peer_torch.run(__file__, [args.min_time, args.repetitions])
    o = {t: seconds(ours[f"BM_pooling_reference<float>/{t}/real_time"]) for t in (1, 2)}
    best_gemm = {}
    for t in (1, 2):
        peaks = {k.split("<")[0].replace("BM_", ""): 2.0 * 1024 ** 3 / seconds(v) / 1e9
                 for k, v in gemm.items() if k.endswith(f"/t:{t}/real_time")}
        best_gemm[t] = max(peaks.items(), key=lambda kv: kv[1])
    report.header(best_gemm={t: v for t, (_, v) in best_gemm.items()},
                  note=f"Pooling {POINTS} x {IN} -> hidden {HIDDEN}, {HEADS} heads -> {OUT}: "
                       f"{FLOPS / 1e6:.1f} MFLOP per forward.")
    _, best_s = peer_torch.best(torch_runs)
    peer_torch.table(["module", "adapt3r 1 thr ms", "adapt3r 2 thr ms"] + peer_torch.time_headers("ms")
                     + ["speed ratio (torch best / adapt3r best)"],
                     [["AttentionExtractor", f"{o[1] * 1e3:.3f}", f"{o[2] * 1e3:.3f}"]
                      + peer_torch.time_cells(torch_runs, lambda r: r * 1e3) + [f"{best_s / min(o.values()):.2f}×"]])
    rows = []
    for t in (1, 2):
        gflops = FLOPS / o[t] / 1e9
        src, peak = best_gemm[t]
        rows.append([t, f"{o[t] * 1e3:.3f}", f"{gflops:.1f}", report.of_fma(gflops, t), f"{peak:.1f} ({src})",
                     peer_torch.fraction(gflops, peak)])
    peer_torch.table(["threads", "adapt3r ms", "adapt3r GFLOP/s", "of FMA peak", "best GEMM measured GFLOP/s",
                      "of best GEMM measured"], rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
