#!/usr/bin/env node
// SPDX-License-Identifier: MIT
// ONNX Runtime CPU (onnxruntime-node) on the modules bench/peers/ort/export_onnx.py exported: first
// checks every output against PyTorch's saved output (max |ort - torch| / max |torch| <= 1e-4, else
// the module fails and is not timed), then times `await session.run(feeds)` as a user calls it.
//
//   node bench/peers/ort/ort_bench.js --threads 1|2 [--build DIR] [--reps N] [--budget S] [--only a,b]
//
// Session options: executionProviders ['cpu'], intraOpNumThreads = --threads, interOpNumThreads 1,
// graphOptimizationLevel 'all', executionMode 'sequential'. Timing: 10 warm-up runs (3 for the
// DDIM loop), then N runs (default 50; stops early after --budget seconds, default 4, once 10 are
// done; `identity`: 100 warm-up runs and at least 1000), wall clock per run via
// process.hrtime.bigint(); min and median reported.
// Modules: everything in BUILD_DIR/manifest.json, plus `dp_ddim10`: the Diffusion Policy loop as a
// user drives it (dp_cond once, then 10 x [dp_unet session.run, DDIM update in JS]), checked
// against PyTorch's whole 10-step loop. `identity` shows what one session.run costs by itself.
// Prints one JSON line per module on stdout (human-readable notes on stderr); exits 1 if any
// module failed its check.
'use strict';

const fs = require('fs');
const path = require('path');
const ort = require('onnxruntime-node');

const TOL = 1e-4;

function parseArgs(argv) {
  const a = { threads: 1, build: path.join(__dirname, '..', '..', '..', 'build', 'ort-peer'), reps: 50, budget: 4,
    only: null };
  for (let i = 0; i < argv.length; ++i) {
    const k = argv[i];
    const v = argv[i + 1];
    if (k === '--threads') { a.threads = parseInt(v, 10); ++i; }
    else if (k === '--build') { a.build = v; ++i; }
    else if (k === '--reps') { a.reps = parseInt(v, 10); ++i; }
    else if (k === '--budget') { a.budget = parseFloat(v); ++i; }
    else if (k === '--only') { a.only = v.split(','); ++i; }
    else throw new Error(`unknown argument ${k}`);
  }
  if (!(a.threads >= 1)) throw new Error('--threads must be >= 1');
  return a;
}

// ------------------------------------------------------------------------------------ data files
function readArray(build, t) {
  const buf = fs.readFileSync(path.join(build, t.file));
  const bytes = buf.buffer.slice(buf.byteOffset, buf.byteOffset + buf.byteLength);
  const n = t.shape.reduce((p, d) => p * d, 1);
  let data;
  if (t.dtype === 'float32') data = new Float32Array(bytes);
  else if (t.dtype === 'int64') data = new BigInt64Array(bytes);
  else if (t.dtype === 'bool') data = new Uint8Array(bytes);
  else throw new Error(`dtype ${t.dtype}`);
  if (data.length !== n) throw new Error(`${t.file}: ${data.length} values, shape ${t.shape} wants ${n}`);
  return data;
}

function tensorOf(build, t) {
  return new ort.Tensor(t.dtype, readArray(build, t), t.shape);
}

// max |got - ref|, max |ref|, their ratio
function agreement(got, ref) {
  if (got.length !== ref.length) throw new Error(`length ${got.length} != ${ref.length}`);
  let err = 0;
  let mag = 0;
  for (let i = 0; i < ref.length; ++i) {
    const e = Math.abs(got[i] - ref[i]);
    if (!(e <= err)) err = e; // NaN propagates
    mag = Math.max(mag, Math.abs(ref[i]));
  }
  return { max_abs_err: err, max_abs_ref: mag, rel_err: err / mag, ok: err / mag <= TOL };
}

// ------------------------------------------------------------------------------------ timing
async function timeIt(fn, { warmup, reps, budget }) {
  for (let i = 0; i < warmup; ++i) await fn();
  const ms = [];
  const start = process.hrtime.bigint();
  while (ms.length < reps) {
    const t0 = process.hrtime.bigint();
    await fn();
    const t1 = process.hrtime.bigint();
    ms.push(Number(t1 - t0) / 1e6);
    if (ms.length >= 10 && Number(t1 - start) / 1e9 > budget) break;
  }
  const s = [...ms].sort((x, y) => x - y);
  const mid = s.length >> 1;
  const median = s.length % 2 ? s[mid] : (s[mid - 1] + s[mid]) / 2;
  return { min: s[0], median, n: s.length };
}

function sessionOptions(threads) {
  return {
    executionProviders: ['cpu'],
    intraOpNumThreads: threads,
    interOpNumThreads: 1,
    graphOptimizationLevel: 'all',
    executionMode: 'sequential',
    logSeverityLevel: 3,
  };
}

async function load(build, file, threads) {
  const t0 = process.hrtime.bigint();
  const s = await ort.InferenceSession.create(path.join(build, file), sessionOptions(threads));
  return { session: s, load_ms: Number(process.hrtime.bigint() - t0) / 1e6 };
}

// ------------------------------------------------------------------------------------ DDIM in JS
// diffusers' DDIMScheduler at the authors' settings, as tools/reference/authors_diffusion.py's DDIM:
// squaredcos_cap_v2 betas (Python double, stored float32), alphas = 1 - betas (float32),
// alphas_cumprod = torch.cumprod (float32 values, product accumulated in double on the CPU),
// epsilon prediction, clip_sample to +-1, set_alpha_to_one, eta 0; every sample operation in float32.
const f32 = Math.fround;

function alphasCumprod(n) {
  const abar = (s) => Math.cos((s + 0.008) / 1.008 * Math.PI / 2) ** 2;
  const out = new Float32Array(n);
  let acc = 1.0;
  for (let i = 0; i < n; ++i) {
    const beta = f32(Math.min(1 - abar((i + 1) / n) / abar(i / n), 0.999));
    acc *= f32(1 - beta);
    out[i] = acc;
  }
  return out;
}

class Ddim {
  constructor(alphas, numTrain, steps, clipRange) {
    this.ac = alphas;
    this.ratio = Math.floor(numTrain / steps);
    this.timesteps = [];
    for (let k = steps - 1; k >= 0; --k) this.timesteps.push(k * this.ratio);
    this.clip = clipRange;
  }

  // x <- step(eps, t, x), in place
  step(eps, t, x) {
    const prev = t - this.ratio;
    const ab = this.ac[t];
    const abPrev = prev >= 0 ? this.ac[prev] : 1.0;
    const beta = f32(1 - ab);
    const sb = f32(Math.sqrt(beta));
    const sa = f32(Math.sqrt(ab));
    const sPrev = f32(Math.sqrt(abPrev));
    const dirCoef = f32(Math.sqrt(f32(1 - abPrev))); // (1 - ab_prev - std^2)^0.5 with std = 0 (eta 0)
    for (let i = 0; i < x.length; ++i) {
      let x0 = f32(f32(x[i] - f32(sb * eps[i])) / sa);
      x0 = Math.min(Math.max(x0, -this.clip), this.clip);
      x[i] = f32(f32(sPrev * x0) + f32(dirCoef * eps[i]));
    }
  }
}

// ------------------------------------------------------------------------------------ modules
async function benchModule(name, m, args, out) {
  const { session, load_ms } = await load(args.build, m.file, args.threads);
  const feeds = {};
  for (const t of m.inputs) feeds[t.name] = tensorOf(args.build, t);
  const res = await session.run(feeds);
  const check = {};
  let ok = true;
  for (const t of m.outputs) {
    const a = agreement(res[t.name].data, readArray(args.build, t));
    check[t.name] = a;
    ok = ok && a.ok;
  }
  const rec = { module: name, threads: args.threads, what: m.what, load_ms, check, ok };
  const tiny = name === 'identity'; // microseconds per call: more calls, same budget
  if (ok) {
    rec.ms = await timeIt(() => session.run(feeds),
      { warmup: tiny ? 100 : 10, reps: tiny ? Math.max(args.reps, 1000) : args.reps, budget: args.budget });
  }
  if (tiny) {
    // The part of that cost that is the binding's own hop to the event loop (session.run resolves
    // through setImmediate), measured alone.
    rec.set_immediate_hop_ms = await timeIt(() => new Promise((r) => setImmediate(r)),
      { warmup: 100, reps: 1000, budget: args.budget });
    rec.ms_create_input_and_run = await timeIt(
      () => session.run({ x: new ort.Tensor('float32', new Float32Array(8), [1, 8]) }),
      { warmup: 100, reps: Math.max(args.reps, 1000), budget: args.budget });
  }
  await session.release();
  out(rec);
  return ok;
}

async function benchDdim(manifest, args, out) {
  const d = manifest.ddim;
  const condM = manifest.modules.dp_cond;
  const unetM = manifest.modules.dp_unet;
  const cond = await load(args.build, condM.file, args.threads);
  const unet = await load(args.build, unetM.file, args.threads);
  const refAlphas = readArray(args.build, d.alphas_cumprod);
  const jsAlphas = alphasCumprod(d.num_train_timesteps);
  const alphaCheck = agreement(jsAlphas, refAlphas);
  const sched = new Ddim(jsAlphas, d.num_train_timesteps, d.num_inference_steps, d.clip_sample_range);
  if (JSON.stringify(sched.timesteps) !== JSON.stringify(d.timesteps)) throw new Error('DDIM timesteps differ');
  const noise = readArray(args.build, d.noise);
  const condFeeds = {};
  for (const t of condM.inputs) condFeeds[t.name] = tensorOf(args.build, t);
  const shape = d.noise.shape;

  // What a user writes: condition once, then one session.run per denoising step and the update.
  async function loop(trace) {
    const g = (await cond.session.run(condFeeds)).output;
    const x = Float32Array.from(noise);
    for (const t of sched.timesteps) {
      const r = await unet.session.run({
        sample: new ort.Tensor('float32', x, shape),
        timestep: new ort.Tensor('int64', BigInt64Array.of(BigInt(t)), []),
        global_cond: g,
      });
      sched.step(r.output.data, t, x);
      if (trace) trace.push(Float32Array.from(x));
    }
    return x;
  }

  const trace = [];
  const x = await loop(trace);
  const ref = readArray(args.build, d.samples);
  const per = ref.length / d.num_inference_steps;
  const stepRel = trace.map((s, k) => agreement(s, ref.subarray(k * per, (k + 1) * per)).rel_err);
  const final = agreement(x, ref.subarray(ref.length - per));
  const rec = {
    module: 'dp_ddim10', threads: args.threads, what: d.what, load_ms: cond.load_ms + unet.load_ms,
    check: { final_sample: final, per_step_rel_err: stepRel, js_alphas_cumprod_vs_torch: alphaCheck }, ok: final.ok,
  };
  if (final.ok) rec.ms = await timeIt(() => loop(null), { warmup: 3, reps: args.reps, budget: args.budget });
  await cond.session.release();
  await unet.session.release();
  out(rec);
  return final.ok;
}

async function main() {
  const args = parseArgs(process.argv.slice(2));
  const manifest = JSON.parse(fs.readFileSync(path.join(args.build, 'manifest.json'), 'utf8'));
  const version = ort.env.versions.node;
  const out = (rec) => {
    rec.ort_version = version;
    process.stdout.write(JSON.stringify(rec) + '\n');
    const c = Object.entries(rec.check).filter(([, v]) => v && v.rel_err !== undefined)
      .map(([k, v]) => `${k} rel ${v.rel_err.toExponential(2)} (abs ${v.max_abs_err.toExponential(2)})`).join(', ');
    const t = rec.ms ? `min ${rec.ms.min.toFixed(3)} ms, median ${rec.ms.median.toFixed(3)} ms (n ${rec.ms.n})` : 'not timed';
    process.stderr.write(`${rec.ok ? 'ok  ' : 'FAIL'} ${rec.module} t=${rec.threads}: ${c}; ${t}\n`);
  };
  const want = (n) => !args.only || args.only.includes(n);
  let ok = true;
  for (const [name, m] of Object.entries(manifest.modules)) {
    if (want(name)) ok = (await benchModule(name, m, args, out)) && ok;
  }
  if (want('dp_ddim10') && manifest.ddim) ok = (await benchDdim(manifest, args, out)) && ok;
  process.exitCode = ok ? 0 : 1;
}

main().catch((e) => {
  process.stderr.write(`ort_bench: ${e.stack || e}\n`);
  process.exitCode = 2;
});
