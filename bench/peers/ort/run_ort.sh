#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# ONNX Runtime CPU as a benchmark peer, end to end:
#   bench/peers/ort/run_ort.sh [BUILD_DIR]          (default build/ort-peer)
# installs onnxruntime-node if missing (install.sh), exports the PyTorch modules to ONNX with their
# inputs and PyTorch outputs (export_onnx.py, /usr/bin/python3), then runs ort_bench.js with 1 and
# with 2 intra-op threads, each in its own process, and writes BUILD_DIR/ort_results.json (every
# JSON line of both runs, with the load averages) and prints a table. Extra ort_bench.js arguments:
# ORT_BENCH_ARGS="--reps 100 --budget 8". Exits non-zero if a module disagrees with PyTorch.
# Run it on an otherwise idle machine: the load average is printed before and after each run.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../../.." && pwd)
build=${1:-$root/build/ort-peer}
mkdir -p "$build"
build=$(cd "$build" && pwd)

"$here/install.sh"
echo "## export ($(date -u +%H:%M:%S) UTC)"
/usr/bin/python3 "$here/export_onnx.py" "$build"

status=0
for t in 1 2; do
  cut -d' ' -f1-3 /proc/loadavg > "$build/load_t$t.before"
  echo "## ort_bench.js --threads $t ($(date -u +%H:%M:%S) UTC, load $(cat "$build/load_t$t.before"))"
  # shellcheck disable=SC2086
  node "$here/ort_bench.js" --threads "$t" --build "$build" ${ORT_BENCH_ARGS:-} > "$build/ort_t$t.jsonl" || status=$?
  cut -d' ' -f1-3 /proc/loadavg > "$build/load_t$t.after"
done

table=0
/usr/bin/python3 - "$build" <<'EOF' || table=$?
import json, os, platform, subprocess, sys, time
build = sys.argv[1]
runs, rows = {}, {}
for t in (1, 2):
    with open(os.path.join(build, f"ort_t{t}.jsonl")) as f:
        recs = [json.loads(line) for line in f if line.strip()]
    load = [open(os.path.join(build, f"load_t{t}.{w}")).read().split() for w in ("before", "after")]
    runs[t] = {"load_before": [float(x) for x in load[0]], "load_after": [float(x) for x in load[1]], "results": recs}
    for r in recs:
        rows.setdefault(r["module"], {})[t] = r
cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.machine())
version = next((r["ort_version"] for rr in rows.values() for r in rr.values()), "?")
out = {"peer": "onnxruntime-node", "ort_version": version, "node": subprocess.run(["node", "--version"], capture_output=True, text=True).stdout.strip(),
       "cpu": cpu, "cpus": os.cpu_count(), "date_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
       "session_options": {"executionProviders": ["cpu"], "interOpNumThreads": 1, "graphOptimizationLevel": "all",
                           "executionMode": "sequential"}, "runs": {str(t): v for t, v in runs.items()}}
with open(os.path.join(build, "ort_results.json"), "w") as f:
    json.dump(out, f, indent=1)

def err(r):
    c = r["check"]
    v = c.get("output") or c.get("final_sample")
    return v["rel_err"]

def ms(r, key="ms"):
    m = r.get(key)
    return f"{m['min']:8.3f} {m['median']:8.3f}" if m else f"{'-':>8} {'-':>8}"

print(f"\nONNX Runtime {version} (onnxruntime-node, CPU EP, graph optimisations 'all', sequential, inter-op 1), {cpu}, {os.cpu_count()} cpus")
for t in (1, 2):
    print(f"load average {t} thread(s): before {' '.join(map(str, runs[t]['load_before']))}, after {' '.join(map(str, runs[t]['load_after']))}")
print(f"\n{'module':14s} {'rel err':>9s} {'ok':>3s} | {'1 thr min':>9s} {'median':>8s} | {'2 thr min':>9s} {'median':>8s}   (ms)")
bad = False
for name, rr in rows.items():
    e = max(err(r) for r in rr.values())
    ok = all(r["ok"] for r in rr.values())
    bad |= not ok
    print(f"{name:14s} {e:9.2e} {'yes' if ok else 'NO':>3s} | {ms(rr[1]) if 1 in rr else '':>18s} | {ms(rr[2]) if 2 in rr else '':>18s}")
ident = rows.get("identity", {})
for t, r in sorted(ident.items()):
    h, c = r.get("set_immediate_hop_ms"), r.get("ms_create_input_and_run")
    if h and c:
        print(f"identity, {t} thr: session.run {r['ms']['median'] * 1e3:.1f} us median ({r['ms']['min'] * 1e3:.1f} min); "
              f"with a new input Tensor {c['median'] * 1e3:.1f} us; the setImmediate hop alone {h['median'] * 1e3:.1f} us")
dd = rows.get("dp_ddim10", {})
for t, r in sorted(dd.items()):
    a = r["check"]["js_alphas_cumprod_vs_torch"]
    print(f"dp_ddim10, {t} thr: per-step rel err {' '.join(f'{x:.1e}' for x in r['check']['per_step_rel_err'])}; "
          f"JS alphas_cumprod vs torch max abs diff {a['max_abs_err']:.1e}")
print(f"\nwrote {os.path.join(build, 'ort_results.json')}")
sys.exit(1 if bad else 0)
EOF
[ "$status" -eq 0 ] && [ "$table" -eq 0 ]
