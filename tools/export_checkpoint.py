#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Exports an authors'-format Adapt3R checkpoint (pairlab/Adapt3R@9563f06) to an adapt3r model
file (safetensors; the format is docs/model_format.md):

  /usr/bin/python3 tools/export_checkpoint.py IN.pth OUT.safetensors [--weights raw|ema]

IN.pth is what the authors' scripts/train.py saves: a torch.save'd dict with `model` (the
policy's state_dict), `config` (the resolved Hydra config) and `norm_stats`. OUT holds the tensors
the C++ models need under the authors' state_dict names, the normalizer statistics as tensors,
and the resolved architecture as JSON in the metadata (`adapt3r.config`).

--weights raw (default) exports the state_dict's weights, which is what the authors'
scripts/evaluate.py runs for Diffusion Policy; --weights ema takes DP's EMA shadow parameters.

Configurations the C++ runtime does not support are rejected with a message naming the setting
and why; nothing is ever exported half-right. Needs Python 3 and Debian's python3-torch only.
Loading a .pth file unpickles it (it holds numpy arrays): export only checkpoints you trust.
"""
import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # tools/, the import root

from reference import st_io  # noqa: E402

FORMAT_VERSION = "1"
SOURCE = "pairlab/Adapt3R@9563f06"
ENCODER_TARGET = "adapt3r.algos.encoders.adapt3r.Adapt3REncoder"
HEAD_TARGETS = {
    "adapt3r.algos.act.ACT": "act",
    "adapt3r.algos.baku.Baku": "baku",
    "adapt3r.algos.diffusion_policy.DiffusionPolicy": "diffusion_policy",
}
# Tensors that never influence inference and are not written (docs/model_format.md, "Dropped"):
# The backbone's layer2-4 and CLIP's attention pool or torchvision's fc (only the stem and layer1
# run) and BatchNorm step counters.
DROPPED_PREFIXES = ("encoder.backbone.layer2.", "encoder.backbone.layer3.", "encoder.backbone.layer4.",
                    "encoder.backbone.attnpool.", "encoder.backbone.fc.")
DROPPED_SUFFIXES = (".num_batches_tracked",)
# diffusers 0.30 DDIMScheduler defaults (heads.md §4.4) for keys the config does not set.
DDIM_DEFAULTS = {"num_train_timesteps": 1000, "beta_schedule": "linear", "beta_start": 0.0001, "beta_end": 0.02,
                 "clip_sample": True, "clip_sample_range": 1.0, "set_alpha_to_one": True, "steps_offset": 0,
                 "prediction_type": "epsilon", "thresholding": False, "timestep_spacing": "leading",
                 "rescale_betas_zero_snr": False, "trained_betas": None}


class ExportError(Exception):
    """A checkpoint this exporter refuses: the message says which setting and why."""


def _get(d, path, default=KeyError):
    cur = d
    for k in path.split("."):
        if not isinstance(cur, dict) or k not in cur:
            if default is KeyError:
                raise ExportError(f"config has no '{path}': not an authors'-format resolved config?")
            return default
        cur = cur[k]
    return cur


def _reject(setting, value, why):
    raise ExportError(f"unsupported configuration: {setting} = {value!r}: {why}")


# ------------------------------------------------------------------------------ configuration
def resolve(config, norm_stats, weights):
    """Returns the `adapt3r.config` dict for a resolved authors' config, or raises ExportError."""
    algo = _get(config, "algo")
    pol = _get(config, "algo.policy")
    enc = _get(config, "algo.policy.encoder")
    head_type = HEAD_TARGETS.get(pol.get("_target_"))
    if head_type is None:
        _reject("algo.policy._target_", pol.get("_target_"),
                "only ACT, BAKU and Diffusion Policy heads are implemented (" + ", ".join(HEAD_TARGETS) + ")")
    if enc.get("_target_") != ENCODER_TARGET:
        _reject("algo.policy.encoder._target_", enc.get("_target_"),
                "only the Adapt3R encoder is implemented (dp3, rgb, rgbd and diffuser_actor are other encoders)")
    abs_action = bool(pol.get("abs_action", False))
    # configs.md §1.1: the network's rotation representation defaults to rotation_6d with
    # absolute actions and axis_angle otherwise; the environment's is shape_meta.rotation_rep_out.
    rot_rep = pol.get("rot_rep") or ("rotation_6d" if abs_action else "axis_angle")
    rot_out = _get(config, "algo.policy.shape_meta", {}).get("rotation_rep_out", "axis_angle")
    if rot_out != "axis_angle":
        _reject("task.shape_meta.rotation_rep_out", rot_out, "only axis_angle outputs are implemented")
    if rot_rep != ("rotation_6d" if abs_action else "axis_angle"):
        _reject("algo.policy.rot_rep", rot_rep,
                "implemented: rotation_6d with abs_action, axis_angle (identity) without")
    if pol.get("bimanual", False):
        _reject("algo.policy.bimanual", True, "bimanual (several hands) is not implemented")
    fs = enc.get("frame_stack", algo.get("frame_stack", 1))
    if fs != 1:
        _reject("algo.frame_stack", fs, "the authors' encoder only works with frame_stack = 1 (encoder.md §1.4)")
    backbone = enc.get("backbone_type")
    if backbone not in ("clip", "resnet50", "resnet18"):
        _reject("algo.policy.encoder.backbone_type", backbone,
                "implemented: clip, resnet50, resnet18 (fusion cannot run with the FPN: encoder.md §3.7)")
    if backbone == "clip" and enc.get("clip_model", "RN50") not in ("RN50", "RN101"):
        _reject("algo.policy.encoder.clip_model", enc.get("clip_model"),
                "implemented: RN50 and RN101 (the authors' load_clip reads these two: configs.md §4.2)")
    proj = enc.get("xyz_proj_type", "nerf")
    if proj not in ("nerf", "none"):
        _reject("algo.policy.encoder.xyz_proj_type", proj, "only 'nerf' and 'none' exist in the authors' encoder")
    mode = enc.get("downsample_mode", "pos")
    if mode not in ("feat", "pos", "none"):
        _reject("algo.policy.encoder.downsample_mode", mode, "the authors' encoder knows feat, pos and none")
    if mode == "feat" and not enc.get("do_image", True):
        _reject("algo.policy.encoder.downsample_mode", mode,
                "feature-space FPS needs image features, and do_image is false (the C++ loader refuses it too)")
    shape_meta = _get(config, "algo.policy.shape_meta")
    obs = shape_meta["observation"]
    rgb_keys, depth_keys = list(obs.get("rgb", {})), list(obs.get("depth", {}))
    cameras = []
    for k in rgb_keys:
        if not k.endswith("_image"):
            _reject("task.shape_meta.observation.rgb", k, "camera image keys must end in '_image'")
        name = k[: -len("_image")]
        if name + "_depth" not in depth_keys:
            _reject("task.shape_meta.observation.depth", depth_keys, f"camera '{name}' has no '{name}_depth' key")
        cameras.append({"name": name, "rgb_key": k, "depth_key": name + "_depth"})
    if not cameras:
        _reject("task.shape_meta.observation.rgb", rgb_keys, "the Adapt3R encoder needs at least one RGB-D camera")
    sizes = {tuple(obs["rgb"][k][1:]) for k in rgb_keys}
    if len(sizes) != 1:
        _reject("task.shape_meta.observation.rgb", obs["rgb"], "all cameras must have one image size")
    H, W = sizes.pop()
    if H % 4 or W % 4:
        _reject("image size", [H, W], "the CLIP stem + layer1 reduce by 4: H and W must be multiples of 4")
    n_points = len(cameras) * (H // 4) * (W // 4)
    if mode == "none" and enc["num_points"] != n_points:
        _reject("algo.policy.encoder.num_points", enc["num_points"],
                f"downsample_mode none needs num_points == {n_points} (the authors' broadcast bug, encoder.md §6.1)")
    lowdim = [{"key": k, "dim": int(d)} for k, d in obs.get("lowdim", {}).items()]
    if not lowdim or enc.get("lowdim_encoder_factory") is None:
        _reject("task.shape_meta.observation.lowdim", obs.get("lowdim"),
                "the heads need the proprioception token: a non-empty lowdim set and a lowdim_encoder_factory")
    task = shape_meta["task"]
    if task["type"] == "vector":
        task_cfg = {"type": "vector", "dim": int(task["dim"])}
    elif task["type"] == "onehot":
        task_cfg = {"type": "onehot", "n_tasks": int(task["n_tasks"])}
    else:
        _reject("task.shape_meta.task.type", task["type"], "only 'vector' and 'onehot' exist")
    lang = enc.get("lang_embed_dim")
    if lang is None:
        _reject("algo.policy.encoder.lang_embed_dim", None, "the heads need the task token (task_encoder)")
    pe = enc["pointcloud_extractor_factory"]
    if not str(pe.get("_target_", "")).endswith("pointnet_extractor.AttentionExtractor"):
        _reject("algo.policy.encoder.pointcloud_extractor_factory._target_", pe.get("_target_"),
                "only the AttentionExtractor pooling is implemented")
    extractor = {"hidden_dim": int(pe.get("hidden_dim", 256)), "num_heads": int(pe.get("num_heads", 4)),
                 "use_layernorm": bool(pe.get("use_layernorm", False)), "final_norm": pe.get("final_norm", "none"),
                 "out_channels": int(pe.get("out_channels", 1024))}
    if extractor["final_norm"] not in ("none", "layernorm"):
        _reject("pointcloud_extractor_factory.final_norm", extractor["final_norm"], "only none and layernorm exist")
    if extractor["hidden_dim"] % extractor["num_heads"]:
        _reject("pointcloud_extractor_factory.num_heads", extractor["num_heads"], "must divide hidden_dim")
    le = enc["lowdim_encoder_factory"]
    lowdim_encoder = {"num_layers": int(le.get("num_layers", 1)), "output_size": int(le["output_size"])}
    if lowdim_encoder["num_layers"] > 1:
        if le.get("hidden_size") is None:
            _reject("lowdim_encoder_factory.hidden_size", None, "MLPProj with num_layers > 1 needs hidden_size")
        lowdim_encoder["hidden_size"] = int(le["hidden_size"])
    if enc["hidden_dim"] % 6 and proj == "nerf":
        _reject("algo.policy.encoder.hidden_dim", enc["hidden_dim"], "the NeRF encoding needs a multiple of 6")
    encoder = {
        "type": "adapt3r", "backbone_type": backbone, "clip_model": enc.get("clip_model", "RN50"),
        "hidden_dim": int(enc["hidden_dim"]), "num_points": int(enc["num_points"]), "downsample_mode": mode,
        "do_crop": bool(enc.get("do_crop", True)), "tight_crop": bool(enc.get("tight_crop", True)),
        "do_hand_crop": bool(enc.get("do_hand_crop", True)), "hand_frame": bool(enc.get("hand_frame", True)),
        "xyz_proj_type": proj, "do_image": bool(enc.get("do_image", True)), "do_lang": bool(enc.get("do_lang", True)),
        "do_pos": bool(enc.get("do_pos", True)), "do_rgb": bool(enc.get("do_rgb", False)),
        "cameras": cameras, "image_size": [int(H), int(W)], "lowdim": lowdim, "task": task_cfg,
        "lang_embed_dim": int(lang), "extractor": extractor, "lowdim_encoder": lowdim_encoder,
        "task_suite_name": enc.get("task_suite_name"), "task_benchmark_name": enc.get("task_benchmark_name"),
    }

    chunk = int(pol["chunk_size"])
    # A_net (configs.md §1.1): absolute actions are Σ abs_actions + 3 wide (6-D instead of 3).
    action_dim = (int(sum(shape_meta["abs_actions"].values())) + 3 if abs_action
                  else int(shape_meta["actions"]["actions"]))
    embed = int(algo.get("embed_dim", pe.get("out_channels")))
    head = {"type": head_type, "chunk_size": chunk, "action_dim": action_dim, "embed_dim": embed}
    if head_type == "act":
        tr = pol["act_model"]["transformer"]
        head.update({"n_heads": int(tr["nheads"]), "enc_layers": int(tr["enc_layers"]),
                     "dec_layers": int(tr["dec_layers"]), "dim_feedforward": int(tr["dim_feedforward"]),
                     "pre_norm": bool(tr.get("pre_norm", False)), "latent_dim": 32})
        if head["pre_norm"]:
            _reject("act_model.transformer.pre_norm", True, "only the post-norm DETR layers are implemented")
    elif head_type == "baku":
        if pol.get("policy_head", "deterministic") != "deterministic":
            _reject("algo.policy.policy_head", pol.get("policy_head"), "the authors only implement 'deterministic'")
        head.update({"hidden_dim": int(pol["hidden_dim"]), "n_layer": 8, "n_head": 4, "block_size": 65,
                     "head_hidden_size": int(pol["hidden_dim"]), "head_num_layers": 2})
    else:
        if chunk % 4:
            _reject("algo.policy.chunk_size", chunk, "the authors' UNet only runs when chunk_size is a multiple of 4")
        dm = pol["diffusion_model_factory"]
        sched = dict(DDIM_DEFAULTS)
        sched.update({k: v for k, v in dm["noise_scheduler"].items() if not k.startswith("_")})
        for k, bad in (("thresholding", True), ("rescale_betas_zero_snr", True)):
            if sched[k] == bad:
                _reject("noise_scheduler." + k, bad, "not implemented by the runtime's DDIM")
        if sched["trained_betas"] is not None:
            _reject("noise_scheduler.trained_betas", "...", "not implemented by the runtime's DDIM")
        # What the runtime's DDIM implements (the authors' diffusion_policy.yaml); the loader
        # refuses the rest too, but a file is never written for it.
        for k, ok in (("beta_schedule", "squaredcos_cap_v2"), ("prediction_type", "epsilon"),
                      ("timestep_spacing", "leading")):
            if sched[k] != ok:
                _reject("noise_scheduler." + k, sched[k], f"the runtime's DDIM implements {ok!r} only")
        head.update({
            "lowdim_embed_dim": int(lowdim_encoder["output_size"]), "down_dims": [int(d) for d in dm["down_dims"]],
            "kernel_size": int(dm.get("kernel_size", 3)), "n_groups": int(dm.get("n_groups", 8)),
            "diffusion_step_embed_dim": int(dm["diffusion_step_emb_dim"]),
            "global_cond_dim": int(dm["global_cond_dim"]),
            "num_train_timesteps": int(sched["num_train_timesteps"]),
            "num_inference_steps": int(dm["diffusion_inf_steps"]), "beta_schedule": sched["beta_schedule"],
            "beta_start": float(sched["beta_start"]), "beta_end": float(sched["beta_end"]),
            "clip_sample": bool(sched["clip_sample"]), "clip_sample_range": float(sched["clip_sample_range"]),
            "set_alpha_to_one": bool(sched["set_alpha_to_one"]), "steps_offset": int(sched["steps_offset"]),
            "prediction_type": sched["prediction_type"], "timestep_spacing": sched["timestep_spacing"], "eta": 0.0})
    if weights == "ema" and head_type != "diffusion_policy":
        raise ExportError(f"--weights ema: a {head_type} checkpoint has no EMA weights (only Diffusion Policy does)")

    ncfg = pol.get("normalizer") or {"mode": "identity"}
    nmode = ncfg.get("mode", "limits")
    if nmode not in ("limits", "identity"):
        _reject("algo.policy.normalizer.mode", nmode, "only limits and identity are implemented")
    keys = ["actions"] + [l["key"] for l in lowdim]
    normalizer = {"mode": nmode, "keys": keys if nmode == "limits" else []}
    if nmode == "limits":
        normalizer["output_min"] = float(ncfg.get("output_min", -1))
        normalizer["output_max"] = float(ncfg.get("output_max", 1))
        if norm_stats is None:
            raise ExportError("normalizer mode limits but the checkpoint has no 'norm_stats'")
        for k in keys:
            if k not in norm_stats or "min" not in norm_stats[k] or "max" not in norm_stats[k]:
                raise ExportError(f"norm_stats has no min/max for '{k}' (normalizer mode limits needs it)")
    policy = {"chunk_size": chunk, "action_dim": action_dim, "temporal_agg": bool(pol.get("temporal_agg", True)),
              "action_horizon": int(pol.get("action_horizon", algo.get("action_horizon", 8))), "frame_stack": 1}
    if abs_action:
        policy.update({"abs_action": True, "rot_rep": "rotation_6d", "rot_rep_out": "axis_angle"})
    if pol.get("eecf", False):   # configs.md §2: the observation must then carry hand_mat
        policy["eecf"] = True
    return {"source": SOURCE, "weights": weights, "head": head, "encoder": encoder, "normalizer": normalizer,
            "policy": policy}


# ------------------------------------------------------------------------------------ tensors
def _is_buffer_name(name):
    # Buffers of the networks subtree (not EMA'd): the crop boxes and BatchNorm statistics.
    return name.endswith(("running_mean", "running_var", "num_batches_tracked", "boundaries"))


def _expect(tensors, name, shape, why):
    if name not in tensors:
        raise ExportError(f"tensor '{name}' (expected shape {list(shape)}, {why}) is missing")
    got = list(tensors[name].shape)
    if got != list(shape):
        raise ExportError(f"tensor '{name}': shape {got}, but the config implies {list(shape)} ({why}): "
                          "the checkpoint's config does not match its weights")


def check_against_config(tensors, cfg):
    """The config's dims must match the tensors' shapes (a mismatched config is never exported)."""
    e = cfg["encoder"]
    x = e["extractor"]
    D = e["hidden_dim"]
    pc_in = (e["do_image"] + e["do_lang"]) * D + e["do_pos"] * (D if e["xyz_proj_type"] == "nerf" else 3) + 3 * e["do_rgb"]
    p = "encoder.pointcloud_extractor."
    _expect(tensors, p + "queries", [x["num_heads"], x["hidden_dim"]], "extractor num_heads x hidden_dim")
    _expect(tensors, p + "K_mlp.0.weight", [x["hidden_dim"], pc_in], "extractor hidden_dim x point feature width")
    fp = p + ("final_projection.0." if x["final_norm"] == "layernorm" else "final_projection.")
    _expect(tensors, fp + "weight", [x["out_channels"], x["num_heads"] * x["hidden_dim"]], "extractor out_channels")
    if x["use_layernorm"]:
        _expect(tensors, p + "K_mlp.1.weight", [x["hidden_dim"]], "use_layernorm")
    elif p + "K_mlp.1.weight" in tensors:
        raise ExportError("tensor 'encoder.pointcloud_extractor.K_mlp.1.weight' exists but use_layernorm is false")
    din = sum(l["dim"] for l in e["lowdim"])
    le = e["lowdim_encoder"]
    first_out = le["output_size"] if le["num_layers"] == 1 else le["hidden_size"]
    _expect(tensors, "encoder.lowdim_encoder.projection.0.weight", [first_out, din], "lowdim dims / lowdim_encoder")
    last = 3 * (le["num_layers"] - 1)
    _expect(tensors, f"encoder.lowdim_encoder.projection.{last}.weight",
            [le["output_size"], din if le["num_layers"] == 1 else le["hidden_size"]], "lowdim_encoder num_layers")
    t = e["task"]
    if t["type"] == "vector":
        _expect(tensors, "encoder.task_encoder.weight", [e["lang_embed_dim"], t["dim"]], "task.dim / lang_embed_dim")
        _expect(tensors, "encoder.task_encoder.bias", [e["lang_embed_dim"]], "task encoder is a Linear")
    else:
        _expect(tensors, "encoder.task_encoder.weight", [t["n_tasks"], e["lang_embed_dim"]], "task.n_tasks")
    if e["lang_embed_dim"] != D:
        _expect(tensors, "encoder.lang_proj.weight", [D, e["lang_embed_dim"]], "lang_embed_dim -> hidden_dim")
    _expect(tensors, "encoder.feature_pyramid.inner_blocks.0.0.weight", [D, 256, 1, 1], "FPN width = hidden_dim")
    if e["do_image"]:   # configs.md §4.3: the stems tell the layouts apart
        clip = e["backbone_type"] == "clip"
        _expect(tensors, "encoder.backbone.conv1.weight", [32, 3, 3, 3] if clip else [64, 3, 7, 7],
                f"backbone_type {e['backbone_type']}")
        if e["backbone_type"] == "resnet18" and "encoder.backbone.layer1.2.conv1.weight" in tensors:
            raise ExportError("tensor 'encoder.backbone.layer1.2.conv1.weight' exists but backbone_type resnet18 "
                              "has two layer1 blocks: the config does not match the weights")
    if "encoder.boundaries" not in tensors:
        raise ExportError("tensor 'encoder.boundaries' (the crop boxes) is missing")
    b = list(tensors["encoder.boundaries"].shape)
    if len(b) != 3 or b[1:] != [2, 3]:
        raise ExportError(f"tensor 'encoder.boundaries': shape {b}, expected [rows, 2, 3]")
    e["boundary_rows"] = b[0]


def collect_tensors(ckpt, cfg, weights):
    import torch
    model = dict(ckpt["model"])  # shallow copy: the caller's checkpoint is never modified
    ema = model.pop("ema", None)
    head = cfg["head"]["type"]
    out = {}
    for name, t in model.items():
        if not torch.is_tensor(t):
            raise ExportError(f"state_dict entry '{name}' is not a tensor ({type(t).__name__})")
    if head == "diffusion_policy":
        # The encoder is registered twice (encoder and networks.encoder): check, keep one copy.
        dup = [n for n in model if n.startswith("networks.encoder.")]
        if not dup:
            raise ExportError("a Diffusion Policy state_dict must hold 'networks.encoder.*' (the same module as encoder.*)")
        for n in dup:
            twin = n[len("networks."):]
            if twin not in model or not torch.equal(model[twin], model[n]):
                raise ExportError(f"'{n}' differs from '{twin}' (or it is missing): they must be the same module")
    if weights == "ema":
        if not isinstance(ema, dict) or "shadow_params" not in ema:
            raise ExportError("--weights ema: the state_dict has no 'ema' entry with 'shadow_params'")
        # shadow_params follow policy.networks.parameters(); parameters keep state_dict order.
        names = [n for n in model if n.startswith("networks.") and not _is_buffer_name(n)]
        shadow = ema["shadow_params"]
        if len(shadow) != len(names):
            raise ExportError(f"ema.shadow_params has {len(shadow)} tensors but networks has {len(names)} parameters")
        for n, s in zip(names, shadow):
            if list(s.shape) != list(model[n].shape):
                raise ExportError(f"ema.shadow_params entry for '{n}': shape {list(s.shape)}, expected "
                                  f"{list(model[n].shape)}: the shadow order does not match the parameters")
            model[n] = s
            if n.startswith("networks.encoder."):
                model[n[len("networks."):]] = s
    for name, t in model.items():
        if name.startswith("networks.encoder.") or name.startswith(DROPPED_PREFIXES) or name.endswith(DROPPED_SUFFIXES):
            continue
        a = t.detach().cpu().contiguous()
        if a.dtype == torch.bfloat16:
            raise ExportError(f"tensor '{name}' is bfloat16: numpy cannot hold it; convert the checkpoint to float32")
        out[name] = a.numpy()
    check_against_config(out, cfg)
    if cfg["normalizer"]["mode"] == "limits":
        for k in cfg["normalizer"]["keys"]:
            for stat in ("min", "max"):
                v = np.asarray(ckpt["norm_stats"][k][stat], dtype=np.float32)
                out[f"normalizer.{k}.{stat}"] = np.ascontiguousarray(v)
        C, A = cfg["policy"]["chunk_size"], cfg["policy"]["action_dim"]
        a = out["normalizer.actions.min"].shape
        if list(a) not in ([C, A], [1, A], [A]):
            raise ExportError(f"norm_stats['actions'] has shape {list(a)}, expected [{C}, {A}] (or broadcastable)")
        for l in cfg["encoder"]["lowdim"]:
            s = out[f"normalizer.{l['key']}.min"].shape
            if s[-1] != l["dim"]:
                raise ExportError(f"norm_stats['{l['key']}'] has shape {list(s)}, expected [1, {l['dim']}]")
    return out


def export(ckpt, weights="raw"):
    """Returns (tensors, metadata) for an authors'-format checkpoint dict, or raises ExportError."""
    for k in ("model", "config"):
        if k not in ckpt:
            raise ExportError(f"checkpoint has no '{k}' entry: not saved by the authors' scripts/train.py?")
    cfg = resolve(ckpt["config"], ckpt.get("norm_stats"), weights)
    tensors = collect_tensors(ckpt, cfg, weights)
    meta = {"adapt3r.format_version": FORMAT_VERSION,
            "adapt3r.config": json.dumps(cfg, separators=(",", ":"))}
    return tensors, meta


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("input", help="authors'-format checkpoint (.pth)")
    ap.add_argument("output", help="model file to write (.safetensors)")
    ap.add_argument("--weights", choices=("raw", "ema"), default="raw",
                    help="raw (default; what scripts/evaluate.py runs) or ema (DP's EMA shadow parameters)")
    args = ap.parse_args(argv)
    import torch
    try:
        try:  # the checkpoint holds numpy arrays and dicts: a full unpickle is needed
            ckpt = torch.load(args.input, map_location="cpu", weights_only=False)
        except TypeError:  # torch without the weights_only argument
            ckpt = torch.load(args.input, map_location="cpu")
        tensors, meta = export(ckpt, args.weights)
    except ExportError as e:
        print(f"export_checkpoint: {args.input}: {e}", file=sys.stderr)
        return 2
    st_io.save(args.output, tensors, meta)
    cfg = json.loads(meta["adapt3r.config"])
    print(f"wrote {args.output}: {len(tensors)} tensors, head {cfg['head']['type']}, weights {args.weights}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
