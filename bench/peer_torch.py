# SPDX-License-Identifier: MIT
"""Shared by the bench/compare_*.py scripts: PyTorch (CPU) as a peer at its best, and the markdown
section each script prints around its figures.

PyTorch at its best: every configuration of CONFIGS runs in its own process (the script itself,
started as `script --torch-worker ARGS...`), with OMP_NUM_THREADS (and MKL_/OPENBLAS_NUM_THREADS)
and OMP_WAIT_POLICY set in its environment before torch is imported:

  1 thread;  2 threads, OMP_WAIT_POLICY unset (libgomp's default);  2 threads, OMP_WAIT_POLICY=PASSIVE.

All of them are shown and every ratio is taken against the fastest (on this 2-core machine torch's
2-thread runs are often slower than its 1-thread runs). A worker calls worker_torch() for torch
with its thread count applied and ends with reply(result).

The section (Report): a `## title` heading, one line with the machine, the build flags, the torch
version and the load average (/proc/loadavg) before and after, and the hardware limits measured in
the same run (bench/limits.py: FMA peak, read bandwidth), against which the scripts express their
rates ("of FMA peak", "of read bandwidth"); "of best GEMM measured" is the best GEMM library
measured (bench_gemm at 1024³), a different thing.
"""
import json
import os
import subprocess
import sys

import limits

CONFIGS = (("1 thread", 1, None), ("2 threads", 2, None), ("2 threads, OMP_WAIT_POLICY=PASSIVE", 2, "PASSIVE"))
LABELS = tuple(label for label, _, _ in CONFIGS)
WORKER_FLAG = "--torch-worker"
_seen = {}  # what the workers reported about torch (version, MKLDNN)


def is_worker(argv=None):
    argv = sys.argv if argv is None else argv
    return len(argv) > 1 and argv[1] == WORKER_FLAG


def worker_torch():
    """In a worker: torch, with the process's thread count (OMP_NUM_THREADS) applied."""
    import torch
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "1")))
    return torch


def reply(result):
    """In a worker: hands `result` (JSON-serialisable) back to run(), as the last line of stdout."""
    import torch
    print(json.dumps({"result": result, "torch": torch.__version__, "mkldnn": torch.backends.mkldnn.is_available(),
                      "threads": torch.get_num_threads()}))


def worker_env(threads, wait_policy):
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads),
               OPENBLAS_NUM_THREADS=str(threads))
    env.pop("OMP_WAIT_POLICY", None)
    if wait_policy:
        env["OMP_WAIT_POLICY"] = wait_policy
    return env


def run(script, args=(), stdin=None):
    """{label: result} of `script --torch-worker *args` in every configuration, one process each."""
    results = {}
    for label, threads, wait_policy in CONFIGS:
        out = subprocess.run([sys.executable, os.path.abspath(script), WORKER_FLAG, *map(str, args)],
                             input=stdin, env=worker_env(threads, wait_policy), check=True, capture_output=True,
                             text=True)
        msg = json.loads(out.stdout.strip().splitlines()[-1])
        if msg["threads"] != threads:
            raise SystemExit(f"torch worker ran {msg['threads']} threads, expected {threads}")
        _seen.update(torch=msg["torch"], mkldnn=msg["mkldnn"])
        results[label] = msg["result"]
    return results


def best(results, pick=lambda r: r):
    """(label, value) of the fastest configuration: the smallest pick(result)."""
    label = min(results, key=lambda lb: pick(results[lb]))
    return label, pick(results[label])


def time_headers(unit):
    """Table headers of the configurations' times and of the fastest."""
    return [f"torch {label} {unit}" for label in LABELS] + [f"torch best {unit}"]


def time_cells(results, pick=lambda r: r, fmt="{:.3f}"):
    """Cells of time_headers(): each configuration's time, then the fastest's."""
    return [fmt.format(pick(results[label])) for label in LABELS] + [fmt.format(best(results, pick)[1])]


def fraction(value, limit):
    return f"{value / limit:.0%}".replace("%", " %") if limit else "n/a"


def table(headers, rows, align=None):
    """A markdown table; `align` is one of 'l', 'r' per column (default: first left, rest right)."""
    align = align or "l" + "r" * (len(headers) - 1)
    print("| " + " | ".join(headers) + " |")
    print("|" + "|".join("---" if a == "l" else "---:" for a in align) + "|")
    for row in rows:
        print("| " + " | ".join(str(c) for c in row) + " |")
    print()


class Report:
    """One script's markdown section. Created before anything is timed: records the load average
    and measures the limits; header() prints the heading, the context line and the limits."""

    def __init__(self, title, build):
        """build: the build directory with bench_limits; None measures no limits (fractions: n/a)."""
        self.title = title
        self.load_before = limits.loadavg()
        self.limits = limits.measure(build) if build else None

    def fma(self, threads):
        return self.limits["fma_gflops"].get(threads) if self.limits else None

    def of_fma(self, gflops, threads):
        """gflops as a fraction of the measured FMA peak with `threads` threads."""
        return fraction(gflops, self.fma(threads))

    def of_read(self, gbs, threads):
        """gbs as a fraction of the measured read bandwidth with `threads` threads."""
        return fraction(gbs, self.limits["read_gbs"].get(threads) if self.limits else None)

    def header(self, best_gemm=None, note=None):
        after = limits.loadavg()
        busy = max(float(self.load_before.split()[0]), float(after.split()[0])) >= 0.5
        if _seen:
            torch = f"torch {_seen['torch']} (MKLDNN {'on' if _seen['mkldnn'] else 'off'})"
        else:
            torch = "torch not run"
        lim = self.limits or {"cpu": limits.cpu_description(), "build": "none (limits not measured)"}
        print(f"## {self.title}\n")
        print(f"Machine: {lim['cpu']}; build: {lim['build']}; {torch}; load average (1, 5, 15 min) "
              f"before {self.load_before}, after {after}"
              + (" (busy machine: 1-minute load ≥ 0.5, the timings are noisy)." if busy else "."))
        print()
        if note:
            print(note + "\n")
        if not self.limits:
            return
        print(f"Hardware limits in this run (bench/compute/bench_limits, best of 5; FMA loop: {self.limits['kernel']}"
              ", 2 FLOP per FMA; read: a sum over a 1 GiB array, i.e. from DRAM: data that stays in the caches "
              "between calls can be read faster):\n")
        limits.print_table(self.limits, best_gemm)
        print()
