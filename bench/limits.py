#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""The machine's limits, measured in the same run as a comparison: the float32 FMA peak (GFLOP/s,
2 per FMA) and the memory read bandwidth (GB/s) on 1 and 2 threads, from
BUILD_DIR/bench/compute/bench_limits (bench/compute/bench_limits.cpp says what it runs). A limit is
the best repetition, not the median: whatever disturbs a run only ever lowers it. The spread of the
FMA loop over its repetitions is printed too (stability_text): the loop touches no memory, so a
spread beyond a few percent says the host moved under the run, and so did every timing in it.

  /usr/bin/python3 bench/limits.py BUILD_DIR      (a Release -DADAPT3R_NATIVE=ON build with bench_limits)
  /usr/bin/python3 bench/limits.py --across FILE  (how far the FMA loop moved between a run's sections)
  /usr/bin/python3 bench/limits.py --joins RUN SECTION  (exit 0 if SECTION's FMA tables keep RUN's steady)

The compare_*.py scripts call measure() and report their rates as fractions of these. The read
bandwidth of measure() is DRAM's (a 1 GiB array); measure_cached() is the same read at a given
working-set size, warm (after an untimed pass), for a rate whose data may stay in the caches
between calls (bench/compare_diffusion.py: the Diffusion Policy weights, at each precision's size).
This script prints it at an L2-sized and an L3-sized set and at the Diffusion Policy's weight sizes
(dp_weight_bytes()).
"""
import json
import math
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

# The /proc/cpuinfo flags that say which SIMD the core has, widest first.
SIMD_FLAGS = ("avx512f", "avx512bw", "avx512vl", "avx512_vnni", "avx512_bf16", "avx512_fp16", "avx2", "fma",
              "avx", "sse4_2", "asimd", "sve", "sve2")


def cpu_description():
    """'<lscpu model name>, <n> CPUs (<SIMD flags>)'."""
    model = "unknown CPU"
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        model = next(line.split(":", 1)[1].strip() for line in out.splitlines() if line.startswith("Model name:"))
    except (OSError, subprocess.CalledProcessError, StopIteration):
        pass
    flags = set()
    with open("/proc/cpuinfo") as f:
        for line in f:
            if line.startswith(("flags", "Features")):
                flags = set(line.split(":", 1)[1].split())
                break
    simd = " ".join(f for f in SIMD_FLAGS if f in flags) or "no SIMD flags found"
    return f"{model}, {os.cpu_count()} CPUs ({simd})"


def build_description(context):
    """The build recorded in a benchmark binary's context (bench/bench_main.cpp)."""
    native = "-march=native" if context.get("march_native") == "yes" else "no -march"
    flags = " ".join(context.get("cxx_flags", "").split())
    return f"{context.get('compiler', 'unknown compiler')}, {context.get('build_type', '?')} {flags}, {native}"


def run_limits(build_dir, benchmark_filter, repetitions, min_time, read_bytes=()):
    """bench_limits' JSON for the benchmarks matching `benchmark_filter`; read_bytes: the working sets
    of BM_read_cached (bytes)."""
    exe = os.path.join(build_dir, "bench", "compute", "bench_limits")
    if not os.path.exists(exe):
        raise SystemExit(f"{exe} does not exist: build the bench_limits target")
    env = dict(os.environ)
    env.pop("ADAPT3R_READ_BYTES", None)
    if read_bytes:
        env["ADAPT3R_READ_BYTES"] = ",".join(str(int(b)) for b in read_bytes)
    out = subprocess.run([exe, "--benchmark_format=json", f"--benchmark_repetitions={repetitions}",
                          f"--benchmark_min_time={min_time}", f"--benchmark_filter={benchmark_filter}"],
                         check=True, capture_output=True, text=True, env=env)
    return json.loads(out.stdout)


def iterations(data):
    """(name, {arg: value}, seconds, benchmark) of every repetition in bench_limits' JSON."""
    for b in data["benchmarks"]:
        if b.get("run_type") != "iteration":
            continue
        parts = b["run_name"].split("/")
        args = {k: int(v) for k, v in (p.split(":") for p in parts if ":" in p)}
        seconds = b["real_time"] * {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}[b["time_unit"]]
        yield parts[0], args, seconds, b


def measure(build_dir, repetitions=5, min_time=0.2):
    """{"fma_gflops": {1: .., 2: ..}, "read_gbs": {1: .., 2: ..}, "fma_slowest": {1: .., 2: ..}, "cpu": ..,
    "build": .., "kernel": ..}:
    the best of `repetitions` runs of bench_limits per benchmark and thread count (read_gbs: the
    1 GiB array, DRAM)."""
    data = run_limits(build_dir, "^BM_fma_peak/|^BM_read_bandwidth/", repetitions, min_time)
    res = {"fma_gflops": {}, "read_gbs": {}, "fma_slowest": {}}
    kernel = ""
    for name, args, seconds, b in iterations(data):
        threads = args["threads"]
        key, amount = ("fma_gflops", b["GFLOP"]) if name == "BM_fma_peak" else ("read_gbs", b["GB"])
        res[key][threads] = max(res[key].get(threads, 0.0), amount / seconds)
        if name == "BM_fma_peak":
            kernel = f"{int(b['vectors'])} independent {int(b['lanes'])}-float vectors"
            slowest = res["fma_slowest"]
            slowest[threads] = min(slowest.get(threads, float("inf")), amount / seconds)
    res["cpu"] = cpu_description()
    res["build"] = build_description(data.get("context", {}))
    res["kernel"] = kernel
    return res


def measure_cached(build_dir, read_bytes, repetitions=5, min_time=0.2):
    """{bytes: {1: GB/s, 2: GB/s}}: the read bandwidth with each working set of `read_bytes` (bytes,
    rounded down to whole floats), warm, best of `repetitions` (bench_limits' BM_read_cached)."""
    sizes = sorted({int(b) for b in read_bytes})
    if not sizes:
        return {}
    data = run_limits(build_dir, "^BM_read_cached/", repetitions, min_time, sizes)
    res = {}
    for name, args, seconds, b in iterations(data):
        if name != "BM_read_cached":
            continue
        per = res.setdefault(args["bytes"], {})
        per[args["threads"]] = max(per.get(args["threads"], 0.0), b["GB"] / seconds)
    missing = [n for n in sizes if n not in res]
    if missing:
        raise SystemExit(f"bench_limits measured no BM_read_cached for {missing} bytes")
    return res


def cached_at(cached, nbytes, threads):
    """The measure_cached() figure for the working set of `nbytes` bytes (None if not measured)."""
    per = cached.get(int(nbytes)) if cached else None
    return per.get(threads) if per else None


def dp_weight_bytes():
    """{"float32": bytes, "bf16": bytes}: the Diffusion Policy head's weights at paper size, from the
    parameter shapes of tests/data/diffusion/dp_paper_pass.safetensors (what bench_diffusion loads)
    plus obs_proj (256 x 384). bf16 (and fp16, the same size) stores the UNet's convolution and FiLM
    weight matrices in 16 bits, every bias, norm, the step encoder and obs_proj in float32. Within
    0.1 % of the head's own weight_bytes() (bench_diffusion's weight_MB, packing differs slightly),
    which bench/compare_diffusion.py uses instead."""
    path = os.path.join(ROOT, "tests", "data", "diffusion", "dp_paper_pass.safetensors")
    with open(path, "rb") as f:
        n = int.from_bytes(f.read(8), "little")
        header = json.loads(f.read(n))
    shapes = json.loads(header["__metadata__"]["parameters"])
    shapes["networks.obs_proj.weight"] = [256, 384]
    shapes["networks.obs_proj.bias"] = [256]
    total = sum(math.prod(s) for s in shapes.values())
    half = sum(math.prod(s) for name, s in shapes.items()
               if len(s) >= 2 and ".diffusion_model." in name and "diffusion_step_encoder" not in name)
    return {"float32": 4 * total, "bf16": 4 * total - 2 * half}


def cache_description():
    """'L1d 48 KiB, L2 1 MiB, L3 508 MiB' as getconf reports the caches (per core for L1 and L2)."""
    sizes = []
    for label, name in (("L1d", "LEVEL1_DCACHE_SIZE"), ("L2", "LEVEL2_CACHE_SIZE"), ("L3", "LEVEL3_CACHE_SIZE")):
        try:
            v = int(subprocess.run(["getconf", name], capture_output=True, text=True, check=True).stdout)
        except (OSError, ValueError, subprocess.CalledProcessError):
            continue
        if v > 0:
            sizes.append(f"{label} {format_bytes(v)}")
    return ", ".join(sizes) or "cache sizes not reported"


def format_bytes(n):
    """1048576 -> '1 MiB', 101225000 -> '101.2 MB' (binary units only when exact)."""
    for unit, scale in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= scale and n % scale == 0:
            return f"{n // scale} {unit}"
    return f"{n / 1e6:.1f} MB"


def loadavg():
    """The 1, 5 and 15 minute load averages (/proc/loadavg)."""
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def print_table(lim, best_gemm=None):
    """The limits as a markdown table; `best_gemm` ({threads: GFLOP/s}) adds the best GEMM measured."""
    extra = best_gemm is not None
    print("| threads | FMA peak GFLOP/s | read bandwidth GB/s |" + (" best GEMM measured GFLOP/s |" if extra else ""))
    print("|---:|---:|---:|" + ("---:|" if extra else ""))
    for t in sorted(lim["fma_gflops"]):
        gemm = f" {best_gemm[t]:.1f} |" if extra and t in best_gemm else (" n/a |" if extra else "")
        print(f"| {t} | {lim['fma_gflops'][t]:.1f} | {lim['read_gbs'].get(t, float('nan')):.1f} |{gemm}")


def print_cached_table(cached, labels=None):
    """The measure_cached() figures as a markdown table; labels: {bytes: what that working set is}."""
    labels = labels or {}
    threads = sorted({t for per in cached.values() for t in per})
    print("| working set | what | " + " | ".join(f"read GB/s, {t} thr" for t in threads) + " |")
    print("|---:|---|" + "---:|" * len(threads))
    for nbytes in sorted(cached):
        cells = " | ".join(f"{cached[nbytes][t]:.1f}" if t in cached[nbytes] else "n/a" for t in threads)
        print(f"| {format_bytes(nbytes)} | {labels.get(nbytes, '')} | {cells} |")


CACHED_TEXT = ("Read bandwidth with a W-byte working set (bench_limits BM_read_cached, best of 5): the same sum "
               "over a W-byte array, split between the threads, repeated after one untimed pass, so that a set "
               "which fits stays warm in the caches between passes; a larger one streams from wherever the last "
               "pass left it. Caches as the system reports them: {caches}.")


STEADY_SPREAD = 5.0  # percent: the FMA loop touches no memory, so an idle core varies less


def spread_text(rates):
    """(text, steady) for {threads: [GFLOP/s, ...]} of the FMA loop: each thread count's
    slowest–fastest rate and spread, and whether every spread is within STEADY_SPREAD. A larger
    spread means the host itself (frequency, a busy sibling thread or another guest) moved, and
    every timing taken meanwhile moved with it. With t > 1 threads, also the slowest t-thread rate
    over t times the fastest 1-thread one: each thread runs the loop on its own registers, so on t
    cores of its own that is 1; more than STEADY_SPREAD below it, a core was not the run's alone
    (seen here: both thread counts at 202–207 GFLOP/s, each spread 2 %)."""
    parts, worst = [], 0.0
    for t in sorted(rates):
        lo, hi = min(rates[t]), max(rates[t])
        spread = (hi / lo - 1.0) * 100.0
        worst = max(worst, spread)
        parts.append(f"{t} thr {lo:.1f}–{hi:.1f} GFLOP/s ({spread:.0f} %)")
    if 1 in rates:
        for t in sorted(rates):
            if t > 1:
                scale = min(rates[t]) / (t * max(rates[1]))
                worst = max(worst, (1.0 - scale) * 100.0)
                parts.append(f"{t} thr's slowest at {scale:.2f} of {t} × 1 thr's fastest")
    return ", ".join(parts), worst <= STEADY_SPREAD


def stability_text(lim):
    """How steady the FMA loop was over the repetitions measure() ran."""
    rates = {t: [lim["fma_slowest"][t], lim["fma_gflops"][t]] for t in lim["fma_gflops"]}
    text, steady = spread_text(rates)
    verdict = ("steady: the host held still" if steady else
               "**unsteady: the host's speed moved during the run (or a core was not the run's alone), and the "
               "timings below will have moved with it**")
    return f"Steadiness of the FMA loop over its 5 repetitions (slowest–fastest): {text}; {verdict}."


def section_rates(markdown):
    """({threads: [GFLOP/s, ...]}, tables): the FMA peak of every table headed "| threads | FMA peak
    GFLOP/s" in `markdown` (each compare script measures the limits again and prints such a table)."""
    rates, tables = {}, 0
    lines = markdown.splitlines()
    for i, line in enumerate(lines):
        if not line.startswith("| threads | FMA peak GFLOP/s"):
            continue
        tables += 1
        for row in lines[i + 2:]:
            if not row.startswith("|"):
                break
            cells = [c.strip() for c in row.strip().strip("|").split("|")]
            rates.setdefault(int(cells[0]), []).append(float(cells[1]))
    return rates, tables


def across_text(markdown):
    """A bullet on how far the FMA loop moved between the sections of one run (section_rates)."""
    rates, tables = section_rates(markdown)
    if not rates:
        return "* Steadiness across the run: no section measured the FMA loop."
    text, steady = spread_text(rates)
    verdict = ("steady" if steady else
               "**unsteady: the host's speed moved between sections (or a core was not the run's alone), so ratios "
               "taken across sections "
               "(the whole-pipeline composite) and comparisons with other runs are unreliable**")
    sections = "the 1 section that measures it" if tables == 1 else f"the {tables} sections that measure it"
    return f"* Steadiness across the run: the FMA loop as {sections} found it, slowest–fastest: {text}; {verdict}."


def joins_steadily(accepted, section):
    """Whether a new section's FMA tables keep the run steady: spread_text over the tables of the
    sections that measure it so far and those of `section` (markdown both). A section without a table
    says nothing about the host, so it always joins; so does any section once the run is unsteady
    already, since running it again cannot make the run steady."""
    rates, _ = section_rates(accepted)
    if not section_rates(section)[1] or (rates and not spread_text(rates)[1]):
        return True
    return spread_text(section_rates(accepted + "\n" + section)[0])[1]


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--across":
        with open(sys.argv[2], encoding="utf-8") as f:
            print(across_text(f.read()))
        return 0
    if len(sys.argv) == 4 and sys.argv[1] == "--joins":
        with open(sys.argv[2], encoding="utf-8") as f, open(sys.argv[3], encoding="utf-8") as g:
            return 0 if joins_steadily(f.read(), g.read()) else 1
    if len(sys.argv) != 2:
        print(__doc__)
        return 2
    before = loadavg()
    lim = measure(sys.argv[1])
    dp = dp_weight_bytes()
    labels = {512 << 10: "L2-sized point", 16 << 20: "L3-sized point",
              dp["float32"]: "Diffusion Policy weights, float32", dp["bf16"]: "Diffusion Policy weights, bf16 / fp16"}
    cached = measure_cached(sys.argv[1], list(labels))
    after = loadavg()
    print("## Hardware limits (bench/limits.py)\n")
    print(f"Machine: {lim['cpu']}; build: {lim['build']}; load average (1, 5, 15 min) before {before}, after {after}.\n")
    print(f"bench/compute/bench_limits, best of 5 repetitions. FMA peak: a register-resident loop of {lim['kernel']} "
          "per thread, 2 FLOP per FMA. Read bandwidth: a sum over a 1 GiB float array (DRAM), split between the "
          "threads.\n")
    print_table(lim)
    print()
    print(stability_text(lim) + "\n")
    print(CACHED_TEXT.format(caches=cache_description()) + "\n")
    print_cached_table(cached, labels)
    return 0


if __name__ == "__main__":
    sys.exit(main())
