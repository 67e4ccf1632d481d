#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""PyTorch modules of the authors' Diffusion Policy head (pairlab/Adapt3R@9563f06, whose UNet is
the original Diffusion Policy ConditionalUnet1D), written from shared/reference/heads.md §4, not
copied: the same attribute names, registration order and shapes, so `state_dict()` keys and
`parameters()` order equal the authors' (`networks.diffusion_model.net.…`, heads.md §4.6).

Also a DDIM sampler transcribed from the semantics of diffusers 0.30's DDIMScheduler at the
authors' configuration (heads.md §4.4; diffusers itself is not needed), and `dp_forward`, the
decoder-only inference path (global conditioning of §4.2, then the DDIM loop) with the initial
noise as an input (§4.5).

Needs only Debian's python3-torch. Run with /usr/bin/python3.
"""
import math

import numpy as np
import torch
import torch.nn as nn


# ------------------------------------------------------------------------------------------ UNet
class SinusoidalPosEmb(nn.Module):
    """[sin(t·f_0..f_{h-1}), cos(t·f_0..f_{h-1})], f_j = exp(-j·ln(10000)/(h-1)), h = dim/2:
    the sin block then the cos block (not interleaved), in float32."""

    def __init__(self, dim):
        super().__init__()
        self.dim = dim

    def forward(self, t):
        half = self.dim // 2
        c = math.log(10000) / (half - 1)
        freq = torch.exp(torch.arange(half, device=t.device) * -c)
        arg = t[:, None] * freq[None, :]
        return torch.cat((arg.sin(), arg.cos()), dim=-1)


class Conv1dBlock(nn.Module):
    """Conv1d(k, padding k//2) → GroupNorm(n_groups) → Mish, as `block.{0,1,2}`."""

    def __init__(self, cin, cout, kernel_size, n_groups=8):
        super().__init__()
        self.block = nn.Sequential(nn.Conv1d(cin, cout, kernel_size, padding=kernel_size // 2),
                                   nn.GroupNorm(n_groups, cout), nn.Mish())

    def forward(self, x):
        return self.block(x)


class ConditionalResidualBlock1D(nn.Module):
    """Two Conv1dBlocks with a FiLM (scale and bias, no "1 +") between them, computed from the
    Mish of the global feature; residual 1x1 conv when the widths differ."""

    def __init__(self, cin, cout, cond_dim, kernel_size=3, n_groups=8):
        super().__init__()
        self.blocks = nn.ModuleList([Conv1dBlock(cin, cout, kernel_size, n_groups),
                                     Conv1dBlock(cout, cout, kernel_size, n_groups)])
        self.out_channels = cout
        self.cond_encoder = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * cout), nn.Unflatten(-1, (-1, 1)))
        self.residual_conv = nn.Conv1d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x, cond):
        h = self.blocks[0](x)
        e = self.cond_encoder(cond).reshape(cond.shape[0], 2, self.out_channels, 1)
        h = e[:, 0, ...] * h + e[:, 1, ...]
        h = self.blocks[1](h)
        return h + self.residual_conv(x)


class Downsample1d(nn.Module):
    def __init__(self, dim):
        super().__init__()
        self.conv = nn.Conv1d(dim, dim, 3, 2, 1)

    def forward(self, x):
        return self.conv(x)


class Upsample1d(nn.Module):
    def __init__(self, dim):
        super().__init__()
        self.conv = nn.ConvTranspose1d(dim, dim, 4, 2, 1)

    def forward(self, x):
        return self.conv(x)


class ConditionalUnet1D(nn.Module):
    """Registration order as the authors': mid_modules, diffusion_step_encoder, up_modules,
    down_modules, final_conv (heads.md §4.6). Input/output [B, C, A]."""

    def __init__(self, input_dim, global_cond_dim, diffusion_step_embed_dim=256, down_dims=(256, 512, 1024),
                 kernel_size=3, n_groups=8):
        super().__init__()
        dims = [input_dim] + list(down_dims)
        pairs = list(zip(dims[:-1], dims[1:]))
        dsed = diffusion_step_embed_dim
        cond_dim = dsed + global_cond_dim
        mid = dims[-1]

        def R(i, o):
            return ConditionalResidualBlock1D(i, o, cond_dim, kernel_size, n_groups)

        self.mid_modules = nn.ModuleList([R(mid, mid), R(mid, mid)])
        self.diffusion_step_encoder = nn.Sequential(SinusoidalPosEmb(dsed), nn.Linear(dsed, 4 * dsed), nn.Mish(),
                                                    nn.Linear(4 * dsed, dsed))
        # Up path: len(pairs) - 1 levels, each with an Upsample (the reference's is_last test
        # cannot be true there).
        self.up_modules = nn.ModuleList([
            nn.ModuleList([R(2 * o, i), R(i, i), Upsample1d(i)]) for i, o in reversed(pairs[1:])])
        self.down_modules = nn.ModuleList([
            nn.ModuleList([R(i, o), R(o, o), Downsample1d(o) if k < len(pairs) - 1 else nn.Identity()])
            for k, (i, o) in enumerate(pairs)])
        self.final_conv = nn.Sequential(Conv1dBlock(down_dims[0], down_dims[0], kernel_size, n_groups),
                                        nn.Conv1d(down_dims[0], input_dim, 1))

    def forward(self, sample, timestep, global_cond, trace=None):
        x = sample.moveaxis(-1, -2)
        t = timestep if torch.is_tensor(timestep) else torch.tensor(timestep, dtype=torch.long)
        t = t.expand(x.shape[0])
        g = torch.cat([self.diffusion_step_encoder(t), global_cond], dim=-1)
        skips = []
        for k, (r1, r2, down) in enumerate(self.down_modules):
            x = r2(r1(x, g), g)
            skips.append(x)
            x = down(x)
            if trace is not None:
                trace[f"down{k}"] = x
        for k, m in enumerate(self.mid_modules):
            x = m(x, g)
            if trace is not None:
                trace[f"mid{k}"] = x
        for k, (r1, r2, up) in enumerate(self.up_modules):
            x = torch.cat((x, skips.pop()), dim=1)
            x = up(r2(r1(x, g), g))
            if trace is not None:
                trace[f"up{k}"] = x
        return self.final_conv(x).moveaxis(-1, -2)


class DiffusionModel(nn.Module):
    """Holds `net` (the UNet) and the scheduler settings; `get_action` is the DDIM loop."""

    def __init__(self, action_dim, global_cond_dim, diffusion_step_emb_dim=256, down_dims=(256, 512, 1024),
                 chunk_size=16, diffusion_inf_steps=10, num_train_timesteps=100, kernel_size=3, n_groups=8):
        super().__init__()
        self.net = ConditionalUnet1D(action_dim, global_cond_dim, diffusion_step_emb_dim, down_dims, kernel_size,
                                     n_groups)
        self.action_dim, self.chunk_size, self.diffusion_inf_steps = action_dim, chunk_size, diffusion_inf_steps
        self.scheduler = DDIM(num_train_timesteps)

    @classmethod
    def from_policy_config(cls, pol, action_dim):
        dm = pol["diffusion_model_factory"]
        return cls(action_dim, dm["global_cond_dim"], dm["diffusion_step_emb_dim"], dm["down_dims"],
                   dm["chunk_size"], dm["diffusion_inf_steps"], dm["noise_scheduler"].get("num_train_timesteps", 1000),
                   dm.get("kernel_size", 3), dm.get("n_groups", 8))


# ------------------------------------------------------------------------------------------ DDIM
def betas_for_alpha_bar(n, max_beta=0.999):
    """squaredcos_cap_v2: β_i = min(1 - ᾱ((i+1)/n)/ᾱ(i/n), max_beta), ᾱ(s) = cos((s+0.008)/1.008·π/2)²,
    in Python double, stored as float32."""
    def abar(s):
        return math.cos((s + 0.008) / 1.008 * math.pi / 2) ** 2
    return torch.tensor([min(1 - abar((i + 1) / n) / abar(i / n), max_beta) for i in range(n)],
                        dtype=torch.float32)


class DDIM:
    """DDIMScheduler (diffusers 0.30) at the authors' settings: squaredcos_cap_v2, epsilon
    prediction, clip_sample (range 1), set_alpha_to_one, 'leading' spacing, steps_offset 0,
    eta = 0. Tensor arithmetic in the library's order (0-d float32 tensors times the sample)."""

    def __init__(self, num_train_timesteps=100, clip_sample=True, clip_sample_range=1.0, set_alpha_to_one=True,
                 steps_offset=0):
        self.num_train_timesteps = num_train_timesteps
        self.betas = betas_for_alpha_bar(num_train_timesteps)
        self.alphas = 1.0 - self.betas
        self.alphas_cumprod = torch.cumprod(self.alphas, dim=0)
        self.final_alpha_cumprod = torch.tensor(1.0, dtype=torch.float32) if set_alpha_to_one else self.alphas_cumprod[0]
        self.eta = 0.0  # step() is called without eta
        self.clip_sample, self.clip_sample_range, self.steps_offset = clip_sample, clip_sample_range, steps_offset
        self.timesteps = None
        self.num_inference_steps = None

    def set_timesteps(self, n):
        self.num_inference_steps = n
        ratio = self.num_train_timesteps // n
        self.timesteps = torch.from_numpy((np.arange(0, n) * ratio).round()[::-1].copy().astype(np.int64))
        self.timesteps += self.steps_offset

    def step(self, eps, t, x):
        t = int(t)
        prev = t - self.num_train_timesteps // self.num_inference_steps
        ab = self.alphas_cumprod[t]
        ab_prev = self.alphas_cumprod[prev] if prev >= 0 else self.final_alpha_cumprod
        beta = 1 - ab
        x0 = (x - beta ** 0.5 * eps) / ab ** 0.5
        if self.clip_sample:
            x0 = x0.clamp(-self.clip_sample_range, self.clip_sample_range)
        beta_prev = 1 - ab_prev
        variance = (beta_prev / beta) * (1 - ab / ab_prev)
        std = self.eta * variance ** 0.5  # a float32 0-d tensor, 0 at eta = 0
        direction = (1 - ab_prev - std ** 2) ** 0.5 * eps
        return ab_prev ** 0.5 * x0 + direction


# ------------------------------------------------------------------------------- decoder forward
def global_cond(policy, z_perc, z_low, lang):
    """heads.md §4.2 at fs = 1: cond = [obs_proj([z_perc, z_low]), lang], [B, 512]."""
    obs = policy.networks.obs_proj(torch.cat([z_perc, z_low], dim=-1))
    return torch.cat([obs, lang], dim=-1)


def dp_forward(policy, z_perc, z_low, lang, noise, trace=None):
    """Decoder-only DP inference: actions [B, C, A] in the normalised space from z_perc [B, E],
    z_low [B, L], lang [B, T] and the initial noise x_T [B, C, A]. `trace` (a list) receives
    (t, eps, x) after every step."""
    dm = policy.networks.diffusion_model
    with torch.no_grad():
        cond = global_cond(policy, z_perc, z_low, lang)
        sched = dm.scheduler
        sched.set_timesteps(dm.diffusion_inf_steps)
        x = noise
        for t in sched.timesteps:
            eps = dm.net(x, t, cond)
            x = sched.step(eps, t, x)
            if trace is not None:
                trace.append((int(t), eps.clone(), x.clone()))
    return x
