#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""adapt3r against ONNX Runtime on every NN stage, in the same run: the modules bench/peers/ort
exports from the reference PyTorch modules (its README says what each is; each is checked against
PyTorch before it is timed), and our Google benchmarks of the same stages, same sizes and weights'
shapes, on 1 and 2 threads. ORT: onnxruntime-node's prebuilt CPU library, intra-op threads 1 and
2 each in its own process, all graph optimisations, sequential execution, medians of its timed
runs; the DDIM loop driven step by step from JavaScript as a user would. adapt3r: medians of
Google Benchmark repetitions. "ORT best / adapt3r best" compares each side's faster thread count.

Then the whole pipeline (RGB-D -> action chunk) per head. FPS (a data-dependent sequential loop) and
the geometry (depth decoding, deprojection, crops, frame transforms) cannot be exported to ONNX, so
an ORT deployment runs the NN stages in ORT and the rest in its own code. The ORT column is a
composite: ORT's medians of the NN stages the pipeline runs (backbone + FPN over the cameras, as
one camera per session.run or all of them in one batch, whichever is faster at that thread count;
pooling, the head; for Diffusion Policy the conditioning + 10-step DDIM loop) PLUS adapt3r's own
medians of the non-NN stages (bench_encoder's deproject_crop and fps, as bench/compare_encoder.py
runs it), at the same thread count: a lower bound on an ORT deployment, which would have to supply
those stages itself. adapt3r: bench_policy's whole pipeline, as bench/compare_policy.py runs it
(its run_ours). The configurations (cameras, image size, points, pooling width, chunk) are read from
the pipeline's model files, the encoder benchmark's fixture and ORT's manifest and checked to match.
The section ends with the limits (bench/limits.py) before ORT's runs and after adapt3r's, so that
bench/run_all.sh's steadiness check covers the minutes between the two sides.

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
sys.path.insert(0, HERE)
import gbench  # noqa: E402
import limits  # noqa: E402

# ORT module: (label, our benchmark binary, our benchmark name pattern with {t} for threads)
STAGES = [
    ("stem_layer1", "CLIP RN50 stem + layer1, 128² camera", "backbone/bench_backbone", "BM_backbone/stage:0/threads:{t}/kind:0"),
    ("fpn", "FPN 256 → 60 at 32²", "backbone/bench_backbone", "BM_backbone/stage:1/threads:{t}/kind:0"),
    ("backbone_fpn", "stem + layer1 + FPN from the CLIP-normalised image", "backbone/bench_backbone",
     "BM_backbone/stage:3/threads:{t}/kind:0"),
    ("pooling", "attention pooling 512 × 180 → 256, 4 heads", "encoder/bench_pooling", "BM_pooling_reference<float>/{t}"),
    ("act_c10", "ACT head, chunk 10", "heads/bench_heads", "BM_act_c10/threads:{t}"),
    ("baku_c15", "BAKU head, chunk 15", "heads/bench_heads", "BM_baku_c15/threads:{t}"),
    ("dp_unet", "DP UNet, one pass (float32 weights)", "diffusion/bench_diffusion", "BM_unet_pass/precision:0/threads:{t}"),
    ("dp_ddim10", "DP: conditioning + 10 DDIM steps (float32 weights)", "diffusion/bench_diffusion",
     "BM_dp_forward/precision:0/threads:{t}"),
]


def medians(build, binary, repetitions, benchmark_filter=None):
    """{benchmark name: median ms} of one Google benchmark binary under bench/ in `build`."""
    return {b["run_name"].replace("/real_time", ""): gbench.real_ms(b)
            for b in gbench.median_records(os.path.join(build, "bench", binary), repetitions, benchmark_filter)}


def ours(build):
    """{(binary, benchmark name): median ms} of every STAGES binary, 5 repetitions."""
    return {(binary, name): ms for binary in sorted({s[2] for s in STAGES})
            for name, ms in medians(build, binary, 5).items()}


# The whole pipeline: (head, the ORT module that runs that head)
PIPELINE_HEADS = [("act", "act_c10"), ("baku", "baku_c15"), ("diffusion_policy", "dp_ddim10")]
ENCODER_MODEL = os.path.join(ROOT, "tests", "data", "encoder", "e2e_reference.model.safetensors")


def _config(path):
    """The adapt3r.config of a model file, read from its safetensors header only."""
    with open(path, "rb") as f:
        n = int.from_bytes(f.read(8), "little")
        return json.loads(json.loads(f.read(n))["__metadata__"]["adapt3r.config"])


def _encoder_shape(enc):
    """What the encoder's NN stages see: cameras, image size, points, pooling input/hidden/heads/out."""
    x = enc["extractor"]
    D = enc["hidden_dim"]
    F = (enc["do_image"] + enc["do_lang"]) * D + enc["do_pos"] * (D if enc["xyz_proj_type"] == "nerf" else 3)
    return {"cameras": len(enc["cameras"]), "image_size": list(enc["image_size"]), "hidden_dim": D,
            "num_points": enc["num_points"], "downsample_mode": enc["downsample_mode"], "pooling_in": F,
            "pooling_hidden": x["hidden_dim"], "pooling_heads": x["num_heads"], "pooling_out": x["out_channels"],
            "do_rgb": enc["do_rgb"]}


def check_configs(demo_dir, ort_build):
    """Compares the pipeline's model files (bench_policy's demo files) with ORT's exported shapes and
    with the encoder benchmark's fixture. Returns (lines to print, list of mismatches, cameras)."""
    with open(os.path.join(ort_build, "manifest.json")) as f:
        mods = json.load(f)["modules"]

    def shape(module, kind, name):
        return next(t["shape"] for t in mods[module][kind] if t["name"] == name)

    bb = shape("backbone_fpn", "inputs", "x")
    bb_out = shape("backbone_fpn", "outputs", "output")
    pts = shape("pooling", "inputs", "points")
    ort_side = {"image_size": bb[2:], "hidden_dim": bb_out[1], "num_points": pts[2], "pooling_in": pts[3],
                "pooling_out": shape("pooling", "outputs", "output")[-1]}
    bad = []
    if bb[0] != 1:
        bad.append(f"ORT backbone_fpn is exported with batch {bb[0]}, not one camera")
    bb2 = shape("backbone_fpn_b2", "inputs", "x") if "backbone_fpn_b2" in mods else None
    if bb2 is not None and bb2[1:] != bb[1:]:
        bad.append(f"ORT backbone_fpn_b2 takes {bb2[1:]} per camera, backbone_fpn {bb[1:]}")
    fixture = _encoder_shape(_config(ENCODER_MODEL)["encoder"])
    lines = []
    for head, module in PIPELINE_HEADS:
        cfg = _config(os.path.join(demo_dir, f"demo_{head}.safetensors"))
        enc = _encoder_shape(cfg["encoder"])
        for k, v in ort_side.items():
            if enc[k] != v:
                bad.append(f"{head}: {k} is {enc[k]} in the pipeline, {v} in ORT's export")
        for k, v in fixture.items():
            if enc[k] != v:
                bad.append(f"{head}: {k} is {enc[k]} in the pipeline, {v} in bench_encoder's fixture")
        chunk = cfg["policy"]["chunk_size"]
        out = shape("dp_unet", "inputs", "sample") if head == "diffusion_policy" else shape(module, "outputs", "output")
        if out[1] != chunk:
            bad.append(f"{head}: chunk {chunk} in the pipeline, {out[1]} in ORT's {module}")
        if head == "diffusion_policy":
            h = cfg["head"]
            if h["num_inference_steps"] != 10:
                bad.append(f"diffusion_policy: {h['num_inference_steps']} DDIM steps in the pipeline, 10 in ORT's loop")
            if shape("dp_unet", "inputs", "global_cond")[1] != h["global_cond_dim"]:
                bad.append("diffusion_policy: global_cond width differs")
            if shape("dp_cond", "inputs", "z_low")[0] != h["lowdim_embed_dim"]:
                bad.append("diffusion_policy: lowdim embedding width differs")
        lines.append(f"{head}: {enc['cameras']} cameras {enc['image_size'][0]}×{enc['image_size'][1]}, hidden "
                     f"{enc['hidden_dim']}, {enc['num_points']} points ({enc['downsample_mode']} FPS), pooling "
                     f"{enc['pooling_in']} → {enc['pooling_out']} ({enc['pooling_heads']} heads), chunk {chunk}")
    if bb2 is not None and bb2[0] != enc["cameras"]:
        bad.append(f"ORT backbone_fpn_b2 is a batch of {bb2[0]} cameras, the pipeline has {enc['cameras']}")
    lines.append(f"ORT exports: backbone_fpn {bb} → {bb_out} (one camera: counted once per camera)"
                 + (f" and backbone_fpn_b2 {bb2} (all cameras in one run)" if bb2 else "") + ", pooling "
                 f"{pts} → {ort_side['pooling_out']}, act_c10 → {shape('act_c10', 'outputs', 'output')}, baku_c15 → "
                 f"{shape('baku_c15', 'outputs', 'output')}, dp_unet sample "
                 f"{shape('dp_unet', 'inputs', 'sample')} × 10 DDIM steps")
    lines.append(f"bench_encoder's fixture ({os.path.relpath(ENCODER_MODEL, ROOT)}): {fixture['cameras']} cameras "
                 f"{fixture['image_size'][0]}×{fixture['image_size'][1]}, hidden {fixture['hidden_dim']}, "
                 f"{fixture['num_points']} points, pooling {fixture['pooling_in']} → {fixture['pooling_out']}")
    return lines, bad, enc["cameras"]


def pipeline_section(build, ort_build, rec, lim_before, reused):
    """The whole-pipeline rows: adapt3r's bench_policy against ORT's NN stages + adapt3r's geometry and FPS."""
    from compare_encoder import run_ours as encoder_stages  # bench_encoder, median of 5
    from compare_policy import CHUNK, run_ours as policy_runs  # bench_policy, median of 3
    from compare_backbone import gemm_peak  # bench_gemm at 1024³, best of ours / Eigen / OpenBLAS
    import peer_torch
    demo_dir = os.path.join(build, "bench", "policy")
    load0 = open("/proc/loadavg").read().split()[:3]
    pipe = policy_runs(build, demo_dir)
    enc = encoder_stages(build)
    lim_after = limits.measure(build)
    fma = lim_after["fma_gflops"]
    gemm = gemm_peak(build)
    load1 = open("/proc/loadavg").read().split()[:3]
    lines, bad, n_cam = check_configs(demo_dir, ort_build)
    rest = {t: enc[("encode", t)] - (enc[("deproject_crop", t)] + enc[("fps", t)] + enc[("pooling", t)]
                                     + n_cam * (enc[("backbone_camera", t)] + enc[("fpn_camera", t)])) for t in (1, 2)}
    print("### Whole pipeline (RGB-D → action chunk): adapt3r vs ORT NN stages + adapt3r's own geometry and FPS")
    print()
    print("adapt3r: the whole pipeline, `Policy::predict_chunk` on `data/sample` (bench/policy/bench_policy as "
          "bench/compare_policy.py runs it, median of 3). ORT composite: **ORT NN stages + adapt3r's own geometry "
          "and FPS: a lower bound on an ORT deployment, which would have to supply those stages itself.** Per thread "
          f"count t: ORT's median of backbone + FPN over the {n_cam} cameras (the faster of {n_cam} session.runs of one "
          f"[1,3,128,128] camera and one run of the batch [{n_cam},3,128,128]) + "
          "ORT pooling + ORT head (ACT / BAKU; for Diffusion Policy the conditioning + 10-step DDIM loop driven "
          "from JS) + adapt3r's bench_encoder medians of `deproject_crop` (depth decoding, deprojection of both "
          "cameras, resize, world and hand crops, hand frame) and `fps` (512 of 2048 points), all at t threads. "
          "Not in the composite (so it favours ORT): the CLIP normalisation of the u8 images (outside ORT's graph), "
          "gathering the sampled points' features, their NeRF encoding, the task / proprioception token MLPs, "
          "lang_proj and the action normalisation (bench_encoder's whole `encode` minus the sum of its separately "
          "timed stages: " + ", ".join(f"{rest[t]:.3f} ms at {t} thr" for t in (1, 2)) + "; the stages timed alone "
          "do not add up exactly, so this only says those pieces are small). Not the same moment: ORT's stages were "
          "timed first (its runs above), adapt3r's pipeline and encoder stages minutes later, load before "
          f"{load0}, after {load1}.")
    print()
    print("Configurations, read from the files: " + "; ".join(lines) + ". "
          + ("They match." if not bad else "**MISMATCH: " + "; ".join(bad) + ".**")
          + " What still differs: the weights' values (demo seed 1 in the pipeline, the comparison scripts' "
          "fixtures in ORT: same shapes, and no stage's cost depends on them); the geometry and FPS are timed on "
          "bench_encoder's fixture observation, the pipeline on `data/sample` (both 2 × 128² RGB-D, FPS over all "
          "2048 points either way); ORT's ACT graph runs all 7 decoder layers as PyTorch does, adapt3r's pipeline "
          "skips the 6 whose output is unused; ORT has no bfloat16-weight DP, so that variant is not compared.")
    print()
    rows, parts, ceilings = [], [], []
    for head, module in PIPELINE_HEADS:
        ours_ms = {t: pipe[(head, t)][0] for t in (1, 2)}
        comp = {}
        for t in (1, 2):
            used = [rec.get((m, t)) for m in ("backbone_fpn", "pooling", module)]
            if not all(used) or not all(r["ok"] for r in used):
                bad.append(f"{head}: an ORT stage is missing or failed its check at {t} thread(s)")
                continue
            nn = {r["module"]: r["ms"]["median"] for r in used}
            geo, fps = enc[("deproject_crop", t)], enc[("fps", t)]
            shared = geo + fps  # G: adapt3r's own stages, in the composite and in adapt3r's pipeline
            # ORT at its best over the cameras: one camera per run, or all of them as one batch.
            per_cam = n_cam * nn["backbone_fpn"]
            batch = rec.get(("backbone_fpn_b2", t))
            if batch is not None and not batch["ok"]:
                bad.append(f"ORT backbone_fpn_b2 failed its check at {t} thread(s)")
                batch = None
            backbone = per_cam if batch is None else min(per_cam, batch["ms"]["median"])
            backbone_cell = f"{n_cam} × {nn['backbone_fpn']:.3f}" + (
                "" if batch is None else
                f" = {per_cam:.3f}; batch {n_cam}: {batch['ms']['median']:.3f}; used {backbone:.3f}")
            ort_nn = backbone + nn["pooling"] + nn[module]
            comp[t] = ort_nn + shared
            parts.append([head, t, backbone_cell, f"{nn['pooling']:.3f}",
                          f"{module} {nn[module]:.3f}", f"{geo:.3f}", f"{fps:.3f}", f"{comp[t]:.2f}",
                          f"{ours_ms[t]:.2f}", f"{comp[t] / ours_ms[t]:.2f}×"])
            # The best adapt3r could do. The ratio is at most (ORT NN + G) / (FLOPs at `rate` + G),
            # which only grows as G shrinks: its bound whatever G becomes is ORT NN / (FLOPs at
            # `rate`), the FMA peak (physical) or the fastest GEMM measured in this run (practical).
            gflop = pipe[(head, t)][1]

            def reach(rate):  # the ceiling at `rate` GFLOP/s and whether it allows 1.5×
                ratio = ort_nn / (1e3 * gflop / rate)
                return [f"{ratio:.2f}×", "yes" if ratio >= 1.5 else "**no**"]

            if fma.get(t):
                floor_ms = 1e3 * gflop / fma[t]
                # 1.5× with this run's G: everything else in at most comp / 1.5 - G.
                budget = comp[t] / 1.5 - shared
                need = peer_torch.fraction(1e3 * gflop / budget, fma[t]) if budget > 0 else "∞"
                ceilings.append([head, t, f"{1e3 * gflop:.0f}", f"{fma[t]:.1f}", f"{floor_ms:.2f}",
                                 f"{ours_ms[t]:.2f}", peer_torch.fraction(floor_ms, ours_ms[t] - shared),
                                 f"{comp[t]:.2f}", f"{ort_nn:.2f}", f"{comp[t] / ours_ms[t]:.2f}×", need]
                                + reach(fma[t]) + ([f"{gemm[t]:.1f}"] + reach(gemm[t]) if gemm.get(t) else ["–"] * 3))
        if len(comp) < 2:
            continue
        rows.append([head, CHUNK[head], n_cam, f"{ours_ms[1]:.2f}", f"{ours_ms[2]:.2f}", f"{comp[1]:.2f}",
                     f"{comp[2]:.2f}", f"{comp[1] / ours_ms[1]:.2f}×", f"{comp[2] / ours_ms[2]:.2f}×",
                     f"**{min(comp.values()) / min(ours_ms.values()):.2f}×**"])
    peer_torch.table(["pipeline (RGB-D → chunk)", "chunk", "cameras", "adapt3r 1 thr ms", "adapt3r 2 thr ms",
                      "ORT composite 1 thr ms", "ORT composite 2 thr ms", "ORT composite / adapt3r, 1 thr",
                      "ORT composite / adapt3r, 2 thr", "ORT composite best / adapt3r best"], rows)
    print("What each composite is made of (ms; ORT medians, adapt3r medians):")
    print()
    peer_torch.table(["pipeline", "threads", "ORT backbone + FPN, all cameras", "ORT pooling", "ORT head",
                      "adapt3r deproject_crop", "adapt3r FPS", "ORT composite", "adapt3r whole pipeline",
                      "ORT composite / adapt3r"], parts, align="lrrrlrrrrr")
    print("How far the whole-pipeline ratio can go. The composite is ORT's NN stages plus adapt3r's own geometry "
          "and FPS (G above: deproject_crop + fps), and adapt3r's pipeline runs the same G, so the ratio is at most "
          "(ORT NN stages + G) / (adapt3r's FLOPs at the FMA peak + G), which only grows as G shrinks (ORT's stages "
          "take longer than adapt3r's FLOPs at the peak): however fast adapt3r's geometry and FPS became, and "
          "however fast everything else, the ratio cannot pass ORT's NN stages over adapt3r's FLOPs at the FMA "
          "peak measured in this run (bench_limits, register-resident FMA loop). That is the ceiling below; where "
          "it is under 1.5×, issue 21's ≥ 1.5× is out of reach at that thread count whatever adapt3r does (unless "
          "ORT's stages themselves slow down). \"needed for 1.5×\": with this run's G, the rate everything but G "
          "(backbone, FPN, pooling, head, gathers, encodings, token MLPs) would have to reach, as a fraction of the "
          "FMA peak, beside the rate it reaches (\"adapt3r at % of peak\", FLOPs over the pipeline's time minus G). "
          "The last three columns take the same ceiling at the fastest GEMM measured in this run (bench_gemm at "
          "1024³, the best of adapt3r's, Eigen's and OpenBLAS's, same threads), a practical ceiling: a few of the "
          "pipeline's own GEMM shapes run a little faster than that square product, most run slower, and memory "
          "traffic only adds time.")
    print()
    peer_torch.table(["pipeline", "threads", "adapt3r MFLOP", "FMA peak GFLOP/s", "at the peak, ms", "adapt3r ms",
                      "adapt3r at % of peak (without G)", "ORT composite ms", "ORT NN stages ms (composite − G)",
                      "ORT composite / adapt3r", "needed for 1.5× (of peak, without G)",
                      "ceiling: ORT NN stages / time at the peak", "1.5× reachable", "best GEMM measured GFLOP/s",
                      "ceiling: ORT NN stages / time at the best GEMM", "1.5× reachable at the best GEMM"], ceilings,
                     align="l" + "r" * 11 + "lrrl")
    # Both tables feed run_all.sh's steadiness check: ORT ran minutes before adapt3r in this section.
    for when, lim in ((f"at the start of this section ({'ORT reused' if reused else 'before ORT ran'})", lim_before),
                      ("after adapt3r's pipeline and encoder runs", lim_after)):
        print(f"The limits {when} (bench/limits.py):")
        print()
        limits.print_table(lim)
        print()
    if bad:
        print("**FAILED: " + "; ".join(bad) + ".**")
    return 1 if bad else 0


def main():
    if len(sys.argv) < 2:
        print(__doc__)
        return 2
    build = sys.argv[1]
    ort_build = os.path.join(ROOT, "build", "ort-peer")
    load0 = open("/proc/loadavg").read().split()[:3]
    lim_before = limits.measure(build)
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
    print()
    # Timed only for the composite below (its parts table shows both ways); its agreement here.
    b2 = [rec.get(("backbone_fpn_b2", t)) for t in (1, 2)]
    if all(b2):
        print("ORT's stem + layer1 + FPN on all cameras in one session.run (backbone_fpn_b2), agreement with "
              f"PyTorch (max rel.): {max(r['check']['output']['rel_err'] for r in b2):.1e}"
              f"{'' if all(r['ok'] for r in b2) else ' FAILED'}; its times are in the whole-pipeline composite.")
        print()
    return pipeline_section(build, ort_build, rec, lim_before, "--reuse" in sys.argv)


if __name__ == "__main__":
    sys.exit(main())
