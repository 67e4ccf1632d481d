# SPDX-License-Identifier: MIT
"""Does our C++ give your checkpoint's actions? A stage-by-stage parity check.

    python3 -m adapt3r.check --ckpt C.pth --obs O.safetensors [--model M.safetensors]
                             [--weights raw|ema] [--threads T]

Exports the authors'-format checkpoint C.pth with tools/export_checkpoint.py (or takes the
already-exported M.safetensors), runs it through the C++ policy (adapt3r.Policy) and through the
project's PyTorch reference built from the *checkpoint's* weights: the authors' module classes
re-typed from their code (tools/reference/authors_format.py, authors_heads.py,
authors_diffusion.py; torchvision's FeaturePyramidNetwork) and the encoder's functional steps
(tools/reference/reference_encoder.py). It prints one row per stage (points, mask, FPS selected
set, attention, z, proprioception and task tokens, normalised and final actions) with the max
abs and relative error against the stated tolerance, then PASS, or FAIL naming the first stage
that diverges. Exit status 0 on PASS, 1 on FAIL, 2 on a file that cannot be read.

Tolerances: relative to the reference's max |value|, 1e-5 for float32 stages (1e-4 for
Diffusion Policy's actions after its denoising steps); the mask and the FPS indices exactly. If
FPS picks the same points in another order (a near-tie decided the other way within float
rounding), both sides are re-run with the reference's indices injected and the table says so.
Diffusion Policy starts from the observation's `noise` [chunk, action_dim]; an observation
without it gets seeded Gaussian noise (both sides get the same).

Not here: running the authors' own policy class (their encoders import dgl.geometry, OpenAI's
clip and diffusers, which Debian does not package); docs/python.md says what the reference is.
"""
import argparse
import os
import sys

import numpy as np

_HERE = os.path.dirname(os.path.abspath(__file__))


def _tools_dir():
    """tools/ of the source tree: the copy next to this package (build tree, install), else the
    checkout this file sits in."""
    for d in (os.path.join(_HERE, "_tools"), os.path.join(os.path.dirname(os.path.dirname(_HERE)), "tools")):
        if os.path.isfile(os.path.join(d, "export_checkpoint.py")):
            return d
    raise SystemExit("adapt3r.check: cannot find the project's tools/ (export_checkpoint.py, reference/)")


def _load_ckpt(path):
    import torch
    try:  # the checkpoint holds numpy arrays and dicts: a full unpickle is needed
        return torch.load(path, map_location="cpu", weights_only=False)
    except TypeError:  # torch without the weights_only argument
        return torch.load(path, map_location="cpu")


def _errors(got, ref):
    got, ref = np.asarray(got, np.float64), np.asarray(ref, np.float64)
    if got.shape != ref.shape:
        return float("inf"), float("inf")
    err = float(np.max(np.abs(got - ref))) if got.size else 0.0
    return err, err / max(float(np.max(np.abs(ref))) if ref.size else 0.0, 1e-30)


def run(args, out=None):
    out = out or sys.stdout
    tools = _tools_dir()
    if tools not in sys.path:
        sys.path.insert(0, tools)
    import torch
    import adapt3r
    import export_checkpoint
    from reference import reference_encoder as ref
    from reference import st_io
    from reference.authors_policy import reference_chunk, reference_model, reference_policy, unnormalize

    torch.set_num_threads(1)
    ckpt = _load_ckpt(args.ckpt)
    if args.model:
        model_path = args.model
        exported = st_io.load(model_path)
    else:
        import tempfile
        tmp = tempfile.TemporaryDirectory()
        model_path = os.path.join(tmp.name, "model.safetensors")
        exported = export_checkpoint.export(ckpt, args.weights)
        st_io.save(model_path, *exported)
    policy = adapt3r.Policy.load(model_path, threads=args.threads)
    torch_policy = reference_policy(ckpt, args.weights)
    ref_model, cfg, from_export = reference_model(torch_policy, ckpt, exported)

    obs, _ = st_io.load(args.obs)
    noise = None
    if cfg["head"]["type"] == "diffusion_policy":
        if "noise" not in obs:
            obs["noise"] = np.random.default_rng(0).normal(
                size=(policy.chunk_size, policy.action_dim)).astype(np.float32)
        noise = obs["noise"]

    def both(tensors):
        o = adapt3r.Observation(tensors)
        stages = policy.encode(o)
        chunk, status = policy.predict_chunk(o)
        r = ref.encode(ref_model, (tensors, {}))
        r = {k: v.numpy() for k, v in r.items()}
        y = reference_chunk(torch_policy, cfg, {k: torch.from_numpy(v) for k, v in r.items()}, noise)
        return stages, chunk, policy.last_chunk_normalized(), status, r, y

    stages, chunk, chunk_norm, status, r, y = both(obs)
    fps_note = "identical"
    if not np.array_equal(stages["fps_indices"], r["fps_indices"]):
        valid = stages["mask"].astype(bool)
        same_set = set(stages["fps_indices"][valid[stages["fps_indices"]]].tolist()) == \
            set(r["fps_indices"][valid[r["fps_indices"]]].tolist())
        fps_note = "same set, another order: re-run with the reference's indices" if same_set else "DIFFERENT SET"
        if same_set:
            stages, chunk, chunk_norm, status, r, y = both({**obs, "fps_indices": r["fps_indices"].astype(np.int64)})
    expected = unnormalize(y, ref_model[0], cfg)
    if cfg["policy"].get("eecf"):  # hand frame -> world frame with the observation's hand_mat
        from reference import rotation
        if "hand_mat" not in obs:
            raise SystemExit(f"{args.obs}: the policy is eecf and the observation has no hand_mat")
        expected = rotation.eecf_postprocess(torch.from_numpy(expected), torch.from_numpy(obs["hand_mat"]),
                                             bool(cfg["policy"].get("abs_action"))).numpy()
    tol_actions = 1e-4 if cfg["head"]["type"] == "diffusion_policy" else 1e-5

    rows = []

    def add(stage, got, want, tol):
        e, rel = _errors(got, want)
        rows.append((stage, e, rel, tol, rel <= tol))

    add("points (world frame)", stages["points_world"], r["points_world"], 1e-5)
    mask_diff = int(np.sum(stages["mask"] != r["mask"]))
    rows.append(("mask", float(mask_diff), float(mask_diff), 0.0, mask_diff == 0))
    fps_ok = np.array_equal(stages["fps_indices"], r["fps_indices"])
    rows.append((f"FPS selected set ({fps_note})", 0.0 if fps_ok else 1.0, 0.0 if fps_ok else 1.0, 0.0, fps_ok))
    add("point features", stages["point_features"], r["point_features"], 1e-5)
    add("attention", stages["attention"], r["attention"], 1e-5)
    add("z (perception token)", stages["z"], r["z"], 1e-5)
    add("proprioception token", stages["lowdim"], r["z_low"], 1e-5)
    add("task token", stages["task_token"], r["task_token"], 1e-5)
    add("normalised actions", chunk_norm, y, tol_actions)
    add("actions", chunk, expected, tol_actions)

    print(f"checkpoint {args.ckpt} ({cfg['head']['type']}, weights {args.weights}); observation {args.obs}; "
          f"C++ status {status.name}", file=out)
    if from_export:
        print(f"taken from the export (not in the checkpoint): {', '.join(from_export)}", file=out)
    print("| stage | max abs err | rel err | tolerance | |", file=out)
    print("|---|---|---|---|---|", file=out)
    for stage, e, rel, tol, ok in rows:
        print(f"| {stage} | {e:.3g} | {rel:.3g} | {tol:g} | {'ok' if ok else 'DIVERGES'} |", file=out)
    first = next((row[0] for row in rows if not row[4]), None)
    if first is None and adapt3r.Status(status).usable:
        print("PASS", file=out)
        return 0
    print(f"FAIL: first divergent stage: {first or 'status ' + status.name}", file=out)
    return 1


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m adapt3r.check", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ckpt", required=True, help="authors'-format checkpoint (.pth, scripts/train.py)")
    ap.add_argument("--obs", required=True, help="observation file (.safetensors, the format adapt3r-run reads)")
    ap.add_argument("--model", help="an exported model file to check instead of exporting the checkpoint")
    ap.add_argument("--weights", choices=("raw", "ema"), default="raw", help="as tools/export_checkpoint.py")
    ap.add_argument("--threads", type=int, default=1, help="C++ threads per workspace")
    args = ap.parse_args(argv)
    for p in (args.ckpt, args.obs) + ((args.model,) if args.model else ()):
        if not os.path.isfile(p):
            print(f"adapt3r.check: {p}: no such file", file=sys.stderr)
            return 2
    try:
        return run(args)
    except Exception as e:  # noqa: BLE001  (a file we cannot read: say which, not a traceback)
        import adapt3r
        if isinstance(e, (adapt3r.Error, OSError, ValueError, KeyError)):
            print(f"adapt3r.check: {type(e).__name__}: {e}", file=sys.stderr)
            return 2
        raise


if __name__ == "__main__":
    sys.exit(main())
