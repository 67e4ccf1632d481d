#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""How the whole pipeline's time grows with the work: image size (which sets the cloud, N =
n_cam·(H/4)², 1152 … 8192 points for two cameras), camera count (1 … 4), sampled points M and
the ACT chunk, from one base configuration (LIBERO ACT, two 128² cameras, M = 512, chunk 16).

Every configuration is a seeded authors'-format checkpoint (tools/reference/authors_format.py,
as tests/policy/test_policy_e2e.py builds them) exported with tools/export_checkpoint.py, with a
rendered observation. adapt3r: `adapt3r-run --repeat` p50 of the whole pipeline (u8 RGB-D →
chunk) on 1 and 2 threads. Peer: PyTorch at its best (1 thread, 2 threads, 2 threads with
OMP_WAIT_POLICY=PASSIVE, each in its own process, the fastest kept) on the same network's NN stages
only — backbone + FPN of every camera, attention pooling, ACT head — so it omits the geometry and
FPS and is a lower bound on any PyTorch pipeline (the authors' FPS is DGL's, not available here).

  /usr/bin/python3 bench/scaling.py BUILD_DIR [--quick]     (BUILD_DIR: the native Release tree)

Prints a markdown section with the table and writes bench/scaling.png (log-log), which the
section links. --quick runs two points per sweep (a smoke test).
"""
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(ROOT, "tools"))

import peer_torch  # noqa: E402
sys.path.insert(0, os.path.join(ROOT, "tests", "policy"))

BASE = dict(algo="act", task="libero", chunk=16, over=dict(n_tasks=3), task_id=1,
            scene=dict(size=(128, 128), cameras=2, tilt_deg=40.0, hand_pos=(0.02, -0.02, 0.25), seed=7))
# sweep name: (label of the x axis, values, how a value changes BASE)
SWEEPS = {
    "image size": ("H = W (N = 2·(H/4)² cloud points)", [96, 128, 192, 256],
                   lambda c, v: c["scene"].update(size=(v, v))),
    "cameras": ("cameras (128² each)", [1, 2, 3, 4], lambda c, v: c["scene"].update(cameras=v)),
    "sampled points": ("M (FPS samples, pooled points; 256² images, N = 8192)", [256, 512, 1024, 2048],
                       lambda c, v: (c["scene"].update(size=(256, 256)), c["over"].update(num_points=v))),
    "chunk": ("ACT chunk C", [8, 16, 32, 64], lambda c, v: c.update(chunk=v)),
}


def config_for(sweep, value):
    import copy
    c = copy.deepcopy(BASE)
    SWEEPS[sweep][2](c, value)
    return c


def build(c, folder, seed=1234):
    """(model path, observation path, .pth path) of configuration c."""
    import torch
    import test_policy_e2e as cases
    from reference import st_io
    _, _, _, ckpt = cases.build_checkpoint("scaling", c, seed)
    pth, model = os.path.join(folder, "ckpt.pth"), os.path.join(folder, "model.safetensors")
    torch.save(ckpt, pth)
    subprocess.run([sys.executable, os.path.join(ROOT, "tools", "export_checkpoint.py"), pth, model],
                   check=True, capture_output=True, text=True)
    loaded = st_io.load(model)
    pol = json.loads(loaded[1]["adapt3r.config"])["policy"]
    obs, _ = cases.observation(c, loaded, pol["chunk_size"], pol["action_dim"], seed)
    path = os.path.join(folder, "obs.safetensors")
    st_io.save(path, obs, {"description": "bench/scaling.py"})
    return model, path, pth


def ours(build_dir, model, obs, threads, repeat=30):
    exe = os.path.join(build_dir, "examples", "adapt3r-run")
    out = subprocess.run([exe, "--model", model, "--obs", obs, "--out",
                          os.path.join(os.path.dirname(obs), "out.safetensors"),
                          "--repeat", str(repeat), "--threads", str(threads)],
                         check=True, capture_output=True, text=True).stdout
    return float(re.search(r"p50 ([0-9.]+) ms", out).group(1))


def torch_worker(model, obs, pth, reps=20):
    """In its own process: median ms of the NN stages (backbone + FPN, pooling, head), JSON."""
    from collections import OrderedDict
    torch = peer_torch.worker_torch()
    from reference import authors_format as af
    from reference import authors_policy
    from reference import reference_encoder as ref
    from reference import st_io
    m = st_io.load(model)
    o = st_io.load(obs)[0]
    L = ref.LoadedEncoder(m)
    cfg = json.loads(m[1]["adapt3r.config"])
    ckpt = torch.load(pth, map_location="cpu")
    policy = af.Policy(ckpt["config"])
    policy.load_state_dict(ckpt["model"], strict=False)
    policy.eval()
    # The stages' values do not change their cost: shapes from the config, values random.
    e = cfg["encoder"]
    g = torch.Generator().manual_seed(0)
    C_in = L.enc.pointcloud_extractor.K_mlp[0].in_features
    M = e["num_points"]
    stages = {"z": torch.randn(e["extractor"]["out_channels"], generator=g),
              "z_low": torch.randn(e["lowdim_encoder"]["output_size"], generator=g),
              "task_token": torch.randn(e["lang_embed_dim"], generator=g)}
    x = ref.backbone_normalize(ref.rgb_to_unit(o["rgb"]), e["backbone_type"])
    pf = torch.randn(1, 1, M, C_in, generator=g)
    mk = torch.ones(1, 1, M, dtype=torch.bool)
    pe = L.enc.pointcloud_extractor

    def backbone():
        L.fpn(OrderedDict([("out", L.enc.backbone(x))]))

    def pooling():
        O, _ = pe.attention(pf, mk)
        pe.final_projection(O.reshape(1, 1, -1))

    def head():
        authors_policy.reference_chunk(policy, cfg, stages)

    res = {}
    with torch.no_grad():
        for name, f in (("backbone", backbone), ("pooling", pooling), ("head", head)):
            for _ in range(3):
                f()
            t = []
            for _ in range(reps):
                t0 = time.perf_counter()
                f()
                t.append((time.perf_counter() - t0) * 1e3)
            res[name] = statistics.median(t)
    peer_torch.reply(sum(res.values()))


def torch_best(model, obs, pth):
    """{config label: total ms}, and the fastest label."""
    times = peer_torch.run(__file__, (model, obs, pth))
    return times, peer_torch.best(times)[0]


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(SWEEPS), figsize=(4 * len(SWEEPS), 3.6))
    for ax, (sweep, (xlabel, _, _)) in zip(axes, SWEEPS.items()):
        pts = [r for r in rows if r["sweep"] == sweep]
        xs = [r["value"] if sweep != "image size" else r["value"] ** 2 for r in pts]
        ax.loglog(xs, [r["ours1"] for r in pts], "o-", label="adapt3r, 1 thread")
        ax.loglog(xs, [r["ours2"] for r in pts], "o-", label="adapt3r, 2 threads")
        ax.loglog(xs, [r["torch"] for r in pts], "s--", label="PyTorch best (NN stages only)")
        ax.set_xlabel(xlabel if sweep != "image size" else "pixels per camera H·W")
        ax.set_ylabel("ms per chunk")
        ax.set_title(sweep)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    if peer_torch.is_worker():
        torch_worker(*sys.argv[2:5])
        return 0
    if len(sys.argv) < 2:
        print(__doc__)
        return 2
    build_dir, quick = sys.argv[1], "--quick" in sys.argv
    rows = []
    load0 = open("/proc/loadavg").read().split()[:3]
    with tempfile.TemporaryDirectory() as tmp:
        for sweep, (_, values, _) in SWEEPS.items():
            for v in (values[:2] if quick else values):
                c = config_for(sweep, v)
                model, obs, pth = build(c, tmp)
                t_torch, best = torch_best(model, obs, pth)
                rows.append(dict(sweep=sweep, value=v, ours1=ours(build_dir, model, obs, 1),
                                 ours2=ours(build_dir, model, obs, 2), torch=t_torch[best], torch_all=t_torch,
                                 best=best))
    png = os.path.join(HERE, "scaling.png")
    plot(rows, png)
    print("## Scaling (bench/scaling.py)")
    print()
    print(f"Load average before {load0}, after {open('/proc/loadavg').read().split()[:3]}. adapt3r: "
          "`adapt3r-run --repeat 30` p50, whole pipeline (u8 RGB-D → chunk). PyTorch: the NN stages "
          "only (backbone + FPN, pooling, ACT head; no geometry, no FPS), median, fastest of its three "
          "configurations (named), each in its own process. ms per chunk.")
    print()
    print("![scaling](scaling.png)")
    print()
    print("| sweep | value | adapt3r 1 thr | adapt3r 2 thr | PyTorch best (config) | PyTorch / adapt3r best |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        o = min(r["ours1"], r["ours2"])
        print(f"| {r['sweep']} | {r['value']} | {r['ours1']:.2f} | {r['ours2']:.2f} | {r['torch']:.2f} ({r['best']}) "
              f"| {r['torch'] / o:.2f}× |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
