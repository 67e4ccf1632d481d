#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""The ACT head (chunk 10) and the BAKU head (chunk 15) at the paper sizes, batch 1, in adapt3r and in
PyTorch (CPU, the authors' modules of tools/reference/authors_heads.py as they execute, i.e. ACT
with all 7 decoder layers), with the same weights and inputs (the parity fixtures' hash recipe), on
1 and 2 threads, in the same run; plus the GEMM peak measured in the same run (bench_gemm at 1024³).

  /usr/bin/python3 bench/compare_heads.py BUILD_DIR     (BUILD_DIR: a Release -DADAPT3R_NATIVE=ON build
                                                          with the bench_heads and bench_gemm targets)
GFLOP/s counts what each side computes: adapt3r's head.flops() (ACT: decoder layer 0 only);
"torch GFLOP/s" uses the FLOPs PyTorch executes (ACT: heads.md §2.5's 7-layer count).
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
sys.path.insert(0, HERE)

import torch  # noqa: E402

from compare_backbone import gemm_peak  # noqa: E402
from fixtures import heads as fx  # noqa: E402
from reference import authors_heads as ah  # noqa: E402
from reference import st_io  # noqa: E402

CASES = {"act_c10": "BM_act_c10", "baku_c15": "BM_baku_c15"}


def run_ours(build):
    exe = os.path.join(build, "bench", "heads", "bench_heads")
    out = subprocess.run([exe, "--benchmark_format=json", "--benchmark_repetitions=5",
                          "--benchmark_report_aggregates_only=true"], check=True, capture_output=True, text=True)
    res = {}
    for b in json.loads(out.stdout)["benchmarks"]:
        if b.get("aggregate_name") != "median":
            continue
        parts = b["run_name"].split("/")
        fields = dict(part.split(":") for part in parts if ":" in part)
        name, threads = parts[0], int(fields["threads"])
        res[(name, threads)] = (b["real_time"], b["MFLOP"])  # us, MFLOP
    return res


def torch_case(case):
    """The fixture's modules and inputs, rebuilt from its recipe (the same weights as the C++ bench)."""
    spec = next(c for c in fx.HEAD_CASES if c[0] == case)
    name, kind, C, A, over, _, seed = spec
    h = fx.head_config(kind, C, A, over)
    torch.manual_seed(seed)
    policy = fx.build_policy(kind, h)
    fx.fill_from_recipe(policy, seed * 1000)
    tensors, _ = st_io.load(os.path.join(ROOT, "tests", "data", "heads", name + ".safetensors"))
    z = [torch.from_numpy(tensors[k]) for k in ("z_perc", "z_low", "lang")]
    args = (z[0][None, None], z[1][None, None], z[2][None])
    if kind == "act":
        fn = lambda: ah.act_forward(policy, *args)  # noqa: E731
    else:
        fn = lambda: ah.baku_forward(policy, *args, C)  # noqa: E731
    expected = tensors["actions"]
    got = fn()[0].numpy()
    err = float(abs(got - expected).max())
    return fn, err, policy, kind


def time_torch(fn, threads, max_reps=200, budget_s=3.0):
    """Median wall time (us) of fn() over up to max_reps calls or budget_s seconds (at least 10)."""
    torch.set_num_threads(threads)
    for _ in range(10):
        fn()
    times, start = [], time.perf_counter()
    while len(times) < max_reps and (len(times) < 10 or time.perf_counter() - start < budget_s):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e6)
    return statistics.median(times)


def weight_bytes(policy, kind):
    """float32 bytes of the weights adapt3r's forward reads (ACT: encoder layers, decoder layer 0 and
    the tensors around them; BAKU: everything but the unused wpe rows and the mask buffers). At batch 1
    the heads are matrix-vector bound: these bytes per call, not the FLOPs, set the floor."""
    n = 0
    for name, t in policy.state_dict().items():
        if kind == "act":
            keep = (name.startswith(("act_model.transformer.encoder.", "act_model.transformer.decoder.layers.0.",
                                     "act_model.transformer.decoder.norm.", "act_model.action_head.",
                                     "act_model.query_embed.", "act_model.additional_pos_embed."))
                    or name == "act_model.latent_out_proj.bias")
            n += t.numel() if keep else 0
        elif not name.endswith("attn.bias"):
            n += 4 * t.shape[1] if name.endswith("wpe.weight") else t.numel()
    return 4 * n


def main():
    if len(sys.argv) != 2:
        print(__doc__)
        return 2
    build = sys.argv[1]
    ours = run_ours(build)
    peak = gemm_peak(build)
    torch_mflop = {"act_c10": 162.0, "baku_c15": 52.0}  # heads.md §2.5 / §3.5 (as PyTorch executes)
    print(f"torch {torch.__version__}, threads available {os.cpu_count()}, load average {os.getloadavg()}")
    print(f"{'head':10s} {'thr':>3s} {'adapt3r us':>10s} {'torch us':>9s} {'speed-up':>8s} {'MFLOP':>6s} "
          f"{'GFLOP/s':>8s} {'of peak':>8s} {'torch GFLOP/s':>13s} {'weights MB':>10s} {'GB/s':>6s}")
    fns = {c: torch_case(c) for c in CASES}
    wbytes = {c: weight_bytes(fns[c][2], fns[c][3]) for c in CASES}
    for threads in (1, 2):
        for case, bm in CASES.items():
            us, mflop = ours[(bm, threads)]
            tt = time_torch(fns[case][0], threads)
            gf = mflop * 1e6 / (us * 1e-6) / 1e9
            frac = f"{gf / peak[threads]:.0%}" if threads in peak else "n/a"
            tgf = torch_mflop[case] * 1e6 / (tt * 1e-6) / 1e9
            mb = wbytes[case] / 1e6
            print(f"{case:10s} {threads:3d} {us:10.1f} {tt:9.1f} {tt / us:7.2f}x {mflop:6.1f} {gf:8.2f} {frac:>8s} "
                  f"{tgf:13.2f} {mb:10.1f} {mb * 1e6 / (us * 1e-6) / 1e9:6.1f}")
    for t, p in sorted(peak.items()):
        print(f"GEMM peak (best of ours/Eigen/OpenBLAS at 1024^3), {t} thread(s): {p:.1f} GFLOP/s")
    for case, (_, err, _, _) in fns.items():
        print(f"check: PyTorch rebuilt from the recipe reproduces {case}'s fixture actions (max abs diff {err:.2g})")
    print(f"load average after the run {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
