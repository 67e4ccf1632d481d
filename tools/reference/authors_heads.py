#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""PyTorch modules with the module trees of the authors' ACT and BAKU heads (pairlab/Adapt3R@9563f06),
written from shared/reference/heads.md §2-§3 (not copied): same attribute names, registration order
and tensor shapes, so `state_dict()` keys equal the authors' (`act_model.*`, `trunk.*`,
`_action_head.*` once attached to a policy), plus plain inference functions:

  act_forward(policy, z_perc, z_low, lang)  -> [B, C, A]   (heads.md §2.2-2.3, normalised space)
  baku_forward(policy, z_perc, z_low, lang) -> [B, C, A]   (heads.md §3.2-3.3, identity normaliser)

with z_perc [B, fs, D], z_low [B, fs, D], lang [B, D]. Both run in eval mode (dropout off) and
compute what the authors' code executes, including ACT's six discarded decoder layers.

Needs only Debian's python3-torch. Run with /usr/bin/python3.
"""
import math

import torch
import torch.nn as nn
import torch.nn.functional as F


# ------------------------------------------------------------------------------------------- ACT
class TransformerEncoderLayer(nn.Module):
    """DETR post-norm encoder layer: self-attention with the position added to q and k, ReLU FFN."""

    def __init__(self, d_model, nhead, dim_feedforward):
        super().__init__()
        self.self_attn = nn.MultiheadAttention(d_model, nhead)
        self.linear1 = nn.Linear(d_model, dim_feedforward)
        self.linear2 = nn.Linear(dim_feedforward, d_model)
        self.norm1 = nn.LayerNorm(d_model)
        self.norm2 = nn.LayerNorm(d_model)

    def forward(self, x, pos):  # x, pos: [S, B, D] (sequence first)
        qk = x + pos
        x = self.norm1(x + self.self_attn(qk, qk, x)[0])
        return self.norm2(x + self.linear2(F.relu(self.linear1(x))))


class TransformerDecoderLayer(nn.Module):
    """DETR post-norm decoder layer: self-attention, cross-attention on the memory, ReLU FFN."""

    def __init__(self, d_model, nhead, dim_feedforward):
        super().__init__()
        self.self_attn = nn.MultiheadAttention(d_model, nhead)
        self.multihead_attn = nn.MultiheadAttention(d_model, nhead)
        self.linear1 = nn.Linear(d_model, dim_feedforward)
        self.linear2 = nn.Linear(dim_feedforward, d_model)
        self.norm1 = nn.LayerNorm(d_model)
        self.norm2 = nn.LayerNorm(d_model)
        self.norm3 = nn.LayerNorm(d_model)

    def forward(self, t, memory, pos, query_pos):
        q = t + query_pos
        t = self.norm1(t + self.self_attn(q, q, t)[0])
        a = self.multihead_attn(t + query_pos, memory + pos, memory)[0]
        t = self.norm2(t + a)
        return self.norm3(t + self.linear2(F.relu(self.linear1(t))))


class TransformerEncoder(nn.Module):
    """A stack of post-norm encoder layers, no final norm (DETR creates one only for pre-norm)."""

    def __init__(self, d_model, nhead, dim_feedforward, num_layers):
        super().__init__()
        self.layers = nn.ModuleList(TransformerEncoderLayer(d_model, nhead, dim_feedforward)
                                    for _ in range(num_layers))

    def forward(self, x, pos):
        for layer in self.layers:
            x = layer(x, pos)
        return x


class TransformerDecoder(nn.Module):
    def __init__(self, d_model, nhead, dim_feedforward, num_layers):
        super().__init__()
        self.layers = nn.ModuleList(TransformerDecoderLayer(d_model, nhead, dim_feedforward)
                                    for _ in range(num_layers))
        self.norm = nn.LayerNorm(d_model)

    def forward(self, t, memory, pos, query_pos):
        """Returns the intermediate stack [L, C, B, D]: norm(output of layer l) for every l (the
        authors' return_intermediate=True, hard-wired in build_transformer)."""
        outs = []
        for layer in self.layers:
            t = layer(t, memory, pos, query_pos)
            outs.append(self.norm(t))
        return torch.stack(outs)


class Transformer(nn.Module):
    def __init__(self, d_model, nhead, dim_feedforward, enc_layers, dec_layers):
        super().__init__()
        self.encoder = TransformerEncoder(d_model, nhead, dim_feedforward, enc_layers)
        self.decoder = TransformerDecoder(d_model, nhead, dim_feedforward, dec_layers)
        self.d_model = d_model
        self.nhead = nhead


def sinusoid_table(n_position, d):
    """The CVAE encoder's 1-D sinusoid (heads.md §2.1): sin at even j, cos at odd j."""
    pos = torch.arange(n_position, dtype=torch.float64)[:, None]
    j = torch.arange(d, dtype=torch.float64)[None, :]
    angle = pos / torch.pow(10000.0, 2 * torch.div(j, 2, rounding_mode="floor") / d)
    table = torch.where(j.long() % 2 == 0, torch.sin(angle), torch.cos(angle))
    return table.to(torch.float32)[None]


class DETRVAE(nn.Module):
    """`act_model` (heads.md §2.1, §2.4). The CVAE encoder (`encoder`), `cls_embed`,
    `encoder_action_proj`, `latent_proj`, `is_pad_head` and `pos_table` exist for training only."""

    LATENT_DIM = 32  # hard-coded in the authors' DETRVAE

    def __init__(self, chunk_size, action_dim, d_model=256, nhead=8, dim_feedforward=1024, enc_layers=4,
                 dec_layers=7, cvae_layers=4, fs=1):
        super().__init__()
        self.num_queries = chunk_size
        self.transformer = Transformer(d_model, nhead, dim_feedforward, enc_layers, dec_layers)
        self.encoder = TransformerEncoder(d_model, nhead, dim_feedforward, cvae_layers)
        self.action_head = nn.Linear(d_model, action_dim)
        self.is_pad_head = nn.Linear(d_model, 1)
        self.query_embed = nn.Embedding(chunk_size, d_model)
        self.cls_embed = nn.Embedding(1, d_model)
        self.encoder_action_proj = nn.Linear(action_dim, d_model)
        self.latent_proj = nn.Linear(d_model, 2 * self.LATENT_DIM)
        self.register_buffer("pos_table", sinusoid_table(1 + chunk_size + 2 * fs, d_model))
        self.latent_out_proj = nn.Linear(self.LATENT_DIM, d_model)
        self.additional_pos_embed = nn.Embedding(2 + 2 * fs, d_model)


def act_model(chunk_size, action_dim, d_model=256, nhead=8, dim_feedforward=1024, enc_layers=4, dec_layers=7):
    return DETRVAE(chunk_size, action_dim, d_model, nhead, dim_feedforward, enc_layers, dec_layers)


def act_model_from_config(pol, action_dim):
    """`act_model` as ACT.__init__ builds it from the resolved `algo.policy` config."""
    tr = pol["act_model"]["transformer"]
    return act_model(pol["chunk_size"], action_dim, tr["hidden_dim"], tr["nheads"], tr["dim_feedforward"],
                     tr["enc_layers"], tr["dec_layers"])


def detrvae_inference(m, z_perc, z_low, lang, latent=None):
    """DETRVAE.forward with actions=None: memory = [lang, latent_out_proj(latent), z_low, z_perc]
    (sequence first), learned positions, zero queries; hs = decoder output [0] (layer 0)."""
    B = lang.shape[0]
    if latent is None:
        latent = torch.zeros(B, m.LATENT_DIM, dtype=lang.dtype)
    src = torch.cat([lang[None], m.latent_out_proj(latent)[None], z_low.transpose(0, 1), z_perc.transpose(0, 1)], 0)
    pos = m.additional_pos_embed.weight[:, None].repeat(1, B, 1)
    query_pos = m.query_embed.weight[:, None].repeat(1, B, 1)
    memory = m.transformer.encoder(src, pos)
    hs = m.transformer.decoder(torch.zeros_like(query_pos), memory, pos, query_pos)  # [L, C, B, D]
    hs = hs.transpose(1, 2)[0]  # [B, C, D]: only decoder layer 0 reaches the output (heads.md §2.3)
    return m.action_head(hs)


def act_forward(policy, z_perc, z_low, lang):
    """The authors' ACT inference output [B, C, A] (normalised action space, not clamped)."""
    m = policy.act_model if hasattr(policy, "act_model") else policy
    m.eval()
    with torch.no_grad():
        return detrvae_inference(m, z_perc, z_low, lang)


# ------------------------------------------------------------------------------------------ BAKU
class CausalSelfAttention(nn.Module):
    def __init__(self, n_embd, n_head, block_size):
        super().__init__()
        self.c_attn = nn.Linear(n_embd, 3 * n_embd)
        self.c_proj = nn.Linear(n_embd, n_embd)
        # A buffer, not a Linear bias: the lower-triangular causal mask (heads.md §3.4).
        self.register_buffer("bias", torch.tril(torch.ones(block_size, block_size)).view(1, 1, block_size, block_size))
        self.n_head = n_head
        self.n_embd = n_embd

    def forward(self, x):
        B, T, E = x.shape
        hd = E // self.n_head
        q, k, v = self.c_attn(x).split(E, dim=2)
        q, k, v = (t.reshape(B, T, self.n_head, hd).transpose(1, 2) for t in (q, k, v))
        att = (q @ k.transpose(-2, -1)) * (1.0 / math.sqrt(hd))
        att = att.masked_fill(self.bias[:, :, :T, :T] == 0, float("-inf")).softmax(-1)
        y = (att @ v).transpose(1, 2).reshape(B, T, E)
        return self.c_proj(y)


def gelu_tanh(x):
    return 0.5 * x * (1.0 + torch.tanh(math.sqrt(2.0 / math.pi) * (x + 0.044715 * torch.pow(x, 3.0))))


class MLP(nn.Module):
    def __init__(self, n_embd):
        super().__init__()
        self.c_fc = nn.Linear(n_embd, 4 * n_embd)
        self.c_proj = nn.Linear(4 * n_embd, n_embd)

    def forward(self, x):
        return self.c_proj(gelu_tanh(self.c_fc(x)))


class Block(nn.Module):
    """Pre-norm GPT block: x + attn(ln_1(x)), then x + mlp(ln_2(x))."""

    def __init__(self, n_embd, n_head, block_size):
        super().__init__()
        self.ln_1 = nn.LayerNorm(n_embd)
        self.attn = CausalSelfAttention(n_embd, n_head, block_size)
        self.ln_2 = nn.LayerNorm(n_embd)
        self.mlp = MLP(n_embd)

    def forward(self, x):
        x = x + self.attn(self.ln_1(x))
        return x + self.mlp(self.ln_2(x))


class GPT(nn.Module):
    def __init__(self, block_size, input_dim, output_dim, n_layer, n_head, n_embd):
        super().__init__()
        self.block_size = block_size
        self.transformer = nn.ModuleDict(dict(
            wte=nn.Linear(input_dim, n_embd),  # a token projection, not an embedding table
            wpe=nn.Embedding(block_size, n_embd),
            drop=nn.Dropout(0.1),
            h=nn.ModuleList(Block(n_embd, n_head, block_size) for _ in range(n_layer)),
            ln_f=nn.LayerNorm(n_embd)))
        self.lm_head = nn.Linear(n_embd, output_dim, bias=False)

    def forward(self, u):
        T = u.shape[1]
        x = self.transformer.wte(u) + self.transformer.wpe(torch.arange(T))[None]
        for block in self.transformer.h:
            x = block(x)
        return self.lm_head(self.transformer.ln_f(x))


class GPTTrunk(nn.Module):
    """`trunk`: GPT(block_size 65, n_layer 8, n_head 4, width hidden_dim) over
    [lang, perception…, lowdim…, _action_token] (heads.md §3.1-3.2)."""

    def __init__(self, repr_dim, hidden_dim, n_layer=8, n_head=4, block_size=65):
        super().__init__()
        self._action_token = nn.Parameter(torch.randn(repr_dim))
        self._policy = GPT(block_size, repr_dim, hidden_dim, n_layer, n_head, hidden_dim)


class DeterministicHead(nn.Module):
    """`_action_head`: num_layers × (Linear, ReLU), Linear to A·C, Tanh (net.0 … net.2L+1)."""

    def __init__(self, input_size, output_size, hidden_size, num_layers=2):
        super().__init__()
        sizes = [input_size] + [hidden_size] * num_layers
        layers = []
        for i in range(num_layers):
            layers += [nn.Linear(sizes[i], sizes[i + 1]), nn.ReLU()]
        layers += [nn.Linear(sizes[-1], output_size), nn.Tanh()]
        self.net = nn.Sequential(*layers)


def baku_modules(chunk_size, action_dim, embed_dim=256, hidden_dim=256, n_layer=8, n_head=4, block_size=65,
                 head_hidden_size=None, head_num_layers=2):
    """Returns (trunk, _action_head) as Baku.__init__ builds them (the authors' head width is
    hidden_dim; head_hidden_size lets tests vary it independently)."""
    trunk = GPTTrunk(embed_dim, hidden_dim, n_layer, n_head, block_size)
    head = DeterministicHead(hidden_dim, action_dim * chunk_size, head_hidden_size or hidden_dim, head_num_layers)
    return trunk, head


def baku_forward(policy, z_perc, z_low, lang, chunk_size):
    """The authors' BAKU inference output [B, C, A]: tokens [lang, z_perc…, z_low…, action token],
    the GPT, the action token's feature, the head's tanh mean, time-major reshape, clamp."""
    trunk, head = policy.trunk, policy._action_head
    trunk.eval()
    head.eval()
    with torch.no_grad():
        B = lang.shape[0]
        tok = trunk._action_token[None, None].expand(B, 1, -1)
        u = torch.cat([lang[:, None], z_perc, z_low, tok], 1)
        feats = trunk._policy(u)
        per_step = z_perc.shape[1] + z_low.shape[1] + 1
        r = feats[:, 1:][:, per_step - 1::per_step]  # [B, 1, hidden]: the action token's output
        mu = head.net(r)  # [B, 1, C·A]
        a = mu.reshape(B, 1, chunk_size, -1).transpose(1, 2)[:, :, -1]  # action[b, t, d] = mu[t·A + d]
        return a.clamp(-1.0, 1.0)


class _Holder(nn.Module):
    pass


def baku_policy(chunk_size, action_dim, **kw):
    """A module with the policy-level BAKU prefixes `trunk.*` and `_action_head.*`."""
    p = _Holder()
    p.trunk, p._action_head = baku_modules(chunk_size, action_dim, **kw)
    return p


def act_policy(chunk_size, action_dim, **kw):
    """A module with the policy-level ACT prefix `act_model.*`."""
    p = _Holder()
    p.act_model = act_model(chunk_size, action_dim, **kw)
    return p


def _self_check():
    """heads.md §2.5 / §3.5 parameter counts (the correction: 4,218,631 ACT parameters influence
    the output at C = 10, i.e. 4,226,823 minus latent_out_proj.weight)."""
    for C, total in ((10, 13725512), (16, 13727048)):
        n = sum(p.numel() for p in act_model(C, 7).parameters())
        assert n == total, (C, n)
    for C, total in ((15, 6625385), (16, 6627184)):
        t, h = baku_modules(C, 7)
        n = sum(p.numel() for p in t.parameters()) + sum(p.numel() for p in h.parameters())
        assert n == total, (C, n)
    m = act_model(10, 7)
    used = sum(p.numel() for n, p in m.named_parameters()
               if not (n.startswith("encoder.") or n.startswith("cls_embed") or n.startswith("encoder_action_proj")
                       or n.startswith("latent_proj") or n.startswith("is_pad_head")
                       or n == "latent_out_proj.weight"
                       or any(n.startswith(f"transformer.decoder.layers.{i}.") for i in range(1, 7))))
    assert used == 4218631, used
    print("authors_heads: parameter counts match heads.md")


if __name__ == "__main__":
    _self_check()
