#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""One command for the attention-pooling figures (issue 6, "Must show"): our AttentionExtractor
at the reference size (512 points x 180 channels, hidden 256, 4 heads, out 256) beside the same
module in PyTorch CPU, and its GFLOP/s as a fraction of the GEMM peak measured in the same run,
on 1 and 2 threads.

  /usr/bin/python3 bench/compare_pooling.py            # configures + builds build-pool-native
  /usr/bin/python3 bench/compare_pooling.py --build-dir DIR --no-build

Builds (unless --no-build) `bench_pooling` and `bench_gemm` in a Release + ADAPT3R_NATIVE=ON tree,
runs them with repetitions (median of real time), runs PyTorch's module
(tools/reference/authors_format.py, fp32, no_grad, one process per thread count with
OMP_NUM_THREADS set before torch loads), and
prints: time per forward, speed ratio (PyTorch time / our time; >= 1 means not slower; PyTorch
is timed with its default OpenMP waiting and with OMP_WAIT_POLICY=PASSIVE, the faster counts), our
GFLOP/s, the GEMM peak (best of ours / Eigen / OpenBLAS at 1024^3 from bench_gemm, same threads,
the compute area's definition) and the fraction of it. The load average is printed before and
after; figures taken with a 1-minute load >= 0.5 are marked as noisy.
Needs Debian's python3-torch and Google Benchmark (libbenchmark-dev).
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
IN, HIDDEN, HEADS, OUT, POINTS = 180, 256, 4, 256, 512
FLOPS = 2.0 * POINTS * (2 * IN * HIDDEN + 6 * HIDDEN * HIDDEN) + 4.0 * HEADS * POINTS * HIDDEN + 2.0 * HEADS * HIDDEN * OUT


def torch_worker(threads, min_time, repetitions):
    """Runs in a child process: times the PyTorch module, prints {"seconds": median}."""
    import torch
    torch.set_num_threads(threads)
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
    print(json.dumps({"seconds": statistics.median(per_iter), "torch": torch.__version__,
                      "threads": torch.get_num_threads()}))


def run_torch(threads, min_time, repetitions):
    """PyTorch's time with its default OpenMP waiting (spinning) and with OMP_WAIT_POLICY=PASSIVE;
    the faster of the two is the one we compare against (spinning collapses on a busy machine)."""
    runs = [dict(run_torch_once(threads, min_time, repetitions, policy), policy=policy or "default")
            for policy in (None, "PASSIVE")]
    return min(runs, key=lambda r: r["seconds"])


def run_torch_once(threads, min_time, repetitions, wait_policy):
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
    if wait_policy:
        env["OMP_WAIT_POLICY"] = wait_policy
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "--torch-worker", str(threads),
                          "--min-time", str(min_time), "--repetitions", str(repetitions)],
                         env=env, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def run_bench(binary, flt, min_time, repetitions):
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        path = f.name
    subprocess.run([binary, f"--benchmark_filter={flt}", f"--benchmark_min_time={min_time}",
                    f"--benchmark_repetitions={repetitions}", "--benchmark_report_aggregates_only=true",
                    f"--benchmark_out={path}", "--benchmark_out_format=json"], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    with open(path) as f:
        data = json.load(f)
    os.unlink(path)
    return {b["run_name"]: b for b in data["benchmarks"] if b.get("aggregate_name", "median") == "median"}


def seconds(b):
    scale = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}[b["time_unit"]]
    return b["real_time"] * scale


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build-dir", default=os.path.join(ROOT, "build-pool-native"))
    ap.add_argument("--no-build", action="store_true")
    ap.add_argument("--min-time", type=float, default=1.0)
    ap.add_argument("--repetitions", type=int, default=5)
    ap.add_argument("--torch-worker", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.torch_worker:
        return torch_worker(args.torch_worker, args.min_time, args.repetitions)

    b = args.build_dir
    if not args.no_build:
        subprocess.run(["cmake", "-S", ROOT, "-B", b, "-DCMAKE_BUILD_TYPE=Release", "-DADAPT3R_NATIVE=ON",
                        "-DADAPT3R_BUILD_BENCHMARKS=ON", "-DADAPT3R_BUILD_TESTS=OFF", "-DADAPT3R_BUILD_EXAMPLES=OFF"],
                       check=True, stdout=subprocess.DEVNULL)
        subprocess.run(["cmake", "--build", b, "--target", "bench_pooling", "bench_gemm", "-j2"], check=True,
                       stdout=subprocess.DEVNULL)
    load_before = os.getloadavg()
    ours = run_bench(os.path.join(b, "bench", "encoder", "bench_pooling"), "BM_pooling_reference<float>",
                     args.min_time, args.repetitions)
    gemm = run_bench(os.path.join(b, "bench", "compute", "bench_gemm"), "<float>/M:1024/N:1024/K:1024/",
                     args.min_time, args.repetitions)
    torch_runs = {t: run_torch(t, args.min_time, args.repetitions) for t in (1, 2)}
    load_after = os.getloadavg()

    noisy = max(load_before[0], load_after[0]) >= 0.5
    print(f"load average before {load_before[0]:.2f}, after {load_after[0]:.2f}"
          + ("  ** machine busy: figures are noisy, re-run on an idle machine **" if noisy else ""))
    print(f"pooling {POINTS} x {IN} -> hidden {HIDDEN}, {HEADS} heads -> {OUT}: {FLOPS / 1e6:.1f} MFLOP per forward; "
          f"PyTorch {torch_runs[1]['torch']}")
    print(f"{'threads':>7} {'ours ms':>9} {'torch ms':>9} {'omp wait':>8} {'torch/ours':>10} {'ours GFLOP/s':>12} "
          f"{'GEMM peak':>10} {'peak from':>16} {'of peak':>8}")
    for t in (1, 2):
        o = ours[f"BM_pooling_reference<float>/{t}/real_time"]
        ts = torch_runs[t]["seconds"]
        peaks = {k.split("<")[0].replace("BM_", ""): 2.0 * 1024 ** 3 / seconds(v)
                 for k, v in gemm.items() if k.endswith(f"/t:{t}/real_time")}
        src, peak = max(peaks.items(), key=lambda kv: kv[1])
        gflops = FLOPS / seconds(o) / 1e9
        print(f"{t:>7} {seconds(o) * 1e3:>9.3f} {ts * 1e3:>9.3f} {torch_runs[t]['policy']:>8} {ts / seconds(o):>10.2f} "
              f"{gflops:>12.1f} {peak / 1e9:>10.1f} {src:>16} {gflops / (peak / 1e9):>8.1%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
