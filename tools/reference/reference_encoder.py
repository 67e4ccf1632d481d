#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""PyTorch reference of the whole Adapt3R encoder (pairlab/Adapt3R@9563f06), run from an adapt3r
model file and an observation file (the parity oracle of the C++ Adapt3REncoder).

    from reference import st_io, reference_encoder as ref    # with tools/ on sys.path
    stages = ref.encode(st_io.load("model.safetensors"), st_io.load("obs.safetensors"))

The networks are the authors' module classes as tools/reference/authors_format.py writes them (CLIP
stem + layer1, AttentionExtractor, MLPProj, task encoder, lang_proj) and torchvision's own
FeaturePyramidNetwork, with the model file's tensors loaded *strictly*: the only names allowed
to be missing are the ones the exporter drops (CLIP layer2-4, attnpool, num_batches_tracked).
The functional steps between them are written as the authors' code computes them
(shared/reference/encoder.md; its "Corrections" override its text), in torch on the CPU:

  * input conversion: u8 / 255 and mm / 1000 as CPU true divisions (encoder.md §1.3, CPU variant);
  * deprojection: source == the authors' -> fp16 quirk (camera point in fp32 subtract, multiply,
    divide, rounded to binary16; pose rounded to binary16; world point accumulated in fp32 as
    ((x*E0 + y*E1) + z*E2) + E3 and rounded to binary16 once: §2.2-2.3, corrections 2 and 6);
    any other source -> float32 throughout in the same orders, pose not rounded (docs/geometry.md,
    DeprojectPrecision::native);
  * F.interpolate(mode="nearest") of the point map: the top-left pixel of each 4x4 block (§2.4);
  * strict world box (encoder.boundaries[task_id]) and strict hand box (§4); masked points and
    features multiplied by 0, not removed (§4.3);
  * hand frame: T_hand_world * p in float32 in the PINNED order ((x*m0 + y*m1) + z*m2) + m3, one
    rounding per op, so no FMA (correction 1; torch evaluates each op as its own kernel). The hand
    crop uses the same order;
  * FPS: DGL's semantics (§6.2) as a vectorised torch loop: start 0, squared distance summed over
    the columns in ascending order in float32 without FMA, running minimum replaced only on a
    strict '>', argmax = the smallest index among the maxima (DGL's CPU rule, the project's default;
    the CUDA rule is not implemented here); feat mode samples on the first 30 feature channels,
    pos mode on the hand-frame xyz, none keeps every point;
  * NeRF encoding without pi, per axis [sin x L, cos x L] (§7); per-point features concatenated
    as [pos-encoding, image features, language] (§9);
  * limits normalisation ((x - min) * 2) / (max - min) + (-1), 0 where max == min (§13).

Needs Debian's python3-torch, python3-torchvision and numpy: run with /usr/bin/python3.
"""
import json
import math
import os
import sys
from collections import OrderedDict

import numpy as np
import torch
import torch.nn.functional as F

# tools/ is the import root (also when this file runs as a script).
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from reference import authors_format as af  # noqa: E402

CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)   # encoder.md §3.1
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)
IMAGENET_MEAN = (0.485, 0.456, 0.406)   # configs.md §4.1 (the authors' resnet.py)
IMAGENET_STD = (0.229, 0.224, 0.225)
FEAT_FPS_CHANNELS = 30                               # hard-coded in the authors' feat mode (§6.1)
# Names the exporter never writes (docs/model_format.md §2.2): allowed to be missing, nothing else.
DROPPED_PREFIXES = ("backbone.layer2.", "backbone.layer3.", "backbone.layer4.", "backbone.attnpool.", "backbone.fc.")
DROPPED_SUFFIXES = (".num_batches_tracked",)


# ---------------------------------------------------------------------------------- model loading
def config_of(model):
    """The `adapt3r.config` object of a loaded model file ((tensors, metadata) from st_io.load)."""
    return json.loads(model[1]["adapt3r.config"])


def authors_encoder_config(cfg):
    """Our `encoder` config object back in the authors' resolved form (what Adapt3REncoder reads)."""
    e = cfg["encoder"]
    H, W = e["image_size"]
    task = dict(e["task"])
    if task["type"] == "onehot":
        task["dim"] = 64  # unused by the authors (encoder.md §8)
    shape_meta = {
        "observation": {
            "rgb": {c["rgb_key"]: [3, H, W] for c in e["cameras"]},
            "depth": {c["depth_key"]: [1, H, W] for c in e["cameras"]},
            "lowdim": OrderedDict((l["key"], l["dim"]) for l in e["lowdim"])},
        "task": task}
    x = e["extractor"]
    low = {"output_size": e["lowdim_encoder"]["output_size"], "num_layers": e["lowdim_encoder"]["num_layers"]}
    if "hidden_size" in e["lowdim_encoder"]:
        low["hidden_size"] = e["lowdim_encoder"]["hidden_size"]
    return {"hidden_dim": e["hidden_dim"], "shape_meta": shape_meta, "lang_embed_dim": e["lang_embed_dim"],
            "lowdim_encoder_factory": low, "do_pos": e["do_pos"], "do_rgb": e["do_rgb"],
            "xyz_proj_type": e["xyz_proj_type"], "do_image": e["do_image"], "do_lang": e["do_lang"],
            "backbone_type": e.get("backbone_type", "clip"), "clip_model": e.get("clip_model", "RN50"),
            "pointcloud_extractor_factory": {"out_channels": x["out_channels"], "use_layernorm": x["use_layernorm"],
                                             "final_norm": x["final_norm"], "hidden_dim": x["hidden_dim"],
                                             "num_heads": x["num_heads"]}}


class LoadedEncoder:
    """The authors' encoder modules with a model file's tensors, in eval mode, plus the config."""

    def __init__(self, model):
        from torchvision.ops import FeaturePyramidNetwork
        tensors, meta = model
        if meta.get("adapt3r.format_version") != "1":
            raise ValueError(f"not an adapt3r model file (format_version {meta.get('adapt3r.format_version')!r})")
        self.cfg = config_of(model)
        e = self.cfg["encoder"]
        sd = {k[len("encoder."):]: torch.from_numpy(np.ascontiguousarray(v)) for k, v in tensors.items()
              if k.startswith("encoder.")}
        for k, v in sd.items():
            if v.is_floating_point():
                sd[k] = v.to(torch.float32)
        enc = af.Adapt3REncoder(authors_encoder_config(self.cfg), {"suite_name": "any"})
        # The box table's row count comes from the file (the constructor's stand-in has one row).
        enc.register_buffer("boundaries", torch.zeros_like(sd["boundaries"]))
        missing, unexpected = enc.load_state_dict(sd, strict=False)
        bad = [k for k in missing if not (k.startswith(DROPPED_PREFIXES) or k.endswith(DROPPED_SUFFIXES))]
        if bad or unexpected:
            raise ValueError(f"model file does not match the authors' encoder: missing {bad}, unexpected {unexpected}")
        self.enc = enc.eval()
        # torchvision's FPN is the authors' module; its state_dict names are the authors' (§3.6).
        D = e["hidden_dim"]
        self.fpn = FeaturePyramidNetwork([256], D)
        self.fpn.load_state_dict({k[len("feature_pyramid."):]: v for k, v in sd.items()
                                  if k.startswith("feature_pyramid.")}, strict=True)
        self.fpn.eval()
        self.normalizer = {}
        n = self.cfg["normalizer"]
        if n["mode"] == "limits":
            for l in e["lowdim"]:
                self.normalizer[l["key"]] = (torch.from_numpy(tensors[f"normalizer.{l['key']}.min"]),
                                             torch.from_numpy(tensors[f"normalizer.{l['key']}.max"]))

    @property
    def fp16_geometry(self):
        """The runtime's rule (docs/model_format.md §3.1): fp16 compatibility for the authors' source."""
        return self.cfg.get("source") == af.SOURCE


# ----------------------------------------------------------------------------------- functional
def depth_to_metres(depth):
    """u16 mm -> float32 / 1000 (CPU true division, §1.3); float32 metres pass through."""
    if depth.dtype == np.float32:
        return torch.from_numpy(np.ascontiguousarray(depth))
    assert depth.dtype == np.uint16, f"depth dtype {depth.dtype}: expected uint16 mm or float32 m"
    return torch.from_numpy(depth.astype(np.int32)).to(torch.float32) / 1000.0


def rgb_to_unit(rgb_u8):
    """u8 [n, H, W, 3] -> float32 [n, 3, H, W] in [0, 1] (CPU true division, then the clamp)."""
    x = torch.from_numpy(np.ascontiguousarray(rgb_u8)).permute(0, 3, 1, 2).contiguous().to(torch.float32) / 255.0
    return x.clamp(0.0, 1.0)


def clip_normalize(x01):
    return backbone_normalize(x01, "clip")


def backbone_normalize(x01, backbone_type):
    """(x01 - mean) / std with float32 constants: CLIP's for the CLIP backbones, ImageNet's for
    the torchvision ResNets (the authors' resnet.py, configs.md §4.1)."""
    m, s = (CLIP_MEAN, CLIP_STD) if backbone_type == "clip" else (IMAGENET_MEAN, IMAGENET_STD)
    mean = torch.tensor(m, dtype=torch.float32).view(1, 3, 1, 1)
    std = torch.tensor(s, dtype=torch.float32).view(1, 3, 1, 1)
    return ((x01 - mean) / std).contiguous()  # contiguous NCHW (correction 5)


def pinned_transform(T, p):
    """float32 rows ((x*T0 + y*T1) + z*T2) + T3, each op rounded on its own (no FMA)."""
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    rows = [((x * T[i, 0] + y * T[i, 1]) + z * T[i, 2]) + T[i, 3] for i in range(3)]
    return torch.stack(rows, dim=-1)


def deproject(depth_m, K, E, fp16):
    """One camera: depth [H, W] float32 metres, K [3, 3], E = T_world_camera [4, 4] (float32)
    -> world points [H, W, 3] float32 (binary16 values when fp16)."""
    H, W = depth_m.shape
    u = torch.arange(W, dtype=torch.float32).view(1, W)   # integer pixel index, no +0.5 (§2.1)
    v = torch.arange(H, dtype=torch.float32).view(H, 1)
    fx, cx, fy, cy = K[0, 0], K[0, 2], K[1, 1], K[1, 2]
    X = ((u - cx) * depth_m) / fx
    Y = ((v - cy) * depth_m) / fy
    p = torch.stack([X, Y, depth_m], dim=-1)
    if fp16:
        p = p.to(torch.float16).to(torch.float32)
        E = E.to(torch.float16).to(torch.float32)
        # The four products of binary16 values are exact in float32; the sum rounds per op, then
        # once to binary16 (correction 2: the authors' half GEMM accumulates in float32).
        return pinned_transform(E, p).to(torch.float16).to(torch.float32)
    return pinned_transform(E, p)


def undistort(x, y, model, k):
    """librealsense's rs2_deproject_pixel_to_point lens inversion (float32, 10 fixed-point
    iterations): normalised distorted (x, y) -> ideal. model: rs2_distortion (0 none, 2 inverse
    Brown-Conrady, 4 Brown-Conrady); k = (k1, k2, p1, p2, k3). A transcription of librealsense's
    documented formulas, not its code."""
    if model == 0:
        return x, y
    k1, k2, p1, p2, k3 = (torch.tensor(float(v), dtype=torch.float32) for v in k)
    xo, yo = x, y
    for _ in range(10):
        r2 = x * x + y * y
        icdist = 1.0 / (1.0 + ((k3 * r2 + k2) * r2 + k1) * r2)
        xq, yq = (x / icdist, y / icdist) if model == 2 else (x, y)
        dx = 2 * p1 * xq * yq + p2 * (r2 + 2 * xq * xq)
        dy = 2 * p2 * xq * yq + p1 * (r2 + 2 * yq * yq)
        x, y = (xo - dx) * icdist, (yo - dy) * icdist
    return x, y


def deproject_lens(depth_m, K, E, model, k):
    """One camera with a lens (a real sensor; the authors' code has none): undistort each pixel's
    normalised coordinates, then p = d·(x, y, 1) in float32 and T_world_camera."""
    H, W = depth_m.shape
    u = torch.arange(W, dtype=torch.float32).view(1, W).expand(H, W)
    v = torch.arange(H, dtype=torch.float32).view(H, 1).expand(H, W)
    x, y = undistort((u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], model, k)
    return pinned_transform(E, torch.stack([x * depth_m, y * depth_m, depth_m], dim=-1))


def strict_inside(p, lo, hi):
    return ((p > lo) & (p < hi)).all(dim=-1)


def squared_distance_ascending(pos_t, s):
    """d[j] = sum_k (pos[j,k] - pos[s,k])^2 in float32, k ascending, one rounding per op (DGL).
    pos_t is the cloud transposed, [d, N] contiguous, so every column sum reads a contiguous row."""
    t = pos_t - pos_t[:, s:s + 1]
    sq = t * t
    d = sq[0].clone()
    for k in range(1, pos_t.shape[0]):
        d.add_(sq[k])
    return d


def farthest_point_sample(pos, m, start=0, with_margin=True):
    """DGL's farthest_point_sampler on one cloud [N, d] float32, CPU tie rule (encoder.md §6.2).
    Returns (indices int64 [m], margin, ties): margin is the smallest relative gap
    (best - runner_up) / best over the iterations that still had a positive best, where the
    runner-up is the largest distance among points whose vector differs from the winner's (the
    cropped points share one vector, so they count as one); ties counts iterations with margin 0.
    with_margin=False skips that bookkeeping (margin inf, ties 0): the sampler alone, for timing."""
    pos_t = pos.t().contiguous()
    idx = torch.empty(m, dtype=torch.int64)
    idx[0] = start
    dist = None
    margin, ties = math.inf, 0
    for i in range(m - 1):
        d = squared_distance_ascending(pos_t, int(idx[i]))
        dist = d if dist is None else torch.where(dist > d, d, dist)
        best_d = dist.max()
        best = int(torch.nonzero(dist == best_d)[0, 0])   # smallest j among the maxima (strict '>')
        idx[i + 1] = best
        if with_margin and best_d > 0:
            others = ~(pos == pos[best]).all(dim=1)
            if others.any():
                gap = float((best_d - dist[others].max()) / best_d)
                margin = min(margin, gap)
                ties += gap == 0.0
    assert dist is None or torch.isfinite(dist).all(), "FPS: non-finite distance"
    return idx, margin, ties


def nerf_encode(p, dim):
    """NeRFSinusoidalPosEmb(dim): 2^k x, k < dim/6, no pi; per axis [sin x L, cos x L] (§7)."""
    L = dim // 6
    freqs = torch.pow(2, torch.linspace(0, L - 1, L))
    a = p[..., None] * freqs                                  # [M, 3, L]
    return torch.cat([a.sin(), a.cos()], dim=-1).reshape(*p.shape[:-1], 6 * L)


def limits_normalize(x, lo, hi):
    """((x - min) * 2) / (max - min) + (-1), 0 where max == min (encoder.md §13), float32."""
    y = ((x - lo) * 2) / (hi - lo) + (-1)
    return torch.where(hi == lo, torch.zeros_like(y), y)


# -------------------------------------------------------------------------------------- encoder
def _obs_tensor(obs, name):
    t = obs[0].get(name)
    if t is None:
        raise KeyError(f"observation has no '{name}'")
    return t


def points_stage(L, obs):
    """Deprojection, nearest resize, strict crops, zeroing and the hand frame (no grad).
    Returns (points_world [N, 3] before zeroing, mask bool [N], points_hand [N, 3] after zeroing)."""
    e, enc = L.cfg["encoder"], L.enc
    depth = depth_to_metres(_obs_tensor(obs, "depth"))
    Ks = torch.from_numpy(_obs_tensor(obs, "intrinsics")).to(torch.float32)
    Es = torch.from_numpy(_obs_tensor(obs, "extrinsics")).to(torch.float32)
    T_hand_world = torch.from_numpy(_obs_tensor(obs, "hand_mat_inv")).to(torch.float32)
    C, H, W = depth.shape
    assert C == len(e["cameras"]) and [H, W] == e["image_size"], "observation does not match the model's cameras"
    h, w = H // 4, W // 4
    # Every pixel is deprojected, as the authors do, then the [C, 3, H, W] map is resized.
    if "distortion" in obs[0]:   # a lens: the native float path (the fp16 path has no lens model)
        lens, models = obs[0]["distortion"], obs[0]["distortion_model"]
        pw = torch.stack([deproject_lens(depth[c], Ks[c], Es[c], int(models[c]), lens[c]) for c in range(C)])
    else:
        pw = torch.stack([deproject(depth[c], Ks[c], Es[c], L.fp16_geometry) for c in range(C)])
    p32 = F.interpolate(pw.permute(0, 3, 1, 2).contiguous(), size=(h, w), mode="nearest")
    points_world = p32.permute(0, 2, 3, 1).reshape(C * h * w, 3).contiguous()
    mask = torch.ones(points_world.shape[0], dtype=torch.bool)
    if e["do_crop"]:
        lo, hi = enc.boundaries[int(_obs_tensor(obs, "task_id").reshape(-1)[0])]
        mask &= strict_inside(points_world, lo, hi)
    if e["do_hand_crop"]:
        hb = enc.hand_frame_boundaries
        mask &= strict_inside(pinned_transform(T_hand_world, points_world), hb[0], hb[1])
    pz = points_world * mask.to(torch.float32)[:, None]
    points_hand = pinned_transform(T_hand_world, pz) if e["hand_frame"] else pz
    return points_world, mask, points_hand


def encode(model, obs, inject_fps=None, loaded=None, fps_margin=True, perturb_features=None, until=None):
    """Runs the authors' encoder on one observation. `model` and `obs` are st_io.load() results;
    `inject_fps` (int64 [M]) replaces the sampler's indices (encoder.md §15: the end-to-end mode
    with reference indices); `loaded` may pass a LoadedEncoder built once for `model`;
    fps_margin=False skips the margin bookkeeping (timing runs); perturb_features (a function of
    the [N, D] FPN output) models another implementation's rounding (precision_report);
    until="fps_indices" returns once the sampler has run (tools/train caches these stages).
    Returns an OrderedDict of torch tensors named as the fixture contract (docs/encoder_parity.md),
    plus `fps_margin` / `fps_ties` when the sampler ran."""
    L = loaded if loaded is not None else LoadedEncoder(model)
    e, enc = L.cfg["encoder"], L.enc
    D, M = e["hidden_dim"], e["num_points"]
    out = OrderedDict()
    with torch.no_grad():
        points_world, mask, points_hand = points_stage(L, obs)
        out["points_world"] = points_world
        out["mask"] = mask.to(torch.uint8)
        # Image features: CLIP stem + layer1 on all cameras at once (the authors' (b, f, cam)
        # batch), then the single-level FPN ('out' key, §3.3); camera-major point order.
        unit_rgb = rgb_to_unit(_obs_tensor(obs, "rgb"))
        layer1 = enc.backbone(backbone_normalize(unit_rgb, e.get("backbone_type", "clip")))
        feat_map = L.fpn(OrderedDict([("out", layer1)]))["out"]
        features = feat_map.permute(0, 2, 3, 1).reshape(-1, D).contiguous()
        if perturb_features is not None:
            features = perturb_features(features)
        out["layer1"] = layer1
        out["features"] = features
        N = points_world.shape[0]
        fz = features * mask.to(torch.float32)[:, None]   # zeroed, not removed (§4.3)
        out["points_hand"] = points_hand

        # Downsampling.
        mode = e["downsample_mode"]
        if inject_fps is not None:
            idx = torch.as_tensor(np.asarray(inject_fps), dtype=torch.int64).reshape(-1)
            assert idx.numel() == M, f"injected indices: {idx.numel()} != num_points {M}"
        elif mode == "none":
            assert N == M, "downsample_mode none needs num_points == N (encoder.md §6.1)"
            idx = torch.arange(N, dtype=torch.int64)
        else:
            src = fz[:, :FEAT_FPS_CHANNELS].contiguous() if mode == "feat" else points_hand
            idx, margin, ties = farthest_point_sample(src, M, with_margin=fps_margin)
            out["fps_margin"] = torch.tensor([margin], dtype=torch.float64)
            out["fps_ties"] = torch.tensor([ties], dtype=torch.int64)
        out["fps_indices"] = idx
        if until == "fps_indices":
            return out
        ph, fe, mk = points_hand[idx], fz[idx], mask[idx]

        # Per-point features: [pos-encoding, image features, language] (§9).
        nerf = nerf_encode(ph, D) if e["xyz_proj_type"] == "nerf" else ph
        out["nerf"] = nerf
        if e["task"]["type"] == "vector":
            token = enc.get_task_emb(task_emb=torch.from_numpy(_obs_tensor(obs, "task_emb")).to(torch.float32)[None])
        else:
            token = enc.get_task_emb(task_id=torch.from_numpy(_obs_tensor(obs, "task_id")).to(torch.int64).reshape(1))
        lang = enc.lang_proj(token)[0]
        out["lang"] = lang
        blocks = []
        if e["do_pos"]:
            blocks.append(nerf)
        if e["do_image"]:
            blocks.append(fe)
        if e["do_lang"]:
            blocks.append(lang[None].expand(M, D))
        if e["do_rgb"]:
            # configs.md §3: the [0, 1] image before normalisation, bilinear to the feature grid
            # (align_corners=False), camera-major like the points, zeroed by the crop mask.
            h, w = layer1.shape[-2:]
            rgb_small = torch.nn.functional.interpolate(unit_rgb, size=(h, w), mode="bilinear",
                                                        align_corners=False)
            rgb_points = rgb_small.permute(0, 2, 3, 1).reshape(-1, 3)
            out["rgb_points"] = rgb_points
            blocks.append((rgb_points * mask.to(torch.float32)[:, None])[idx])
        point_features = torch.cat(blocks, dim=-1).contiguous()
        out["point_features"] = point_features

        # Attention pooling (the authors' module; its math path with the boolean mask).
        pe = enc.pointcloud_extractor
        assert mk.any(), "every sampled point is cropped: the authors' encoder returns NaN (encoder.md §10.2)"
        O, p = pe.attention(point_features[None, None], mk[None, None])
        z = pe.final_projection(O.reshape(1, 1, -1))[0, 0]
        out["attention"] = p[0, 0]
        out["z"] = z

        # Proprioception: normalise per key, concatenate in config order, MLPProj.
        parts = []
        for l in e["lowdim"]:
            xk = torch.from_numpy(_obs_tensor(obs, l["key"])).to(torch.float32).reshape(1, l["dim"])
            if l["key"] in L.normalizer:
                lo_k, hi_k = L.normalizer[l["key"]]
                xk = limits_normalize(xk, lo_k.reshape(1, -1), hi_k.reshape(1, -1))
            parts.append(xk)
        low = torch.cat(parts, dim=-1)
        out["lowdim_normalized"] = low[0]
        out["z_low"] = enc.lowdim_encoder(low[None])[0, 0]
        out["task_token"] = token[0]
    return out


# ------------------------------------------------------------------------------- precision report
def _rel(a, b):
    a, b = a.detach().to(torch.float64), b.detach().to(torch.float64)
    return float((a - b).abs().max() / max(float(b.abs().max()), 1e-30))


def precision_report(model, obs):
    """How far the float32 reference is from float64 maths on the same stage inputs, and what the
    authors' own einsum would change in the hand frame (docs/encoder_parity.md's tolerances).
    Returns an OrderedDict name -> number."""
    import copy
    L = LoadedEncoder(model)
    st = encode(model, obs, loaded=L)
    e = L.cfg["encoder"]
    r = OrderedDict()
    enc64, fpn64 = copy.deepcopy(L.enc).double(), copy.deepcopy(L.fpn).double()
    T = torch.from_numpy(obs[0]["hand_mat_inv"]).to(torch.float32)
    with torch.no_grad():
        x = backbone_normalize(rgb_to_unit(obs[0]["rgb"]), e.get("backbone_type", "clip")).double()
        l64 = enc64.backbone(x)
        f64 = fpn64(OrderedDict([("out", st["layer1"].double())]))["out"]
        D = f64.shape[1]
        r["layer1 (rel. to max |.|)"] = _rel(st["layer1"], l64)
        r["features given layer1"] = _rel(st["features"], f64.permute(0, 2, 3, 1).reshape(-1, D))
        idx = st["fps_indices"]
        mk = st["mask"].bool()[idx]
        if e["xyz_proj_type"] == "nerf":
            r["nerf (abs)"] = float((st["nerf"].double() - nerf_encode(st["points_hand"][idx].double(), D)).abs().max())
        pe = enc64.pointcloud_extractor
        O, p = pe.attention(st["point_features"].double()[None, None], mk[None, None])
        r["attention given point_features"] = _rel(st["attention"], p[0, 0])
        r["z given point_features"] = _rel(st["z"], pe.final_projection(O.reshape(1, 1, -1))[0, 0])
        r["z_low given lowdim_normalized"] = _rel(st["z_low"], enc64.lowdim_encoder(st["lowdim_normalized"].double()[None]))
        r["lang given task_token"] = _rel(st["lang"], enc64.lang_proj(st["task_token"].double()[None])[0])
        # The authors' hand frame is an einsum (a bmm); ours is the pinned order (correction 1).
        P = st["points_world"] * st["mask"].to(torch.float32)[:, None]
        ph = torch.einsum("nd,id->ni", torch.cat([P, torch.ones(P.shape[0], 1)], 1), T)[:, :3]
        r["points_hand coordinates differing from einsum"] = int((ph != st["points_hand"]).sum())
        r["points_hand max |pinned - einsum|"] = float((ph - st["points_hand"]).abs().max())
        if e["do_hand_crop"]:
            q = torch.einsum("nd,id->ni", torch.cat([st["points_world"], torch.ones(P.shape[0], 1)], 1), T)[:, :3]
            hb = L.enc.hand_frame_boundaries
            r["hand-box decisions differing from einsum"] = int(
                (strict_inside(q, hb[0], hb[1]) != strict_inside(pinned_transform(T, st["points_world"]), hb[0],
                                                                  hb[1])).sum())
    if "fps_margin" in st:
        r["fps_margin"] = float(st["fps_margin"][0])
        r["fps_ties"] = int(st["fps_ties"][0])
    # Another implementation's features: each value moved by up to k float32 ulps at random.
    for k in (4, 64):
        g = torch.Generator().manual_seed(k)

        def jitter(f, k=k, g=g):
            steps = torch.randint(-k, k + 1, f.shape, generator=g).to(torch.float32)
            return f + steps * f.abs() * 2.0 ** -24
        inj = encode(model, obs, loaded=L, inject_fps=st["fps_indices"].numpy(), perturb_features=jitter)
        r[f"features +-{k} ulp, indices injected: z rel. change"] = _rel(inj["z"], st["z"])
        if "fps_margin" in st and e["downsample_mode"] == "feat":
            free = encode(model, obs, loaded=L, perturb_features=jitter)
            a, b = set(free["fps_indices"].tolist()), set(st["fps_indices"].tolist())
            r[f"features +-{k} ulp, free-running: FPS index-set overlap"] = len(a & b) / len(b)
            r[f"features +-{k} ulp, free-running: first differing FPS position"] = int(
                next((i for i, (x, y) in enumerate(zip(free["fps_indices"].tolist(), st["fps_indices"].tolist()))
                      if x != y), -1))
            r[f"features +-{k} ulp, free-running: z rel. change"] = _rel(free["z"], st["z"])
    return r


def main(argv=None):
    import argparse
    from reference import st_io
    ap = argparse.ArgumentParser(description="Prints the reference's stage shapes and its precision report.")
    ap.add_argument("model", help="adapt3r model file (.safetensors)")
    ap.add_argument("obs", help="observation file (.safetensors)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    model, obs = st_io.load(args.model), st_io.load(args.obs)
    for k, v in encode(model, obs).items():
        print(f"{k:20s} {str(v.dtype):14s} {list(v.shape)}")
    for k, v in precision_report(model, obs).items():
        print(f"{k:48s} {v:.3g}" if isinstance(v, float) else f"{k:48s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
