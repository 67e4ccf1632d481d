#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""End to end, from authors'-format checkpoints to actions: for each configuration below, build a
seeded authors'-format policy (tools/reference/authors_format.py), torch.save it as a .pth
checkpoint, export it with tools/export_checkpoint.py (the CLI), run the C++ `adapt3r-run` on a
rendered observation, and compare its action chunk and z with PyTorch
(tools/reference/reference_encoder.py + the authors' head modules + the normalizer, numpy float32).

  /usr/bin/python3 tests/policy/test_policy_e2e.py PATH/TO/adapt3r-run [--keep DIR]

Every case also runs on 2 threads, whose actions and z must equal the 1-thread run's bit for bit.
Tolerances (relative to the max |value|): actions and z 1e-5 (Diffusion Policy actions 1e-4 after
10 DDIM steps). Absolute 6-D actions also: actions_out and action_agg at the actions' tolerance,
their rotations within 1e-4 rad of the reference's (a row with a short 6-D vector amplifies
the rows' rounding) and within 1e-5 rad of the reference conversion of the C++'s own rows. FPS runs free; if its indices differ from the reference's (a near-tie within float
rounding decided the other way), the case is re-run with the reference's indices injected through
the observation, and the table says so. Exit status 1 on any failure.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TOOLS = os.path.join(ROOT, "tools")
sys.path.insert(0, TOOLS)

from fixtures import encoder_e2e as e2e  # noqa: E402
from fixtures.backbone import _randomize as randomize_cnn  # noqa: E402
from fixtures.common import generator  # noqa: E402
from reference import authors_format as af  # noqa: E402
from reference import authors_policy  # noqa: E402
from reference import reference_encoder as ref  # noqa: E402
from reference import rotation  # noqa: E402
from reference import sensor_frame as sensor_ref  # noqa: E402
from reference import st_io  # noqa: E402

LIBERO_ROWS = ["KITCHEN", "LIVING_ROOM", "STUDY"]
# name: algo, task, chunk, resolved_config overrides, scene, task_id, seed, tolerance on actions.
CASES = {
    "act_libero": dict(algo="act", task="libero", chunk=10, over=dict(n_tasks=3), task_id=1,
                       scene=dict(size=128, cameras=2, tilt_deg=40.0, hand_pos=(0.02, -0.02, 0.25), seed=7)),
    "act_mimicgen_pos_ln": dict(
        algo="act", task="mimicgen", chunk=10, task_id=0,
        over=dict(hidden_dim=120, num_points=128, downsample_mode="pos",
                  extractor=dict(hidden_dim=128, num_heads=4, use_layernorm=True, final_norm="layernorm")),
        scene=dict(size=64, cameras=2, tilt_deg=25.0, hand_pos=(-0.06, 0.05, 0.22), seed=11)),
    "baku_libero": dict(algo="baku", task="libero", chunk=15, over=dict(n_tasks=3), task_id=2,
                        scene=dict(size=128, cameras=2, tilt_deg=40.0, hand_pos=(0.02, -0.02, 0.25), seed=7)),
    "baku_mimicgen_none": dict(
        algo="baku", task="mimicgen", chunk=15, task_id=0,
        over=dict(hidden_dim=36, num_points=256, downsample_mode="none", do_hand_crop=False),
        scene=dict(size=64, cameras=1, tilt_deg=30.0, hand_pos=(0.05, 0.0, 0.3), seed=13)),
    "dp_libero_c8": dict(algo="diffusion_policy", task="libero", chunk=8, over=dict(n_tasks=3, down_dims=[32, 64, 128]),
                         task_id=0, scene=dict(size=128, cameras=2, tilt_deg=40.0, hand_pos=(0.02, -0.02, 0.25), seed=7),
                         tol=1e-4),
    "dp_mimicgen_c16_ema": dict(algo="diffusion_policy", task="mimicgen", chunk=16, over=dict(down_dims=[32, 64, 128]),
                                task_id=0, weights="ema",
                                scene=dict(size=64, cameras=2, tilt_deg=25.0, hand_pos=(-0.06, 0.05, 0.22), seed=11),
                                tol=1e-4),
    # configs.md §1, `abs_rot6d` (task=mimicgen algo.abs_action=true): 10-d network rows
    # [pos, rotation_6d, gripper], converted to [pos, axis-angle, gripper] after aggregation.
    "act_mimicgen_abs_rot6d": dict(
        algo="act", task="mimicgen", chunk=10, task_id=0, over=dict(abs_action=True, num_points=256),
        scene=dict(size=64, cameras=2, tilt_deg=25.0, hand_pos=(-0.06, 0.05, 0.22), seed=11)),
    "baku_mimicgen_abs_rot6d": dict(
        algo="baku", task="mimicgen", chunk=15, task_id=0, over=dict(abs_action=True, num_points=256),
        scene=dict(size=64, cameras=2, tilt_deg=30.0, hand_pos=(0.05, 0.0, 0.3), seed=13)),
    # configs.md §5 (three_cam, at half its 96x160) with per-point RGB (§3).
    "act_libero_three_cam_rgb": dict(
        algo="act", task="libero", chunk=10, task_id=0, over=dict(n_tasks=3, do_rgb=True, num_points=256),
        scene=dict(size=(48, 80), cameras=3, tilt_deg=30.0, hand_pos=(0.03, -0.02, 0.26), seed=19)),
    # The same three cameras as real sensors: a D4xx-like colour lens (inverse Brown-Conrady), a
    # Brown-Conrady one and an ideal one, in librealsense's layout (the observation's distortion).
    "act_libero_three_cam_rgb_lens": dict(
        algo="act", task="libero", chunk=10, task_id=0, over=dict(n_tasks=3, do_rgb=True, num_points=256),
        scene=dict(size=(48, 80), cameras=3, tilt_deg=30.0, hand_pos=(0.03, -0.02, 0.26), seed=19),
        lens=dict(models=[2, 4, 0], coeffs=[[0.12, -0.25, 0.001, -0.0008, 0.1], [-0.05, 0.03, 0.0005, 0.0002, 0.0],
                                            [0.0] * 5])),
    # configs.md §2: eecf with delta actions (libero_eecf: only the position turns) and with
    # absolute 6-D actions (abs_rot6d_eecf); the observation carries hand_mat.
    "act_libero_eecf": dict(
        algo="act", task="libero", chunk=10, task_id=1, over=dict(n_tasks=3, eecf=True, num_points=256),
        scene=dict(size=64, cameras=2, tilt_deg=40.0, hand_pos=(0.02, -0.02, 0.25), seed=7)),
    "baku_mimicgen_abs_rot6d_eecf": dict(
        algo="baku", task="mimicgen", chunk=15, task_id=0, over=dict(abs_action=True, eecf=True, num_points=256),
        scene=dict(size=64, cameras=2, tilt_deg=30.0, hand_pos=(0.05, 0.0, 0.3), seed=13)),
    "dp_mimicgen_abs_rot6d_c8": dict(
        algo="diffusion_policy", task="mimicgen", chunk=8, task_id=0,
        over=dict(abs_action=True, num_points=256, down_dims=[32, 64, 128]),
        scene=dict(size=64, cameras=2, tilt_deg=25.0, hand_pos=(-0.06, 0.05, 0.22), seed=11), tol=1e-4),
    # Real sensors in front (camera/sensor_frame.hpp, adapt3r-run --sensor): three D4xx-like
    # cameras at native sizes, 16:9 colour 144x256 with lenses and unaligned depth 120x212 (a wider
    # field of view, 15 mm to the side, u16 at 10 000 units/m as a D405), stretched to the model's
    # non-square 48x80. The frames are pinhole renders from the colour and the depth camera's poses;
    # the lens coefficients are data that both sides apply (registration and deprojection).
    "act_libero_three_cam_sensor_lens": dict(
        algo="act", task="libero", chunk=10, task_id=0, over=dict(n_tasks=3, do_rgb=True, num_points=256),
        scene=dict(size=(48, 80), cameras=3, tilt_deg=30.0, hand_pos=(0.03, -0.02, 0.26), seed=19),
        sensor=dict(color=(144, 256), depth=(120, 212), depth_fovy_scale=1.3, units=10000.0,
                    T_color_depth=((0.9998, -0.0175, 0.0, 0.015), (0.0175, 0.9998, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0)),
                    color_lens=dict(models=[2, 4, 0], coeffs=[[0.12, -0.25, 0.001, -0.0008, 0.1],
                                                              [-0.05, 0.03, 0.0005, 0.0002, 0.0], [0.0] * 5]),
                    depth_lens=dict(models=[4, 0, 4], coeffs=[[0.01, -0.005, 0.0, 0.0, 0.0], [0.0] * 5,
                                                              [-0.01, 0.002, 0.0001, 0.0, 0.0]]))),
    # configs.md §4: the other backbones. libero_resnet50 / the authors' Bottleneck "resnet18"
    # (torchvision's own ResNet, random float32 weights, ImageNet normalisation) and CLIP RN101
    # (the RN50 computation; the checkpoint's 23-block layer3 and 512-wide attnpool are dropped).
    "act_libero_resnet50": dict(
        algo="act", task="libero", chunk=10, task_id=1, over=dict(n_tasks=3, backbone_type="resnet50", num_points=256),
        scene=dict(size=64, cameras=2, tilt_deg=40.0, hand_pos=(0.02, -0.02, 0.25), seed=7)),
    "baku_mimicgen_resnet18": dict(
        algo="baku", task="mimicgen", chunk=15, task_id=0, over=dict(backbone_type="resnet18", num_points=256),
        scene=dict(size=(48, 80), cameras=2, tilt_deg=30.0, hand_pos=(0.05, 0.0, 0.3), seed=13)),
    "dp_libero_rn101_c8": dict(
        algo="diffusion_policy", task="libero", chunk=8, task_id=2,
        over=dict(n_tasks=3, clip_model="RN101", num_points=256, down_dims=[32, 64, 128]),
        scene=dict(size=64, cameras=2, tilt_deg=40.0, hand_pos=(0.02, -0.02, 0.25), seed=7), tol=1e-4),
}


def build_checkpoint(name, c, seed):
    config = af.resolved_config(c["algo"], c["task"], chunk_size=c["chunk"], **dict(c["over"]))
    size, n_cam = c["scene"]["size"], c["scene"]["cameras"]
    h, w = size if isinstance(size, tuple) else (size, size)
    obs = config["task"]["shape_meta"]["observation"]
    obs["rgb"] = {f"{n}_image": [3, h, w] for n in e2e.CAMERA_NAMES[:n_cam]}
    obs["depth"] = {f"{n}_depth": [1, h, w] for n in e2e.CAMERA_NAMES[:n_cam]}
    config["task"]["img_height"], config["task"]["img_width"] = h, w
    if c["task"] == "libero":
        config["task"]["_box_rows"] = LIBERO_ROWS
        config["task"]["n_tasks"] = len(LIBERO_ROWS)
    torch.manual_seed(seed)
    policy = af.randomize_(af.Policy(config), seed)
    g = generator(seed)
    # CLIP convs are fp16 values (the released weights); the authors' ResNets are random float32.
    randomize_cnn(policy.encoder.backbone, g, fp16_values=c["over"].get("backbone_type", "clip") == "clip")
    randomize_cnn(policy.encoder.feature_pyramid, g)
    policy.eval()
    stats = af.norm_stats(config, seed)
    ema = af.ema_state(policy, seed=seed) if c.get("weights") == "ema" else None
    return config, policy, stats, af.checkpoint(config, policy, stats, ema)


def sensor_frames(c):
    """Native frames of c["sensor"] and, through tools/reference/sensor_frame.py (numpy, written
    from the helper's specification), the model input they make: (sensor.* tensors, model
    input tensors, T_world_color [n, 4, 4], T_world_hand, rng)."""
    sc, sn = c["scene"], c["sensor"]
    rng = np.random.default_rng(sc["seed"])
    cams, T_world_hand = e2e.scene_cameras(sc["cameras"], sc["tilt_deg"], sc["hand_pos"])
    (Hc, Wc), (Hd, Wd), (H, W) = sn["color"], sn["depth"], sc["size"]
    T_color_depth = np.eye(4)
    T_color_depth[:3] = np.asarray(sn["T_color_depth"])
    T_color_depth = T_color_depth.astype(np.float32).astype(np.float64)   # the file holds float32
    n = len(cams)
    color = np.zeros((n, Hc, Wc, 3), np.uint8)
    depth = np.zeros((n, Hd, Wd), np.uint16)
    Kc, Kd = np.zeros((n, 3, 3), np.float32), np.zeros((n, 3, 3), np.float32)
    for i, (T_world_color, fovy) in enumerate(cams):
        img, _, _, K = e2e.render(e2e.ms.intrinsics, fovy, T_world_color, Hc, Wc)
        _, depth_m, glossy, K2 = e2e.render(e2e.ms.intrinsics, min(fovy * sn["depth_fovy_scale"], 100.0),
                                            T_world_color @ np.linalg.inv(T_color_depth), Hd, Wd)
        raw = (depth_m * sn["units"]).astype(np.uint16)
        raw[glossy] = 0
        raw[rng.random(raw.shape) < 0.02] = 0
        color[i], depth[i], Kc[i], Kd[i] = img, raw, K, K2
    lc = np.asarray(sn["color_lens"]["coeffs"], np.float32)
    ld = np.asarray(sn["depth_lens"]["coeffs"], np.float32)
    mc = np.asarray(sn["color_lens"]["models"], np.int32)
    md = np.asarray(sn["depth_lens"]["models"], np.int32)
    tensors = {"sensor.color": color, "sensor.depth": depth, "sensor.color_intrinsics": Kc,
               "sensor.depth_intrinsics": Kd, "sensor.color_distortion": lc, "sensor.color_distortion_model": mc,
               "sensor.depth_distortion": ld, "sensor.depth_distortion_model": md,
               "sensor.T_color_depth": np.repeat(T_color_depth[None].astype(np.float32), n, 0),
               "sensor.depth_units_per_metre": np.array([sn["units"]], np.float32)}
    model_in = {"rgb": np.zeros((n, H, W, 3), np.uint8), "depth": np.zeros((n, H, W), np.float32),
                "intrinsics": np.zeros((n, 3, 3), np.float32), "distortion": lc, "distortion_model": mc}
    f32 = np.float32
    for i in range(n):
        cfg = dict(Hc=Hc, Wc=Wc, Hd=Hd, Wd=Wd, H=H, W=W, aligned=False, fit=sensor_ref.STRETCH,
                   resize=sensor_ref.AREA, units=f32(sn["units"]), K_color=Kc[i], lens_color_model=int(mc[i]),
                   lens_color=lc[i], K_depth=Kd[i], lens_depth_model=int(md[i]), lens_depth=ld[i],
                   T_color_depth=T_color_depth.astype(np.float32))
        out = sensor_ref.prepare(cfg, color[i], depth[i], f32)
        model_in["rgb"][i], model_in["depth"][i], model_in["intrinsics"][i] = out["rgb"], out["depth_m"], out["K"]
    E = np.stack([T for T, _ in cams]).astype(np.float32)
    return tensors, model_in, E, T_world_hand, rng


def observation(c, model, chunk, action_dim, seed):
    """(the observation adapt3r-run reads, the one the reference encodes): the same dict, except
    with sensor frames, where the C++ gets the native frames and the reference their model input."""
    if "sensor" in c:
        frames, model_in, E, T_world_hand, rng = sensor_frames(c)
        t = {"extrinsics": E}
    else:
        rgb, depth_mm, K, E, T_world_hand, rng = e2e._scene(**c["scene"])
        t = {"rgb": rgb, "depth": depth_mm, "intrinsics": K, "extrinsics": E}
    cfg = json.loads(model[1]["adapt3r.config"])
    t.update({"hand_mat_inv": np.linalg.inv(T_world_hand).astype(np.float32),
              "task_id": np.array([c["task_id"]], dtype=np.int64)})
    for low in cfg["encoder"]["lowdim"]:
        lo = model[0].get(f"normalizer.{low['key']}.min")
        hi = model[0].get(f"normalizer.{low['key']}.max")
        if lo is None:  # identity normalizer (BAKU): raw values in [-1, 1]
            t[low["key"]] = rng.uniform(-1, 1, low["dim"]).astype(np.float32)
        else:
            lo, hi = lo.reshape(-1), hi.reshape(-1)
            t[low["key"]] = (lo + rng.uniform(-0.1, 1.1, low["dim"]) * (hi - lo)).astype(np.float32)
    if cfg["encoder"]["task"]["type"] == "vector":
        t["task_emb"] = rng.normal(size=cfg["encoder"]["task"]["dim"]).astype(np.float32)
    if c["algo"] == "diffusion_policy":
        t["noise"] = np.random.default_rng(seed).normal(size=(chunk, action_dim)).astype(np.float32)
    if cfg["policy"].get("eecf"):
        t["hand_mat"] = T_world_hand.astype(np.float32)   # cast from float64, as the wrappers do
    if "lens" in c:
        t["distortion"] = np.asarray(c["lens"]["coeffs"], np.float32)
        t["distortion_model"] = np.asarray(c["lens"]["models"], np.int32)
    if "sensor" in c:
        return dict(t, **frames), dict(t, **model_in)
    return t, t


def reference_actions(c, policy, stats, model, obs, chunk):
    stages = ref.encode(model, (obs, {}))
    cfg = json.loads(model[1]["adapt3r.config"])
    if c.get("weights") == "ema":  # the exported EMA weights are what the C++ runs
        shadow = iter(policy_ema_params(policy))
        for p in policy.networks.parameters():
            p.data.copy_(next(shadow))
    y = authors_policy.reference_chunk(policy, cfg, stages, obs.get("noise"))
    actions = authors_policy.unnormalize(y, model[0], cfg)
    if cfg["policy"].get("eecf"):
        actions = rotation.eecf_postprocess(torch.from_numpy(actions), torch.from_numpy(obs["hand_mat"]),
                                            bool(cfg["policy"].get("abs_action"))).numpy()
    return stages, actions


_EMA = {}


def policy_ema_params(policy):
    return _EMA[id(policy)]


def rel(a, b):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-30))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("adapt3r_run")
    ap.add_argument("--keep", help="write the generated files here instead of a temporary folder")
    ap.add_argument("--case", action="append", help="run only these cases")
    args = ap.parse_args()
    torch.set_num_threads(1)
    failures = []
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        out_dir = args.keep or tmp
        os.makedirs(out_dir, exist_ok=True)
        for k, (name, c) in enumerate(CASES.items()):
            if args.case and name not in args.case:
                continue
            seed = 1000 + k
            config, policy, stats, ckpt = build_checkpoint(name, c, seed)
            if ckpt["model"].get("ema") is not None:
                _EMA[id(policy)] = ckpt["model"]["ema"]["shadow_params"]
            pth = os.path.join(out_dir, f"{name}.pth")
            model_path = os.path.join(out_dir, f"{name}.safetensors")
            torch.save(ckpt, pth)
            cmd = [sys.executable, os.path.join(TOOLS, "export_checkpoint.py"), pth, model_path]
            if c.get("weights"):
                cmd += ["--weights", c["weights"]]
            subprocess.run(cmd, check=True, capture_output=True, text=True)
            model = st_io.load(model_path)
            pol = json.loads(model[1]["adapt3r.config"])["policy"]
            obs, obs_ref = observation(c, model, pol["chunk_size"], pol["action_dim"], seed)
            stages, expected = reference_actions(c, policy, stats, model, obs_ref, pol["chunk_size"])
            margin = float(stages["fps_margin"][0]) if "fps_margin" in stages else float("inf")
            obs_path = os.path.join(out_dir, f"{name}.obs.safetensors")
            out_path = os.path.join(out_dir, f"{name}.out.safetensors")

            def run_cpp(threads=1, out=out_path):
                st_io.save(obs_path, obs, {"description": f"test_policy_e2e {name}"})
                return subprocess.run([args.adapt3r_run, "--model", model_path, "--obs", obs_path, "--out", out,
                                       "--stages", "--threads", str(threads)] + (["--sensor"] if "sensor" in c else []),
                                      capture_output=True, text=True)
            run = run_cpp()
            mode = "identical"
            ref_idx = stages["fps_indices"].numpy()
            free = st_io.load(out_path)[0] if run.returncode == 0 else None
            if free is not None and not np.array_equal(free["fps_indices"], ref_idx):
                # A near-tie decided the other way (margin below float rounding): the same valid
                # points must still be selected, and the rest is compared with the reference's
                # indices injected (the table says so).
                valid = free["mask"].astype(bool)
                if set(free["fps_indices"][valid[free["fps_indices"]]].tolist()) != \
                        set(ref_idx[valid[ref_idx]].tolist()):
                    failures.append(f"{name}: FPS selected another set of valid points")
                if margin > 1e-4:
                    failures.append(f"{name}: FPS order differs although the margin is {margin:.1e}")
                mode = f"injected (free-running differs, same set, margin {margin:.1e})"
                obs["fps_indices"] = stages["fps_indices"].numpy().astype(np.int64)
                obs_ref["fps_indices"] = obs["fps_indices"]
                run = run_cpp()
            if run.returncode != 0:
                failures.append(f"{name}: adapt3r-run failed: {run.stderr.strip()}")
                continue
            got = st_io.load(out_path)[0]
            if "sensor" in c:
                # The model input SensorRig made, against the numpy reference's: colour within one
                # u8 step (a rounding tie may fall the other way), depth and K to float rounding.
                steps = np.abs(got["input_rgb"].astype(int) - obs_ref["rgb"].astype(int))
                err_d = rel(got["input_depth_m"], obs_ref["depth"])
                err_k = rel(got["input_intrinsics"], obs_ref["intrinsics"])
                mode += (f"; sensor input: rgb {int((steps > 0).sum())} of {steps.size} values one step off, "
                         f"depth {err_d:.1e}, K {err_k:.1e}")
                if steps.max() > 1 or (steps > 0).mean() > 1e-3 or not err_d <= 1e-6 or not err_k <= 1e-6:
                    failures.append(f"{name}: the sensor helper's model input differs from the reference's "
                                    f"(rgb max step {steps.max()}, depth {err_d:.3g}, K {err_k:.3g})")
            out2_path = os.path.join(out_dir, f"{name}.out2.safetensors")
            run2 = run_cpp(2, out2_path)
            if run2.returncode != 0:
                failures.append(f"{name}: adapt3r-run --threads 2 failed: {run2.stderr.strip()}")
            else:
                two = st_io.load(out2_path)[0]
                for k in ("actions", "z", "actions_out", "action_agg"):
                    if k in got and not (k in two and got[k].tobytes() == two[k].tobytes()):
                        failures.append(f"{name}: {k} on 2 threads is not bitwise the 1-thread result")
            err_a = rel(got["actions"], expected)
            err_z = rel(got["z"], stages["z"].numpy())
            tol = c.get("tol", 1e-5)
            rows.append((name, c["chunk"], err_a, err_z, mode))
            if not err_a <= tol:
                failures.append(f"{name}: actions rel err {err_a:.3g} > {tol:g}")
            if not err_z <= 1e-5:
                failures.append(f"{name}: z rel err {err_z:.3g} > 1e-5")
            if got["actions"].shape != expected.shape:
                failures.append(f"{name}: actions shape {got['actions'].shape} != {expected.shape}")
            if pol.get("abs_action"):
                # Rows converted in float32 (the no-aggregation path) and the first aggregated
                # action (float64 conversion), elementwise and as rotations.
                # The angle end to end grows as 1/|a1| and 1/sin(a1, a2) of each row (configs.md
                # §1.3), so the conversion alone is also held to the reference on the C++'s rows.
                want_out = rotation.final_postprocess(torch.from_numpy(expected)).numpy()
                want_agg = rotation.aggregate_then_convert(expected[None])[0]
                err_o, err_g = rel(got["actions_out"], want_out), rel(got["action_agg"], want_agg)
                ang = max(float(rotation.rotation_angle_between(got["actions_out"][:, 3:6], want_out[:, 3:6]).max()),
                          float(rotation.rotation_angle_between(got["action_agg"][3:6], want_agg[3:6])))
                own = rotation.final_postprocess(torch.from_numpy(got["actions"])).numpy()
                own_agg = rotation.aggregate_then_convert(got["actions"][None])[0]
                ang_own = max(float(rotation.rotation_angle_between(got["actions_out"][:, 3:6], own[:, 3:6]).max()),
                              float(rotation.rotation_angle_between(got["action_agg"][3:6], own_agg[3:6])))
                rows[-1] = rows[-1][:4] + (mode + f"; actions_out {err_o:.2e}, action_agg {err_g:.2e}; rotations "
                                                  f"within {ang:.1e} rad (conversion alone {ang_own:.1e})",)
                for what, e in (("actions_out", err_o), ("action_agg", err_g)):
                    if not e <= tol:
                        failures.append(f"{name}: {what} rel err {e:.3g} > {tol:g}")
                if not ang <= 1e-4:
                    failures.append(f"{name}: rotations differ by {ang:.3g} rad")
                if not ang_own <= 1e-5:
                    failures.append(f"{name}: the conversion of the same rows differs by {ang_own:.3g} rad")
    print("| configuration | chunk | actions rel err | z rel err | FPS indices |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]:.2e} | {r[3]:.2e} | {r[4]} |")
    for f in failures:
        print("FAIL", f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
