#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Behaviour cloning of an Adapt3R encoder + ACT head on adapt3r-sim demonstrations (robomimic
HDF5, docs/sim.md), on the CPU, with Debian's python3-torch:

  /usr/bin/python3 tools/train/train_act.py --demos demos.hdf5 --out DIR [--epochs N] [--seed S]

DIR receives `policy.pth` (the dict the authors' scripts/train.py saves: `model` = the policy's
state_dict under the authors' module names, `config` = the resolved config, `norm_stats`), the
exported model `model.safetensors` (tools/export_checkpoint.py, unchanged),
`parity_observation.safetensors` and `parity_expected.safetensors` (an observation and what this
code's torch modules compute on it, for the C++ parity test),
`train_log.json` and, with python3-matplotlib, `loss.png`. docs/training.md says what it does
and what it measured.

The backbone (CLIP ModifiedResNet-50 stem + layer1) and the FPN are randomly initialised and
frozen: pretrained CLIP weights cannot be fetched here, and a frozen encoder front makes every
point cloud a function of its observation alone, so it is computed once per frame (the authors'
feature-space FPS included) and cached. Training then runs what the authors train behind it: the
task and language projections, the proprioception MLP, the attention pooling and the whole DETR
VAE (its CVAE encoder included), with the authors' loss (L1 + kl_weight * KL), optimiser (AdamW,
betas (0.95, 0.999), weight decay off for biases, norms and embeddings), warm-up + cosine schedule,
gradient clipping and batch size. The BatchNorm statistics of the random backbone are measured on
the demonstration images first (the authors' frozen CLIP also has train-mode BN statistics from
their data, encoder.md §3.5).

What differs from the authors' training, and why, is in docs/training.md ("Deviations").
"""
import argparse
import copy
import json
import math
import os
import sys
import time

import numpy as np

TOOLS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, TOOLS)

import torch  # noqa: E402

import export_checkpoint  # noqa: E402
from reference import authors_format as af  # noqa: E402
from reference import authors_heads as ah  # noqa: E402
from reference import reference_encoder as ref  # noqa: E402
from reference import st_io  # noqa: E402
from reference.authors_policy import reference_chunk, reference_model, reference_policy, unnormalize  # noqa: E402

CAMERAS = ("agentview", "robot0_eye_in_hand")
LOWDIM = (("robot0_eef_pos", 3), ("robot0_gripper_qpos", 2))
# The scene's crop box (world frame, metres; docs/sim.md): the table top (z = 0, kept: strict
# bounds) and the space above it, without the wall behind the table and the floor. A box above
# the table top leaves frames with no point in the crops (docs/training.md).
SCENE_BOX = ((-0.35, -0.45, -0.01), (0.35, 0.45, 0.40))
TASK_EMB_DIM = 512


# ----------------------------------------------------------------------------------- the config
def lift_cube_config(embed_dim, chunk_size, hidden_dim, num_points, pool_hidden, image_size, action_dim, seed,
                     temporal_agg, action_horizon):
    """The resolved config of the authors' train.yaml with algo=act, encoder=adapt3r, for the
    simulated task: a LIBERO-shaped task (two cameras, eef position + gripper proprioception, a
    512-d task embedding) with this scene's actions and crop box."""
    cfg = af.resolved_config("act", "libero", n_tasks=1, embed_dim=embed_dim, chunk_size=chunk_size,
                             hidden_dim=hidden_dim, num_points=num_points,
                             extractor={"hidden_dim": pool_hidden}, temporal_agg=temporal_agg,
                             action_horizon=action_horizon)
    task = cfg["task"]
    task.update({"suite_name": "adapt3r_sim", "benchmark_name": "lift_cube", "img_height": image_size,
                 "img_width": image_size, "horizon": 100})
    sm = task["shape_meta"]
    sm["actions"] = {"actions": action_dim}
    sm["abs_actions"] = {"abs_actions": action_dim}
    for cam in CAMERAS:
        sm["observation"]["rgb"][f"{cam}_image"] = [3, image_size, image_size]
        sm["observation"]["depth"][f"{cam}_depth"] = [1, image_size, image_size]
    enc = cfg["algo"]["policy"]["encoder"]
    enc["task_suite_name"], enc["task_benchmark_name"] = "adapt3r_sim", "lift_cube"
    # The CVAE encoder's width must equal the transformer's (act.yaml hard-codes 256, the default
    # embed_dim); DETRVAE feeds one into the other.
    cfg["algo"]["policy"]["act_model"]["encoder"]["hidden_dim"] = embed_dim
    cfg["seed"] = seed
    cfg["exp_name"] = "adapt3r_sim_lift_cube_act"
    return cfg


# ------------------------------------------------------------------------------------- the data
def load_demos(path):
    """Every demo of a robomimic HDF5 file, in demo-index order, as dicts of numpy arrays."""
    import h5py
    demos = []
    with h5py.File(path, "r") as f:
        names = sorted(f["data"].keys(), key=lambda n: int(n.split("_")[1]))
        for n in names:
            g = f["data"][n]
            o = g["obs"]
            d = {"actions": g["actions"][()].astype(np.float32)}
            for cam in CAMERAS:
                d[f"{cam}_image"] = o[f"{cam}_image"][()]
                d[f"{cam}_depth"] = o[f"{cam}_depth"][()][..., 0]
                d[f"{cam}_intrinsic"] = o[f"{cam}_intrinsic"][()].astype(np.float32)
                d[f"{cam}_extrinsic"] = o[f"{cam}_extrinsic"][()].astype(np.float32)
            for k, _ in LOWDIM:
                d[k] = o[k][()].astype(np.float32)
            d["hand_mat_inv"] = o["hand_mat_inv"][()].astype(np.float32)
            demos.append(d)
    return demos


def observation(d, t):
    """Frame t of demo d in the library's observation layout (what adapt3r-sim eval feeds)."""
    return {
        "rgb": np.stack([d[f"{c}_image"][t] for c in CAMERAS]),
        "depth": np.stack([d[f"{c}_depth"][t] for c in CAMERAS]),
        "intrinsics": np.stack([d[f"{c}_intrinsic"][t] for c in CAMERAS]),
        "extrinsics": np.stack([d[f"{c}_extrinsic"][t] for c in CAMERAS]),
        "hand_mat_inv": d["hand_mat_inv"][t],
        "robot0_eef_pos": d["robot0_eef_pos"][t],
        "robot0_gripper_qpos": d["robot0_gripper_qpos"][t],
        "task_id": np.zeros([1], np.int64),
        "task_emb": np.zeros([TASK_EMB_DIM], np.float32),
    }


def action_chunks(demos, C):
    """[samples, C, A]: for every step of every demo, the next C actions, the last action repeated
    past the demo's end (robomimic SequenceDataset with pad_seq_length, pad_same: the authors'
    dataset; no padding mask reaches the loss, as in the authors' ACT)."""
    out = []
    for d in demos:
        a = d["actions"]
        T = a.shape[0]
        for t in range(T):
            idx = np.minimum(np.arange(t, t + C), T - 1)
            out.append(a[idx])
    return np.stack(out).astype(np.float32)


def norm_stats(demos, chunks):
    """The authors' compute_norm_stats on the training samples: per key min/max/mean/std (only
    min and max are used, limits mode), lowdim [1, d] over all frames, actions [C, A] over the
    samples' chunks."""
    def stats(x, shape):
        x = x.reshape(-1, *shape)
        return {"min": x.min(0), "max": x.max(0), "mean": x.mean(0), "std": x.std(0),
                "p1": np.percentile(x, 1, axis=0).astype(np.float32),
                "p99": np.percentile(x, 99, axis=0).astype(np.float32)}
    out = {}
    for k, dim in LOWDIM:
        out[k] = {n: v.reshape(1, dim).astype(np.float32)
                  for n, v in stats(np.concatenate([d[k] for d in demos]), (dim,)).items()}
    out["actions"] = {n: v.astype(np.float32) for n, v in stats(chunks, chunks.shape[1:]).items()}
    return out


# ---------------------------------------------------------------------------- the frozen front
def init_policy(cfg, seed):
    """The authors'-format policy, seeded: torch's default initialisation everywhere, then the
    authors' weight_init on act_model (orthogonal Linear weights, zero biases, act.py)."""
    torch.manual_seed(seed)
    policy = af.Policy(cfg)
    policy.encoder.register_buffer("boundaries", torch.tensor([SCENE_BOX], dtype=torch.float32))
    for m in policy.act_model.modules():
        if isinstance(m, torch.nn.Linear):
            torch.nn.init.orthogonal_(m.weight)
            if m.bias is not None:
                torch.nn.init.zeros_(m.bias)
    return policy


def calibrate_backbone_bn(policy, demos, frames=96, seed=0):
    """BatchNorm running statistics of the random backbone measured on demonstration images
    (a cumulative average over `frames` random frames of both cameras, train-mode BN)."""
    bb = policy.encoder.backbone
    g = np.random.default_rng(seed)
    batch = []
    for i in g.integers(0, len(demos), frames):
        d = demos[int(i)]
        t = int(g.integers(0, d["actions"].shape[0]))
        batch.append(np.stack([d[f"{c}_image"][t] for c in CAMERAS]))
    x = ref.clip_normalize(ref.rgb_to_unit(np.concatenate(batch)))
    for m in bb.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.reset_running_stats()
            m.momentum = None
    bb.train()
    with torch.no_grad():
        for chunk in torch.split(x, 32):
            bb(chunk)
    for m in bb.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.momentum = 0.1
    bb.eval()


def export_model(policy, cfg, stats):
    ckpt = af.checkpoint(cfg, policy, stats)
    return ckpt, export_checkpoint.export(copy.deepcopy(ckpt))


_WORKER = {}


def _init_worker(model):
    """Each worker process gets the model and builds its encoder once, not once per batch of demos."""
    torch.set_num_threads(1)
    _WORKER["model"], _WORKER["loaded"] = model, ref.LoadedEncoder(model)


def _cache_demos(demos):
    model, loaded = _WORKER["model"], _WORKER["loaded"]
    out = []
    for d in demos:
        for t in range(d["actions"].shape[0]):
            s = ref.encode(model, (observation(d, t), {}), loaded=loaded, fps_margin=False, until="fps_indices")
            idx = s["fps_indices"]
            keep = s["mask"][idx].to(torch.bool)
            out.append((s["points_hand"][idx].numpy(), (s["features"][idx] * keep[:, None]).numpy(),
                        keep.numpy()))
    return out


def cache_point_clouds(model, demos, workers, progress):
    """Per frame, what the frozen front gives the trainable part: the sampled points in the hand
    frame [M, 3], their image features [M, D] (zero where cropped, as the encoder zeroes them)
    and the crop mask [M]: the reference encoder's own stages (docs/encoder_parity.md), computed
    by `workers` processes over contiguous runs of demos."""
    import multiprocessing as mp
    groups = [demos[i:i + 8] for i in range(0, len(demos), 8)]
    n = sum(d["actions"].shape[0] for d in demos)
    rows, done = [], 0
    with mp.get_context("fork").Pool(workers, initializer=_init_worker, initargs=(model,)) as pool:
        for part in pool.imap(_cache_demos, groups):
            rows.extend(part)
            done += len(part)
            progress(done, n)
    return tuple(np.stack([r[i] for r in rows]) for i in range(3))


# ----------------------------------------------------------------------------- the trained part
def perception(policy, ph, fe, mk, D):
    """z_perc [B, 1, E] and the task token [B, E], as reference_encoder.encode computes them from
    the cached stages (NeRF encoding, [pos, image, language] features, attention pooling)."""
    enc = policy.encoder
    B, M = ph.shape[:2]
    token = enc.get_task_emb(task_emb=torch.zeros(B, TASK_EMB_DIM))
    lang = enc.lang_proj(token)
    pf = torch.cat([ref.nerf_encode(ph, D), fe, lang[:, None].expand(B, M, D)], dim=-1)
    pe = enc.pointcloud_extractor
    O, _ = pe.attention(pf[:, None], mk[:, None])
    return pe.final_projection(O.reshape(B, 1, -1)), token


def proprioception(policy, low):
    return policy.encoder.lowdim_encoder(low[:, None])


def decoder_layer0(m, forward):
    """Runs `forward` with only the first decoder layer registered: the authors' ACT output is
    that layer's (heads.md §2.3), so the loss and its gradients are the same, without computing
    the six later layers that PyTorch discards (they never receive a gradient in the authors'
    training either; their initial weights are what the checkpoint keeps)."""
    dec = m.transformer.decoder
    layers = dec.layers
    dec.layers = torch.nn.ModuleList(list(layers)[:1])
    try:
        return forward()
    finally:
        dec.layers = layers


def act_loss(policy, z, z_low, token, actions, kl_weight, gen):
    """The authors' ACT.compute_loss: the CVAE encoder reads [CLS, z_low, z_perc, actions], the
    latent is sampled by reparametrisation, the decoder runs as at inference with that latent;
    loss = L1(a_hat, actions) + kl_weight * KL summed over the latent, averaged over the batch."""
    m = policy.act_model
    B = z.shape[0]
    cls = m.cls_embed.weight[None].expand(B, 1, -1)
    x = torch.cat([cls, z_low, z, m.encoder_action_proj(actions)], dim=1).transpose(0, 1)
    h = m.encoder(x, m.pos_table.transpose(0, 1))[0]
    info = m.latent_proj(h)
    mu, logvar = info[:, :m.LATENT_DIM], info[:, m.LATENT_DIM:]
    eps = torch.randn(mu.shape, generator=gen)
    latent = mu + (logvar / 2).exp() * eps
    a_hat = decoder_layer0(m, lambda: ah.detrvae_inference(m, z, z_low, token, latent=latent))
    l1 = torch.nn.functional.l1_loss(a_hat, actions)
    kld = (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp())).sum(1).mean()
    return l1 + kl_weight * kld, l1, kld


def param_groups(module, trainable):
    """The authors' separate_no_decay: weight decay on Linear/Conv weights only."""
    no_decay_types = (torch.nn.LayerNorm, torch.nn.Embedding, torch.nn.BatchNorm2d, torch.nn.GroupNorm)
    decay, no_decay = [], []
    for m in module.modules():
        for pn, p in m.named_parameters(recurse=False):
            if id(p) not in trainable:
                continue
            if pn.endswith("bias") or isinstance(m, no_decay_types) or (pn == "queries"):
                no_decay.append(p)
            else:
                decay.append(p)
    return decay, no_decay


def lr_at(step, total, warmup, lr, end_factor):
    """Linear warm-up from end_factor * lr, then cosine to end_factor * lr (the authors'
    create_scheduler, schedule_type cosine)."""
    if step < warmup:
        return lr * (end_factor + (1 - end_factor) * step / max(warmup, 1))
    t = (step - warmup) / max(total - warmup, 1)
    return lr * (end_factor + (1 - end_factor) * 0.5 * (1 + math.cos(math.pi * min(t, 1.0))))


class Progress:
    """One status line on stderr: a bar, the counts, rate, elapsed and ETA, and a message."""

    def __init__(self, label, total):
        self.label, self.total, self.t0, self.last = label, total, time.time(), 0.0

    def __call__(self, done, total=None, msg=""):
        now = time.time()
        if done < self.total and now - self.last < 0.5:
            return
        self.last = now
        el = now - self.t0
        eta = el / done * (self.total - done) if done else 0.0
        frac = done / self.total
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        sys.stderr.write(f"\r{self.label} [{bar}] {done}/{self.total} {el:6.0f} s, ETA {eta:5.0f} s {msg}   ")
        if done >= self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def train(policy, cfg, stats, cache, chunks, low, args, log):
    D = cfg["algo"]["policy"]["encoder"]["hidden_dim"]
    ph, fe, mk = (torch.from_numpy(a) for a in cache)
    lo_a, hi_a = (torch.from_numpy(stats["actions"][k]) for k in ("min", "max"))
    y = ref.limits_normalize(torch.from_numpy(chunks), lo_a, hi_a)   # the normaliser's forward map
    lows = []
    for j, (k, _) in enumerate(LOWDIM):
        lo_k, hi_k = (torch.from_numpy(stats[k][s]) for s in ("min", "max"))
        lows.append(ref.limits_normalize(torch.from_numpy(low[j]), lo_k, hi_k))
    low_n = torch.cat(lows, dim=-1)

    enc = policy.encoder
    frozen = list(enc.backbone.parameters()) + list(enc.feature_pyramid.parameters())
    for p in frozen:
        p.requires_grad_(False)
    trainable = {id(p) for p in policy.parameters() if p.requires_grad}
    decay, no_decay = param_groups(policy, trainable)
    opt = torch.optim.AdamW([{"params": decay, "weight_decay": args.weight_decay},
                             {"params": no_decay, "weight_decay": 0.0}],
                            lr=args.lr, betas=(0.95, 0.999), eps=1e-8)
    n = y.shape[0]
    steps_per_epoch = n // args.batch_size
    total = steps_per_epoch * args.epochs
    warmup = min(args.warmup, total // 10)
    gen = torch.Generator().manual_seed(args.seed)
    order_rng = np.random.default_rng(args.seed)
    policy.train()
    enc.backbone.eval()
    bar = Progress("train", total)
    step = 0
    for epoch in range(args.epochs):
        perm = order_rng.permutation(n)
        ep_loss, ep_l1 = 0.0, 0.0
        for b in range(steps_per_epoch):
            idx = torch.from_numpy(perm[b * args.batch_size:(b + 1) * args.batch_size])
            for g in opt.param_groups:
                g["lr"] = lr_at(step, total, warmup, args.lr, 0.01)
            z, token = perception(policy, ph[idx], fe[idx], mk[idx], D)
            z_low = proprioception(policy, low_n[idx])
            loss, l1, kld = act_loss(policy, z, z_low, token, y[idx], args.kl_weight, gen)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_([p for p in policy.parameters() if p.requires_grad], 100.0)
            opt.step()
            step += 1
            ep_loss += float(loss)
            ep_l1 += float(l1)
            bar(step, msg=f"epoch {epoch + 1}/{args.epochs} loss {float(loss):.4f} l1 {float(l1):.4f}")
        log["epochs"].append({"epoch": epoch + 1, "loss": ep_loss / steps_per_epoch,
                              "l1": ep_l1 / steps_per_epoch, "lr": lr_at(step, total, warmup, args.lr, 0.01)})
    policy.eval()
    return total


def parity_fixture(ckpt, exported, obs):
    """The observation and what the training code's torch modules compute on it: the reference
    pipeline of adapt3r.check (reference_policy -> reference_encoder.encode -> the ACT forward ->
    un-normalisation) from the checkpoint's own weights."""
    torch_policy = reference_policy(ckpt, "raw")
    ref_model, cfg, _ = reference_model(torch_policy, ckpt, exported)
    r = ref.encode(ref_model, (obs, {}))
    y = reference_chunk(torch_policy, cfg, r)
    return {"actions": unnormalize(y, ref_model[0], cfg), "z": r["z"].numpy().astype(np.float32),
            "fps_indices": r["fps_indices"].numpy().astype(np.int64)}


def plot_loss(log, path):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    ep = [e["epoch"] for e in log["epochs"]]
    fig, ax = plt.subplots(figsize=(6, 3.2), dpi=110)
    ax.plot(ep, [e["loss"] for e in log["epochs"]], label="loss (L1 + 10 KL)")
    ax.plot(ep, [e["l1"] for e in log["epochs"]], label="L1 (normalised actions)")
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_title("training loss, tools/train/train_act.py")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    return True


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--demos", required=True, help="robomimic HDF5 from adapt3r-sim demos")
    ap.add_argument("--out", required=True, help="output directory")
    ap.add_argument("--epochs", type=int, default=60, help="authors: 101")
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--lr", type=float, default=3e-4, help="authors: 1e-4 (docs/training.md)")
    ap.add_argument("--weight-decay", type=float, default=1e-6)
    ap.add_argument("--warmup", type=int, default=1000)
    ap.add_argument("--kl-weight", type=float, default=10.0)
    ap.add_argument("--embed-dim", type=int, default=128)
    ap.add_argument("--chunk-size", type=int, default=8)
    ap.add_argument("--hidden-dim", type=int, default=60)
    ap.add_argument("--num-points", type=int, default=128, help="authors: 512 (docs/training.md)")
    ap.add_argument("--pool-hidden", type=int, default=128, help="the attention pooling's width (authors: 256)")
    ap.add_argument("--cache", help="point-cloud cache file: written if missing, else read (same demos, seed "
                    "and encoder settings)")
    ap.add_argument("--seed", type=int, default=0)
    # Inference-only keys, saved in the config as the authors' algo.temporal_agg/action_horizon.
    # Off: the authors' uniform average over the last C predictions lags by C/2 steps, most of a
    # 15-step episode (docs/training.md measures both).
    ap.add_argument("--temporal-agg", choices=("on", "off"), default="off",
                    help="authors: on (their default); off executes --action-horizon actions per query")
    ap.add_argument("--action-horizon", type=int, default=1, help="authors: 8 (used only with --temporal-agg off)")
    ap.add_argument("--threads", type=int, default=1,
                    help="torch threads of the training step (1 is fastest here: the step is small)")
    ap.add_argument("--workers", type=int, default=2, help="processes computing the point clouds")
    ap.add_argument("--max-demos", type=int, default=0, help="use only the first N demos (0: all)")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    os.makedirs(args.out, exist_ok=True)
    t_start = time.time()

    demos = load_demos(args.demos)
    if args.max_demos:
        demos = demos[:args.max_demos]
    image_size = demos[0]["agentview_image"].shape[1]
    A = demos[0]["actions"].shape[1]
    if not 1 <= args.action_horizon <= args.chunk_size:
        raise SystemExit(f"--action-horizon {args.action_horizon}: expected in [1, {args.chunk_size}] (--chunk-size)")
    cfg = lift_cube_config(args.embed_dim, args.chunk_size, args.hidden_dim, args.num_points, args.pool_hidden,
                           image_size, A, args.seed, args.temporal_agg == "on", args.action_horizon)
    chunks = action_chunks(demos, args.chunk_size)
    stats = norm_stats(demos, chunks)
    low = [np.concatenate([d[k] for d in demos]) for k, _ in LOWDIM]
    print(f"{len(demos)} demos, {chunks.shape[0]} samples, chunk {args.chunk_size}, action dim {A}", file=sys.stderr)

    policy = init_policy(cfg, args.seed)
    t0 = time.time()
    if args.cache and os.path.exists(args.cache):
        saved = torch.load(args.cache)
        policy.encoder.backbone.load_state_dict(saved["front"]["backbone"])
        policy.encoder.feature_pyramid.load_state_dict(saved["front"]["feature_pyramid"])
        cache = saved["cache"]
        if cache[0].shape[0] != chunks.shape[0]:
            raise SystemExit(f"--cache {args.cache}: {cache[0].shape[0]} clouds, the demos have {chunks.shape[0]}")
    else:
        calibrate_backbone_bn(policy, demos, seed=args.seed)
        _, exported = export_model(policy, cfg, stats)
        cache = cache_point_clouds(exported, demos, args.workers, Progress("point clouds", chunks.shape[0]))
        if args.cache:
            torch.save({"front": {"backbone": policy.encoder.backbone.state_dict(),
                                  "feature_pyramid": policy.encoder.feature_pyramid.state_dict()},
                        "cache": cache}, args.cache)
    t_cache = time.time() - t0
    kept = cache[2].mean()
    print(f"cached {chunks.shape[0]} clouds in {t_cache:.0f} s; {100 * kept:.1f} % of sampled points inside "
          f"the crops", file=sys.stderr)

    # A frame whose sampled points are all cropped has no cloud: the authors' pooling gives NaN
    # there and the C++ policy a status (encoder.md §10.2). Such samples are left out.
    usable = cache[2].any(axis=1)
    if not usable.all():
        print(f"left out {int((~usable).sum())} samples whose sampled points are all cropped", file=sys.stderr)
        cache = tuple(c[usable] for c in cache)
        chunks, low = chunks[usable], [x[usable] for x in low]
    log = {"args": vars(args), "demos": len(demos), "samples": int(chunks.shape[0]), "epochs": [],
           "cache_seconds": t_cache, "kept_fraction": float(kept), "left_out": int((~usable).sum())}
    t0 = time.time()
    log["steps"] = train(policy, cfg, stats, cache, chunks, low, args, log)
    log["train_seconds"] = time.time() - t0

    ckpt, exported = export_model(policy, cfg, stats)
    ckpt["epoch"], ckpt["steps"] = args.epochs, log["steps"]
    ckpt["experiment_name"] = cfg["exp_name"]
    torch.save(ckpt, os.path.join(args.out, "policy.pth"))
    st_io.save(os.path.join(args.out, "model.safetensors"), *exported)
    obs = observation(demos[0], 3)
    st_io.save(os.path.join(args.out, "parity_observation.safetensors"), obs, {})
    st_io.save(os.path.join(args.out, "parity_expected.safetensors"), parity_fixture(ckpt, exported, obs),
               {"adapt3r.parity": "what tools/train/train_act.py's torch modules compute on "
                                  "parity_observation.safetensors (adapt3r.check's reference pipeline)"})
    log["total_seconds"] = time.time() - t_start
    with open(os.path.join(args.out, "train_log.json"), "w") as f:
        json.dump(log, f, indent=1)
    plot_loss(log, os.path.join(args.out, "loss.png"))
    print(f"trained {log['steps']} steps in {log['train_seconds']:.0f} s (total {log['total_seconds']:.0f} s); "
          f"final loss {log['epochs'][-1]['loss']:.4f}; wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
