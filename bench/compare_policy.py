#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""The whole pipeline, RGB-D observation → action chunk, in adapt3r (bench/policy/bench_policy) and in
PyTorch CPU (the authors' modules: tools/reference/reference_encoder.py +
tools/reference/authors_heads.py / tools/reference/authors_diffusion.py, FPS as a vectorised torch
loop), with the same weights (the demo model files bench_policy writes) on the same observation
(data/sample), in the same run. adapt3r: 1 and 2 threads (median of 3). PyTorch: each configuration
in its own process (bench/peer_torch.py: 1 thread; 2 threads with OMP_WAIT_POLICY unset and
PASSIVE); speed-ups are against the fastest of them. adapt3r's GFLOP/s are shown against the FMA
peak measured in the same run (bench/limits.py) and the best GEMM measured (bench_gemm at 1024³,
best of ours, Eigen and OpenBLAS).

  /usr/bin/python3 bench/compare_policy.py BUILD_DIR [--heads act,baku,diffusion_policy]

BUILD_DIR: a Release -DADAPT3R_NATIVE=ON build with benchmarks. Prints a markdown section.
"""
import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "tools"))
sys.path.insert(0, HERE)

import gbench  # noqa: E402
import peer_torch  # noqa: E402
from compare_backbone import gemm_peak  # noqa: E402
from reference import st_io  # noqa: E402

CHUNK = {"act": 10, "baku": 15, "diffusion_policy": 8}


def run_ours(build, demo_dir):
    exe = os.path.join(build, "bench", "policy", "bench_policy")
    env = dict(os.environ, ADAPT3R_DEMO_DIR=demo_dir)
    res = {}
    for b in gbench.median_records(exe, 3, env=env):
        parts = b["run_name"].split("/")
        head, threads = parts[1], int(parts[2].split(":")[1])
        res[(head, threads)] = (b["real_time"], b["GFLOP"])
    return res


def import_torch_side():
    """The torch-side modules, imported in the worker only: the parent process never loads torch."""
    global torch, af, ref, authors_heads, authors_diffusion
    peer_torch.worker_torch()
    import torch
    from reference import authors_diffusion
    from reference import authors_format as af
    from reference import authors_heads
    from reference import reference_encoder as ref


class TorchPolicy:
    """The authors' modules loaded with a demo model file's tensors."""

    def __init__(self, head, path):
        self.head = head
        self.model = st_io.load(path)
        self.loaded = ref.LoadedEncoder(self.model)
        cfg = json.loads(self.model[1]["adapt3r.config"])
        self.chunk = cfg["policy"]["chunk_size"]
        config = af.resolved_config(head, "libero", chunk_size=self.chunk)
        self.policy = af.Policy(config).eval()
        sd = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in self.model[0].items()
              if not k.startswith(("encoder.", "normalizer."))}
        missing, unexpected = self.policy.load_state_dict(sd, strict=False)
        if unexpected:
            raise ValueError(f"{path}: tensors the authors' {head} does not have: {unexpected[:5]}")
        self.limits = None
        if cfg["normalizer"]["mode"] == "limits":
            self.limits = (self.model[0]["normalizer.actions.min"], self.model[0]["normalizer.actions.max"])
        self.noise = torch.from_numpy(np.random.default_rng(0).normal(size=(1, self.chunk, 7)).astype(np.float32))

    def __call__(self, obs):
        with torch.no_grad():
            s = ref.encode(self.model, obs, loaded=self.loaded, fps_margin=False)
            z, z_low, lang = s["z"][None], s["z_low"][None], s["task_token"][None]
            if self.head == "act":
                y = authors_heads.act_forward(self.policy, z[:, None], z_low[:, None], lang)
            elif self.head == "baku":
                y = authors_heads.baku_forward(self.policy, z[:, None], z_low[:, None], lang, self.chunk)
            else:
                y = authors_diffusion.dp_forward(self.policy, z, z_low, lang, self.noise)
            y = y[0].numpy()
            if self.limits is not None:
                lo, hi = self.limits
                y = ((y - np.float32(-1)) * (hi - lo)) / np.float32(2) + lo
            return y


def median_ms(fn, reps, warmup=2):
    for _ in range(warmup):
        fn()
    t = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        t.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(t)


def torch_worker(demo_dir, heads):
    """Runs in its own process: the median ms of each head's whole pipeline."""
    import_torch_side()
    obs = st_io.load(os.path.join(ROOT, "data", "sample", "observation.safetensors"))
    res = {}
    for head in heads.split(","):
        tp = TorchPolicy(head, os.path.join(demo_dir, f"demo_{head}.safetensors"))
        res[head] = median_ms(lambda: tp(obs), 5 if head == "diffusion_policy" else 20)
    peer_torch.reply(res)


def main():
    if peer_torch.is_worker():
        torch_worker(*sys.argv[2:])
        return 0
    ap = argparse.ArgumentParser()
    ap.add_argument("build")
    ap.add_argument("--heads", default="act,baku,diffusion_policy")
    args = ap.parse_args()
    heads = args.heads.split(",")
    demo_dir = os.path.join(args.build, "bench", "policy")
    report = peer_torch.Report("Whole pipeline (RGB-D → action chunk): adapt3r vs PyTorch", args.build)
    ours = run_ours(args.build, demo_dir)
    peak = gemm_peak(args.build)
    torch_runs = peer_torch.run(__file__, [demo_dir, args.heads])
    report.header(best_gemm=peak)
    times, rates = [], []
    for head in heads:
        variants = [(head, head)]
        if head == "diffusion_policy":  # adapt3r only: PyTorch has no bf16-weight float32 path to compare
            variants.append(("diffusion_policy (bf16 weights)", "diffusion_policy_bf16"))
        for label, key in variants:
            ms = {t: ours[(key, t)][0] for t in (1, 2)}
            if key == head:
                _, best_ms = peer_torch.best(torch_runs, lambda r: r[head])
                theirs = peer_torch.time_cells(torch_runs, lambda r: r[head], "{:.2f}") + [f"{best_ms / min(ms.values()):.2f}×"]
            else:
                theirs = ["–"] * (len(peer_torch.LABELS) + 2)
            times.append([label, CHUNK[head], f"{ms[1]:.2f}", f"{ms[2]:.2f}"] + theirs)
            gflop = ours[(head, 1)][1]  # the float32 policy's count: the bf16 weights do the same arithmetic
            for t in (1, 2):
                rate = gflop / (ms[t] * 1e-3)
                rates.append([label, t, f"{ms[t]:.2f}", f"{1e3 / ms[t]:.1f}", f"{gflop:.3f}", f"{rate:.1f}",
                              report.of_fma(rate, t), peer_torch.fraction(rate, peak.get(t))])
    peer_torch.table(["pipeline (RGB-D → chunk)", "chunk", "adapt3r 1 thr ms", "adapt3r 2 thr ms"]
                     + peer_torch.time_headers("ms") + ["speed-up (torch best / adapt3r best)"], times)
    peer_torch.table(["pipeline (RGB-D → chunk)", "threads", "adapt3r ms", "adapt3r Hz", "GFLOP/query",
                      "adapt3r GFLOP/s", "of FMA peak", "of best GEMM measured"], rates)
    return 0


if __name__ == "__main__":
    sys.exit(main())
