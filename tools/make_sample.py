#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Renders the bundled sample observation: data/sample/observation.safetensors.

A synthetic tabletop (numpy ray casting, no simulator): a checkered table top partly outside the
KITCHEN crop box, a floor and a back wall outside it, four textured objects, two cameras of
128x128 (agentview and eye-in-hand), depth in uint16 millimetres truncated as the reference's
wrapper does (astype(uint16) of metres x 1000), with pixels without a reading (a glossy object
and a speckle of dropouts). The observation format is include/adapt3r/observation/observation.hpp.

The metadata also carries the expected pipeline summary, computed here independently of the C++
code with numpy (fp16 deprojection emulated as encoder.md 2.2-2.3 prescribes, nearest resize 4i,
strict crops, pinned fp32 hand transform), which tests/observation checks end to end.

Run: /usr/bin/python3 tools/make_sample.py   (numpy only)
"""
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import st_io  # noqa: E402

f32 = np.float32
H = W = 128
KITCHEN_LO = np.array([-0.5, -0.6, 0.0], dtype=f32)   # encoder.md 4.1, tight KITCHEN box
KITCHEN_HI = np.array([0.5, 0.6, 2.0], dtype=f32)
HAND_LO = np.array([-1.0, -1.0, 0.0], dtype=f32)
HAND_HI = np.array([1.0, 1.0, 1.0], dtype=f32)
TABLE_Z = 0.02


def look_at(eye, target, up=(0.0, 0.0, 1.0)):
    """T_world_camera with OpenCV axes (x right, y down, z forward)."""
    eye, target, up = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def intrinsics(fovy_deg):
    f = 0.5 * H / math.tan(fovy_deg * math.pi / 360)   # the LIBERO wrapper's formula
    return np.array([[f, 0, W / 2], [0, f, H / 2], [0, 0, 1]])


def checker(p, size, a, b):
    k = (np.floor(p[:, 0] / size) + np.floor(p[:, 1] / size)).astype(np.int64) & 1
    return np.where(k[:, None] == 1, np.asarray(a, float), np.asarray(b, float))


def render(K, T_wc):
    """Returns (rgb uint8 [H,W,3], depth metres float64 [H,W], no_reading bool [H,W])."""
    np.seterr(invalid="ignore", divide="ignore")   # rays parallel to a plane: inf/NaN, never hits
    v, u = np.meshgrid(np.arange(H, dtype=np.float64), np.arange(W, dtype=np.float64), indexing="ij")
    d_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1).reshape(-1, 3)
    d = d_cam @ T_wc[:3, :3].T            # world direction with camera z = 1: t is z-depth
    o = T_wc[:3, 3]
    n = d.shape[0]
    best_t = np.full(n, np.inf)
    colour = np.zeros((n, 3))
    normal = np.zeros((n, 3))
    glossy = np.zeros(n, dtype=bool)

    def take(t, hit, col, nrm, gloss=False):
        sel = hit & (t > 1e-6) & (t < best_t)
        best_t[sel] = t[sel]
        colour[sel] = col[sel] if np.ndim(col) == 2 else col
        normal[sel] = nrm[sel] if np.ndim(nrm) == 2 else nrm
        glossy[sel] = gloss

    def plane(axis, value, bounds, col_fn, nrm):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (value - o[axis]) / d[:, axis]
        p = o + t[:, None] * d
        hit = np.ones(n, dtype=bool)
        for ax, (lo, hi) in bounds.items():
            hit &= (p[:, ax] > lo) & (p[:, ax] < hi)
        take(t, hit, col_fn(p), np.asarray(nrm, float))

    def box(lo, hi, col_fn, gloss=False):
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (lo - o) / d, (hi - o) / d
        tmin, tmax = np.minimum(t1, t2), np.maximum(t1, t2)
        t_near, t_far = tmin.max(1), tmax.min(1)
        hit = (t_near <= t_far) & (t_near > 0)
        p = o + t_near[:, None] * d
        axis = tmin.argmax(1)
        nrm = np.zeros((n, 3))
        nrm[np.arange(n), axis] = -np.sign(d[np.arange(n), axis])
        take(t_near, hit, col_fn(p), nrm, gloss)

    def sphere(c, r, col_fn):
        c = np.asarray(c, float)
        oc = o - c
        a = (d * d).sum(1)
        b = 2 * (d @ oc)
        disc = b * b - 4 * a * (oc @ oc - r * r)
        hit = disc >= 0
        t = (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a)
        p = o + t[:, None] * d
        take(t, hit, col_fn(p), (p - c) / r)

    plane(2, -0.75, {}, lambda p: checker(p, 0.5, (90, 80, 70), (60, 55, 50)), (0, 0, 1))          # floor
    plane(0, -1.3, {}, lambda p: np.tile([150.0, 160, 175], (n, 1)), (1, 0, 0))                       # wall
    plane(2, TABLE_Z, {0: (-0.75, 0.75), 1: (-0.9, 0.9)},
          lambda p: checker(p, 0.1, (205, 185, 150), (170, 140, 105)), (0, 0, 1))                    # table
    stripes = lambda base: (lambda p: np.asarray(base, float) * (0.75 + 0.25 * (np.sin(p[:, 2] * 120) > 0))[:, None])
    box((0.05, 0.08, TABLE_Z), (0.15, 0.18, TABLE_Z + 0.10), stripes((200, 40, 40)))                 # red block
    box((-0.22, -0.12, TABLE_Z), (-0.12, 0.02, TABLE_Z + 0.06), stripes((40, 70, 200)))              # blue block
    box((0.25, -0.30, TABLE_Z), (0.33, -0.22, TABLE_Z + 0.16), lambda p: np.tile([230.0, 230, 240], (n, 1)),
        gloss=True)                                                                                   # glossy: no depth
    sphere((-0.05, -0.28, TABLE_Z + 0.05), 0.05, lambda p: checker(p * 4, 0.1, (40, 170, 60), (230, 220, 40)))

    light = np.array([0.4, 0.3, 1.0])
    light /= np.linalg.norm(light)
    shade = 0.35 + 0.65 * np.clip(normal @ light, 0, 1)
    rgb = np.clip(colour * shade[:, None], 0, 255).astype(np.uint8).reshape(H, W, 3)
    depth = np.where(np.isfinite(best_t), best_t, 0.0).reshape(H, W)
    return rgb, depth, glossy.reshape(H, W)


def expected_summary(depth_mm, K, E, hand_inv):
    """Numpy version of the pipeline the example runs (reference fp16 path, floor resize)."""
    out = {}
    world32 = []
    valid32 = []
    for c in range(depth_mm.shape[0]):
        d = depth_mm[c].astype(f32) / f32(1000)
        u = np.arange(W, dtype=f32)[None, :]
        v = np.arange(H, dtype=f32)[:, None]
        fx, cx, fy, cy = f32(K[c, 0, 0]), f32(K[c, 0, 2]), f32(K[c, 1, 1]), f32(K[c, 1, 2])
        p = np.stack([((u - cx) * d) / fx, ((v - cy) * d) / fy, d], -1).astype(np.float16).astype(f32)
        E16 = E[c].astype(np.float16).astype(f32)
        w = np.stack([(((p[..., 0] * E16[i, 0] + p[..., 1] * E16[i, 1]) + p[..., 2] * E16[i, 2]) + E16[i, 3])
                      for i in range(3)], -1).astype(np.float16).astype(f32)
        world32.append(w[::4, ::4].reshape(-1, 3))
        valid32.append(depth_mm[c][::4, ::4].reshape(-1) > 0)
        out[f"expected_valid_pixels_cam{c}"] = int(np.count_nonzero(depth_mm[c]))
    P = np.concatenate(world32)
    in_world = np.all((P > KITCHEN_LO) & (P < KITCHEN_HI), axis=1)
    x, y, z = P[:, 0], P[:, 1], P[:, 2]
    Q = np.stack([((x * hand_inv[i, 0] + y * hand_inv[i, 1]) + z * hand_inv[i, 2]) + hand_inv[i, 3]
                  for i in range(3)], -1)
    in_hand = np.all((Q > HAND_LO) & (Q < HAND_HI), axis=1)
    keep = in_world & in_hand
    out["expected_points_32"] = int(P.shape[0])
    out["expected_valid_32"] = int(np.count_nonzero(np.concatenate(valid32)))
    out["expected_kept_world_box"] = int(np.count_nonzero(in_world))
    out["expected_kept_hand_box"] = int(np.count_nonzero(in_hand))
    out["expected_kept_both"] = int(np.count_nonzero(keep))
    lo, hi = P[keep].min(0), P[keep].max(0)
    out["expected_kept_world_min"] = ",".join(repr(float(a)) for a in lo)
    out["expected_kept_world_max"] = ",".join(repr(float(a)) for a in hi)
    return out


def main():
    rng = np.random.default_rng(7)
    # The gripper points down and tilts 40 degrees towards -x, so its z = 0 plane cuts the table:
    # the hand box removes the table's +x strip (behind the fingers) as well as the space above.
    a = math.radians(40.0)
    down = np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])                    # z_hand = -z_world
    tilt = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    T_world_hand = np.eye(4)
    T_world_hand[:3, :3] = down @ tilt
    T_world_hand[:3, 3] = [0.02, -0.02, 0.25]
    T_hand_camera = np.eye(4)                          # wrist camera: hand axes, 6 cm behind the tip
    T_hand_camera[:3, 3] = [0.0, 0.05, -0.06]
    cams = [("agentview", look_at((0.95, 0.0, 0.75), (-0.05, 0.0, 0.05)), intrinsics(45.0)),
            ("robot0_eye_in_hand", T_world_hand @ T_hand_camera, intrinsics(75.0))]
    rgb = np.zeros((2, H, W, 3), np.uint8)
    depth_mm = np.zeros((2, H, W), np.uint16)
    for c, (_, T, K) in enumerate(cams):
        img, depth_m, glossy = render(K, T)
        mm = (depth_m * 1000).astype(np.uint16)      # truncation, as the reference wrapper
        mm[glossy] = 0                                # no return from the glossy object
        mm[rng.random((H, W)) < 0.02] = 0             # sensor dropouts
        rgb[c], depth_mm[c] = img, mm
    K = np.stack([c[2] for c in cams]).astype(f32)
    E = np.stack([c[1] for c in cams]).astype(f32)
    hand_inv = np.linalg.inv(T_world_hand).astype(f32)   # float64 inverse, then cast (encoder.md 1.1)
    tensors = {
        "rgb": rgb,
        "depth": depth_mm,
        "intrinsics": K,
        "extrinsics": E,
        "hand_mat_inv": hand_inv,
        "robot0_eef_pos": T_world_hand[:3, 3].astype(f32),
        "robot0_gripper_qpos": np.array([0.038, -0.038], dtype=f32),
        "task_emb": rng.normal(size=512).astype(f32),   # synthetic stand-in for a CLIP embedding
        "task_id": np.array([0], dtype=np.int64),        # a KITCHEN row in libero_90's order
    }
    meta = {
        "description": "adapt3r synthetic tabletop sample (tools/make_sample.py)",
        "cameras": ",".join(c[0] for c in cams),
        "world_box_lo": ",".join(repr(float(a)) for a in KITCHEN_LO),
        "world_box_hi": ",".join(repr(float(a)) for a in KITCHEN_HI),
        "task_emb_note": "random normal vector, not a real CLIP text embedding",
    }
    meta.update({k: str(v) for k, v in expected_summary(depth_mm, K, E, hand_inv).items()})
    # argv[1]: another output folder (the test command regenerates there and compares).
    out_dir = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "sample")
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, "observation.safetensors")
    st_io.save(path, tensors, meta)
    print(f"wrote {os.path.normpath(path)} ({os.path.getsize(path)} bytes)")
    for k in sorted(meta):
        print(f"  {k} = {meta[k]}")


if __name__ == "__main__":
    main()
