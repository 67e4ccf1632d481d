#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""adapt3r against ONNX Runtime on every NN stage, in the same run: the modules bench/peers/ort
exports from the reference PyTorch modules (its README says what each is; each is checked against
PyTorch before it is timed), and our Google benchmarks of the same stages, same sizes and weights'
shapes, on 1 and 2 threads. ORT: onnxruntime-node's prebuilt CPU library, intra-op threads 1 and
2 each in its own process, all graph optimisations, sequential execution, medians of its timed
runs; the DDIM loop driven step by step from JavaScript as a user would. adapt3r: medians of
Google Benchmark repetitions. "ORT best / adapt3r best" compares each side's faster thread count.

  /usr/bin/python3 bench/compare_ort.py BUILD_DIR [--reuse ORT_BUILD]

--reuse takes ORT's results from an earlier bench/peers/ort/run_ort.sh into ORT_BUILD instead of
running it again.
"""
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

# ORT module: (label, our benchmark binary, our benchmark name pattern with {t} for threads)
STAGES = [
    ("stem_layer1", "CLIP RN50 stem + layer1, 128² camera", "backbone/bench_backbone", "BM_backbone/stage:0/threads:{t}/kind:0"),
    ("fpn", "FPN 256 → 60 at 32²", "backbone/bench_backbone", "BM_backbone/stage:1/threads:{t}/kind:0"),
    ("backbone_fpn", "stem + layer1 + FPN (ours also normalises the u8 image)", "backbone/bench_backbone",
     "BM_backbone/stage:2/threads:{t}/kind:0"),
    ("pooling", "attention pooling 512 × 180 → 256, 4 heads", "encoder/bench_pooling", "BM_pooling_reference<float>/{t}"),
    ("act_c10", "ACT head, chunk 10", "heads/bench_heads", "BM_act_c10/threads:{t}"),
    ("baku_c15", "BAKU head, chunk 15", "heads/bench_heads", "BM_baku_c15/threads:{t}"),
    ("dp_unet", "DP UNet, one pass (float32 weights)", "diffusion/bench_diffusion", "BM_unet_pass/precision:0/threads:{t}"),
    ("dp_ddim10", "DP: conditioning + 10 DDIM steps (float32 weights)", "diffusion/bench_diffusion",
     "BM_dp_forward/precision:0/threads:{t}"),
]


def ours(build):
    """{(binary, benchmark name): median ms}."""
    res = {}
    for binary in sorted({s[2] for s in STAGES}):
        out = subprocess.run([os.path.join(build, "bench", binary), "--benchmark_format=json",
                              "--benchmark_repetitions=5", "--benchmark_report_aggregates_only=true"],
                             check=True, capture_output=True, text=True).stdout
        for b in json.loads(out)["benchmarks"]:
            if b.get("aggregate_name") != "median":
                continue
            scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[b["time_unit"]]
            res[(binary, b["run_name"].replace("/real_time", ""))] = b["real_time"] * scale
    return res


def main():
    if len(sys.argv) < 2:
        print(__doc__)
        return 2
    build = sys.argv[1]
    ort_build = os.path.join(ROOT, "build", "ort-peer")
    load0 = open("/proc/loadavg").read().split()[:3]
    if "--reuse" in sys.argv:
        ort_build = sys.argv[sys.argv.index("--reuse") + 1]
        log = "(reused)"
    else:
        run = subprocess.run([os.path.join(ROOT, "bench", "peers", "ort", "run_ort.sh"), ort_build],
                             capture_output=True, text=True)
        if run.returncode != 0:
            print("## ONNX Runtime\n\nbench/peers/ort/run_ort.sh failed:\n\n```\n" + run.stdout[-3000:] +
                  run.stderr[-2000:] + "\n```")
            return 1
        log = ""
    with open(os.path.join(ort_build, "ort_results.json")) as f:
        ort = json.load(f)
    rec = {(r["module"], int(t)): r for t, run in ort["runs"].items() for r in run["results"]}
    mine = ours(build)
    print("## adapt3r vs ONNX Runtime, every NN stage (bench/compare_ort.py)")
    print()
    print(f"ONNX Runtime {ort['ort_version']} (npm onnxruntime-node, prebuilt CPU library; Node {ort['node']}), "
          f"session options {json.dumps(ort['session_options'])}. Load before {load0}, after "
          f"{open('/proc/loadavg').read().split()[:3]}; ORT's own runs saw "
          + ", ".join(f"{t} thr {v['load_before'][0]:.2f}" for t, v in ort["runs"].items()) + f". {log}")
    ident = rec.get(("identity", 1))
    if ident:
        print(f"One empty session.run costs {ident['ms']['median'] * 1e3:.1f} µs (median), included in ORT's times.")
    print()
    print("| stage | ORT agreement with PyTorch (max rel.) | ORT 1 thr ms | ORT 2 thr ms | adapt3r 1 thr ms | "
          "adapt3r 2 thr ms | ORT best / adapt3r best |")
    print("|---|---|---|---|---|---|---|")
    for module, label, binary, pattern in STAGES:
        o = [rec.get((module, t)) for t in (1, 2)]
        if not all(o):
            print(f"| {label} | not exported | | | | | |")
            continue
        check = o[0]["check"]
        agree = (check.get("output") or check.get("final_sample"))["rel_err"]
        ok = all(r["ok"] for r in o)
        ort_ms = [r["ms"]["median"] for r in o]
        ours_ms = [mine.get((binary, pattern.format(t=t))) for t in (1, 2)]
        if None in ours_ms:
            print(f"| {label} | {agree:.1e} | {ort_ms[0]:.3f} | {ort_ms[1]:.3f} | missing | missing | |")
            continue
        ratio = min(ort_ms) / min(ours_ms)
        print(f"| {label} | {agree:.1e}{'' if ok else ' FAILED'} | {ort_ms[0]:.3f} | {ort_ms[1]:.3f} | "
              f"{ours_ms[0]:.3f} | {ours_ms[1]:.3f} | {ratio:.2f}× |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
