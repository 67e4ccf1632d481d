#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""adapt3r against ONNX Runtime in interleaved rounds, for the stages where the two are close.

bench/compare_ort.py times all of ORT first and adapt3r minutes later; on a host whose speed drifts
by up to 2x within minutes, a ratio of a few per cent taken that way says little. Here each round
times one stage on ORT and on adapt3r back to back, at one thread count, in alternating order (ORT
first in even rounds, adapt3r first in odd ones), each in its own process, so both sides see
nearly the same host. The per-round ratio ORT / adapt3r is the statistic: its median, its range and
the number of rounds ORT won, per stage and thread count.

  /usr/bin/python3 bench/interleave_ort.py BUILD_DIR [--ort-build DIR] [--rounds N] [--stages a,b]

BUILD_DIR: a Release -DADAPT3R_NATIVE=ON build with benchmarks. --ort-build: where
bench/peers/ort/run_ort.sh (or export_onnx.py) put the ONNX files (default build/ort-peer; exported
there if missing). --stages: compare_ort.py's STAGES modules (default backbone_fpn,pooling,fpn:
the closest margins in bench/RESULTS.md). ORT: ort_bench.js --only <stage> (checked against PyTorch
before timing, median of up to 30 runs in 2 s); adapt3r: the same Google benchmark as
compare_ort.py, median of 3 repetitions.
"""
import argparse
import json
import os
import re
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
from compare_ort import STAGES, medians  # noqa: E402  (STAGES: module, label, our binary, our pattern)

ORT_DIR = os.path.join(HERE, "peers", "ort")


def ort_once(ort_build, module, threads):
    """ORT's median ms for one module at `threads`, and its agreement with PyTorch (max rel.)."""
    run = subprocess.run(["node", os.path.join(ORT_DIR, "ort_bench.js"), "--threads", str(threads), "--build",
                          ort_build, "--only", module, "--reps", "30", "--budget", "2"],
                         capture_output=True, text=True)
    recs = [json.loads(line) for line in run.stdout.splitlines() if line.strip()]
    rec = next((r for r in recs if r["module"] == module), None)
    if run.returncode != 0 or rec is None or not rec["ok"]:
        raise RuntimeError(f"ort_bench.js --only {module} --threads {threads} failed:\n{run.stderr[-2000:]}")
    return rec["ms"]["median"], rec["check"]["output"]["rel_err"]


def ours_once(build, binary, name):
    """adapt3r's median ms of the one Google benchmark called `name` (3 repetitions)."""
    got = medians(build, binary, 3, "^" + re.escape(name) + "(/real_time)?$")
    if name not in got:
        raise RuntimeError(f"{binary}: no benchmark called {name}")
    return got[name]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build")
    ap.add_argument("--ort-build", default=os.path.join(ROOT, "build", "ort-peer"))
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--stages", default="backbone_fpn,pooling,fpn")
    args = ap.parse_args()
    stages = {s[0]: s for s in STAGES}
    wanted = args.stages.split(",")
    unknown = [m for m in wanted if m not in stages]
    if unknown:
        print(f"interleave_ort.py: unknown stage(s) {unknown}; known: {', '.join(stages)}", file=sys.stderr)
        return 2
    if not os.path.exists(os.path.join(args.ort_build, "manifest.json")):
        subprocess.run(["/usr/bin/python3", os.path.join(ORT_DIR, "export_onnx.py"), args.ort_build], check=True,
                       stdout=subprocess.DEVNULL)
    load0 = open("/proc/loadavg").read().split()[:3]
    ratios, times, agree = {}, {}, {}
    for r in range(args.rounds):
        for module in wanted:
            _, _, binary, pattern = stages[module]
            for t in (1, 2):
                sides = [("ort", lambda: ort_once(args.ort_build, module, t)),
                         ("ours", lambda: (ours_once(args.build, binary, pattern.format(t=t)), None))]
                got = {}
                for side, run in (sides if r % 2 == 0 else sides[::-1]):
                    got[side], err = run()
                    if err is not None:
                        agree[module] = max(agree.get(module, 0.0), err)
                ratios.setdefault((module, t), []).append(got["ort"] / got["ours"])
                times.setdefault((module, t), []).append((got["ort"], got["ours"]))
    load1 = open("/proc/loadavg").read().split()[:3]

    print("## adapt3r vs ONNX Runtime in interleaved rounds (bench/interleave_ort.py)")
    print()
    print(f"{args.rounds} rounds; in each, per stage and thread count, ORT (`ort_bench.js --only`, median of up to 30 "
          "runs in 2 s, checked against PyTorch first) and adapt3r (the Google benchmark compare_ort.py uses, median "
          "of 3 repetitions) back to back, each in its own process, ORT first in even rounds and adapt3r first in "
          "odd ones. The ratio is taken within each round, so a drift of the host between rounds cancels; the "
          f"median ms columns are over the rounds. Load before {load0}, after {load1}.")
    print()
    print("| stage | threads | ORT agreement with PyTorch (max rel.) | ORT median ms | adapt3r median ms | "
          "ORT / adapt3r, median of rounds | range over rounds | rounds ORT was faster |")
    print("|---|---:|---|---:|---:|---:|---|---:|")
    for module in wanted:
        for t in (1, 2):
            q = ratios[(module, t)]
            o = statistics.median(a for a, _ in times[(module, t)])
            m = statistics.median(b for _, b in times[(module, t)])
            print(f"| {stages[module][1]} | {t} | {agree[module]:.1e} | {o:.3f} | {m:.3f} | "
                  f"**{statistics.median(q):.2f}×** | {min(q):.2f}–{max(q):.2f}× | {sum(x < 1 for x in q)} of {len(q)} |")
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
