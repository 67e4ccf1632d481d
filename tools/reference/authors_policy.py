# SPDX-License-Identifier: MIT
"""A whole policy in the reference: the authors'-format module tree of a checkpoint
(authors_format.Policy) with its weights, the model-file view of it that reference_encoder.encode
takes, the head's chunk from the encoder's tokens and the action un-normalisation. Used by
adapt3r.check (python/adapt3r/check.py) and tests/policy/test_policy_e2e.py."""
import json

import numpy as np


def reference_policy(ckpt, weights):
    """The authors'-format torch module with the checkpoint's weights (EMA shadow parameters for
    --weights ema, as the exporter takes them), in eval mode."""
    from reference import authors_format as af
    policy = af.Policy(ckpt["config"])
    state = {k: v for k, v in ckpt["model"].items() if k != "ema"}
    boundaries = state.get("encoder.boundaries")
    if boundaries is not None:  # the box table's row count comes from the checkpoint
        policy.encoder.register_buffer("boundaries", boundaries.clone())
    missing, unexpected = policy.load_state_dict(state, strict=False)
    if missing or unexpected:
        raise ValueError(f"the checkpoint does not match its config's module tree: missing {missing}, "
                         f"unexpected {unexpected}")
    if weights == "ema":
        shadow = iter(ckpt["model"]["ema"]["shadow_params"])
        for p in policy.networks.parameters():
            p.data.copy_(next(shadow))
    return policy.eval()


def reference_model(policy, ckpt, exported):
    """(tensors, metadata) as a model file would hold them, but with the reference policy's
    encoder weights and the checkpoint's normalisation limits; only the configuration (and any
    tensor the checkpoint does not hold, listed in the second result) comes from the export."""
    tensors, meta = exported
    cfg = json.loads(meta["adapt3r.config"])
    out, from_export = {}, []
    sd = {f"encoder.{k}": v.detach().numpy() for k, v in policy.encoder.state_dict().items()}
    stats = ckpt.get("norm_stats") or {}
    for name, value in tensors.items():
        if name.startswith("encoder.") and name in sd:
            out[name] = sd[name].astype(value.dtype).reshape(value.shape)
        elif name.startswith("normalizer."):
            key, side = name[len("normalizer."):].rsplit(".", 1)
            if key in stats and side in stats[key]:
                out[name] = np.asarray(stats[key][side], value.dtype).reshape(value.shape)
            else:
                out[name], _ = value, from_export.append(name)
        else:
            out[name] = value
            if name.startswith("encoder."):
                from_export.append(name)
    return (out, meta), cfg, from_export


def reference_chunk(policy, cfg, stages, noise=None):
    """The head's normalised chunk [C, A] from the reference encoder's tokens."""
    import torch
    from reference import authors_diffusion, authors_heads
    z, z_low, lang = stages["z"][None], stages["z_low"][None], stages["task_token"][None]
    head, C = cfg["head"]["type"], cfg["policy"]["chunk_size"]
    with torch.no_grad():
        if head == "act":
            y = authors_heads.act_forward(policy, z[:, None], z_low[:, None], lang)
        elif head == "baku":
            y = authors_heads.baku_forward(policy, z[:, None], z_low[:, None], lang, C)
        else:
            y = authors_diffusion.dp_forward(policy, z, z_low, lang, torch.from_numpy(noise)[None])
    return y[0].numpy().astype(np.float32)


def unnormalize(y, tensors, cfg):
    """The authors' limits map of the actions, [output_min, output_max] → [min, max], float32."""
    n = cfg["normalizer"]
    if n["mode"] != "limits":
        return y
    lo = tensors["normalizer.actions.min"].astype(np.float32).reshape(-1, y.shape[-1])
    hi = tensors["normalizer.actions.max"].astype(np.float32).reshape(-1, y.shape[-1])
    o_lo, o_hi = np.float32(n["output_min"]), np.float32(n["output_max"])
    return ((y - o_lo) * (hi - lo)) / (o_hi - o_lo) + lo
