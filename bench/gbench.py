# SPDX-License-Identifier: MIT
"""Runs one Google Benchmark binary with repetitions and returns its median records: the one way the
bench scripts read our timings. A record is Google Benchmark's JSON object for one benchmark
("run_name", "real_time" in its "time_unit", the user counters)."""
import json
import subprocess

UNIT_MS = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}


def median_records(exe, repetitions, benchmark_filter=None, args=(), env=None, cwd=None):
    """The median record of every benchmark `exe` runs (in its order). Google Benchmark reports no
    median for a single repetition, hence repetitions >= 2; `args` go to the binary after ours."""
    if repetitions < 2:
        raise ValueError(f"median_records: repetitions must be >= 2, got {repetitions}")
    cmd = [exe, "--benchmark_format=json", f"--benchmark_repetitions={repetitions}",
           "--benchmark_report_aggregates_only=true", *args]
    if benchmark_filter:
        cmd.append(f"--benchmark_filter={benchmark_filter}")
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env, cwd=cwd).stdout
    return [b for b in json.loads(out)["benchmarks"] if b.get("aggregate_name") == "median"]


def real_ms(record):
    """A record's real time in milliseconds, whatever unit the benchmark reports in."""
    return record["real_time"] * UNIT_MS[record["time_unit"]]
