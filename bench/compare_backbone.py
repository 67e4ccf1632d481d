#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""The 2D backbone per camera (stem + layer1 + FPN at 128×128) in adapt3r and in PyTorch (CPU,
oneDNN convolutions), with the same weights, in the same run, for each backbone: CLIP RN50 (RN101
runs the same computation), the authors' torchvision-layout resnet50 and their Bottleneck
"resnet18" (configs.md §4). Weights: the parity fixtures (tests/data/backbone).

PyTorch runs each configuration in its own process: 1 thread, and 2 threads with OMP_WAIT_POLICY
unset and PASSIVE; every speed-up is against the fastest of them (all are shown). adapt3r runs
bench/backbone/bench_backbone (Google Benchmark, median of 5). Also printed: the GEMM peak measured
in the same run (bench_gemm at 1024³, best of ours, Eigen and OpenBLAS) — the best library measured,
not the hardware limit.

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

KINDS = ["clip_rn50", "resnet50", "resnet18"]          # bench_backbone's `kind` argument, in order
TORCH_CONFIGS = [("1 thread", 1, None), ("2 threads", 2, None), ("2 threads, OMP_WAIT_POLICY=PASSIVE", 2, "PASSIVE")]


def run_ours(build):
    exe = os.path.join(build, "bench", "backbone", "bench_backbone")
    out = subprocess.run([exe, "--benchmark_format=json", "--benchmark_repetitions=5",
                          "--benchmark_report_aggregates_only=true"], check=True, capture_output=True, text=True)
    res = {}
    for b in json.loads(out.stdout)["benchmarks"]:
        if b.get("aggregate_name") != "median":
            continue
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


def torch_worker(kind, threads, reps=30):
    """Runs in its own process: medians (ms) of stem+layer1, FPN and both, as JSON on stdout."""
    import torch
    from torchvision.ops import FeaturePyramidNetwork
    from fixtures.backbone import make_backbone
    from reference import st_io
    torch.set_num_threads(threads)
    tensors, _ = st_io.load(os.path.join(ROOT, "tests", "data", "backbone", f"{kind}_layer1_fpn.safetensors"))
    net = make_backbone(kind)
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
        for _ in range(5):
            fpn(OrderedDict([("out", net(x))]))
        for _ in range(reps):
            t0 = time.perf_counter(); l1 = net(x); t1 = time.perf_counter()
            fpn(OrderedDict([("out", l1)])); t2 = time.perf_counter()
            times[0].append((t1 - t0) * 1e3); times[1].append((t2 - t1) * 1e3); times[2].append((t2 - t0) * 1e3)
    print(json.dumps({str(k): statistics.median(v) for k, v in times.items()}))


def run_torch(kind, threads, wait_policy):
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    env.pop("OMP_WAIT_POLICY", None)
    if wait_policy:
        env["OMP_WAIT_POLICY"] = wait_policy
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "--torch-worker", kind, str(threads)],
                         check=True, capture_output=True, text=True, env=env)
    return {int(k): v for k, v in json.loads(out.stdout.strip().splitlines()[-1]).items()}


def macs(kind):
    """Multiply-accumulates per camera at 128×128: stem + layer1 (ResNetLayer1::macs), FPN."""
    n2, n4 = 64 * 64, 32 * 32
    stem = n2 * (3 * 32 * 9 + 32 * 32 * 9 + 32 * 64 * 9) if kind == "clip_rn50" else n2 * 3 * 64 * 49
    blocks = n4 * (64 * 64 + 64 * 64 * 9 + 64 * 256 * 2) + (1 if kind == "resnet18" else 2) * n4 * (
        256 * 64 + 64 * 64 * 9 + 64 * 256)
    fpn = n4 * (256 * 60 + 60 * 60 * 9)
    return {0: stem + blocks, 1: fpn, 2: stem + blocks + fpn}


def main():
    if len(sys.argv) == 4 and sys.argv[1] == "--torch-worker":
        torch_worker(sys.argv[2], int(sys.argv[3]))
        return 0
    if len(sys.argv) != 2:
        print(__doc__)
        return 2
    import torch
    build = sys.argv[1]
    print(f"torch {torch.__version__}, MKLDNN {torch.backends.mkldnn.is_available()}, "
          f"threads available {os.cpu_count()}, load {open('/proc/loadavg').read().split()[:3]}")
    ours = run_ours(build)
    peak = gemm_peak(build)
    names = {0: "stem+layer1", 1: "FPN", 2: "norm+stem+layer1+FPN"}
    for kind in KINDS:
        tt = {label: run_torch(kind, t, wp) for label, t, wp in TORCH_CONFIGS}
        print(f"\n### {kind}")
        print("| stage | adapt3r 1 thr ms | adapt3r 2 thr ms | " + " | ".join(f"torch {l} ms" for l, _, _ in TORCH_CONFIGS)
              + " | torch best ms | speed-up (torch best / adapt3r best) | adapt3r GFLOP/s (1, 2 thr) |")
        print("|---" * (6 + len(TORCH_CONFIGS)) + "|")
        m = macs(kind)
        for stage in (0, 1, 2):
            o1, o2 = ours[(kind, stage, 1)], ours[(kind, stage, 2)]
            best_t = min(tt[l][stage] for l, _, _ in TORCH_CONFIGS)
            gf = [2 * m[stage] / (o * 1e-3) / 1e9 for o in (o1, o2)]
            print(f"| {names[stage]} | {o1:.3f} | {o2:.3f} | " + " | ".join(f"{tt[l][stage]:.3f}" for l, _, _ in TORCH_CONFIGS)
                  + f" | {best_t:.3f} | {best_t / min(o1, o2):.2f}× | {gf[0]:.1f}, {gf[1]:.1f} |")
    for t, p in sorted(peak.items()):
        print(f"GEMM at 1024³ (best of ours/Eigen/OpenBLAS), {t} thread(s): {p:.1f} GFLOP/s")
    print(f"load after: {open('/proc/loadavg').read().split()[:3]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
