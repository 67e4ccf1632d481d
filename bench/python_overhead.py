#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""What a Python call adds to the C++ call (docs/python.md, "Overhead").

    PYTHONPATH=<build>/python /usr/bin/python3 bench/python_overhead.py MODEL OBS ADAPT3R_RUN [--repeat N]

Three numbers from one process, medians over N calls after warm-up, 1 thread:
- the binding's own cost: Policy.act on an observation with the wrong image size, which the C++
  rejects in its first check (observation_mismatch) — argument conversion, the workspace lookup,
  the GIL release and re-acquire, the output array;
- Policy.predict_chunk on OBS from Python (perf_counter around the call);
- adapt3r-run --repeat N on the same files (steady_clock around Policy::predict_chunk in C++,
  the same build tree's flags): the difference to the line above is the overhead of a real call.
"""
import argparse
import re
import statistics
import subprocess
import tempfile
import time

import numpy as np

import adapt3r


def median_us(f, n):
    for _ in range(min(n, 20)):
        f()
    t = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        t.append(time.perf_counter() - t0)
    return statistics.median(t) * 1e6


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("model")
    ap.add_argument("obs")
    ap.add_argument("adapt3r_run")
    ap.add_argument("--repeat", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=4)
    a = ap.parse_args()
    policy = adapt3r.Policy.load(a.model, threads=1)
    obs = adapt3r.load_observation(a.obs, policy)
    t = {k: np.array(obs[k]) for k in obs.keys()}
    small = adapt3r.Observation({**t, "rgb": t["rgb"][:, :8, :8].copy(), "depth": t["depth"][:, :8, :8].copy()})
    assert policy.act(small)[1] == adapt3r.Status.observation_mismatch
    binding = median_us(lambda: policy.act(small), a.repeat * 50)
    print(f"binding alone (act on a rejected observation): {binding:.2f} us per call (median of {a.repeat * 50})")
    # Interleaved rounds: this machine's speed drifts within minutes, so compare neighbours.
    def cpp_us():
        with tempfile.NamedTemporaryFile(suffix=".safetensors") as out:
            r = subprocess.run([a.adapt3r_run, "--model", a.model, "--obs", a.obs, "--out", out.name,
                                "--repeat", str(a.repeat), "--threads", "1"], capture_output=True, text=True,
                               check=True)
        return float(re.search(r"p50 ([0-9.]+) ms", r.stdout).group(1)) * 1e3

    for k in range(a.rounds):  # the order alternates, so a drift favours neither side
        if k % 2 == 0:
            py, cpp = median_us(lambda: policy.predict_chunk(obs), a.repeat), cpp_us()
        else:
            cpp, py = cpp_us(), median_us(lambda: policy.predict_chunk(obs), a.repeat)
        print(f"round {k + 1}: predict_chunk from Python {py / 1e3:.2f} ms, adapt3r-run (C++) {cpp / 1e3:.2f} ms "
              f"(medians of {a.repeat}): difference {py - cpp:+.0f} us ({(py - cpp) / cpp * 100:+.2f} %)")


if __name__ == "__main__":
    main()
