#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""The README's pictures, from the project's own code (tools/make_pictures.sh runs this):

    PYTHONPATH=<build>/python /usr/bin/python3 tools/docs/pictures.py MODEL OBS OUT_DIR

Writes OUT_DIR/attention.png (every camera's attention picture from Policy.save_pictures, side by
side, enlarged 3x with nearest pixels) and OUT_DIR/cloud.png (the kept cloud of the PLY that
save_pictures writes, in the hand frame, seen along two axes with matplotlib: the points in their
pixel's colour, the FPS-selected ones coloured by attention rank as in the camera pictures).
Needs python3-matplotlib and python3-pil.
"""
import os
import sys
import tempfile

import numpy as np
from PIL import Image

import adapt3r


def read_ply(path):
    with open(path) as f:
        lines = f.read().splitlines()
    end = lines.index("end_header")
    props = [l.split()[-1] for l in lines[:end] if l.startswith("property")]
    rows = np.array([[float(x) for x in l.split()] for l in lines[end + 1:]])
    return {p: rows[:, i] for i, p in enumerate(props)}


def main():
    if len(sys.argv) != 4:
        print(__doc__, file=sys.stderr)
        return 2
    model, obs_path, out = sys.argv[1:]
    os.makedirs(out, exist_ok=True)
    policy = adapt3r.Policy.load(model)
    obs = adapt3r.load_observation(obs_path, policy)
    with tempfile.TemporaryDirectory() as tmp:
        files = policy.save_pictures(obs, ply=os.path.join(tmp, "cloud.ply"), png=os.path.join(tmp, "attention.png"))
        cams = [np.asarray(Image.open(f)) for f in files[1:]]
        ply = read_ply(files[0])
    gap = np.full((cams[0].shape[0], 4, 3), 255, np.uint8)
    strip = np.concatenate(sum(([c, gap] for c in cams), [])[:-1], axis=1)
    Image.fromarray(strip).resize((strip.shape[1] * 3, strip.shape[0] * 3), Image.NEAREST).save(
        os.path.join(out, "attention.png"))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import colormaps
    xyz = np.stack([ply["x"], ply["y"], ply["z"]], 1)
    rgb = np.stack([ply["red"], ply["green"], ply["blue"]], 1) / 255.0
    sel = ply["selected"] > 0
    rank = np.argsort(np.argsort(ply["attention"][sel])) / max(sel.sum() - 1, 1)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6), dpi=100)
    for ax, (i, j, what) in zip(axes, [(0, 1, "seen along the hand's z axis"), (0, 2, "seen along its y axis")]):
        ax.scatter(xyz[~sel, i], xyz[~sel, j], c=rgb[~sel], s=3, linewidths=0)
        order = np.argsort(rank)
        ax.scatter(xyz[sel][order, i], xyz[sel][order, j], c=colormaps["viridis"](rank[order]), s=12, linewidths=0)
        ax.set_xlabel("xyz"[i] + "_hand (m)")
        ax.set_ylabel("xyz"[j] + "_hand (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(what, fontsize=9)
    fig.suptitle(f"kept cloud in the hand frame: {len(xyz)} points in their pixel's colour; the {int(sel.sum())} "
                 "FPS-selected ones by attention rank (viridis)", fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "cloud.png"))
    print(f"wrote {os.path.join(out, 'attention.png')} and {os.path.join(out, 'cloud.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
