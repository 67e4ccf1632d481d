#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""The whole Adapt3R encoder and its stages: adapt3r's bench_encoder beside the PyTorch reference
(tools/reference/reference_encoder.py) on the same model and observation files
(tests/data/encoder/e2e_reference.*: 2 cameras 128x128, hidden 60, 512 points, feat FPS), in the
same run, with the FMA peak measured in that run (bench/limits.py) and the best GEMM measured.
Prints a markdown section.

  /usr/bin/python3 bench/compare_encoder.py BUILD_DIR              # BUILD_DIR: Release, -DADAPT3R_NATIVE=ON
  /usr/bin/python3 bench/compare_encoder.py --torch-only           # PyTorch side only
  /usr/bin/python3 bench/compare_encoder.py BUILD_DIR --reps 50    # more PyTorch repetitions

Ours: BUILD_DIR/bench/encoder/bench_encoder --benchmark_format=json, benchmarks named
encoder/<stage>/threads:<t> on 1 and 2 threads (median of 5 repetitions, real time). PyTorch: one
child process per configuration (bench/peer_torch.py: 1 thread; 2 threads with OMP_WAIT_POLICY
unset and PASSIVE; the environment set before torch is imported), float32 CPU, no_grad, 5 warm-up
calls, then the median of --reps (>= 20) timed calls of each stage; every configuration is shown and
the ratios are against the fastest one per stage:

  deproject_crop   depth mm -> m, deprojection of every pixel of both cameras (fp16 path, as the
                   authors), nearest resize, world + hand crops, zeroing, hand frame
  backbone_camera  CLIP normalisation + stem + layer1 for one camera ([1, 3, 128, 128])
  fpn_camera       the FPN on one camera's layer1 output
  fps              the vectorised DGL-semantics loop: 512 of 2048 points on 30 channels
  pooling          the AttentionExtractor on [512, 180] with the mask
  encode           reference_encoder.encode(): everything, incl. task/lang/proprio maps

GFLOP/s of the whole encoder use the REFERENCE FLOP count (2 x multiply-adds, from the config):
  per camera  stem  (H/2)(W/2) x 9 x (3*32 + 32*32 + 32*64)
              layer1 (H/4)(W/4) x [ (64*64 + 9*64*64 + 64*256 + 64*256)          block 0 + shortcut
                                   + 2 x (256*64 + 9*64*64 + 64*256) ]          blocks 1, 2
              FPN   (H/4)(W/4) x (256*D + 9*D*D)
  extractor   M x 2 x (F*h + 3*h*h)   (K and V MLPs; F = per-point width, h = hidden)
  attention   2 x heads x M x h        (scores and the weighted sum)
  final       heads*h x out
BatchNorm, pooling, ReLU, NeRF, FPS (comparisons), the crops and the small task/proprio maps are
not counted. "of FMA peak": against the float32 FMA peak measured by bench_limits in the same run;
"of best GEMM measured": against the best of ours / Eigen / OpenBLAS at 1024^3 from
BUILD_DIR/bench/compute/bench_gemm (bench/compare_backbone.py's gemm_peak).
The load average is printed before and after; figures taken at a 1-minute load >= 0.5 are noisy.
"""
import argparse
import json
import os
import statistics
import sys
import time
from collections import OrderedDict

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
MODEL = os.path.join(ROOT, "tests", "data", "encoder", "e2e_reference.model.safetensors")
OBS = os.path.join(ROOT, "tests", "data", "encoder", "e2e_reference.obs.safetensors")
STAGES = ("deproject_crop", "backbone_camera", "fpn_camera", "fps", "pooling", "encode")
THREADS = (1, 2)

sys.path.insert(0, HERE)
import gbench  # noqa: E402
import peer_torch  # noqa: E402


def reference_flops(cfg):
    """2 x multiply-adds of the convolutions and the extractor (the formula in the docstring)."""
    e = cfg["encoder"]
    H, W = e["image_size"]
    D, M = e["hidden_dim"], e["num_points"]
    x = e["extractor"]
    h, heads, out = x["hidden_dim"], x["num_heads"], x["out_channels"]
    F = (e["do_image"] + e["do_lang"]) * D + e["do_pos"] * (D if e["xyz_proj_type"] == "nerf" else 3)
    stem = (H // 2) * (W // 2) * 9 * (3 * 32 + 32 * 32 + 32 * 64)
    layer1 = (H // 4) * (W // 4) * ((64 * 64 + 9 * 64 * 64 + 64 * 256 + 64 * 256) + 2 * (256 * 64 + 9 * 64 * 64 + 64 * 256))
    fpn = (H // 4) * (W // 4) * (256 * D + 9 * D * D)
    macs = len(e["cameras"]) * (stem + layer1 + fpn)
    macs += M * 2 * (F * h + 3 * h * h) + 2 * heads * M * h + heads * h * out
    return 2.0 * macs, {"backbone_camera": 2.0 * (stem + layer1), "fpn_camera": 2.0 * fpn}


def _median_ms(fn, reps, warmup=5):
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(ts)


def torch_worker(reps):
    """Child process: times every stage in its configuration, replies {stage: ms}."""
    torch = peer_torch.worker_torch()
    sys.path.insert(0, os.path.join(ROOT, "tools"))
    from reference import reference_encoder as ref
    from reference import st_io
    model, obs = st_io.load(MODEL), st_io.load(OBS)
    L = ref.LoadedEncoder(model)
    e = L.cfg["encoder"]
    st = ref.encode(model, obs, loaded=L)
    M = e["num_points"]
    x1 = ref.rgb_to_unit(obs[0]["rgb"][:1])
    layer1 = st["layer1"][:1].contiguous()
    fps_in = (st["features"] * st["mask"].to(torch.float32)[:, None])[:, :ref.FEAT_FPS_CHANNELS].contiguous()
    pf = st["point_features"][None, None]
    mk = st["mask"].bool()[st["fps_indices"]][None, None]
    pe = L.enc.pointcloud_extractor

    def pooling():
        O, _ = pe.attention(pf, mk)
        pe.final_projection(O.reshape(1, 1, -1))

    fns = OrderedDict([
        ("deproject_crop", lambda: ref.points_stage(L, obs)),
        ("backbone_camera", lambda: L.enc.backbone(ref.clip_normalize(x1))),
        ("fpn_camera", lambda: L.fpn(OrderedDict([("out", layer1)]))),
        ("fps", lambda: ref.farthest_point_sample(fps_in, M, with_margin=False)),
        ("pooling", pooling),
        ("encode", lambda: ref.encode(model, obs, loaded=L, fps_margin=False)),
    ])
    res = {}
    with torch.no_grad():
        for name, fn in fns.items():
            res[name] = _median_ms(fn, reps if name not in ("fps", "encode") else max(20, reps // 2))
    peer_torch.reply(res)


def run_ours(build):
    exe = os.path.join(build, "bench", "encoder", "bench_encoder")
    if not os.path.exists(exe):
        raise SystemExit(f"{exe} does not exist: build the bench_encoder target (or pass --torch-only)")
    res = {}
    for b in gbench.median_records(exe, 5, cwd=ROOT):
        parts = b["run_name"].split("/")
        if len(parts) < 3 or parts[0] != "encoder":
            continue
        fields = dict(p.split(":") for p in parts if ":" in p)
        res[(parts[1], int(fields["threads"]))] = gbench.real_ms(b)
    return res


def main():
    if peer_torch.is_worker():
        torch_worker(int(sys.argv[2]))
        return 0
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build", nargs="?", help="build directory with bench/encoder/bench_encoder, "
                    "bench/compute/bench_gemm and bench/compute/bench_limits")
    ap.add_argument("--torch-only", action="store_true", help="time PyTorch only (no C++ build needed)")
    ap.add_argument("--reps", type=int, default=30, help="timed PyTorch calls per stage (>= 20; FPS and encode: half, >= 20)")
    args = ap.parse_args()
    if args.reps < 20:
        ap.error("--reps must be >= 20")
    if not args.torch_only and not args.build:
        ap.error("BUILD_DIR is required unless --torch-only")
    sys.path.insert(0, os.path.join(ROOT, "tools"))
    from reference import st_io
    cfg = json.loads(st_io.load(MODEL)[1]["adapt3r.config"])
    flops, stage_flops = reference_flops(cfg)
    report = peer_torch.Report("Whole Adapt3R encoder and its stages: adapt3r vs PyTorch",
                               None if args.torch_only else args.build)
    ours, peak = {}, {}
    if not args.torch_only:
        from compare_backbone import gemm_peak
        ours = run_ours(args.build)
        peak = gemm_peak(args.build)
    torch_runs = peer_torch.run(__file__, [args.reps])
    report.header(best_gemm=peak, note=f"Model {os.path.relpath(MODEL, ROOT)}; reference FLOPs of the encoder: "
                  f"{flops / 1e9:.3f} GFLOP.")

    def ms_cell(v):
        return f"{v:.3f}" if v else "n/a"

    rows = []
    for s in STAGES:
        o = {t: ours.get((s, t)) for t in THREADS}
        _, best_t = peer_torch.best(torch_runs, lambda r: r[s])
        ratio = f"{best_t / min(o.values()):.2f}×" if all(o.values()) else "n/a"
        rows.append([s, ms_cell(o[1]), ms_cell(o[2])] + peer_torch.time_cells(torch_runs, lambda r: r[s]) + [ratio])
    peer_torch.table(["stage", "adapt3r 1 thr ms", "adapt3r 2 thr ms"] + peer_torch.time_headers("ms")
                     + ["torch best / adapt3r best"], rows)
    rows = []
    candidates = [("adapt3r", f"{t} thread" + "s" * (t > 1), t, ours.get(("encode", t))) for t in THREADS]
    candidates += [("torch", label, threads, torch_runs[label]["encode"]) for label, threads, _ in peer_torch.CONFIGS]
    for who, label, t, ms in candidates:
        if ms is None:
            continue
        gf = flops / (ms * 1e-3) / 1e9
        rows.append([who, label, f"{ms:.3f}", f"{gf:.1f}", report.of_fma(gf, t), peer_torch.fraction(gf, peak.get(t))])
    peer_torch.table(["whole encoder", "configuration", "ms", "GFLOP/s", "of FMA peak", "of best GEMM measured"], rows,
                     "llrrrr")
    rows = [[s, f"{f / 1e9:.3f}"] + [f"{f / (torch_runs[label][s] * 1e-3) / 1e9:.1f}" for label in peer_torch.LABELS]
            for s, f in stage_flops.items()]
    peer_torch.table(["stage (per camera)", "reference GFLOP"] + [f"torch {label} GFLOP/s" for label in peer_torch.LABELS],
                     rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
