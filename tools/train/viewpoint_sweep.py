#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""The paper's viewpoint experiment in miniature: one trained model, the agentview camera moved
around the table and up, success rates from `adapt3r-sim eval` (C++, Policy::act in the loop).

  /usr/bin/python3 tools/train/viewpoint_sweep.py --sim build/.../adapt3r-sim --model M.safetensors \\
      --out results.json [--png plot.png] [--episodes 50] [--seed 1000] [--jobs 2]

Each condition is one `adapt3r-sim eval` process (--threads 1; --jobs of them at a time), the same
seeds for every condition. Writes every condition's JSON (eval --json) into one file and, with
python3-matplotlib, the plot of success rate over the azimuth shift.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

SHIFTS_DEG = (-45, -30, -15, 0, 15, 30, 45)
HEIGHTS_M = (0.15,)


def conditions():
    return [(a, 0.0) for a in SHIFTS_DEG] + [(0.0, h) for h in HEIGHTS_M]


def run_all(sim, model, episodes, seed, jobs):
    tmp = tempfile.mkdtemp(prefix="adapt3r_sweep_")
    pending = list(enumerate(conditions()))
    running, results = [], {}
    t0 = time.time()
    while pending or running:
        while pending and len(running) < jobs:
            i, (a, h) = pending.pop(0)
            path = os.path.join(tmp, f"{i}.json")
            cmd = [sim, "eval", "--model", model, "--episodes", str(episodes), "--seed", str(seed),
                   "--camera-shift-deg", str(a), "--camera-height-m", str(h), "--threads", "1", "--json", path]
            running.append((i, path, subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)))
        time.sleep(0.2)
        for item in list(running):
            i, path, p = item
            if p.poll() is None:
                continue
            out, err = p.communicate()
            if p.returncode != 0:
                raise SystemExit(f"adapt3r-sim eval failed ({p.returncode}): {err.strip()}")
            with open(path) as f:
                results[i] = json.load(f)
            r = results[i]
            sys.stderr.write(f"  shift {r['camera_shift_deg']:+5.0f} deg, height {r['camera_height_m']:+.2f} m: "
                             f"{r['successes']}/{r['episodes']} ({time.time() - t0:.0f} s)\n")
            running.remove(item)
    return [results[i] for i in sorted(results)]


def plot(results, path, title):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    az = [r for r in results if r["camera_height_m"] == 0.0]
    up = [r for r in results if r["camera_height_m"] != 0.0]
    fig, ax = plt.subplots(figsize=(6, 3.4), dpi=110)
    x = [r["camera_shift_deg"] for r in az]
    y = [100.0 * r["successes"] / r["episodes"] for r in az]
    ax.plot(x, y, "o-", label="Adapt3R + ACT (C++ closed loop), azimuth shift")
    for r in up:
        ax.plot([r["camera_shift_deg"]], [100.0 * r["successes"] / r["episodes"]], "s", ms=8,
                label=f"camera {100 * r['camera_height_m']:+.0f} cm higher")
    ax.set_xlabel("agentview azimuth shift around the table (deg)")
    ax.set_ylabel(f"success rate (%), {az[0]['episodes']} episodes")
    ax.set_ylim(-3, 103)
    ax.set_xticks(list(SHIFTS_DEG))
    ax.grid(True, alpha=0.3)
    ax.axvline(0, color="gray", lw=0.8, ls=":")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8, loc="lower center")
    fig.tight_layout()
    fig.savefig(path)
    return True


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sim", required=True)
    ap.add_argument("--model", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--png")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    t0 = time.time()
    results = run_all(a.sim, a.model, a.episodes, a.seed, a.jobs)
    doc = {"model": os.path.basename(a.model), "episodes": a.episodes, "seed": a.seed,
           "wall_seconds": time.time() - t0, "conditions": results}
    with open(a.out, "w") as f:
        json.dump(doc, f, indent=1)
    if a.png:
        plot(results, a.png, f"one trained model, seeds {a.seed}..{a.seed + a.episodes - 1} per viewpoint "
                             f"(tools/train/viewpoint_sweep.py)")
    print(f"wrote {a.out}" + (f" and {a.png}" if a.png else "") + f" in {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
