#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""The paper's viewpoint experiment in miniature: one trained model, the agentview camera moved
around the table and up, success rates from `adapt3r-sim eval` (C++, Policy::act in the loop).

  /usr/bin/python3 tools/train/viewpoint_sweep.py --sim build/.../adapt3r-sim --model M.safetensors \\
      --out results.json [--png plot.png] [--episodes 50] [--seed 1000] [--jobs 2] [--also-temporal-agg]

Each condition is one `adapt3r-sim eval` process (--threads 1; --jobs of them at a time), the same
seeds for every condition. Writes every condition's JSON (eval --json) into one file and, with
python3-matplotlib, the plot of success rate over the azimuth shift. --also-temporal-agg runs every
condition a second time with `--temporal-agg on` (the authors' default execution, same weights) and
draws both curves.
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


def run_all(sim, model, episodes, seed, jobs, variants):
    """Every (variant, condition) pair; a variant is a list of extra `eval` arguments. Returns one
    list of condition results per variant."""
    tmp = tempfile.mkdtemp(prefix="adapt3r_sweep_")
    pending = [(i, v, c) for v in range(len(variants)) for i, c in enumerate(conditions())]
    running, results = [], {}
    t0 = time.time()
    while pending or running:
        while pending and len(running) < jobs:
            i, v, (a, h) = pending.pop(0)
            path = os.path.join(tmp, f"{v}_{i}.json")
            cmd = [sim, "eval", "--model", model, "--episodes", str(episodes), "--seed", str(seed),
                   "--camera-shift-deg", str(a), "--camera-height-m", str(h), "--threads", "1", "--json", path]
            cmd += variants[v]
            running.append(((v, i), path, subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                                           text=True)))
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
            sys.stderr.write(f"  {execution(r)}: shift {r['camera_shift_deg']:+5.0f} deg, height "
                             f"{r['camera_height_m']:+.2f} m: {r['successes']}/{r['episodes']} "
                             f"({time.time() - t0:.0f} s)\n")
            running.remove(item)
    return [[results[(v, i)] for i in range(len(conditions()))] for v in range(len(variants))]


def execution(r):
    """How the policy was executed in a result, in words."""
    if r["temporal_agg"]:
        return "temporal aggregation (the authors' default)"
    return f"temporal_agg off, {r['action_horizon']} action(s) per query"


def plot(series, path, title):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=110)
    for k, results in enumerate(series):
        az = [r for r in results if r["camera_height_m"] == 0.0]
        up = [r for r in results if r["camera_height_m"] != 0.0]
        x = [r["camera_shift_deg"] for r in az]
        y = [100.0 * r["successes"] / r["episodes"] for r in az]
        line, = ax.plot(x, y, "o-" if k == 0 else "o--", label=f"{execution(az[0])}: azimuth shift")
        for r in up:
            ax.plot([r["camera_shift_deg"]], [100.0 * r["successes"] / r["episodes"]], "s", ms=8,
                    color=line.get_color(), mfc="none" if k else line.get_color(),
                    label=f"camera {100 * r['camera_height_m']:+.0f} cm higher")
    ax.set_xlabel("agentview azimuth shift around the table (deg)")
    ax.set_ylabel(f"success rate (%), {series[0][0]['episodes']} episodes")
    ax.set_ylim(-3, 103)
    ax.set_xticks(list(SHIFTS_DEG))
    ax.grid(True, alpha=0.3)
    ax.axvline(0, color="gray", lw=0.8, ls=":")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2)
    fig.tight_layout()
    fig.savefig(path, bbox_inches="tight")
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
    ap.add_argument("--also-temporal-agg", action="store_true",
                    help="run every condition again with --temporal-agg on (the authors' default execution)")
    a = ap.parse_args(argv)
    t0 = time.time()
    variants = [[]] + ([["--temporal-agg", "on"]] if a.also_temporal_agg else [])
    series = run_all(a.sim, a.model, a.episodes, a.seed, a.jobs, variants)
    doc = {"model": os.path.basename(a.model), "episodes": a.episodes, "seed": a.seed,
           "wall_seconds": time.time() - t0, "conditions": series[0]}
    if a.also_temporal_agg:
        doc["conditions_temporal_agg"] = series[1]
    with open(a.out, "w") as f:
        json.dump(doc, f, indent=1)
    if a.png:
        plot(series, a.png, f"one trained model, seeds {a.seed}..{a.seed + a.episodes - 1} per viewpoint "
                             f"(tools/train/viewpoint_sweep.py)")
    print(f"wrote {a.out}" + (f" and {a.png}" if a.png else "") + f" in {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
