#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""The 2D backbone per camera (CLIP RN50 stem + layer1 + FPN at 128×128) in adapt3r and in PyTorch
(CPU, oneDNN convolutions), with the same weights, on 1 and 2 threads, in the same run; plus the
GEMM peak measured in the same run (bench_gemm at 1024³, best of ours, Eigen and OpenBLAS).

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

import torch  # noqa: E402
from torchvision.ops import FeaturePyramidNetwork  # noqa: E402

from fixtures.backbone import ClipStemLayer1  # noqa: E402
from reference import st_io  # noqa: E402


def run_ours(build):
    exe = os.path.join(build, "bench", "backbone", "bench_backbone")
    out = subprocess.run([exe, "--benchmark_format=json", "--benchmark_repetitions=5",
                          "--benchmark_report_aggregates_only=true"], check=True, capture_output=True, text=True)
    res = {}
    for b in json.loads(out.stdout)["benchmarks"]:
        if b.get("aggregate_name") != "median":
            continue
        fields = dict(part.split(":") for part in b["run_name"].split("/") if ":" in part)
        stage, threads = int(fields["stage"]), int(fields["threads"])
        res[(stage, threads)] = b["real_time"]  # ms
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


def run_torch(threads, reps=30):
    torch.set_num_threads(threads)
    tensors, _ = st_io.load(os.path.join(ROOT, "tests", "data", "backbone", "clip_rn50_layer1_fpn.safetensors"))
    net = ClipStemLayer1()
    sd = {k[len("encoder.backbone."):]: torch.from_numpy(v.astype("float32") if v.dtype.kind == "f" else v)
          for k, v in tensors.items() if k.startswith("encoder.backbone.")}
    net.load_state_dict(sd, strict=False)  # the fixture holds the stem and layer1 only
    fpn = FeaturePyramidNetwork([256], 60)
    fpn.load_state_dict({k[len("encoder.feature_pyramid."):]: torch.from_numpy(v)
                         for k, v in tensors.items() if k.startswith("encoder.feature_pyramid.")})
    net.eval()
    fpn.eval()
    x = torch.randn(1, 3, 128, 128)
    times = {0: [], 1: [], 2: []}
    with torch.no_grad():
        l1 = net(x)
        for _ in range(5):
            fpn(OrderedDict([("out", net(x))]))
        for _ in range(reps):
            t0 = time.perf_counter(); l1 = net(x); t1 = time.perf_counter()
            fpn(OrderedDict([("out", l1)])); t2 = time.perf_counter()
            times[0].append((t1 - t0) * 1e3); times[1].append((t2 - t1) * 1e3); times[2].append((t2 - t0) * 1e3)
    return {k: statistics.median(v) for k, v in times.items()}


def main():
    if len(sys.argv) != 2:
        print(__doc__)
        return 2
    build = sys.argv[1]
    ours = run_ours(build)
    peak = gemm_peak(build)
    macs = {0: 0.0, 1: 32 * 32 * (256 * 60 + 60 * 60 * 9)}
    macs[0] = 64 * 64 * (3 * 32 * 9 + 32 * 32 * 9 + 32 * 64 * 9) + 32 * 32 * (
        (64 * 64 + 64 * 64 * 9 + 64 * 256 * 2) + 2 * (256 * 64 + 64 * 64 * 9 + 64 * 256))
    macs[2] = macs[0] + macs[1]
    names = {0: "stem+layer1", 1: "FPN", 2: "backbone (norm+stem+layer1+FPN)"}
    print(f"torch {torch.__version__}, MKLDNN {torch.backends.mkldnn.is_available()}, "
          f"threads available {os.cpu_count()}")
    print(f"{'stage':34s} {'thr':>3s} {'adapt3r ms':>11s} {'torch ms':>9s} {'speed-up':>8s} {'GFLOP/s':>8s} {'of peak':>8s}")
    for threads in (1, 2):
        tt = run_torch(threads)
        for stage in (0, 1, 2):
            o = ours[(stage, threads)]
            gf = 2 * macs[stage] / (o * 1e-3) / 1e9
            frac = f"{gf / peak[threads]:.0%}" if threads in peak else "n/a"
            print(f"{names[stage]:34s} {threads:3d} {o:11.3f} {tt[stage]:9.3f} {tt[stage] / o:7.2f}x {gf:8.1f} {frac:>8s}")
    for t, p in sorted(peak.items()):
        print(f"GEMM peak (best of ours/Eigen/OpenBLAS at 1024^3), {t} thread(s): {p:.1f} GFLOP/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
