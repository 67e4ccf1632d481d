#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Generates tests/data/geometry/geometry_fixture.safetensors: the geometry core's parity oracle.

Independent of the C++ code: numpy float16/float32 arithmetic, cross-checked against PyTorch CPU
where PyTorch can run the operation (the depth division, the fp16 casts, F.interpolate, sin/cos).

Contents (reference semantics from encoder.md 1.3, 2.1-2.4 and corrections 1, 2 and 6):
  depth_mm        u16 [2,128,128]  synthetic millimetre depth (0, 1..20 mm, table range, far)
  K               f32 [2,3,3]      intrinsics (cx = cy = 64, integer pixel indices)
  E               f32 [2,4,4]      T_world_camera
  cam16           f16 [2,32,128,3] camera-frame points of rows 0..31 (fp32 subtract, multiply,
                                   divide, then fp16)
  world16         f16 [2,128,128,3] world points: fp16 pose, fp32 accumulation
                                   ((x*E0 + y*E1) + z*E2) + E3, one fp16 rounding
  hand_T          f32 [4,4]        a T_hand_world
  hand_in         f32 [1024,3]     world points (from world16)
  hand_out        f32 [1024,3]     ((x*m0 + y*m1) + z*m2) + m3 per row, fp32, no FMA
  u8_cpu, u8_gpu  f32 [256]        u8 / 255 (true division) and u8 * fp32(1/255)
  u16_probe       u16 [2048]       probe values; u16_cpu / u16_gpu f32 [2048] their conversions
  resize/<rule>/<in>_<out>  i64 [out]  source indices F.interpolate picks
  fourier_p       f32 [64,3]; fourier_ref f32 [64,60]  PyTorch CPU sin/cos, reference layout L=10
Metadata: value counts and the number of values where the double-rounding rule differs from a
single exact rounding, and where the CPU and GPU divisions differ over all u16 / u8 values.

Run with Debian's python (torch installed): /usr/bin/python3 tools/fixtures_geometry.py
"""
import math
import os
import sys

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import st_io  # noqa: E402

f32 = np.float32
H = W = 128


def rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def pose(rng, scale):
    T = np.eye(4)
    T[:3, :3] = rotation(rng)
    T[:3, 3] = rng.uniform(-scale, scale, size=3)
    return T.astype(f32)


def synthetic_depth(rng):
    d = rng.integers(300, 3000, size=(2, H, W)).astype(np.uint16)
    flat = d.reshape(-1)
    n = flat.size
    idx = rng.permutation(n)
    flat[idx[:800]] = 0                                            # no reading
    flat[idx[800:1600]] = rng.integers(1, 21, size=800)            # fp16 subnormal X/Y
    flat[idx[1600:2000]] = rng.integers(20000, 65536, size=400)    # far, large fp16 spacing
    return d


def camera_points(depth_m, K):
    """fp32 ((u - cx) * d) / fx, ((v - cy) * d) / fy, d, each rounded to fp16 (encoder.md 2.2)."""
    fx, cx, fy, cy = f32(K[0, 0]), f32(K[0, 2]), f32(K[1, 1]), f32(K[1, 2])
    u = np.arange(W, dtype=f32)[None, :]
    v = np.arange(H, dtype=f32)[:, None]
    X = ((u - cx) * depth_m) / fx
    Y = ((v - cy) * depth_m) / fy
    assert X.dtype == f32 and Y.dtype == f32
    return np.stack([X, Y, depth_m], axis=-1).astype(np.float16)


def world_points(cam16, E):
    """fp16 pose, fp32 accumulation in the order d = 0..3, one fp16 rounding (correction 2)."""
    E16 = E.astype(np.float16).astype(f32)
    p = cam16.astype(f32)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    rows = [((x * E16[i, 0] + y * E16[i, 1]) + z * E16[i, 2]) + E16[i, 3] for i in range(3)]
    acc = np.stack(rows, axis=-1)
    assert acc.dtype == f32
    # The same sum in float64 (exact here: four products of 11-bit significands) rounded once,
    # straight from float64 to float16, to count where the fp32-accumulate rule differs.
    x64, y64, z64, E64 = x.astype(np.float64), y.astype(np.float64), z.astype(np.float64), E16.astype(np.float64)
    exact = np.stack([((x64 * E64[i, 0] + y64 * E64[i, 1]) + z64 * E64[i, 2]) + E64[i, 3]
                      for i in range(3)], -1)
    assert exact.dtype == np.float64
    return acc.astype(np.float16), exact.astype(np.float16)


def torch_resize_indices(n_in, n_out, mode):
    src = torch.arange(n_in, dtype=torch.float32).reshape(1, 1, 1, n_in)
    out = F.interpolate(src, size=(1, n_out), mode=mode)
    return out.reshape(-1).numpy().astype(np.int64)


def main():
    rng = np.random.default_rng(20261213)
    tensors, meta = {}, {}

    depth_mm = synthetic_depth(rng)
    depth_m = depth_mm.astype(f32) / f32(1000)
    torch_depth = (torch.from_numpy(depth_mm.astype(np.int32)).float() / 1000).numpy()
    assert np.array_equal(depth_m.view(np.uint32), torch_depth.view(np.uint32)), "CPU division"

    fovs = [45.0, 75.0]
    K = np.zeros((2, 3, 3), dtype=f32)
    for c, fov in enumerate(fovs):
        f = 0.5 * H / math.tan(fov * math.pi / 360)
        K[c] = np.array([[f, 0, W / 2], [0, f, H / 2], [0, 0, 1]], dtype=f32)
    E = np.stack([pose(rng, 1.5), pose(rng, 0.8)])

    cam16 = np.stack([camera_points(depth_m[c], K[c]) for c in range(2)])
    torch_cam = torch.from_numpy(np.stack([camera_points(depth_m[c], K[c]).astype(f32)
                                           for c in range(2)])).half().numpy()
    assert np.array_equal(cam16.view(np.uint16), torch_cam.view(np.uint16)), "fp16 cast"
    world = [world_points(cam16[c], E[c]) for c in range(2)]
    world16 = np.stack([w[0] for w in world])
    single = np.stack([w[1] for w in world])
    double_rounding = int(np.count_nonzero(world16.view(np.uint16) != single.view(np.uint16)))
    stored = cam16[:, :32]
    subnormal = int(np.count_nonzero((np.abs(stored.astype(f32)) < 6.103515625e-05) & (stored != 0)))

    tensors["depth_mm"] = depth_mm
    tensors["K"] = K
    tensors["E"] = E
    tensors["cam16"] = np.ascontiguousarray(cam16[:, :32])
    tensors["world16"] = world16
    meta["world16_values"] = str(world16.size)
    meta["cam16_values"] = str(tensors["cam16"].size)
    meta["world16_double_rounding_differences"] = str(double_rounding)
    meta["cam16_subnormal_values"] = str(subnormal)

    hand_T = pose(rng, 1.0)
    sel = rng.choice(2 * H * W, size=1024, replace=False)
    hand_in = world16.reshape(-1, 3)[sel].astype(f32)
    x, y, z = hand_in[:, 0], hand_in[:, 1], hand_in[:, 2]
    hand_out = np.stack([((x * hand_T[i, 0] + y * hand_T[i, 1]) + z * hand_T[i, 2]) + hand_T[i, 3]
                         for i in range(3)], -1)
    assert hand_out.dtype == f32
    tensors["hand_T"] = hand_T
    tensors["hand_in"] = hand_in
    tensors["hand_out"] = hand_out

    u8 = np.arange(256, dtype=f32)
    u8_cpu = u8 / f32(255)
    u8_gpu = u8 * (f32(1) / f32(255))
    assert np.array_equal(u8_cpu, (torch.arange(256).float() / 255.0).numpy()), "u8 CPU division"
    u16 = np.arange(65536, dtype=f32)
    u16_cpu_all = u16 / f32(1000)
    u16_gpu_all = u16 * (f32(1) / f32(1000))
    assert np.array_equal(u16_cpu_all, (torch.arange(65536).float() / 1000).numpy()), "u16 CPU"
    probe = np.sort(np.concatenate([np.arange(0, 1024), rng.choice(np.arange(1024, 65536), 1024,
                                                                     replace=False)])).astype(np.uint16)
    tensors["u8_cpu"] = u8_cpu
    tensors["u8_gpu"] = u8_gpu
    tensors["u16_probe"] = probe
    tensors["u16_cpu"] = u16_cpu_all[probe]
    tensors["u16_gpu"] = u16_gpu_all[probe]
    meta["u8_division_differences"] = str(int(np.count_nonzero(u8_cpu != u8_gpu)))
    meta["u16_division_differences"] = str(int(np.count_nonzero(u16_cpu_all != u16_gpu_all)))

    pairs = [(128, 32), (128, 128), (64, 128), (100, 37), (37, 100), (480, 128), (720, 96), (7, 3),
             (129, 32), (1000, 333)]
    for n_in, n_out in pairs:
        tensors[f"resize/floor/{n_in}_{n_out}"] = torch_resize_indices(n_in, n_out, "nearest")
        tensors[f"resize/centred/{n_in}_{n_out}"] = torch_resize_indices(n_in, n_out, "nearest-exact")
    meta["resize_pairs"] = ",".join(f"{a}_{b}" for a, b in pairs)

    p = rng.uniform(-1, 1, size=(64, 3)).astype(f32)
    p[0] = hand_T[:3, 3]  # a masked point's location in the hand frame is t_inv: keep one such
    pt = torch.from_numpy(p)
    freqs = torch.pow(2, torch.linspace(0, 9, 10))
    a = pt[..., None] * freqs                               # [64, 3, 10]
    emb = torch.cat([a.sin(), a.cos()], dim=-1).reshape(64, 60)  # per axis [sin x 10, cos x 10]
    tensors["fourier_p"] = p
    tensors["fourier_ref"] = emb.numpy().astype(f32)

    # argv[1]: another output folder (the test command regenerates there and compares).
    out_dir = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "data", "geometry")
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, "geometry_fixture.safetensors")
    meta["generator"] = "tools/fixtures_geometry.py"
    meta["torch"] = torch.__version__
    meta["numpy"] = np.__version__
    st_io.save(path, tensors, meta)
    print(f"wrote {path} ({os.path.getsize(path)} bytes)")
    for k in sorted(meta):
        print(f"  {k} = {meta[k]}")


if __name__ == "__main__":
    main()
