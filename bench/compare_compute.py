#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""One command for every compute figure: GEMM (ours / Eigen / OpenBLAS), the backbone's
convolutions (ours vs PyTorch's oneDNN) and the thread pool, on 1 and 2 threads, in the same run.

  cmake -S . -B build-nn-native -DCMAKE_BUILD_TYPE=Release -DADAPT3R_NATIVE=ON
  cmake --build build-nn-native --target bench_gemm bench_conv bench_thread_pool bench_limits -j2
  /usr/bin/python3 bench/compare_compute.py build-nn-native       (or --build-dir build-nn-native)

Prints a markdown section: the machine, the load before and after (figures taken with load >= 0.5
are marked noisy) and the hardware limits measured in the same run (bench/limits.py); the GEMM table
with ours as a fraction of the best of the three at each shape and of the float32 FMA peak (the
"best GEMM measured" is the best of the three at 1024^3, same threads and flags); the convolution
table, PyTorch in every configuration of bench/peer_torch.py (1 thread; 2 threads with
OMP_WAIT_POLICY unset and PASSIVE), each shape in its own process, with
speed ratio = fastest PyTorch time / our faster time (>= 0.7 is the target, >= 1 matches it).
Needs Debian's python3-torch (uses OpenBLAS when libopenblas is installed) and numpy.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import peer_torch  # noqa: E402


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


def gemm_table(data, report):
    """Prints the GEMM table and the best GEMM measured (1024^3) per type and thread count."""
    rows = {}
    for name, b in medians(data).items():
        impl, rest = name.split("/", 1)
        fields = dict(kv.split(":") for kv in rest.split("/") if ":" in kv)
        M, N, K, t = int(fields["M"]), int(fields["N"]), int(fields["K"]), int(fields["t"])
        key = (impl.split("<")[1].rstrip(">"), M, N, K, t)
        rows.setdefault(key, {})[impl.split("<")[0][3:]] = 2.0 * M * N * K / seconds(b, t) * 1e-9
    table, peaks = [], []

    def f(v):
        return f"{v:.1f}" if v else "–"

    def of_fma(v, key):  # the measured peak is float32's; double rows have none to compare with
        return report.of_fma(v, key[4]) if key[0] == "float" and v else "–"

    for key in sorted(rows, key=lambda k: (k[0], k[4], -k[1] * k[2] * k[3])):
        r = rows[key]
        others = [v for k, v in r.items() if k in ("eigen", "openblas")]
        ours, pb = r.get("ours", 0), r.get("ours_prepacked_b", 0)
        best = max([ours, pb] + others)
        table.append([key[0], key[1], key[2], key[3], key[4], f(ours), f(pb), f(r.get("eigen", 0)),
                      f(r.get("openblas", 0)), f"{ours / best:.2f}", f"{pb / best:.2f}" if pb else "–",
                      of_fma(ours, key), of_fma(pb, key)])
        if key[1:4] == (1024, 1024, 1024):
            lib = max(others) if others else 0
            peaks.append([key[0], key[4], f"{best:.1f}", f"{lib:.1f}", peer_torch.fraction(ours, best),
                          peer_torch.fraction(pb, best) if pb else "–", of_fma(best, key)])
    print(f"### GEMM, GFLOP/s (C = A·B, row-major; median of repetitions; clock: {CLOCK}"
          f"{' for 1 thread, real for 2' if CLOCK == 'cpu' else ''})\n")
    peer_torch.table(["type", "M", "N", "K", "threads", "ours", "ours_pB", "eigen", "openblas",
                      "ours / best of this shape", "ours_pB / best of this shape", "ours of FMA peak",
                      "ours_pB of FMA peak"], table, "l" + "r" * 12)
    print("The best GEMM measured (best of ours / Eigen / OpenBLAS at 1024³); the FMA peak is float32's, so "
          "double rows have no FMA fraction.\n")
    peer_torch.table(["type", "threads", "best GEMM measured GFLOP/s", "best library GFLOP/s",
                      "ours of best GEMM measured", "ours_pB of best GEMM measured (target ≥ 85 %)",
                      "best GEMM of FMA peak"], peaks)


def torch_conv_ms(torch, shape, threads, repeats=5):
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


def torch_worker():
    """Child process: times the shapes read from stdin (JSON list), replies a list of ms. One
    process per configuration (bench/peer_torch.py), with the OMP/OpenBLAS thread counts and the
    wait policy set before torch loads, so no idle BLAS or OpenMP pool of another configuration
    competes with the measurement."""
    torch = peer_torch.worker_torch()
    peer_torch.reply([torch_conv_ms(torch, s, torch.get_num_threads()) for s in json.load(sys.stdin)])
    return 0


def torch_times(shape):
    """{configuration: ms} of one shape. One fresh process per shape and configuration: in torch
    1.13 a Cin=3 convolution leaves oneDNN/OpenBLAS in a state that slows every later convolution
    of the process several-fold (seen here), so sharing a process would make the order of the table
    decide the ratios."""
    return {label: r[0] for label, r in peer_torch.run(__file__, ["--clock", CLOCK], json.dumps([shape])).items()}


def conv_measure(data):
    """Ours per layer ({"shape", (impl, threads): ms, ("gflops", threads)}), the Conv1d rows, and
    PyTorch's times per layer and configuration."""
    med = medians(data)
    ours, seq = {}, []
    for name, b in med.items():
        impl = name.split("/")[0][3:]
        threads = int(b["threads"])
        if impl == "conv1d":
            seq.append((b["label"], threads, seconds(b, threads) * 1e3, b["GFLOPS"]))
            continue
        entry = ours.setdefault(b["label"], {"shape": {k: int(b[k]) for k in ("cin", "cout", "k", "stride", "pad", "hw")}})
        entry[(impl, threads)] = seconds(b, threads) * 1e3
        if impl == "conv2d":
            entry[("gflops", threads)] = b["GFLOPS"]
    return ours, seq, {label: torch_times(r["shape"]) for label, r in ours.items()}


def conv_table(measured, report):
    ours, seq, torch_runs = measured
    print(f"### Backbone convolutions, batch 1, ms (median of repetitions; clock: {CLOCK})\n")
    rows, ratios = [], []
    for label, r in ours.items():
        s, theirs = r["shape"], torch_runs[label]
        _, t_ref = peer_torch.best(theirs)
        mine = min(r[("conv2d", t)] for t in (1, 2))
        ratios.append(t_ref / mine)
        explicit = ", ".join(f"{r[('conv2d_explicit_im2col', t)]:.3f}" if ("conv2d_explicit_im2col", t) in r else "–"
                             for t in (1, 2))
        rows.append([label, f"{s['cin']}->{s['cout']} k{s['k']} s{s['stride']} {s['hw']}²", f"{r[('conv2d', 1)]:.3f}",
                     f"{r[('conv2d', 2)]:.3f}", explicit] + peer_torch.time_cells(theirs)
                    + [f"{t_ref / mine:.2f}×", ", ".join(f"{r[('gflops', t)]:.1f}" for t in (1, 2)),
                       ", ".join(report.of_fma(r[("gflops", t)], t) for t in (1, 2))])
    peer_torch.table(["layer", "shape", "adapt3r 1 thr ms", "adapt3r 2 thr ms", "explicit im2col (1, 2 thr) ms"]
                     + peer_torch.time_headers("ms") + ["speed (torch best / adapt3r best)",
                                                        "adapt3r GFLOP/s (1, 2 thr)", "of FMA peak (1, 2 thr)"], rows)
    if ratios:
        print(f"Worst {min(ratios):.2f}×, best {max(ratios):.2f}× (target ≥ 0.7×).\n")
    if seq:
        print("### DP UNet Conv1d / ConvTranspose1d (ours only)\n")
        peer_torch.table(["layer", "threads", "ms", "GFLOP/s", "of FMA peak"],
                         [[label, t, f"{ms:.3f}", f"{gf:.1f}", report.of_fma(gf, t)] for label, t, ms, gf in sorted(seq)])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build", nargs="?", help="the build directory (same as --build-dir)")
    ap.add_argument("--build-dir", default="build-nn-native")
    ap.add_argument("--min-time", default="0.3")
    ap.add_argument("--repetitions", type=int, default=3)
    ap.add_argument("--only", choices=["gemm", "conv"])
    ap.add_argument("--clock", choices=["real", "cpu"], default="real",
                    help="cpu: time single-threaded runs by CPU time (for a loaded machine)")
    worker = peer_torch.is_worker()
    args = ap.parse_args(sys.argv[2:] if worker else None)
    global CLOCK
    CLOCK = args.clock
    if worker:
        return torch_worker()
    build = args.build or args.build_dir
    report = peer_torch.Report("GEMM, convolutions, thread pool", build)
    gemm = conv = pool = None
    if args.only in (None, "gemm"):
        gemm = run_bench(os.path.join(build, "bench/compute/bench_gemm"), args.min_time, args.repetitions)
    pool_bin = os.path.join(build, "bench/compute/bench_thread_pool")
    if args.only is None and os.path.exists(pool_bin):
        pool = run_bench(pool_bin, args.min_time, args.repetitions)
    if args.only in (None, "conv"):
        conv = conv_measure(run_bench(os.path.join(build, "bench/nn/bench_conv"), args.min_time, args.repetitions))
    report.header()
    if gemm:
        gemm_table(gemm, report)
    if pool:
        print("### ThreadPool: one parallel_for dispatch (wall time, µs)\n")
        peer_torch.table(["benchmark", "participants", "µs"], [[name.split("/")[0], int(b["threads"]),
                                                                f"{seconds(b, 2) * 1e6:.2f}"]
                                                               for name, b in medians(pool).items()])
    if conv:
        conv_table(conv, report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
