#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Generates adapt3r's PyTorch fixtures (tests/data/**.safetensors), or checks them for drift.

  /usr/bin/python3 tools/gen_fixtures.py                 # (re)write every fixture
  /usr/bin/python3 tools/gen_fixtures.py --check         # regenerate into a temp dir, compare
  /usr/bin/python3 tools/gen_fixtures.py --area nn       # only one area

Needs Debian's python3-torch, numpy and (for the backbone area's FPN) python3-torchvision, nothing else. Areas are the modules in tools/fixtures/
listed in AREAS; each exposes FIXTURES = {relative path: fn() -> (tensors, metadata)}. Later
issues add a module and one line here.

--check: tensors listed in a fixture's "exact" metadata, integer and boolean tensors must match
bitwise; other floating-point tensors within rtol 1e-5 of their max abs value for float32
(1e-12 for float64), because PyTorch's CPU kernels may pick another code path on another
machine. For the same reason the FPS picks of a fixture whose committed margin is below
FPS_ORDER_MARGIN must be the committed set, in any order (the per-sample tensors are compared
after reordering), and fps_margin within 1e-5. Exit status 1 on any drift, missing or extra tensor.
"""
import argparse
import importlib
import os
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import st_io  # noqa: E402

AREAS = ["nn", "backbone", "pooling", "heads", "encoder_e2e", "diffusion"]
DATA_DIR = os.path.join(os.path.dirname(HERE), "tests", "data")


def _load_area(area):
    return importlib.import_module("fixtures." + area).FIXTURES


def generate(out_dir, areas):
    import torch
    torch.set_num_threads(1)  # one reduction order on every machine where possible
    written = []
    for area in areas:
        for rel, fn in _load_area(area).items():
            tensors, meta = fn()
            meta = dict(meta)
            meta.setdefault("generator", "tools/gen_fixtures.py")
            meta.setdefault("torch", torch.__version__)
            path = os.path.join(out_dir, rel)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            st_io.save(path, tensors, meta)
            written.append(rel)
    return written


# Below this FPS margin (the smallest relative gap between a pick and its runner-up) the order
# of near-tied picks follows the last ulp of torch's float32 convolutions, which differ between
# CPU kernels (AVX2, AVX-512): the selected set must match, its order may not.
FPS_ORDER_MARGIN = 1e-4
# Per-sample tensors of the encoder fixtures and their sample axis (reordered with the picks).
PER_SAMPLE = {"nerf": 0, "point_features": 0, "attention": 1}


def _align_near_tied_fps(new, old, problems, rel):
    """Where the committed FPS margin is a near-tie and the fresh picks are the committed set in
    another order, reorders the fresh per-sample tensors to the committed order (in place)."""
    if "fps_indices" not in new or "fps_margin" not in old:
        return set()
    a, b = new["fps_indices"], old["fps_indices"]
    if a.tobytes() == b.tobytes() or float(old["fps_margin"][0]) >= FPS_ORDER_MARGIN:
        return set()
    if a.shape != b.shape or sorted(a.tolist()) != sorted(b.tolist()):
        problems.append(f"{rel}:fps_indices: not the committed set")
        return {"fps_indices"}
    where = {int(v): i for i, v in enumerate(a.tolist())}
    perm = np.array([where[int(v)] for v in b.tolist()])
    for name, axis in PER_SAMPLE.items():
        if name in new:
            new[name] = np.take(new[name], perm, axis=axis)
    return {"fps_indices"}


def _compare(rel, fresh_path, committed_path):
    problems = []
    if not os.path.exists(committed_path):
        return [f"{rel}: not committed"]
    new, new_meta = st_io.load(fresh_path)
    old, old_meta = st_io.load(committed_path)
    exact = set(filter(None, new_meta.get("exact", "").split(",")))
    if set(new) != set(old):
        problems.append(f"{rel}: tensor names differ: {sorted(set(new) ^ set(old))}")
    checked = _align_near_tied_fps(new, old, problems, rel)
    for name in sorted(set(new) & set(old) - checked):
        a, b = new[name], old[name]
        if a.shape != b.shape or a.dtype != b.dtype:
            problems.append(f"{rel}:{name}: {b.dtype}{list(b.shape)} -> {a.dtype}{list(a.shape)}")
            continue
        if name in exact or not np.issubdtype(a.dtype, np.floating):
            if a.tobytes() != b.tobytes():
                problems.append(f"{rel}:{name}: not bitwise identical")
            continue
        rtol = 1e-12 if a.dtype == np.float64 else 1e-5
        scale = max(float(np.max(np.abs(b))) if b.size else 0.0, 1e-30)
        if name == "fps_margin":  # a relative gap of float32 distances: absolute, float32-level
            rtol, scale = 1e-5, 1.0
        err = float(np.max(np.abs(a.astype(np.float64) - b.astype(np.float64)))) if a.size else 0.0
        if err > rtol * scale:
            problems.append(f"{rel}:{name}: drift {err:.3g} > {rtol:g} x {scale:.3g}")
    return problems


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="compare against the committed fixtures")
    ap.add_argument("--area", action="append", choices=AREAS, help="limit to an area (repeatable)")
    ap.add_argument("--out", default=DATA_DIR, help="output root (default: tests/data)")
    args = ap.parse_args()
    areas = args.area or AREAS
    if not args.check:
        for rel in generate(args.out, areas):
            print("wrote", os.path.join(args.out, rel))
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        problems = []
        for rel in generate(tmp, areas):
            problems += _compare(rel, os.path.join(tmp, rel), os.path.join(args.out, rel))
    for p in problems:
        print("DRIFT", p)
    print("fixtures:", "OK" if not problems else f"{len(problems)} problem(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
