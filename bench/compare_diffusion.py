#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Diffusion Policy head at paper size (down_dims 256/512/1024, chunk 8) in adapt3r and in PyTorch
(CPU), with the same weights (tools/fixtures/diffusion.py::lattice_tensor) and the same inputs, in
the same run: one UNet pass and the 10-step DDIM loop (float32, and adapt3r's bf16/fp16 weights),
and adapt3r's convolutions of one pass alone (bench_diffusion BM_unet_convs: the pass's im2col and
weight-streaming GEMMs in its order and shapes, nothing else), to show how much of a loop step they are.
adapt3r: bench_diffusion on 1 and 2 threads (median of 5, repetitions of all its benchmarks randomly
interleaved). PyTorch: each configuration in its own
process (bench/peer_torch.py: 1 thread; 2 threads with OMP_WAIT_POLICY unset and PASSIVE); ratios
are against the fastest of them. adapt3r's GFLOP/s are shown against the FMA peak and its weight
traffic (GB/s; the loop streams every weight once per step) against the read bandwidth with the same
working set: bench_limits' warm read of an array of that precision's weight bytes (bench/limits.py
measure_cached; float32 ~200 MB, bf16/fp16 ~101 MB), on the same thread count; and, apart, against
the DRAM read bandwidth (the 1 GiB array). All limits are measured in the same run.

  /usr/bin/python3 bench/compare_diffusion.py BUILD_DIR     (BUILD_DIR: a Release -DADAPT3R_NATIVE=ON build)

Prints a markdown section (with the load average at start and end: timings on a busy machine are
not comparable).
"""
import json
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "tools"))
sys.path.insert(0, HERE)

import gbench  # noqa: E402
import limits  # noqa: E402
import peer_torch  # noqa: E402

PRECISION = {0: "float32", 1: "bf16", 2: "fp16"}


def run_ours(build):
    exe = os.path.join(build, "bench", "diffusion", "bench_diffusion")
    # Repetitions of all benchmarks randomly interleaved: this host's speed drifts within minutes,
    # and the step breakdown below divides one benchmark's median by another's.
    res = {}
    for b in gbench.median_records(exe, 5, args=["--benchmark_enable_random_interleaving=true"]):
        name = b["run_name"].split("/")[0]
        fields = dict(part.split(":") for part in b["run_name"].split("/") if ":" in part)
        res[(name, int(fields["precision"]), int(fields["threads"]))] = (
            b["real_time"], b["weight_GB/s"] / 1e9, b["GFLOP/s"] / 1e9, round(b["weight_MB"] * 1e6))
    return res


def torch_model(torch):
    from fixtures.diffusion import lattice_tensor, PREFIX
    from reference import authors_diffusion as ad
    from reference import st_io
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
    from fixtures.diffusion import lattice_tensor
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


def torch_worker():
    """Runs in its own process: median ms of one UNet pass and of the DDIM loop."""
    torch = peer_torch.worker_torch()
    from reference import authors_diffusion as ad
    net, obs_proj = torch_model(torch)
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

    peer_torch.reply({"BM_unet_pass": time_ms(unet_pass, 20), "BM_dp_forward": time_ms(dp_loop, 5)})


WHAT = (("BM_unet_pass", "one UNet pass"), ("BM_dp_forward", "10-step DDIM loop"))
CONVS = ("BM_unet_convs", "one pass's convolutions alone")


def main():
    if peer_torch.is_worker():
        torch_worker()
        return 0
    if len(sys.argv) > 2:
        print(__doc__)
        return 2
    build = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "build-bench")
    report = peer_torch.Report("Diffusion Policy head (paper size, chunk 8): adapt3r vs PyTorch", build)
    ours = run_ours(build)
    # The read bandwidth at each precision's weight working set, right after our timings.
    kinds = {}  # working set (bytes) -> {what it is: [precisions]}
    for (name, p, _), r in sorted(ours.items(), key=lambda item: item[0][1]):
        kind = "convolution weights" if name == CONVS[0] else "weights"
        precisions = kinds.setdefault(r[3], {}).setdefault(kind, [])
        if PRECISION[p] not in precisions:
            precisions.append(PRECISION[p])
    cached = limits.measure_cached(build, kinds.keys())
    torch_runs = peer_torch.run(__file__)
    report.header()
    rows = []
    for name, label in WHAT:
        ms = {t: ours[(name, 0, t)][0] for t in (1, 2)}
        _, best_ms = peer_torch.best(torch_runs, lambda r: r[name])
        rows.append([label, f"{ms[1]:.2f}", f"{ms[2]:.2f}"] + peer_torch.time_cells(torch_runs, lambda r: r[name], "{:.2f}")
                    + [f"{best_ms / min(ms.values()):.2f}×"])
    print("float32 weights on both sides.\n")
    peer_torch.table(["what", "adapt3r 1 thr ms", "adapt3r 2 thr ms"] + peer_torch.time_headers("ms")
                     + ["speed-up (torch best / adapt3r best)"], rows)
    rows = []
    for name, label in (WHAT[0], CONVS, WHAT[1]):
        best_ms = peer_torch.best(torch_runs, lambda r: r[name])[1] if name != CONVS[0] else None
        for t in (1, 2):
            for p in (0, 1, 2):
                if (name, p, t) not in ours:
                    continue
                ms, gbs, gf, nbytes = ours[(name, p, t)]
                # PyTorch has no bf16/fp16-weight float32 path (nor a convolutions-only pass).
                ratio = f"{best_ms / ms:.2f}×" if p == 0 and best_ms is not None else "–"
                rows.append([label, PRECISION[p], t, f"{ms:.2f}", f"{1e3 / ms:.1f}", ratio, f"{gf:.1f}",
                             report.of_fma(gf, t), f"{nbytes / 1e6:.1f}", f"{gbs:.1f}",
                             peer_torch.fraction(gbs, limits.cached_at(cached, nbytes, t)), report.of_read(gbs, t)])
    labels = {nbytes: "; ".join(f"{kind}, {' / '.join(ps)}" for kind, ps in k.items())
              for nbytes, k in kinds.items()}
    print("Read bandwidth at the weights' working sets, measured in this run right after adapt3r's timings "
          "(bench_limits BM_read_cached, best of 5): the same sum as the 1 GiB read above, over an array of each "
          "precision's weight bytes (the head's weight_bytes(); for the convolutions alone, the UNet's "
          "conv_weight_bytes()), split between the threads and repeated after "
          "one untimed pass, so that whatever part of it the caches can hold between passes is warm, as the "
          f"weights are between denoising steps. Caches as the system reports them: {limits.cache_description()}."
          "\n")
    limits.print_cached_table(cached, labels)
    print()
    print("adapt3r per weight precision and thread count. \"weight GB/s\": the weight bytes one UNet pass / one "
          "forward reads (convolution weights once per step, FiLM weights once; the convolutions alone: their "
          "weights) over its time. \"of read "
          "bandwidth (same working set)\": against the read bandwidth above at that row's weight bytes, with "
          "the row's thread count, the limit for weights that are re-read every step; \"of DRAM read "
          "bandwidth\": against the 1 GiB read in the limits table, for comparison only. \"of FMA peak\": "
          "against the FMA loop in the limits table.\n")
    peer_torch.table(["what", "weights", "threads", "adapt3r ms", "adapt3r Hz", "torch best / adapt3r", "GFLOP/s",
                      "of FMA peak", "weight MB", "weight GB/s", "of read bandwidth (same working set)",
                      "of DRAM read bandwidth (1 GiB)"], rows)
    print()
    print("Where a loop step's time goes: the 10-step loop over 10 (each step's share of the forward, its "
          "conditioning and the one FiLM GEMM included) against one pass's convolutions alone, same run. The "
          "rest is what the step does besides its convolutions: GroupNorm, Mish, the FiLM affine, the skips "
          "and residual adds, the DDIM update (a negative value: the host's speed moved between the two "
          "timings).\n")
    rows = []
    for t in (1, 2):
        for p in (0, 1, 2):
            if (WHAT[1][0], p, t) not in ours or (CONVS[0], p, t) not in ours:
                continue
            step = ours[(WHAT[1][0], p, t)][0] / 10
            convs = ours[(CONVS[0], p, t)][0]
            rows.append([PRECISION[p], t, f"{step:.3f}", f"{convs:.3f}", f"{100 * convs / step:.0f} %",
                         f"{step - convs:.3f}"])
    peer_torch.table(["weights", "threads", "loop step ms (loop / 10)", "convolutions alone ms",
                      "convolutions' share", "the rest ms"], rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
