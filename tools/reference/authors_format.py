#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""PyTorch stand-ins for the authors' modules (pairlab/Adapt3R@9563f06), written from the
reference specs (shared/reference/encoder.md, heads.md), not copied: same attribute names,
registration order and tensor shapes, so `state_dict()` keys and `named_parameters()` order equal
the authors'. Tests use them to build authors'-format checkpoints
(`torch.save({'model': state_dict, 'config': resolved_config, 'norm_stats': {...}})`) without the
authors' code, its dependencies (DGL, CLIP, diffusers) or a GPU.

Structured per component so later issues can extend it:
  * encoder:  AttentionExtractor (complete, with forward), MLPProj (complete), CLIP
    ModifiedResNet RN50 / RN101 trees (stem + layer1 forward), torchvision's own ResNet for the
    authors' resnet50 / "resnet18" (configs.md §4.1), FeaturePyramidNetwork([256], D) tree,
    Adapt3REncoder (the module tree; forward of the small parts only).
  * heads:    ACT, BAKU and DP *partial* trees: the top-level prefixes and a few exactly named
    tensors each (query_embed, action_head, ...), enough for the exporter's rules (DP's duplicate
    `networks.encoder.*`, EMA shadow_params order). The head issues replace them by full trees.
  * config:   resolved_config(): the layout of `OmegaConf.to_container(cfg, resolve=True)` of
    the authors' train config, for the keys the exporter reads.
  * checkpoint(): the dict scripts/train.py saves.

Needs only Debian's python3-torch and numpy. Run with /usr/bin/python3.
"""
import copy
import math
from collections import OrderedDict

import numpy as np
import torch
import torch.nn as nn

SOURCE = "pairlab/Adapt3R@9563f06"


# ----------------------------------------------------------------------------------- encoder parts
class AttentionExtractor(nn.Module):
    """encoder.md §10: learned full-width queries attend over K_mlp(x), V_mlp(x); heads
    concatenated h-major; final projection (optionally + LayerNorm)."""

    def __init__(self, in_shape, out_channels=1024, use_layernorm=False, final_norm="none",
                 hidden_dim=256, num_heads=4):
        super().__init__()
        in_channels = in_shape if isinstance(in_shape, int) else in_shape[-1]
        assert hidden_dim % num_heads == 0
        self.out_channels = out_channels
        self.hidden_dim = hidden_dim
        self.num_heads = num_heads
        self.queries = nn.Parameter(torch.randn(num_heads, hidden_dim))

        def mlp():
            norm = (lambda: nn.LayerNorm(hidden_dim)) if use_layernorm else (lambda: nn.Identity())
            return nn.Sequential(nn.Linear(in_channels, hidden_dim), norm(), nn.ReLU(),
                                 nn.Linear(hidden_dim, hidden_dim), norm(), nn.ReLU(),
                                 nn.Linear(hidden_dim, hidden_dim), norm(), nn.ReLU(),
                                 nn.Linear(hidden_dim, hidden_dim))

        self.K_mlp = mlp()
        self.V_mlp = mlp()
        if final_norm == "layernorm":
            self.final_projection = nn.Sequential(nn.Linear(hidden_dim * num_heads, out_channels),
                                                  nn.LayerNorm(out_channels))
        elif final_norm == "none":
            self.final_projection = nn.Linear(hidden_dim * num_heads, out_channels)
        else:
            raise NotImplementedError(final_norm)

    def attention(self, pc, mask=None):
        """Returns (O [B, F, heads, hidden], p [B, F, heads, N]). torch 1.13 has no public SDPA:
        this is its math path (q and k scaled by sqrt(1/sqrt(E)) each, boolean mask -> -inf)."""
        K = self.K_mlp(pc)
        V = self.V_mlp(pc)
        Q = self.queries.unsqueeze(0).unsqueeze(0)
        s = math.sqrt(1.0 / math.sqrt(Q.shape[-1]))
        scores = (Q * s) @ (K * s).transpose(-2, -1)
        if mask is not None:
            scores = scores.masked_fill(~mask.unsqueeze(2), float("-inf"))
        p = torch.softmax(scores, dim=-1)
        return p @ V, p

    def forward(self, pc, mask=None):
        O, _ = self.attention(pc, mask)
        B, F = O.shape[:2]
        return self.final_projection(O.reshape(B, F, -1))


class MLPProj(nn.Module):
    """encoder.md §11: (Linear, ReLU, Dropout) × (num_layers - 1), then Linear, in `projection`."""

    def __init__(self, input_size, output_size, hidden_size=None, num_layers=1, dropout=0.0):
        super().__init__()
        sizes = [input_size] + [hidden_size] * (num_layers - 1) + [output_size]
        layers = []
        for i in range(num_layers - 1):
            layers += [nn.Linear(sizes[i], sizes[i + 1]), nn.ReLU(), nn.Dropout(p=dropout)]
        layers.append(nn.Linear(sizes[-2], sizes[-1]))
        self.projection = nn.Sequential(*layers)
        self.out_channels = output_size

    def forward(self, x):
        return self.projection(x)


class _Bottleneck(nn.Module):
    """CLIP ModifiedResNet's bottleneck block (names per encoder.md §3.6): 1x1, 3x3, avgpool, 1x1;
    downsample = Sequential('-1': AvgPool, '0': conv 1x1, '1': BN) when stride > 1 or widths differ."""

    def __init__(self, inplanes, planes, stride=1):
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.conv2 = nn.Conv2d(planes, planes, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.avgpool = nn.AvgPool2d(stride) if stride > 1 else nn.Identity()
        self.conv3 = nn.Conv2d(planes, planes * 4, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(planes * 4)
        self.downsample = None
        if stride > 1 or inplanes != planes * 4:
            self.downsample = nn.Sequential(OrderedDict([
                ("-1", nn.AvgPool2d(stride)),
                ("0", nn.Conv2d(inplanes, planes * 4, 1, bias=False)),
                ("1", nn.BatchNorm2d(planes * 4))]))

    def forward(self, x):
        out = torch.relu(self.bn1(self.conv1(x)))
        out = torch.relu(self.bn2(self.conv2(out)))
        out = self.bn3(self.conv3(self.avgpool(out)))
        identity = x if self.downsample is None else self.downsample(x)
        return torch.relu(out + identity)


class _AttentionPool2d(nn.Module):
    def __init__(self, spacial_dim, embed_dim, output_dim):
        super().__init__()
        self.positional_embedding = nn.Parameter(torch.randn(spacial_dim ** 2 + 1, embed_dim) / embed_dim ** 0.5)
        self.k_proj = nn.Linear(embed_dim, embed_dim)
        self.q_proj = nn.Linear(embed_dim, embed_dim)
        self.v_proj = nn.Linear(embed_dim, embed_dim)
        self.c_proj = nn.Linear(embed_dim, output_dim)


class ClipModifiedResNet(nn.Module):
    """The CLIP RN50 visual tree (stem, layer1-4, attnpool), layers [3, 4, 6, 3], width 64, output
    1024. forward() runs what Adapt3R runs (encoder.md §3.2): the stem and layer1 only; layers 2-4
    and the attention pool exist for their state_dict names."""

    def __init__(self, layers=(3, 4, 6, 3), width=64, output_dim=1024, input_resolution=224):
        super().__init__()
        self.conv1 = nn.Conv2d(3, width // 2, 3, stride=2, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(width // 2)
        self.conv2 = nn.Conv2d(width // 2, width // 2, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(width // 2)
        self.conv3 = nn.Conv2d(width // 2, width, 3, padding=1, bias=False)
        self.bn3 = nn.BatchNorm2d(width)
        self.avgpool = nn.AvgPool2d(2)
        self._inplanes = width
        self.layer1 = self._make_layer(width, layers[0])
        self.layer2 = self._make_layer(width * 2, layers[1], stride=2)
        self.layer3 = self._make_layer(width * 4, layers[2], stride=2)
        self.layer4 = self._make_layer(width * 8, layers[3], stride=2)
        self.attnpool = _AttentionPool2d(input_resolution // 32, width * 32, output_dim)

    def forward(self, x):
        x = torch.relu(self.bn1(self.conv1(x)))
        x = torch.relu(self.bn2(self.conv2(x)))
        x = torch.relu(self.bn3(self.conv3(x)))
        return self.layer1(self.avgpool(x))

    def _make_layer(self, planes, blocks, stride=1):
        layers = [_Bottleneck(self._inplanes, planes, stride)]
        self._inplanes = planes * 4
        layers += [_Bottleneck(self._inplanes, planes) for _ in range(1, blocks)]
        return nn.Sequential(*layers)


class TorchvisionResNetLayer1:
    """The authors' `ResNetFeatures` (adapt3r/algos/encoders/resnet.py; configs.md §4.1): a
    torchvision `ResNet` built with `Bottleneck` blocks, resnet50 [3, 4, 6, 3] and their "resnet18"
    [2, 2, 2, 2] (not ImageNet's BasicBlock ResNet-18). The module is torchvision's own; forward()
    runs what the authors' _forward_impl runs: conv1, bn1, relu, maxpool, layer1."""

    LAYERS = {"resnet50": (3, 4, 6, 3), "resnet18": (2, 2, 2, 2)}

    def __new__(cls, backbone_type):
        from torchvision.models.resnet import Bottleneck, ResNet

        class ResNetFeatures(ResNet):
            def forward(self, x):
                return self.layer1(self.maxpool(self.relu(self.bn1(self.conv1(x)))))

        return ResNetFeatures(Bottleneck, list(cls.LAYERS[backbone_type]))


def make_backbone(enc):
    """The backbone module an encoder config builds (configs.md §4): CLIP RN50 or RN101 (layers
    (3, 4, 23, 3), output 512: only the unused layer3 and attnpool differ), or a torchvision ResNet."""
    kind = enc.get("backbone_type", "clip")
    if kind == "clip":
        if enc.get("clip_model", "RN50") == "RN101":
            return ClipModifiedResNet(layers=(3, 4, 23, 3), output_dim=512)
        return ClipModifiedResNet()
    return TorchvisionResNetLayer1(kind)


class FeaturePyramidNetwork(nn.Module):
    """torchvision.ops.FeaturePyramidNetwork([256], D)'s tree at torchvision 0.19:
    inner_blocks.0.0 (1x1 conv, bias) and layer_blocks.0.0 (3x3 conv, bias)."""

    def __init__(self, in_channels, out_channels):
        super().__init__()
        self.inner_blocks = nn.ModuleList([nn.Sequential(nn.Conv2d(in_channels, out_channels, 1))])
        self.layer_blocks = nn.ModuleList([nn.Sequential(nn.Conv2d(out_channels, out_channels, 3, padding=1))])


LIBERO_TIGHT_BOXES = {  # encoder.md §4.1
    "KITCHEN": ((-0.5, -0.6, 0.0), (0.5, 0.6, 2.0)),
    "LIVING_ROOM": ((-0.3, -0.5, 0.0), (0.5, 0.5, 2.0)),
    "STUDY": ((-0.5, -0.5, 0.0), (0.5, 0.5, 2.0)),
}


def boundaries_for(task):
    if task["suite_name"] == "mimicgen":
        return torch.tensor([((-1, -1, 0), (1, 1, 2))], dtype=torch.float32)
    if task["suite_name"] == "libero":
        rows = task.get("_box_rows") or ["KITCHEN"] * int(task["n_tasks"])
        return torch.tensor([LIBERO_TIGHT_BOXES[r] for r in rows], dtype=torch.float32)
    return torch.tensor([((-1, -1, -1), (1, 1, 1))], dtype=torch.float32)


class Adapt3REncoder(nn.Module):
    """Adapt3REncoder's module tree in the authors' registration order (task_encoder,
    lowdim_encoder, buffers, pointcloud_extractor, backbone, feature_pyramid, lang_proj), from
    the *resolved encoder config* (config['algo']['policy']['encoder'])."""

    def __init__(self, enc, task):
        super().__init__()
        D = enc["hidden_dim"]
        shape_meta = enc["shape_meta"]
        lang = enc["lang_embed_dim"]
        if shape_meta["task"]["type"] == "onehot":
            self.task_encoder = nn.Embedding(shape_meta["task"]["n_tasks"], lang)
        else:
            self.task_encoder = nn.Linear(shape_meta["task"]["dim"], lang)
        lowdim = shape_meta["observation"]["lowdim"]
        le = enc["lowdim_encoder_factory"]
        self.lowdim_encoder = MLPProj(sum(lowdim.values()), le["output_size"], le.get("hidden_size"),
                                      le.get("num_layers", 1)) if lowdim else None
        self.register_buffer("boundaries", boundaries_for(task))
        self.register_buffer("hand_frame_boundaries", torch.tensor(((-1, -1, 0), (1, 1, 1)), dtype=torch.float32))
        do_pos, do_rgb = enc.get("do_pos", True), enc.get("do_rgb", False)
        proj = enc.get("xyz_proj_type", "nerf")
        pc_in = (enc["do_image"] + enc["do_lang"]) * D + do_pos * (3 if proj == "none" else D) + 3 * do_rgb
        pe = enc["pointcloud_extractor_factory"]
        self.pointcloud_extractor = AttentionExtractor(pc_in, pe["out_channels"], pe["use_layernorm"],
                                                       pe["final_norm"], pe["hidden_dim"], pe["num_heads"])
        self.backbone = make_backbone(enc)
        self.feature_pyramid = FeaturePyramidNetwork(256, D)
        self.lang_proj = nn.Linear(lang, D) if lang != D else nn.Identity()

    def get_task_emb(self, task_emb=None, task_id=None):
        return self.task_encoder(task_emb if task_emb is not None else task_id)


# ------------------------------------------------------------------------------ heads (partial)
# ACT and BAKU: the full module trees live in tools/reference/authors_heads.py (heads.md §2-§3).
from reference.authors_heads import act_model_from_config as _act_model_from_config  # noqa: E402
from reference.authors_heads import baku_modules as _baku_modules  # noqa: E402


# Diffusion Policy: the full UNet and DDIM live in tools/reference/authors_diffusion.py
# (heads.md §4).
from reference.authors_diffusion import DiffusionModel as _DiffusionModel  # noqa: E402


class _DiffusionPolicyNetwork(nn.Module):
    def __init__(self, diffusion_model, encoder, obs_proj):
        super().__init__()
        self.diffusion_model = diffusion_model
        self.encoder = encoder
        self.obs_proj = obs_proj


class Policy(nn.Module):
    """A policy with the authors' top-level prefixes: `encoder.*` then the head's modules
    (ACT: act_model; BAKU: trunk, _action_head; DP: networks, whose `encoder` is the same module)."""

    def __init__(self, config):
        super().__init__()
        algo, task = config["algo"], config["task"]
        pol = algo["policy"]
        self.encoder = Adapt3REncoder(pol["encoder"], task)
        name = algo["name"]
        C, D, A = pol["chunk_size"], algo["embed_dim"], network_action_dim(pol)
        if name == "act":
            self.act_model = _act_model_from_config(pol, A)
        elif name == "baku":
            self.trunk, self._action_head = _baku_modules(C, A, embed_dim=D, hidden_dim=pol["hidden_dim"])
        elif name == "diffusion_policy":
            obs = self.encoder.pointcloud_extractor.out_channels + (
                self.encoder.lowdim_encoder.out_channels if self.encoder.lowdim_encoder is not None else 0)
            self.networks = _DiffusionPolicyNetwork(_DiffusionModel.from_policy_config(pol, A), self.encoder,
                                                    nn.Linear(obs, pol["embed_dim"]))
        else:
            raise ValueError(name)


def network_action_dim(policy_cfg):
    """7 = pos 3 + axis-angle 3 + gripper 1; abs_action swaps axis-angle for rotation_6d (+3)."""
    a = policy_cfg["shape_meta"]["actions"]["actions"]
    return a + 3 if policy_cfg["abs_action"] else a


def ema_state(policy, perturb=0.01, seed=0):
    """DP's `ema` entry: diffusers EMAModel.state_dict() with shadow_params in
    `policy.networks.parameters()` order (here: the raw weights plus a seeded perturbation, so raw
    and EMA exports differ)."""
    g = torch.Generator().manual_seed(seed)
    shadow = [p.detach().clone() + perturb * torch.randn(p.shape, generator=g) for p in policy.networks.parameters()]
    return {"decay": 0.9999, "min_decay": 0.0, "optimization_step": 1000, "update_after_step": 0,
            "use_ema_warmup": False, "inv_gamma": 1.0, "power": 0.75, "shadow_params": shadow}


# --------------------------------------------------------------------------------------- config
def _task_config(task, n_tasks=None):
    if task == "libero":
        lowdim = {"robot0_eef_pos": 3, "robot0_gripper_qpos": 2}
        ttype = {"type": "vector", "dim": 512}
        suite, bench = "libero", "libero_90"
        n = 90 if n_tasks is None else n_tasks
    elif task == "mimicgen":
        lowdim = {"robot0_eef_pos": 3, "robot0_eef_quat": 4, "robot0_gripper_qpos": 2}
        ttype = {"type": "onehot", "n_tasks": 1, "dim": 64}
        suite, bench = "mimicgen", "square_d1"
        n = 1
    else:
        raise ValueError(task)
    img = [3, 128, 128]
    shape_meta = {
        "actions": {"actions": 7}, "abs_actions": {"abs_actions": 7},
        "rotation_rep_in": "axis_angle", "rotation_rep_in_abs": "axis_angle", "rotation_rep_out": "axis_angle",
        "observation": {
            "rgb": {"agentview_image": img, "robot0_eye_in_hand_image": img},
            "depth": {"agentview_depth": [1, 128, 128], "robot0_eye_in_hand_depth": [1, 128, 128]},
            "lowdim": lowdim},
        "task": ttype}
    return {"suite_name": suite, "benchmark_name": bench, "n_tasks": n, "img_height": 128, "img_width": 128,
            "bimanual": False, "shape_meta": shape_meta}


def resolved_config(algo="act", task="libero", **over):
    """Returns the resolved train config dict (the parts an exporter reads), defaults as the
    authors' yaml files resolve them (encoder.md §0, heads.md §0). `over` may override:
    hidden_dim, num_points, extractor (dict), lowdim_layers, lowdim_hidden, embed_dim,
    lowdim_embed_dim, chunk_size, n_tasks, and any algo key (abs_action, eecf, frame_stack, ...)."""
    t = _task_config(task, over.pop("n_tasks", None))
    embed = over.pop("embed_dim", 256)
    low = over.pop("lowdim_embed_dim", 128 if algo == "diffusion_policy" else embed)
    chunk = over.pop("chunk_size", 16)
    extractor = {"_target_": "adapt3r.algos.utils.pointnet_extractor.AttentionExtractor", "_partial_": True,
                 "out_channels": embed, "use_layernorm": False, "final_norm": "none", "hidden_dim": 256,
                 "num_heads": 4}
    extractor.update(over.pop("extractor", {}))
    lowdim_factory = {"_target_": "adapt3r.algos.utils.mlp_proj.MLPProj", "_partial_": True,
                      "output_size": low, "num_layers": over.pop("lowdim_layers", 1)}
    if "lowdim_hidden" in over:
        lowdim_factory["hidden_size"] = over.pop("lowdim_hidden")
    algo_keys = {"abs_action": False, "frame_stack": 1, "eecf": False, "temporal_agg": True,
                 "action_horizon": 2 if algo == "baku" else 8}
    for k in list(algo_keys):
        if k in over:
            algo_keys[k] = over.pop(k)
    encoder = {
        "_target_": over.pop("encoder_target", "adapt3r.algos.encoders.adapt3r.Adapt3REncoder"),
        "frame_stack": algo_keys["frame_stack"], "shape_meta": t["shape_meta"], "lang_embed_dim": embed,
        "load_image": True, "load_depth": True, "task_embedding_format": "clip",
        "backbone_type": "clip", "pointcloud_extractor_factory": extractor, "lowdim_encoder_factory": lowdim_factory,
        "num_points": over.pop("num_points", 512), "hidden_dim": over.pop("hidden_dim", 60),
        "task_suite_name": t["suite_name"], "task_benchmark_name": t["benchmark_name"], "finetune": False,
        "hand_frame": True, "do_crop": True, "tight_crop": True, "do_hand_crop": True, "downsample_mode": "feat",
        "xyz_proj_type": "nerf", "do_image": True, "do_lang": True, "use_old_hand_frame_crop": False,
        "clip_model": "RN50"}
    for k in ("do_pos", "do_rgb", "downsample_mode", "backbone_type", "clip_model", "hand_frame", "do_crop", "do_hand_crop",
              "tight_crop", "xyz_proj_type", "do_image", "do_lang"):
        if k in over:
            encoder[k] = over.pop(k)
    normalizer = {"_target_": "adapt3r.algos.utils.normalizer.Normalizer", "mode": "limits",
                  "output_min": -1, "output_max": 1}
    if algo == "baku":
        normalizer["mode"] = "identity"
    policy = {"encoder": encoder, "normalizer": normalizer, "abs_action": algo_keys["abs_action"],
              "shape_meta": t["shape_meta"], "eecf": algo_keys["eecf"], "bimanual": False, "device": "cuda:0",
              "action_horizon": algo_keys["action_horizon"], "chunk_size": chunk,
              "temporal_agg": algo_keys["temporal_agg"]}
    if algo == "act":
        policy["_target_"] = "adapt3r.algos.act.ACT"
        policy["act_model"] = {
            "_target_": "adapt3r.algos.utils.act_utils.detr_vae.DETRVAE", "_partial_": True,
            "transformer": {"_target_": "adapt3r.algos.utils.act_utils.transformer.build_transformer",
                            "hidden_dim": embed, "dropout": 0.1, "nheads": 8, "dim_feedforward": embed * 4,
                            "enc_layers": 4, "dec_layers": 7, "pre_norm": False},
            "encoder": {"_target_": "adapt3r.algos.utils.act_utils.detr_vae.build_encoder", "hidden_dim": 256,
                        "nheads": 8, "dim_feedforward": embed * 4, "enc_layers": 4, "pre_norm": False,
                        "dropout": 0.1},
            "num_queries": chunk}
        policy["kl_weight"] = 10.0
    elif algo == "baku":
        policy.update({"_target_": "adapt3r.algos.baku.Baku", "hidden_dim": 256, "std": 0.1,
                       "frame_stack": algo_keys["frame_stack"], "embed_dim": embed, "policy_head": "deterministic"})
    elif algo == "diffusion_policy":
        policy.update({
            "_target_": "adapt3r.algos.diffusion_policy.DiffusionPolicy", "embed_dim": embed,
            "diffusion_model_factory": {
                "_target_": "adapt3r.algos.diffusion_policy.DiffusionModel", "_partial_": True,
                "noise_scheduler": {"_target_": "diffusers.schedulers.scheduling_ddim.DDIMScheduler",
                                    "num_train_timesteps": 100, "beta_schedule": "squaredcos_cap_v2"},
                "global_cond_dim": embed + embed, "diffusion_step_emb_dim": embed, "down_dims": over.pop("down_dims", [256, 512, 1024]),
                "chunk_size": chunk, "diffusion_inf_steps": 10, "device": "cuda:0"},
            "ema_factory": {"_target_": "diffusers.training_utils.EMAModel", "_partial_": True, "decay": 0.9999,
                            "use_ema_warmup": False, "inv_gamma": 1.0, "power": 0.75}})
    else:
        raise ValueError(algo)
    algo_cfg = {"name": algo, "embed_dim": embed, "lowdim_embed_dim": low, "lang_embed_dim": embed,
                "chunk_size": chunk, "batch_size": 64, "policy": policy, "encoder": encoder}
    algo_cfg.update(algo_keys)
    if over:
        raise TypeError(f"resolved_config: unknown overrides {sorted(over)}")
    return {"task": t, "algo": algo_cfg, "seed": 10000, "device": "cuda:0", "exp_name": "test"}


def norm_stats(config, seed=0):
    """`ckpt['norm_stats']`: per key mean/std/max/min/p1/p99 float32 arrays; lowdim [1, d],
    actions [chunk_size, A] (encoder.md §13). One lowdim dim is constant (max == min)."""
    g = np.random.default_rng(seed)
    pol = config["algo"]["policy"]
    shapes = {k: (1, d) for k, d in pol["shape_meta"]["observation"]["lowdim"].items()}
    shapes["actions"] = (pol["chunk_size"], network_action_dim(pol))
    out = {}
    for k, s in shapes.items():
        lo = g.uniform(-1, 0, s).astype(np.float32)
        hi = (lo + g.uniform(0.1, 1, s)).astype(np.float32)
        if k != "actions":
            hi[0, -1] = lo[0, -1]
        out[k] = {"min": lo, "max": hi, "mean": (lo + hi) / 2, "std": (hi - lo) / 4, "p1": lo, "p99": hi}
    return out


def randomize_(module, seed):
    """Seeded non-trivial values for every parameter and float buffer except the crop boxes and
    BAKU's causal-mask buffers (BN running_var kept positive)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for name, t in list(module.named_parameters()) + list(module.named_buffers()):
            if not t.is_floating_point() or name.endswith(("boundaries", ".attn.bias")):  # boxes, causal masks
                continue
            fan = t.shape[-1] if t.dim() > 1 else max(t.numel(), 1)
            v = torch.randn(t.shape, generator=g) / math.sqrt(fan)
            if name.endswith("running_var"):
                v = v.abs() + 0.5
            t.copy_(v)
    return module


def checkpoint(config, policy, stats, ema=None):
    """The dict scripts/train.py saves (encoder.md §13, heads.md §5)."""
    model = policy.state_dict()
    if ema is not None:
        model["ema"] = ema
    return {"model": model, "config": copy.deepcopy(config), "norm_stats": stats, "optimizers": {},
            "schedulers": {}, "scaler": None, "epoch": 10, "steps": 1000, "wandb_id": None,
            "experiment_dir": "./experiments/test", "experiment_name": "test"}
