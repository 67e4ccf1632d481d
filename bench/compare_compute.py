#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""One command for every compute figure: GEMM (ours / Eigen / OpenBLAS) and the backbone's
convolutions (ours vs PyTorch's oneDNN), on 1 and 2 threads, in the same run.

  cmake -S . -B build-nn-native -DCMAKE_BUILD_TYPE=Release -DADAPT3R_NATIVE=ON
  cmake --build build-nn-native --target bench_gemm bench_conv bench_thread_pool -j2
  /usr/bin/python3 bench/compare_compute.py --build-dir build-nn-native

Prints the machine load before and after (figures taken with load >= 0.5 are marked noisy),
the GEMM table with ours / best-of-three ratios (the project's "GEMM peak" is the best of the
three at 1024^3, same threads and flags), and the convolution table with
speed ratio = oneDNN time / our time (>= 0.7 is the target, >= 1 matches it).
Needs Debian's python3-torch (uses OpenBLAS when libopenblas is installed) and numpy.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time


def load():
    return os.getloadavg()


def run_bench(binary, min_time, repetitions):
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        out = f.name
    cmd = [binary, f"--benchmark_min_time={min_time}", f"--benchmark_repetitions={repetitions}",
           "--benchmark_report_aggregates_only=true", "--benchmark_format=console",
           f"--benchmark_out={out}", "--benchmark_out_format=json"]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    with open(out) as f:
        data = json.load(f)
    os.unlink(out)
    return data


def medians(data):
    """{run_name: benchmark dict} for the median aggregates (or plain runs)."""
    out = {}
    for b in data["benchmarks"]:
        if b.get("run_type") == "aggregate" and b.get("aggregate_name") != "median":
            continue
        out[b["run_name"]] = b
    return out


CLOCK = "real"


def seconds(b, threads):
    """The benchmark's time per iteration in seconds: wall time, or with --clock cpu the main
    thread's CPU time for single-threaded runs (robust to other processes; meaningless for 2).
    PyTorch's side then uses time.thread_time() of the calling thread, where its 1-thread
    convolution runs."""
    unit = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}[b.get("time_unit", "ns")]
    use_cpu = CLOCK == "cpu" and threads == 1
    return (b["cpu_time"] if use_cpu else b["real_time"]) * unit


def gemm_table(data):
    rows = {}
    for name, b in medians(data).items():
        impl, rest = name.split("/", 1)
        fields = dict(kv.split(":") for kv in rest.split("/") if ":" in kv)
        M, N, K, t = int(fields["M"]), int(fields["N"]), int(fields["K"]), int(fields["t"])
        key = (impl.split("<")[1].rstrip(">"), M, N, K, t)
        rows.setdefault(key, {})[impl.split("<")[0][3:]] = 2.0 * M * N * K / seconds(b, t) * 1e-9
    print(f"\n## GEMM, GFLOP/s (C = A·B, row-major; median of repetitions; clock: {CLOCK}"
          f"{' for 1 thread, real for 2' if CLOCK == 'cpu' else ''})")
    print(f"{'type':5} {'M':>5} {'N':>5} {'K':>5} {'t':>2} | {'ours':>7} {'ours_pB':>7} {'eigen':>7} {'openblas':>8} | ours/best  ours_pB/best")
    for key in sorted(rows, key=lambda k: (k[0], k[4], -k[1] * k[2] * k[3])):
        r = rows[key]
        others = [v for k, v in r.items() if k in ("eigen", "openblas")]
        best = max([r.get("ours", 0), r.get("ours_prepacked_b", 0)] + others)
        def f(v):
            return f"{v:7.1f}" if v else "      -"
        ours, pb = r.get("ours", 0), r.get("ours_prepacked_b", 0)
        print(f"{key[0]:5} {key[1]:5} {key[2]:5} {key[3]:5} {key[4]:2} | {f(ours)} {f(pb)} {f(r.get('eigen', 0))} "
              f"{f(r.get('openblas', 0)):>8} | {ours / best:9.2f}  {pb / best if pb else 0:12.2f}")
        if key[1:4] == (1024, 1024, 1024):
            lib = max(others) if others else 0
            print(f"      GEMM peak ({key[0]}, {key[4]} thread(s)) = {best:.1f} GFLOP/s "
                  f"(best library: {lib:.1f}); ours {100 * ours / best:.0f}% of the peak, "
                  f"ours with B prepacked {100 * pb / best if pb else 0:.0f}% (target >= 85%)")


def torch_conv_ms(shape, threads, repeats=5):
    import torch
    torch.set_num_threads(threads)
    conv = torch.nn.Conv2d(shape["cin"], shape["cout"], shape["k"], stride=shape["stride"],
                           padding=shape["pad"], bias=True).eval()
    x = torch.randn(1, shape["cin"], shape["hw"], shape["hw"]).contiguous()
    with torch.no_grad():
        for _ in range(5):
            conv(x)
        clock = time.thread_time if (CLOCK == "cpu" and threads == 1) else time.perf_counter
        samples = []
        for _ in range(repeats):
            n, t0 = 0, clock()
            while True:
                conv(x)
                n += 1
                dt = clock() - t0
                if dt > 0.2:
                    break
            samples.append(dt / n)
    samples.sort()
    return samples[len(samples) // 2] * 1e3


def torch_worker(threads):
    """Child process: times the shapes read from stdin (JSON list) and prints a JSON list of ms.
    One process per thread count, with OMP/OpenBLAS thread counts set before torch loads, so
    no idle BLAS or OpenMP pool of another configuration competes with the measurement."""
    shapes = json.load(sys.stdin)
    print(json.dumps([torch_conv_ms(s, threads) for s in shapes]))
    return 0


def torch_times(shapes, threads):
    """One fresh process per shape: in torch 1.13 a Cin=3 convolution leaves oneDNN/OpenBLAS in a
    state that slows every later convolution of the process several-fold (seen here), so
    sharing a process would make the order of the table decide the ratios."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), OPENBLAS_NUM_THREADS=str(threads),
               MKL_NUM_THREADS=str(threads))
    cmd = [sys.executable, os.path.abspath(__file__), "--torch-worker", str(threads), "--clock", CLOCK]
    times = []
    for shape in shapes:
        out = subprocess.run(cmd, input=json.dumps([shape]), env=env, check=True, capture_output=True,
                             text=True)
        times += json.loads(out.stdout)
    return times


def conv_table(data):
    info = subprocess.run([sys.executable, "-c", "import torch; print(torch.__version__, "
                           "torch.backends.mkldnn.is_available())"], capture_output=True, text=True).stdout.split()
    print(f"\n## Backbone convolutions, batch 1, ms (torch {info[0]}, mkldnn={info[1]}, "
          f"median of repetitions; clock: {CLOCK})")
    print(f"{'layer':16} {'shape':22} {'t':>2} | {'ours':>8} {'explicit':>8} {'oneDNN':>8} | speed vs oneDNN")
    med = medians(data)
    ours = {}
    seq = []
    for name, b in med.items():
        impl = name.split("/")[0][3:]
        if impl == "conv1d":
            seq.append((int(b["threads"]), b["label"], seconds(b, int(b["threads"])) * 1e3, b["GFLOPS"]))
            continue
        shape = {k: int(b[k]) for k in ("cin", "cout", "k", "stride", "pad", "hw")}
        key = (b["label"], int(b["threads"]))
        ours.setdefault(key, {"shape": shape})[impl] = seconds(b, key[1]) * 1e3
    ratios = []
    keys = sorted(ours, key=lambda k: (k[1], list(ours).index(k)))
    ref = {}
    for threads in sorted({k[1] for k in keys}):
        ks = [k for k in keys if k[1] == threads]
        ref.update(zip(ks, torch_times([ours[k]["shape"] for k in ks], threads)))
    for key in keys:
        r = ours[key]
        s = r["shape"]
        t_ref = ref[key]
        mine = r["conv2d"]
        ratios.append(t_ref / mine)
        desc = f"{s['cin']}->{s['cout']} k{s['k']} s{s['stride']} {s['hw']}²"
        print(f"{key[0]:16} {desc:22} {key[1]:2} | {mine:8.3f} {r.get('conv2d_explicit_im2col', 0):8.3f} "
              f"{t_ref:8.3f} | {t_ref / mine:5.2f}x")
    if ratios:
        print(f"   worst {min(ratios):.2f}x, best {max(ratios):.2f}x (target >= 0.7x)")
    if seq:
        print("\n## DP UNet Conv1d / ConvTranspose1d (ours only), ms")
        for threads, label, ms, _ in sorted(seq):
            print(f"  {label:24} t={threads}: {ms:.3f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build-dir", default="build-nn-native")
    ap.add_argument("--min-time", default="0.3")
    ap.add_argument("--repetitions", type=int, default=3)
    ap.add_argument("--only", choices=["gemm", "conv"])
    ap.add_argument("--clock", choices=["real", "cpu"], default="real",
                    help="cpu: time single-threaded runs by CPU time (for a loaded machine)")
    ap.add_argument("--torch-worker", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    global CLOCK
    CLOCK = args.clock
    if args.torch_worker:
        return torch_worker(args.torch_worker)
    before = load()
    print(f"load average before: {before[0]:.2f} {before[1]:.2f} {before[2]:.2f}"
          f"{'  (NOISY: machine not idle)' if before[0] >= 0.5 else ''}")
    if args.only in (None, "gemm"):
        gemm_table(run_bench(os.path.join(args.build_dir, "bench/compute/bench_gemm"), args.min_time, args.repetitions))
    pool_bin = os.path.join(args.build_dir, "bench/compute/bench_thread_pool")
    if args.only is None and os.path.exists(pool_bin):
        print("\n## ThreadPool: one parallel_for dispatch (wall time, us)")
        for name, b in medians(run_bench(pool_bin, args.min_time, args.repetitions)).items():
            print(f"  {name.split('/')[0]} participants={int(b['threads'])}: {seconds(b, 2) * 1e6:.2f}")
    if args.only in (None, "conv"):
        conv_table(run_bench(os.path.join(args.build_dir, "bench/nn/bench_conv"), args.min_time, args.repetitions))
    after = load()
    print(f"\nload average after: {after[0]:.2f} {after[1]:.2f} {after[2]:.2f}"
          f"{'  (NOISY: machine not idle)' if max(before[0], after[0]) >= 0.5 else ''}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
