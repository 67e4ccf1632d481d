#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""The 2D backbone per camera (stem + layer1 + FPN at 128×128) in adapt3r and in PyTorch (CPU,
oneDNN convolutions), with the same weights, in the same run, for each backbone: CLIP RN50 (RN101
runs the same computation), the authors' torchvision-layout resnet50 and their Bottleneck
"resnet18" (configs.md §4). Weights: the parity fixtures (tests/data/backbone).

PyTorch runs each configuration in its own process (bench/peer_torch.py): 1 thread, and 2 threads
with OMP_WAIT_POLICY unset and PASSIVE; every speed-up is against the fastest of them (all are
shown). adapt3r runs bench/backbone/bench_backbone (Google Benchmark, median of 5). Its GFLOP/s are
shown as fractions of the FMA peak measured in the same run (bench/limits.py) and of the best GEMM
measured (bench_gemm at 1024³, best of ours, Eigen and OpenBLAS). Prints a markdown section.

  /usr/bin/python3 bench/compare_backbone.py BUILD_DIR     (BUILD_DIR: a Release -DADAPT3R_NATIVE=ON build)
"""
import json
import os
import statistics
import subprocess
import sys
import time
from collections import OrderedDict

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "tools"))
sys.path.insert(0, HERE)

import gbench  # noqa: E402
import peer_torch  # noqa: E402

KINDS = ["clip_rn50", "resnet50", "resnet18"]          # bench_backbone's `kind` argument, in order


def run_ours(build):
    exe = os.path.join(build, "bench", "backbone", "bench_backbone")
    res = {}
    for b in gbench.median_records(exe, 5):
        fields = dict(part.split(":") for part in b["run_name"].split("/") if ":" in part)
        res[(KINDS[int(fields["kind"])], int(fields["stage"]), int(fields["threads"]))] = b["real_time"]  # ms
    return res


def gemm_peak(build):
    """Best GFLOP/s at 1024³ per thread count over bench_gemm's variants (ours, Eigen, OpenBLAS)."""
    exe = os.path.join(build, "bench", "compute", "bench_gemm")
    if not os.path.exists(exe):
        return {}
    out = subprocess.run([exe, "--benchmark_format=json", "--benchmark_filter=<float>/M:1024/N:1024/K:1024/"],
                         check=True, capture_output=True, text=True)
    peak = {}
    for b in json.loads(out.stdout)["benchmarks"]:
        fields = dict(part.split(":") for part in b["run_name"].split("/") if ":" in part)
        threads = int(fields.get("t", 1))
        seconds = b["real_time"] * {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}[b["time_unit"]]
        peak[threads] = max(peak.get(threads, 0.0), 2 * 1024 ** 3 / seconds / 1e9)
    return peak


def torch_worker(kind, reps=30):
    """Runs in its own process: medians (ms) of stem+layer1, FPN and both."""
    torch = peer_torch.worker_torch()
    from fixtures.backbone import fixture_modules
    net, fpn, _ = fixture_modules(kind)
    x = torch.randn(1, 3, 128, 128)
    times = {0: [], 1: [], 2: []}
    with torch.no_grad():
        for _ in range(5):
            fpn(OrderedDict([("out", net(x))]))
        for _ in range(reps):
            t0 = time.perf_counter(); l1 = net(x); t1 = time.perf_counter()
            fpn(OrderedDict([("out", l1)])); t2 = time.perf_counter()
            times[0].append((t1 - t0) * 1e3); times[1].append((t2 - t1) * 1e3); times[2].append((t2 - t0) * 1e3)
    peer_torch.reply({str(k): statistics.median(v) for k, v in times.items()})


def macs(kind):
    """Multiply-accumulates per camera at 128×128: stem + layer1 (ResNetLayer1::macs), FPN."""
    n2, n4 = 64 * 64, 32 * 32
    stem = n2 * (3 * 32 * 9 + 32 * 32 * 9 + 32 * 64 * 9) if kind == "clip_rn50" else n2 * 3 * 64 * 49
    blocks = n4 * (64 * 64 + 64 * 64 * 9 + 64 * 256 * 2) + (1 if kind == "resnet18" else 2) * n4 * (
        256 * 64 + 64 * 64 * 9 + 64 * 256)
    fpn = n4 * (256 * 60 + 60 * 60 * 9)
    return {0: stem + blocks, 1: fpn, 2: stem + blocks + fpn}


def main():
    if peer_torch.is_worker() and len(sys.argv) == 3:
        torch_worker(sys.argv[2])
        return 0
    if len(sys.argv) != 2:
        print(__doc__)
        return 2
    build = sys.argv[1]
    report = peer_torch.Report("2D backbone per camera (stem + layer1 + FPN, 128×128): adapt3r vs PyTorch", build)
    ours = run_ours(build)
    peak = gemm_peak(build)
    torch_runs = {kind: peer_torch.run(__file__, [kind]) for kind in KINDS}
    report.header(best_gemm=peak)
    names = {0: "stem+layer1", 1: "FPN", 2: "stem+layer1+FPN"}
    # torch's stage 2 runs both modules on a float image, as bench_backbone's stage 3 does
    # (its stage 2 also normalises the u8 image, the encoder's work).
    our_stage = {0: 0, 1: 1, 2: 3}
    headers = (["stage", "adapt3r 1 thr ms", "adapt3r 2 thr ms"] + peer_torch.time_headers("ms")
               + ["speed-up (torch best / adapt3r best)", "adapt3r GFLOP/s (1, 2 thr)", "of FMA peak (1, 2 thr)",
                  "of best GEMM measured (1, 2 thr)"])
    for kind in KINDS:
        m = macs(kind)
        rows = []
        for stage in (0, 1, 2):
            o = {t: ours[(kind, our_stage[stage], t)] for t in (1, 2)}
            _, best_t = peer_torch.best(torch_runs[kind], lambda r: r[str(stage)])
            gf = {t: 2 * m[stage] / (o[t] * 1e-3) / 1e9 for t in (1, 2)}
            rows.append([names[stage], f"{o[1]:.3f}", f"{o[2]:.3f}"]
                        + peer_torch.time_cells(torch_runs[kind], lambda r: r[str(stage)])
                        + [f"{best_t / min(o.values()):.2f}×", f"{gf[1]:.1f}, {gf[2]:.1f}",
                           ", ".join(report.of_fma(gf[t], t) for t in (1, 2)),
                           ", ".join(peer_torch.fraction(gf[t], peak.get(t)) for t in (1, 2))])
        print(f"### {kind}\n")
        peer_torch.table(headers, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
