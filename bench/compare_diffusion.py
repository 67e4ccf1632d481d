#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Diffusion Policy head at paper size (down_dims 256/512/1024, chunk 8) in adapt3r and in PyTorch
(CPU), with the same weights (tools/fixtures/diffusion.py::lattice_tensor) and the same inputs, on 1
and 2 threads, in the same run: one UNet pass and the 10-step DDIM loop (float32, and adapt3r's
bf16/fp16 weights), plus the memory read bandwidth measured in that run (bench_diffusion's 1 GiB
sum), against which the loop's weight traffic is compared.

  /usr/bin/python3 bench/compare_diffusion.py BUILD_DIR     (BUILD_DIR: a Release -DADAPT3R_NATIVE=ON build)

Prints a Markdown table; the load average at start and end is printed too (timings on a busy
machine are not comparable).
"""
import json
import os
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "tools"))

import torch  # noqa: E402

from fixtures.diffusion import lattice_tensor, PREFIX  # noqa: E402
from reference import authors_diffusion as ad  # noqa: E402
from reference import st_io  # noqa: E402

PRECISION = {0: "float32", 1: "bf16", 2: "fp16"}


def run_ours(build):
    exe = os.path.join(build, "bench", "diffusion", "bench_diffusion")
    out = subprocess.run([exe, "--benchmark_format=json", "--benchmark_repetitions=5",
                          "--benchmark_report_aggregates_only=true"], check=True, capture_output=True, text=True)
    res, bw = {}, {}
    for b in json.loads(out.stdout)["benchmarks"]:
        if b.get("aggregate_name") != "median":
            continue
        name = b["run_name"].split("/")[0]
        fields = dict(part.split(":") for part in b["run_name"].split("/") if ":" in part)
        threads = int(fields["threads"])
        if name == "BM_read_bandwidth":
            bw[threads] = b["GB/s"] / 1e9
        else:
            res[(name, int(fields["precision"]), threads)] = (b["real_time"], b["weight_GB/s"] / 1e9)
    return res, bw


def torch_model():
    _, meta = st_io.load(os.path.join(ROOT, "tests", "data", "diffusion", "dp_paper_pass.safetensors"))
    head = json.loads(meta["head"])
    net = ad.ConditionalUnet1D(head["action_dim"], head["global_cond_dim"], head["diffusion_step_embed_dim"],
                               head["down_dims"])
    obs_proj = torch.nn.Linear(384, 256)
    with torch.no_grad():
        for name, p in net.named_parameters():
            p.copy_(lattice_tensor(PREFIX + name, tuple(p.shape)))
        obs_proj.weight.copy_(lattice_tensor("networks.obs_proj.weight", (256, 384)))
        obs_proj.bias.copy_(lattice_tensor("networks.obs_proj.bias", (256,)))
    return net.eval(), obs_proj.eval()


def inputs():
    """bench_diffusion.cpp's Inputs."""
    return {"perc": lattice_tensor("input.z_perc", (256,)), "low": lattice_tensor("input.z_low", (128,)),
            "task": lattice_tensor("input.task", (256,)), "cond": lattice_tensor("input.cond", (512,)) * 4,
            "noise": lattice_tensor("input.noise", (8, 7)) * 4}


def time_ms(fn, reps):
    fn()
    samples = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(samples)


def run_torch(net, obs_proj, threads):
    torch.set_num_threads(threads)
    x = inputs()
    sched = ad.DDIM(100)

    def unet_pass():
        with torch.no_grad():
            net(x["noise"][None], torch.tensor(90), x["cond"][None])

    def dp_loop():
        with torch.no_grad():
            cond = torch.cat([obs_proj(torch.cat([x["perc"], x["low"]])[None]), x["task"][None]], -1)
            sched.set_timesteps(10)
            s = x["noise"][None]
            for t in sched.timesteps:
                s = sched.step(net(s, t, cond), t, s)

    return {"BM_unet_pass": time_ms(unet_pass, 20), "BM_dp_forward": time_ms(dp_loop, 5)}


def main():
    build = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "build-bench")
    load0 = os.getloadavg()
    ours, bw = run_ours(build)
    net, obs_proj = torch_model()
    theirs = {t: run_torch(net, obs_proj, t) for t in (1, 2)}
    load1 = os.getloadavg()
    print(f"load average at start {load0[0]:.2f}, at end {load1[0]:.2f} (1 min); torch {torch.__version__}")
    print(f"memory read bandwidth (1 GiB sum): " + ", ".join(f"{t} thread(s) {bw[t]:.1f} GB/s" for t in sorted(bw)))
    print()
    print("| what | weights | threads | adapt3r ms | PyTorch ms | PyTorch / adapt3r | adapt3r Hz | weight GB/s | % of bandwidth |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, label in (("BM_unet_pass", "one UNet pass"), ("BM_dp_forward", "10-step DDIM loop")):
        for threads in (1, 2):
            for p in (0, 1, 2):
                if (name, p, threads) not in ours:
                    continue
                ms, gbs = ours[(name, p, threads)]
                ref = theirs[threads][name] if p == 0 else None
                ratio = f"{ref / ms:.2f}" if ref else "–"
                print(f"| {label} | {PRECISION[p]} | {threads} | {ms:.2f} | {ref:.2f} | {ratio} | {1e3 / ms:.1f} | "
                      f"{gbs:.1f} | {100 * gbs / bw[threads]:.0f} % |" if ref else
                      f"| {label} | {PRECISION[p]} | {threads} | {ms:.2f} | – | – | {1e3 / ms:.1f} | {gbs:.1f} | "
                      f"{100 * gbs / bw[threads]:.0f} % |")


if __name__ == "__main__":
    main()
