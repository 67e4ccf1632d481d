#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""The README's strip of one simulated episode (tools/make_pictures.sh runs this):

    /usr/bin/python3 tools/docs/sim_strip.py FRAMES_DIR OUT.png [--every K]

FRAMES_DIR holds what `adapt3r-sim replay --png` wrote (agentview_NNNN.png,
robot0_eye_in_hand_NNNN.png); the strip shows every K-th step (and the last), agentview on top,
the eye-in-hand camera below, enlarged 2x with nearest pixels. Needs python3-pil.
"""
import argparse
import os

import numpy as np
from PIL import Image


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("frames")
    ap.add_argument("out")
    ap.add_argument("--every", type=int, default=3)
    a = ap.parse_args()
    n = len([f for f in os.listdir(a.frames) if f.startswith("agentview_")])
    steps = sorted(set(list(range(0, n, a.every)) + [n - 1]))
    rows = []
    for cam in ("agentview", "robot0_eye_in_hand"):
        tiles = [np.asarray(Image.open(os.path.join(a.frames, f"{cam}_{t:04d}.png"))) for t in steps]
        gap = np.full((tiles[0].shape[0], 3, 3), 255, np.uint8)
        rows.append(np.concatenate(sum(([t, gap] for t in tiles), [])[:-1], axis=1))
    sep = np.full((3, rows[0].shape[1], 3), 255, np.uint8)
    strip = np.concatenate([rows[0], sep, rows[1]], axis=0)
    Image.fromarray(strip).resize((strip.shape[1] * 2, strip.shape[0] * 2), Image.NEAREST).save(a.out)
    print(f"wrote {a.out}: steps {steps} of {n}")


if __name__ == "__main__":
    main()
