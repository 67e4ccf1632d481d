#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""Farthest point sampling: adapt3r vs Open3D 0.16 and PCL 1.13, same clouds, same run.

One command reproduces every FPS figure of bench/RESULTS.md:

    /usr/bin/python3 bench/compare_fps.py            # builds, runs, prints markdown
    /usr/bin/python3 bench/compare_fps.py --write    # ... and updates bench/RESULTS.md

Needs: apt-get install -y python3-open3d libpcl-dev libbenchmark-dev (and the project's usual
build dependencies). Use Debian's /usr/bin/python3 (open3d, numpy).

What it does:
  1. configures and builds build-fps-native (Release, -DADAPT3R_NATIVE=ON): bench_fps, fps_ours;
     builds bench/peers/fps_pcl with bench/peers/build_pcl_peer.sh;
  2. runs bench_fps (Google Benchmark: adapt3r vs the plain scalar loop, GFLOP/s);
  3. writes uniform random float32 clouds (fixed seed) and times, on those exact bytes,
     adapt3r (float and double), Open3D's farthest_point_down_sample and PCL's
     FarthestPointSampling, all single-threaded, and checks index agreement:
       * Open3D: start 0, double precision, squared distance, strict '>' -- the same semantics
         as adapt3r in double from start 0. It returns the points in index order, so the *sets*
         are compared (mapped back to indices by coordinates; the clouds have no duplicates).
       * PCL: random start from mt19937(seed), float, Euclidean (sqrt) distance, strict '>'
         (lowest index), selected points excluded. sqrt is monotone, so with adapt3r started at
         PCL's first index the sequences coincide unless two different squared distances round to
         the same float sqrt at an argmax (a tie for PCL only); the script reports any mismatch.
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "bench"))
import gbench  # noqa: E402

BUILD = os.path.join(ROOT, "build-fps-native")      # -DADAPT3R_NATIVE=ON (-march=native)
BUILD_PORTABLE = os.path.join(ROOT, "build-fps-portable")  # default flags (x86-64: SSE2)
CASES = [(2048, 512), (32768, 512), (131072, 4096)]
SEED = 20260613
PCL_SEED = 42


def sh(cmd, **kw):
    return subprocess.run(cmd, check=True, text=True, capture_output=True, **kw).stdout


def build():
    for build_dir, native in ((BUILD, "ON"), (BUILD_PORTABLE, "OFF")):
        sh(["cmake", "-S", ROOT, "-B", build_dir, "-DCMAKE_BUILD_TYPE=Release", f"-DADAPT3R_NATIVE={native}",
            "-DADAPT3R_BUILD_TESTS=OFF", "-DADAPT3R_BUILD_EXAMPLES=OFF", "-DADAPT3R_BUILD_BENCHMARKS=ON"])
        sh(["cmake", "--build", build_dir, "--target", "bench_fps", "fps_ours", "-j2"])
    pcl = os.path.join(BUILD, "peers", "fps_pcl")
    os.makedirs(os.path.dirname(pcl), exist_ok=True)
    sh([os.path.join(ROOT, "bench", "peers", "build_pcl_peer.sh"), pcl])
    return os.path.join(BUILD, "bench", "sampling", "bench_fps"), os.path.join(BUILD, "bench", "sampling", "fps_ours"), pcl


def write_cloud(path, pts):
    with open(path, "wb") as f:
        np.array([pts.shape[0], pts.shape[1]], dtype=np.int64).tofile(f)
        np.ascontiguousarray(pts, dtype=np.float32).tofile(f)


def run_json(cmd):
    return json.loads(sh(cmd).strip().splitlines()[-1])


def read_indices(path):
    return np.fromfile(path, dtype=np.int64)


def gflops(n, m, d, ms):
    return 3.0 * n * m * d / (ms * 1e-3) / 1e9


def open3d_fps(pts64, m, repeats):
    import open3d as o3d
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts64))
    times, cpu = [], []
    out = None
    for _ in range(repeats):
        c0, t0 = time.thread_time(), time.perf_counter()
        out = pcd.farthest_point_down_sample(m)
        times.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.thread_time() - c0) * 1e3)
    lookup = {tuple(p): i for i, p in enumerate(pts64)}
    idx = np.array(sorted(lookup[tuple(p)] for p in np.asarray(out.points)), dtype=np.int64)
    return {"min_ms": min(times), "cpu_min_ms": min(cpu)}, idx


def lscpu_model():
    model, flags = "?", set()
    for line in sh(["lscpu"]).splitlines():
        if line.startswith("Model name"):
            model = line.split(":", 1)[1].strip()
        if line.startswith("Flags"):
            flags = set(line.split(":", 1)[1].split())
    simd = ", ".join(f for f in ("avx512f", "avx2", "fma", "neon", "asimd") if f in flags)
    return f"{model} (lscpu; SIMD flags: {simd or 'none of avx512f/avx2/fma/asimd'})"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per library and case (min and median reported)")
    ap.add_argument("--write", action="store_true", help="update the FPS section of bench/RESULTS.md")
    ap.add_argument("--no-build", action="store_true", help="reuse build-fps-native as it is")
    args = ap.parse_args()

    os.environ["OMP_NUM_THREADS"] = "1"  # single thread for every library
    if args.no_build:
        bench = os.path.join(BUILD, "bench", "sampling", "bench_fps")
        ours = os.path.join(BUILD, "bench", "sampling", "fps_ours")
        pcl = os.path.join(BUILD, "peers", "fps_pcl")
    else:
        bench, ours, pcl = build()

    import open3d as o3d
    load_before = os.getloadavg()
    summary = {}
    pooled = {}
    lines = []
    p = lines.append
    p(f"Machine: {lscpu_model()}, {os.cpu_count()} hardware threads. Load average before the run: "
      f"{load_before[0]:.2f} {load_before[1]:.2f} {load_before[2]:.2f}.")
    p(f"Open3D {o3d.__version__} (Debian python3-open3d), PCL 1.13 (Debian libpcl-dev, the shipped "
      f"PointXYZ instantiation in Debian's libpcl_filters; only the driver bench/peers/fps_pcl.cpp is "
      f"compiled here, -O2). adapt3r: CMake Release "
      f"(-O3 -DNDEBUG), GCC {sh(['gcc', '-dumpfullversion']).strip()}; 'native' = -DADAPT3R_NATIVE=ON "
      f"(-march=native), 'portable' = no -march (x86-64 baseline, SSE2); the peer comparison uses the native "
      f"build. Single thread (OMP_NUM_THREADS=1).")
    p("")

    # --- 1. Google Benchmark: adapt3r vs the plain scalar loop, native and portable builds -------
    p("### adapt3r vs a plain scalar loop with the same semantics and flags (Google Benchmark, bench/sampling/bench_fps)")
    p("")
    p("CPU time per call (median of 3 repetitions); the baseline is `naive_fps` (bench/sampling/naive_fps.hpp), "
      "compiled in the same binary with the same flags. adapt3r runs its automatic path: brute force at D = 30, "
      "pruned at D = 3 (from 2048 points), where GFLOP/s = 3·N·count·D / time is brute-force-equivalent; the "
      "`brute` rows force the vectorised brute force, whose GFLOP/s is real arithmetic.")
    p("")
    p("| build | workload | adapt3r ms | GFLOP/s | plain loop ms | GFLOP/s | adapt3r / loop |")
    p("|---|---|---|---|---|---|---|")
    for label, build_dir in (("native", BUILD), ("portable", BUILD_PORTABLE)):
        exe = os.path.join(build_dir, "bench", "sampling", "bench_fps")
        if not os.path.exists(exe):
            p(f"| {label} | (not built) | | | | | |")
            continue
        rows = {bm["run_name"].split("/")[0]: bm for bm in gbench.median_records(exe, 3)}
        for case in ["2048_512_d30", "2048_512_d30@double", "2048_512_d3", "2048_512_d3@brute",
                     "32768_512_d3", "32768_512_d3@brute", "131072_4096_d3", "131072_4096_d3@brute"]:
            base, _, variant = case.partition("@")
            ours_name = {"": "adapt3r", "double": "adapt3r_double", "brute": "brute"}[variant]
            naive_name = "naive_double" if variant == "double" else "naive"
            a_row = rows.get(f"BM_fps_{base}_{ours_name}")
            n_row = rows.get(f"BM_fps_{base}_{naive_name}")
            if a_row is None or n_row is None:
                continue
            ta, tn = a_row["cpu_time"], n_row["cpu_time"]
            if label == "native" and case == "2048_512_d30":
                summary["d30"] = (100 * ta / tn, a_row["GFLOP/s"])
            label_case = base.replace('_', ' → ', 1).replace('_d', ', D = ')
            label_case += {"": "", "double": " (double)", "brute": " (brute)"}[variant]
            p(f"| {label} | {label_case} | {ta:.3f} | {a_row['GFLOP/s']:.1f} | {tn:.3f} | {n_row['GFLOP/s']:.1f} | "
              f"**{100 * ta / tn:.1f} %** |")
        for threads in (1, 2):
            for variant in ("", "_plain"):
                row = rows.get(f"BM_fps_2048_512_d30_pool{threads}{variant}")
                if row is not None:
                    pooled.setdefault(label, {})[(threads, variant)] = row
    p("")
    p("### One cloud on one and two threads (2048 → 512, D = 30; Google Benchmark, real time)")
    p("")
    p("`FarthestPointSampler::sample(..., pool)` with a ThreadPool of 1 and of 2 threads: on 2 the points are "
      "split into two block ranges whose participants exchange their maxima after every pass. Look-ahead "
      "(`FpsOptions::look_ahead`, automatic at this size) applies a guess at the next sample in the same pass, "
      "which saves the next pass when it holds; `never` is one pass per sample, the previous algorithm. "
      "GFLOP/s counts one sample's arithmetic per sample (3·N·count·D), whatever the passes computed. The "
      "benchmark first checks that the pooled indices equal the one-thread ones without look-ahead (it fails "
      "otherwise).")
    p("")
    p("| build | pool threads | threads used | look-ahead | passes | ms (real time) | GFLOP/s |")
    p("|---|---:|---:|---|---:|---:|---:|")
    for label, by_threads in pooled.items():
        for (threads, variant), row in sorted(by_threads.items()):
            mode = "never" if variant else "automatic"
            p(f"| {label} | {threads} | {int(row.get('threads_used', 0))} | {mode} | "
              f"{int(row.get('passes', 0))} | {row['real_time']:.3f} | {row['GFLOP/s']:.1f} |")
            if label == "native":
                summary[f"pool{threads}{variant}"] = row["real_time"]
    p("")

    # --- 2. Peers on the same clouds --------------------------------------------------------------
    p("### adapt3r vs Open3D and PCL on the same uniform clouds (bench/compare_fps.py)")
    p("")
    p(f"Milliseconds per call: minimum over {args.repeats} runs of the calling thread's CPU time "
      "(wall-clock minimum in brackets); ratios use CPU time. GFLOP/s is 3·N·count·D over the time: "
      "the pruned path (see the path column) skips most of that work, so there it is a speed figure, "
      "not a hardware throughput.")
    p("")
    p("| N → count (D = 3) | adapt3r float | path | adapt3r double | Open3D | PCL | Open3D / adapt3r | PCL / adapt3r | brute-force-equivalent GFLOP/s (adapt3r float) | indices |")
    p("|---|---|---|---|---|---|---|---|---|---|")
    rng = np.random.default_rng(SEED)

    def cell(r):
        return f"{r['cpu_min_ms']:.3f} ({r['min_ms']:.3f})"

    with tempfile.TemporaryDirectory() as tmp:
        for n, m in CASES:
            pts = rng.uniform(-1.0, 1.0, size=(n, 3)).astype(np.float32)
            cloud = os.path.join(tmp, f"cloud_{n}.bin")
            write_cloud(cloud, pts)
            out = os.path.join(tmp, "idx.bin")
            reps = args.repeats
            of = run_json([ours, cloud, str(m), str(reps), "float", "automatic", "0", out])
            ours_f0 = read_indices(out)
            od = run_json([ours, cloud, str(m), str(reps), "double", "automatic", "0", out])
            ours_d0 = read_indices(out)
            o3, o3_idx = open3d_fps(pts.astype(np.float64), m, reps)
            pc = run_json([pcl, cloud, str(m), str(reps), str(PCL_SEED), out])
            pcl_idx = read_indices(out)
            run_json([ours, cloud, str(m), "1", "float", "automatic", str(pc["first"]), out])
            ours_fp = read_indices(out)
            o3_same = np.array_equal(np.sort(ours_d0), o3_idx)
            o3_same_f = np.array_equal(np.sort(ours_f0), o3_idx)
            pcl_same = np.array_equal(ours_fp, pcl_idx)
            agree = (f"Open3D set {'=' if o3_same else '≠'} ours (double, start 0)"
                     f"{'; = ours (float) too' if o3_same_f else '; ours (float) differs'}; "
                     f"PCL sequence {'=' if pcl_same else '≠'} ours (float, start {pc['first']})")
            if not pcl_same:
                agree += f" (first difference at position {int(np.argmax(ours_fp != pcl_idx))})"
            if n == 32768:
                summary["32768"] = (o3["cpu_min_ms"] / of["cpu_min_ms"], pc["cpu_min_ms"] / of["cpu_min_ms"],
                                    o3_same, pcl_same)
            p(f"| {n} → {m} | {cell(of)} | {of['path']} | {cell(od)} | {cell(o3)} | {cell(pc)} | "
              f"**{o3['cpu_min_ms'] / of['cpu_min_ms']:.1f}×** | **{pc['cpu_min_ms'] / of['cpu_min_ms']:.1f}×** | "
              f"{gflops(n, m, 3, of['cpu_min_ms']):.1f} | {agree} |")
    load_after = os.getloadavg()
    p("")
    p("### Must show (single thread, native build, this run)")
    p("")
    if "d30" in summary:
        pct, gf = summary["d30"]
        p(f"* 2048 → 512 at D = 30: {pct:.1f} % of the plain scalar loop's time (target ≤ 20 %: "
          f"{'met' if pct <= 20 else 'NOT met'}), {gf:.1f} GFLOP/s.")
    for threads, limit in ((1, 0.8), (2, 0.5)):
        if f"pool{threads}" in summary:
            t = summary[f"pool{threads}"]
            plain = summary.get(f"pool{threads}_plain")
            without = f" (without look-ahead {plain:.3f} ms)" if plain is not None else ""
            p(f"* 2048 → 512 at D = 30 on {threads} thread{'s' if threads > 1 else ''}: {t:.3f} ms{without} (issue 21 "
              f"target ≤ {limit} ms: {'met' if t <= limit else 'NOT met'}); indices equal to the one-thread call's.")
    if "32768" in summary:
        r_o3, r_pcl, same_o3, same_pcl = summary["32768"]
        p(f"* 32768 → 512 at D = 3: {r_o3:.1f}× faster than Open3D, {r_pcl:.1f}× faster than PCL (target ≥ 5×: "
          f"{'met' if min(r_o3, r_pcl) >= 5 else 'NOT met'}); indices "
          f"{'identical' if same_o3 and same_pcl else 'DIFFERENT'} where the semantics coincide.")
    p("")
    p(f"Load average after the run: {load_after[0]:.2f} {load_after[1]:.2f} {load_after[2]:.2f} "
      f"(on {os.cpu_count()} hardware threads; above ~0.5 the figures are taken under load).")
    text = "\n".join(lines)
    print(text)

    if args.write:
        results = os.path.join(ROOT, "bench", "RESULTS.md")
        begin, end = "<!-- fps:begin (generated by bench/compare_fps.py --write) -->", "<!-- fps:end -->"
        with open(results) as f:
            content = f.read()
        pattern = re.compile(re.escape(begin) + ".*?" + re.escape(end), re.S)
        if not pattern.search(content):
            sys.exit("bench/RESULTS.md has no FPS markers")
        content = pattern.sub(lambda _: begin + "\n" + text + "\n" + end, content)
        with open(results, "w") as f:
            f.write(content)


if __name__ == "__main__":
    main()
