# SPDX-License-Identifier: MIT
"""Writes the seed corpora of fuzz_config, fuzz_model_file and fuzz_observation.

    /usr/bin/python3 tests/fuzz/make_seeds.py          # rewrites tests/fuzz/corpus/{config,model_file,observation}

config: every `adapt3r.config` stored in tests/data/**/*.safetensors, the example of
docs/model_format.md §5, and variants of it (one-hot task, two-layer MLPProj, LayerNorm
extractor). model_file: tiny model files (widths 4-18) holding the task encoder, MLPProj,
AttentionExtractor and LangProj tensors their configs ask for, in F32 and F16. observation:
one-camera observations of 8x8 pixels (u16 millimetres and f32 metres, optional tensors);
the LIBERO-size seed is the bundled data/sample/observation.safetensors (not copied).
Deterministic: the same bytes on every run.
"""
import copy
import glob
import json
import os
import re
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import st_io  # noqa: E402


def compact(obj):
    return json.dumps(obj, separators=(",", ":"), sort_keys=False)


def example_config():
    text = open(os.path.join(ROOT, "docs", "model_format.md"), encoding="utf-8").read()
    section = text[text.index("## 5."):]
    return json.loads(re.search(r"```json\n(.*?)```", section, re.S).group(1))


def write(path, data):
    with open(path, "wb") as f:
        f.write(data)


def config_seeds(out):
    for f in sorted(glob.glob(os.path.join(ROOT, "tests", "data", "**", "*.safetensors"), recursive=True)):
        _, meta = st_io.load(f)
        if "adapt3r.config" in meta:
            name = os.path.splitext(os.path.basename(f))[0]
            write(os.path.join(out, name + ".json"), meta["adapt3r.config"].encode("utf-8"))
    ex = example_config()
    write(os.path.join(out, "model_format_example.json"), compact(ex).encode("utf-8"))
    onehot = copy.deepcopy(ex)
    onehot["encoder"]["task"] = {"type": "onehot", "n_tasks": 10}
    write(os.path.join(out, "onehot_task.json"), compact(onehot).encode("utf-8"))
    deep = copy.deepcopy(ex)
    deep["encoder"]["lowdim_encoder"] = {"num_layers": 3, "output_size": 128, "hidden_size": 64}
    deep["encoder"]["extractor"].update(use_layernorm=True, final_norm="layernorm", num_heads=8)
    deep["encoder"]["xyz_proj_type"] = "none"
    deep["encoder"]["do_rgb"] = True
    write(os.path.join(out, "mlp3_layernorm_xyz.json"), compact(deep).encode("utf-8"))


def lattice(shape, seed):
    n = int(np.prod(shape))
    i = np.arange(n, dtype=np.uint64)
    u = ((i * np.uint64(2654435761) + np.uint64(seed * 97)) % np.uint64(1 << 32)) >> np.uint64(16)
    return ((u.astype(np.float64) - 32768.0) / 32768.0 / 4.0).astype(np.float32).reshape(shape)


def tiny_model(task="vector", layers=1, layernorm=False, final_norm="none", lang=8, dtype=np.float32):
    D = 6  # encoder.hidden_dim (nerf: a multiple of 6)
    enc = {"type": "adapt3r", "hidden_dim": D, "do_image": True, "do_lang": True, "do_pos": True, "do_rgb": False,
           "xyz_proj_type": "nerf", "lang_embed_dim": lang,
           "lowdim": [{"key": "robot0_eef_pos", "dim": 3}, {"key": "robot0_gripper_qpos", "dim": 2}],
           "task": {"type": "vector", "dim": 4} if task == "vector" else {"type": "onehot", "n_tasks": 3},
           "extractor": {"hidden_dim": 4, "num_heads": 2, "use_layernorm": layernorm, "final_norm": final_norm,
                         "out_channels": 8},
           "lowdim_encoder": {"num_layers": layers, "output_size": 8}}
    if layers > 1:
        enc["lowdim_encoder"]["hidden_size"] = 4
    t = {}
    seed = [1]

    def add(name, *shape):
        t[name] = lattice(shape, seed[0]).astype(dtype)
        seed[0] += 1

    if task == "vector":
        add("encoder.task_encoder.weight", lang, 4)
        add("encoder.task_encoder.bias", lang)
    else:
        add("encoder.task_encoder.weight", 3, lang)
    for i in range(layers):
        fan_in = 5 if i == 0 else 4
        fan_out = 8 if i == layers - 1 else 4
        add(f"encoder.lowdim_encoder.projection.{3 * i}.weight", fan_out, fan_in)
        add(f"encoder.lowdim_encoder.projection.{3 * i}.bias", fan_out)
    ex = "encoder.pointcloud_extractor."
    cin, h = 3 * D, 4
    add(ex + "queries", 2, h)
    for m in ("K_mlp", "V_mlp"):
        for i, fan_in in zip((0, 3, 6, 9), (cin, h, h, h)):
            add(f"{ex}{m}.{i}.weight", h, fan_in)
            add(f"{ex}{m}.{i}.bias", h)
        if layernorm:
            for i in (1, 4, 7):
                add(f"{ex}{m}.{i}.weight", h)
                add(f"{ex}{m}.{i}.bias", h)
    if final_norm == "layernorm":
        add(ex + "final_projection.0.weight", 8, 2 * h)
        add(ex + "final_projection.0.bias", 8)
        add(ex + "final_projection.1.weight", 8)
        add(ex + "final_projection.1.bias", 8)
    else:
        add(ex + "final_projection.weight", 8, 2 * h)
        add(ex + "final_projection.bias", 8)
    if lang != D:
        add("encoder.lang_proj.weight", D, lang)
        add("encoder.lang_proj.bias", D)
    # The rest of a complete configuration (EncoderConfig::read), and the normalizer's limits.
    enc.update({"num_points": 8, "downsample_mode": "feat", "do_crop": True, "do_hand_crop": True, "hand_frame": True,
                "cameras": [{"name": "agentview", "rgb_key": "agentview_image", "depth_key": "agentview_depth"}],
                "image_size": [8, 8], "boundary_rows": 2})
    chunk, action_dim = 4, 7
    for key, width, rows in (("actions", action_dim, chunk), ("robot0_eef_pos", 3, 1), ("robot0_gripper_qpos", 2, 1)):
        lo = lattice((rows, width), seed[0]) - 1.0
        t[f"normalizer.{key}.min"] = lo.astype(dtype)
        t[f"normalizer.{key}.max"] = (lo + 2.0).astype(dtype)
        seed[0] += 1
    config = {"source": "pairlab/Adapt3R@9563f06", "weights": "raw", "encoder": enc,
              "normalizer": {"mode": "limits", "keys": ["actions", "robot0_eef_pos", "robot0_gripper_qpos"],
                             "output_min": -1.0, "output_max": 1.0},
              "policy": {"chunk_size": chunk, "action_dim": action_dim, "temporal_agg": True, "action_horizon": 8,
                         "frame_stack": 1}}
    return t, {"adapt3r.format_version": "1", "adapt3r.config": compact(config)}


def model_seeds(out):
    cases = {
        "tiny_vector_f32": {},
        "tiny_onehot_mlp2_f32": {"task": "onehot", "layers": 2},
        "tiny_layernorm_final_ln_f32": {"layernorm": True, "final_norm": "layernorm"},
        "tiny_identity_lang_proj_f16": {"lang": 6, "dtype": np.float16},
    }
    for name, kw in cases.items():
        t, meta = tiny_model(**kw)
        st_io.save(os.path.join(out, name + ".safetensors"), t, meta)


def observation(H=8, W=8, depth="u16", extras=False):
    rng = np.random.default_rng(7)
    K = np.array([[[10.0, 0.0, W / 2], [0.0, 10.0, H / 2], [0.0, 0.0, 1.0]]], dtype=np.float32)
    E = np.eye(4, dtype=np.float32)[None].copy()
    E[0, :3, 3] = [0.0, 0.0, -0.5]
    t = {"rgb": rng.integers(0, 256, (1, H, W, 3), dtype=np.uint8),
         "intrinsics": K, "extrinsics": E,
         "hand_mat_inv": np.eye(4, dtype=np.float32),
         "task_id": np.array([0], dtype=np.int64),
         "robot0_eef_pos": np.array([0.1, -0.2, 0.3], dtype=np.float32)}
    mm = rng.integers(0, 2000, (1, H, W)).astype(np.uint16)
    mm[0, 0, :] = 0  # a row without readings
    t["depth"] = mm if depth == "u16" else (mm.astype(np.float32) / 1000.0)
    if extras:
        t["task_emb"] = np.linspace(-1, 1, 512, dtype=np.float32)
        t["noise"] = np.zeros((4, 7), dtype=np.float32)
        t["features"] = np.zeros((1, 6, 2, 2), dtype=np.float32)
        t["fps_indices"] = np.arange(4, dtype=np.int64)
    return t


def observation_seeds(out):
    st_io.save(os.path.join(out, "one_camera_8x8_u16.safetensors"), observation())
    st_io.save(os.path.join(out, "one_camera_8x8_f32_extras.safetensors"), observation(depth="f32", extras=True))
    st_io.save(os.path.join(out, "one_camera_6x10_u16.safetensors"), observation(H=6, W=10))


def main():
    corpus = os.path.join(HERE, "corpus")
    for name, fn in (("config", config_seeds), ("model_file", model_seeds), ("observation", observation_seeds)):
        out = os.path.join(corpus, name)
        os.makedirs(out, exist_ok=True)
        fn(out)


if __name__ == "__main__":
    main()
