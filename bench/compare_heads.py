#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""The ACT head (chunk 10) and the BAKU head (chunk 15) at the paper sizes, batch 1, in adapt3r and in
PyTorch (CPU, the authors' modules of tools/reference/authors_heads.py as they execute, i.e. ACT
with all 7 decoder layers), with the same weights and inputs (the parity fixtures' hash recipe), in
the same run. adapt3r: bench_heads on 1 and 2 threads (median of 5). PyTorch: each configuration in
its own process (bench/peer_torch.py: 1 thread; 2 threads with OMP_WAIT_POLICY unset and PASSIVE);
speed-ups are against the fastest of them. Prints a markdown section.

  /usr/bin/python3 bench/compare_heads.py BUILD_DIR     (BUILD_DIR: a Release -DADAPT3R_NATIVE=ON build
                                                          with the bench_heads, bench_gemm and bench_limits targets)
GFLOP/s counts what each side computes: adapt3r's head.flops() (ACT: decoder layer 0 only);
"torch GFLOP/s" uses the FLOPs PyTorch executes (ACT: heads.md §2.5's 7-layer count). adapt3r's
GFLOP/s are shown against the FMA peak measured in the same run (bench/limits.py) and the best GEMM
measured (bench_gemm at 1024³); its weight streaming (GB/s) against the measured read bandwidth.
"""
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "tools"))
sys.path.insert(0, HERE)

import gbench  # noqa: E402
import peer_torch  # noqa: E402
from compare_backbone import gemm_peak  # noqa: E402

CASES = {"act_c10": "BM_act_c10", "baku_c15": "BM_baku_c15"}


def run_ours(build):
    exe = os.path.join(build, "bench", "heads", "bench_heads")
    res = {}
    for b in gbench.median_records(exe, 5):
        parts = b["run_name"].split("/")
        fields = dict(part.split(":") for part in parts if ":" in part)
        name, threads = parts[0], int(fields["threads"])
        res[(name, threads)] = (b["real_time"], b["MFLOP"])  # us, MFLOP
    return res


def torch_case(torch, case):
    """The fixture's modules and inputs, rebuilt from its recipe (the same weights as the C++ bench)."""
    from fixtures import heads as fx
    from reference import authors_heads as ah
    from reference import st_io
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
    return fn, err, policy, kind, C, args


def time_torch(fn, max_reps=200, budget_s=3.0):
    """Median wall time (us) of fn() over up to max_reps calls or budget_s seconds (at least 10)."""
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


def torch_worker():
    """Runs in its own process: per case, the median time (us), the fixture check and the weight bytes."""
    torch = peer_torch.worker_torch()
    res = {}
    for case in CASES:
        fn, err, policy, kind, _, _ = torch_case(torch, case)
        res[case] = {"us": time_torch(fn), "err": err, "weight_bytes": weight_bytes(policy, kind)}
    peer_torch.reply(res)


def main():
    if peer_torch.is_worker():
        torch_worker()
        return 0
    if len(sys.argv) != 2:
        print(__doc__)
        return 2
    build = sys.argv[1]
    report = peer_torch.Report("ACT and BAKU heads (batch 1): adapt3r vs PyTorch", build)
    ours = run_ours(build)
    peak = gemm_peak(build)
    torch_runs = peer_torch.run(__file__)
    torch_mflop = {"act_c10": 162.0, "baku_c15": 52.0}  # heads.md §2.5 / §3.5 (as PyTorch executes)
    report.header(best_gemm=peak)
    rows = []
    for case, bm in CASES.items():
        us = {t: ours[(bm, t)][0] for t in (1, 2)}
        _, best_us = peer_torch.best(torch_runs, lambda r: r[case]["us"])
        rows.append([case, f"{us[1]:.1f}", f"{us[2]:.1f}"]
                    + peer_torch.time_cells(torch_runs, lambda r: r[case]["us"], "{:.1f}")
                    + [f"{best_us / min(us.values()):.2f}×", f"{torch_mflop[case] * 1e6 / (best_us * 1e-6) / 1e9:.2f}"])
    peer_torch.table(["head", "adapt3r 1 thr µs", "adapt3r 2 thr µs"] + peer_torch.time_headers("µs")
                     + ["speed-up (torch best / adapt3r best)", "torch best GFLOP/s"], rows)
    rows = []
    for case, bm in CASES.items():
        mb = torch_runs[peer_torch.LABELS[0]][case]["weight_bytes"] / 1e6
        for t in (1, 2):
            us, mflop = ours[(bm, t)]
            gf = mflop * 1e6 / (us * 1e-6) / 1e9
            gbs = mb * 1e6 / (us * 1e-6) / 1e9
            rows.append([case, t, f"{mflop:.1f}", f"{gf:.2f}", report.of_fma(gf, t), peer_torch.fraction(gf, peak.get(t)),
                         f"{mb:.1f}", f"{gbs:.1f}", report.of_read(gbs, t)])
    print("adapt3r's rates. At batch 1 the heads are matrix-vector bound: the weights read per call, not the "
          "FLOPs, set the floor.\n")
    peer_torch.table(["head", "threads", "MFLOP", "adapt3r GFLOP/s", "of FMA peak", "of best GEMM measured",
                      "weights MB", "weight GB/s", "of read bandwidth"], rows)
    for case in CASES:
        err = max(r[case]["err"] for r in torch_runs.values())
        print(f"Check: PyTorch rebuilt from the recipe reproduces {case}'s fixture actions (max abs diff {err:.2g}).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
