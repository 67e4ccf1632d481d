# SPDX-License-Identifier: MIT
"""Writes the seed corpora of fuzz_config, fuzz_model_file and fuzz_observation.

    /usr/bin/python3 tests/fuzz/make_seeds.py          # rewrites tests/fuzz/corpus/{config,model_file,observation}

config: every `adapt3r.config` stored in tests/data/**/*.safetensors, the example of
docs/model_format.md §5, and variants of it (one-hot task, two-layer MLPProj, LayerNorm
extractor), and the configs of the head seeds below. model_file: tiny model files (widths 4-18)
holding the task encoder, MLPProj, AttentionExtractor and LangProj tensors their configs ask for,
in F32 and F16; tiny head-only files for ACT, BAKU and Diffusion Policy (widths 2-8, one or two
layers, two DDIM steps), and one encoder + ACT head + normalizer file. observation:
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
from reference import st_io  # noqa: E402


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
    for name, (make, dtype, kw) in HEAD_SEEDS.items():
        _, meta = head_model(make, dtype, **kw)
        write(os.path.join(out, name + ".json"), meta["adapt3r.config"].encode("utf-8"))
    write(os.path.join(out, "tiny_vector_act_head.json"), encoder_act_model()[1]["adapt3r.config"].encode("utf-8"))
    # Out-of-range literals: the parser gives the largest finite double, not inf.
    dp = head_model(dp_head)[1]["adapt3r.config"].replace('"clip_sample_range":1.0', '"clip_sample_range":1e999')
    write(os.path.join(out, "head_dp_clip_range_1e999.json"), dp.encode("utf-8"))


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


class Tensors:
    """Deterministic lattice tensors by name; norm scales near 1 so forward passes stay tame."""

    def __init__(self, dtype=np.float32, seed=1):
        self.t, self.seed, self.dtype = {}, seed, dtype

    def add(self, name, *shape, one=False):
        self.t[name] = (lattice(shape, self.seed) + (1.0 if one else 0.0)).astype(self.dtype)
        self.seed += 1

    def linear(self, p, fan_in, fan_out):
        self.add(p + "weight", fan_out, fan_in)
        self.add(p + "bias", fan_out)

    def norm(self, p, n):
        self.add(p + "weight", n, one=True)
        self.add(p + "bias", n)


def act_head(t, C=4, A=3, D=4, heads=2, F=8, latent=2, dec_layers=2):
    """ActHead's tensors (heads/act.hpp): one encoder layer, decoder layer 0, the action head."""
    p = "act_model.transformer."

    def mha(q):
        t.add(q + "in_proj_weight", 3 * D, D)
        t.add(q + "in_proj_bias", 3 * D)
        t.linear(q + "out_proj.", D, D)

    mha(p + "encoder.layers.0.self_attn.")
    t.linear(p + "encoder.layers.0.linear1.", D, F)
    t.linear(p + "encoder.layers.0.linear2.", F, D)
    for i in (1, 2):
        t.norm(p + f"encoder.layers.0.norm{i}.", D)
    d = p + "decoder.layers.0."
    mha(d + "self_attn.")
    mha(d + "multihead_attn.")
    t.linear(d + "linear1.", D, F)
    t.linear(d + "linear2.", F, D)
    for i in (1, 2, 3):
        t.norm(d + f"norm{i}.", D)
    t.norm(p + "decoder.norm.", D)
    t.linear("act_model.action_head.", D, A)
    t.add("act_model.query_embed.weight", C, D)
    t.add("act_model.additional_pos_embed.weight", 4, D)
    t.add("act_model.latent_out_proj.weight", D, latent)
    t.add("act_model.latent_out_proj.bias", D)
    return {"type": "act", "chunk_size": C, "action_dim": A, "embed_dim": D, "n_heads": heads, "enc_layers": 1,
            "dec_layers": dec_layers, "dim_feedforward": F, "pre_norm": False, "latent_dim": latent}


def baku_head(t, C=2, A=3, E=4, H=4, heads=2, block=4, hidden=4, head_layers=1):
    """BakuHead's tensors (heads/baku.hpp): one GPT block with its causal mask, a 2-Linear head."""
    p = "trunk._policy.transformer."
    t.add("trunk._action_token", E)
    t.linear(p + "wte.", E, H)
    t.add(p + "wpe.weight", block, H)
    b = p + "h.0."
    t.norm(b + "ln_1.", H)
    t.linear(b + "attn.c_attn.", H, 3 * H)
    t.linear(b + "attn.c_proj.", H, H)
    t.norm(b + "ln_2.", H)
    t.linear(b + "mlp.c_fc.", H, 4 * H)
    t.linear(b + "mlp.c_proj.", 4 * H, H)
    t.t[b + "attn.bias"] = np.tril(np.ones((block, block))).reshape(1, 1, block, block).astype(t.dtype)
    t.norm(p + "ln_f.", H)
    t.add("trunk._policy.lm_head.weight", H, H)
    for i in range(head_layers + 1):
        t.linear(f"_action_head.net.{2 * i}.", H if i == 0 else hidden, C * A if i == head_layers else hidden)
    return {"type": "baku", "chunk_size": C, "action_dim": A, "embed_dim": E, "hidden_dim": H, "n_layer": 1,
            "n_head": heads, "block_size": block, "head_hidden_size": hidden, "head_num_layers": head_layers}


def dp_head(t, C=4, A=2, embed=4, low=3, down=(4, 8), k=3, groups=2, dsed=4, task=2, steps=2, train=10,
            alpha_one=True, offset=0):
    """DiffusionPolicyHead's tensors (heads/diffusion_policy.hpp, unet1d.hpp) for a two-level UNet."""
    gcd = embed + task
    gdim = dsed + gcd
    t.linear("networks.obs_proj.", embed + low, embed)
    p = "networks.diffusion_model.net."
    t.linear(p + "diffusion_step_encoder.1.", dsed, 4 * dsed)
    t.linear(p + "diffusion_step_encoder.3.", 4 * dsed, dsed)

    def conv(q, cin, cout, kk):
        t.add(q + "weight", cout, cin, kk)
        t.add(q + "bias", cout)

    def block(q, cin, cout):
        conv(q + "blocks.0.block.0.", cin, cout, k)
        t.norm(q + "blocks.0.block.1.", cout)
        conv(q + "blocks.1.block.0.", cout, cout, k)
        t.norm(q + "blocks.1.block.1.", cout)
        t.linear(q + "cond_encoder.1.", gdim, 2 * cout)
        if cin != cout:
            conv(q + "residual_conv.", cin, cout, 1)

    dims = [A] + list(down)
    L = len(down)
    for i in range(L):
        q = p + f"down_modules.{i}."
        block(q + "0.", dims[i], dims[i + 1])
        block(q + "1.", dims[i + 1], dims[i + 1])
        if i + 1 < L:
            conv(q + "2.conv.", dims[i + 1], dims[i + 1], 3)
    for m in range(2):
        block(p + f"mid_modules.{m}.", down[-1], down[-1])
    for j in range(L - 1):
        out, cin = dims[L - j], dims[L - 1 - j]
        q = p + f"up_modules.{j}."
        block(q + "0.", 2 * out, cin)
        block(q + "1.", cin, cin)
        conv(q + "2.conv.", cin, cin, 4)  # ConvTranspose1d: [in, out, 4]
    conv(p + "final_conv.0.block.0.", down[0], down[0], k)
    t.norm(p + "final_conv.0.block.1.", down[0])
    conv(p + "final_conv.1.", down[0], A, 1)
    return {"type": "diffusion_policy", "chunk_size": C, "action_dim": A, "embed_dim": embed, "lowdim_embed_dim": low,
            "down_dims": list(down), "kernel_size": k, "n_groups": groups, "diffusion_step_embed_dim": dsed,
            "global_cond_dim": gcd, "num_train_timesteps": train, "num_inference_steps": steps,
            "beta_schedule": "squaredcos_cap_v2", "beta_start": 0.0001, "beta_end": 0.02, "clip_sample": True,
            "clip_sample_range": 1.0, "set_alpha_to_one": alpha_one, "steps_offset": offset,
            "prediction_type": "epsilon", "timestep_spacing": "leading", "eta": 0.0}


def head_model(make, dtype=np.float32, **kw):
    """A head-only model file: the head's tensors and a config holding just `head`."""
    t = Tensors(dtype, seed=1000)
    head = make(t, **kw)
    return t.t, {"adapt3r.format_version": "1", "adapt3r.config": compact({"head": head})}


HEAD_SEEDS = {
    "head_act_tiny_f32": (act_head, np.float32, {}),
    "head_act_tiny_f16": (act_head, np.float16, {"C": 3, "heads": 1}),
    "head_baku_tiny_f32": (baku_head, np.float32, {}),
    "head_baku_two_layer_head_f32": (baku_head, np.float32, {"C": 1, "block": 5, "head_layers": 2}),
    "head_dp_one_level_f32": (dp_head, np.float32, {"down": (4,), "C": 3}),
    "head_dp_two_levels_offset_f32": (dp_head, np.float32, {"down": (2, 4), "alpha_one": False, "offset": 1, "k": 5}),
    # Edge shapes: one-wide attention heads, chunk 1, a kernel wider than the sequence, one group per channel.
    "head_act_c1_head_dim1_f32": (act_head, np.float32, {"C": 1, "A": 1, "D": 2, "heads": 2, "F": 1, "latent": 1}),
    "head_baku_c1_head_dim1_f32": (baku_head, np.float32, {"C": 1, "A": 1, "E": 1, "H": 2, "heads": 2, "hidden": 1}),
    "head_dp_c1_kernel9_f32": (dp_head, np.float32, {"C": 1, "A": 1, "down": (2,), "k": 9, "groups": 2, "steps": 1,
                                                     "train": 1, "task": 1, "embed": 1, "low": 1}),
}


def encoder_act_model():
    """The tiny encoder of tiny_model() with an ACT head of its policy's chunk shape (4 x 7)."""
    t, meta = tiny_model()
    config = json.loads(meta["adapt3r.config"])
    heads = Tensors(seed=2000)
    config["head"] = act_head(heads, C=config["policy"]["chunk_size"], A=config["policy"]["action_dim"])
    t.update(heads.t)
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
    for name, (make, dtype, kw) in HEAD_SEEDS.items():
        t, meta = head_model(make, dtype, **kw)
        st_io.save(os.path.join(out, name + ".safetensors"), t, meta)
    t, meta = encoder_act_model()
    st_io.save(os.path.join(out, "tiny_vector_act_head_f32.safetensors"), t, meta)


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
        # A real sensor's extras: T_world_hand (eecf) and a D4xx-like lens (inverse Brown-Conrady).
        t["hand_mat"] = np.eye(4, dtype=np.float32)
        t["distortion"] = np.array([[0.12, -0.25, 0.001, -0.0008, 0.1]], dtype=np.float32)
        t["distortion_model"] = np.array([2], dtype=np.int32)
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
