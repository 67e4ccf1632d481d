// SPDX-License-Identifier: MIT
// adapt3r-run: runs an exported Adapt3R policy on one observation file and writes the action chunk.
//
//   adapt3r-run --model M.safetensors --obs O.safetensors --out R.safetensors
//               [--stages] [--repeat N] [--threads T] [--double] [--memory]
//               [--ply OUT.ply] [--png OUT.png] [--arithmetic cpu|cuda] [--sensor]
//
// Writes `actions` float32 [C, A_net] (un-normalised and post-processed: what enters temporal
// aggregation), `actions_out` [C, A_out] (each row in the output representation: a 6-D rotation
// as axis-angle with abs_action; equal to `actions` otherwise), `action_agg` [A_out] (what the
// first act() after a reset returns) and `z` float32 [embed]; with --stages also `points`
// float32 [N, 3] (world frame after the resize, before zeroing), `mask` uint8 [N], `fps_indices` int64 [p], `attention` float32 [heads, p].
// With --repeat N, prints latency percentiles over N runs after warm-up. With --memory, prints the
// model file's tensor bytes, the heap the loaded Policy holds (glibc only), the workspace's
// PolicyWorkspace::memory_bytes() and the process's peak RSS (VmHWM, Linux only). --ply writes the
// kept cloud in the hand frame with colour, `selected` and `attention` (viz/point_cloud_ply.hpp);
// --png the attention picture of each camera, OUT_cam<c>.png (viz/attention_overlay.hpp; needs
// libstb-dev at build time). --arithmetic cuda reproduces a CUDA evaluation of the same checkpoint
// (PolicyOptions::for_arithmetic: CUDA's divisions and FPS tie rule; default cpu). --sensor reads
// native sensor frames instead of the model's images (docs/geometry.md,
// "The sensor frames file"): camera/sensor_frame.hpp's SensorRig resizes them, scales K and registers depth to
// colour first; with --stages the model input it made is written too (`input_rgb`,
// `input_depth_m`, `input_intrinsics`).
// Exit status: 0 ok (a warning for degenerate but finite outputs goes to stderr), 1 a bad file,
// tensor or observation (one line on stderr naming it), 2 bad usage.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#if defined(__GLIBC__) && (__GLIBC__ > 2 || (__GLIBC__ == 2 && __GLIBC_MINOR__ >= 33))
#  include <malloc.h>
#  define ADAPT3R_RUN_HAVE_MALLINFO2 1
#else
#  define ADAPT3R_RUN_HAVE_MALLINFO2 0
#endif

#include "adapt3r/camera/sensor_frame.hpp"
#include "adapt3r/io/safetensors_writer.hpp"
#include "adapt3r/observation/observation.hpp"
#include "adapt3r/policy/policy.hpp"
#include "adapt3r/viz/point_cloud_ply.hpp"
#if ADAPT3R_RUN_HAVE_PNG
#  include "adapt3r/interop/stb_png.hpp"
#endif

namespace {

using namespace adapt3r;

int usage(const char* msg) {
  std::fprintf(stderr,
               "adapt3r-run: %s\nusage: adapt3r-run --model M.safetensors --obs O.safetensors "
               "--out R.safetensors"
               " [--stages] [--repeat N] [--threads T] [--double] [--memory] [--ply OUT.ply]"
               " [--png OUT.png] [--arithmetic cpu|cuda] [--sensor]\n",
               msg);
  return 2;
}

int fail(const std::string& what) {
  std::fprintf(stderr, "adapt3r-run: %s\n", what.c_str());
  return 1;
}

// Bytes the allocator has handed out and not taken back (main arena and mmapped chunks), or -1
// where glibc's mallinfo2 is missing. A difference across a call is what that call keeps.
long long heap_in_use() {
#if ADAPT3R_RUN_HAVE_MALLINFO2
  const struct mallinfo2 m = mallinfo2();
  return static_cast<long long>(m.uordblks + m.hblkhd);
#else
  return -1;
#endif
}

// The "VmHWM:" line of /proc/self/status (peak resident set), or "n/a" where there is none.
std::string peak_rss() {
  std::ifstream f("/proc/self/status");
  for (std::string line; std::getline(f, line);)
    if (line.rfind("VmHWM:", 0) == 0) {
      const auto b = line.find_first_not_of(" \t", 6);
      return b == std::string::npos ? "n/a" : line.substr(b);
    }
  return "n/a";
}

std::string heap_delta(long long before, long long after) {
  return before < 0 || after < 0 ? std::string("n/a") : std::to_string(after - before) + " bytes";
}

// Sum of the model file's tensor bytes as stored (what load() converts into Scalar buffers).
std::string file_tensor_bytes(const std::string& path) {
  auto f = io::Safetensors::open(path);
  if (!f) return "n/a";
  std::uint64_t n = 0;
  for (const io::TensorInfo& t : f.value().tensors()) n += t.end - t.begin;
  return std::to_string(n) + " bytes in " + std::to_string(f.value().tensors().size()) + " tensors";
}

// --sensor: an observation whose images are native sensor frames, the `sensor.*` tensors of
// docs/geometry.md ("The sensor frames file"), converted by SensorRig to the model's H×W; every other tensor (extrinsics,
// hand pose, proprio, task, noise, ...) passes through unchanged. Returns the bytes of an
// ordinary observation file, which load_observation then validates as any other.
Result<std::vector<std::byte>> sensor_observation(const std::string& path, std::size_t H,
                                                  std::size_t W) {
  ADAPT3R_TRY(auto file, io::Safetensors::open(path));
  const auto find = [&](const char* name) { return file.find(name); };
  const auto need = [&](const char* name) -> Result<const io::TensorInfo*> {
    const io::TensorInfo* t = find(name);
    if (t == nullptr)
      return make_error(ErrorCode::tensor_not_found,
                        "sensor tensor '" + std::string(name) + "': required but missing");
    return t;
  };
  std::size_t n = 0, Hc = 0, Wc = 0, Hd = 0, Wd = 0;
  ADAPT3R_TRY(const io::TensorInfo* color, need("sensor.color"));
  ADAPT3R_RETURN_IF_ERROR(detail::obs_dtype(*color, io::DType::U8));
  ADAPT3R_RETURN_IF_ERROR(detail::obs_shape(*color, {&n, &Hc, &Wc}, {3}));
  ADAPT3R_TRY(const io::TensorInfo* depth, need("sensor.depth"));
  ADAPT3R_RETURN_IF_ERROR(detail::obs_shape(*depth, {&n, &Hd, &Wd}));
  if (depth->dtype != io::DType::U16 && depth->dtype != io::DType::F32)
    return detail::obs_error(ErrorCode::dtype_mismatch, depth->name,
                             "expected U16 (raw units) or F32 (metres), got " +
                                 std::string(io::dtype_name(depth->dtype)));
  // [n, k] float tensors (k fixed) and their per-camera int32 model codes, read as vectors.
  const auto floats = [&](const io::TensorInfo* t,
                          std::vector<std::size_t> fixed) -> Result<std::vector<float>> {
    std::vector<std::size_t*> dims{&n};
    ADAPT3R_RETURN_IF_ERROR(detail::obs_dtype(*t, io::DType::F32));
    ADAPT3R_RETURN_IF_ERROR(detail::obs_shape(*t, dims, std::move(fixed)));
    return io::read_vector<float>(*t);
  };
  const auto lens = [&](const char* coeffs, const char* models,
                        std::vector<Distortion<float>>& out) -> VoidResult {
    out.assign(n, Distortion<float>{});
    const io::TensorInfo *c = find(coeffs), *m = find(models);
    if (c == nullptr && m == nullptr) return Ok{};
    if (c == nullptr || m == nullptr)
      return make_error(ErrorCode::tensor_not_found,
                        "sensor tensor '" + std::string(c == nullptr ? coeffs : models) +
                            "': required with '" + (c == nullptr ? models : coeffs) + "'");
    ADAPT3R_TRY(auto k, floats(c, {5}));
    ADAPT3R_RETURN_IF_ERROR(detail::obs_dtype(*m, io::DType::I32));
    ADAPT3R_RETURN_IF_ERROR(detail::obs_shape(*m, {&n}));
    ADAPT3R_TRY(auto codes, io::read_vector<std::int32_t>(*m));
    for (std::size_t i = 0; i < n; ++i) {
      if (!distortion_model_from_rs2(codes[i], out[i].model))
        return detail::obs_error(ErrorCode::invalid_argument, models,
                                 "camera " + std::to_string(i) + ": rs2_distortion " +
                                     std::to_string(codes[i]) + " is not implemented");
      for (std::size_t j = 0; j < 5; ++j) out[i].coeffs[j] = k[5 * i + j];
    }
    return Ok{};
  };
  ADAPT3R_TRY(const io::TensorInfo* kc, need("sensor.color_intrinsics"));
  ADAPT3R_TRY(auto K_color, floats(kc, {3, 3}));
  std::vector<Distortion<float>> color_lens, depth_lens;
  ADAPT3R_RETURN_IF_ERROR(
      lens("sensor.color_distortion", "sensor.color_distortion_model", color_lens));
  ADAPT3R_RETURN_IF_ERROR(
      lens("sensor.depth_distortion", "sensor.depth_distortion_model", depth_lens));
  const io::TensorInfo* T = find("sensor.T_color_depth");
  std::vector<float> K_depth, T_color_depth;
  if (T != nullptr) {
    ADAPT3R_TRY(T_color_depth, floats(T, {4, 4}));
    ADAPT3R_TRY(const io::TensorInfo* kd, need("sensor.depth_intrinsics"));
    ADAPT3R_TRY(K_depth, floats(kd, {3, 3}));
  }
  float units = 1000.0f;
  if (const io::TensorInfo* u = find("sensor.depth_units_per_metre")) {
    ADAPT3R_RETURN_IF_ERROR(detail::obs_dtype(*u, io::DType::F32));
    ADAPT3R_RETURN_IF_ERROR(detail::obs_shape(*u, {}, {1}));
    ADAPT3R_RETURN_IF_ERROR(io::read_into<float>(*u, Span<float>(&units, 1)));
  }

  std::vector<SensorCameraConfig<float>> cfgs(n);
  for (std::size_t c = 0; c < n; ++c) {
    SensorCameraConfig<float>& g = cfgs[c];
    g.color.height = Hc, g.color.width = Wc;
    g.color.intrinsics = Pinhole<float>::from_matrix(K_color.data() + 9 * c);
    g.color.lens = color_lens[c];
    g.depth.height = Hd, g.depth.width = Wd;
    g.depth_aligned = T == nullptr;
    if (T != nullptr) {
      g.depth.intrinsics = Pinhole<float>::from_matrix(K_depth.data() + 9 * c);
      g.depth.lens = depth_lens[c];
      g.T_color_depth = RigidTransform<float>::from_matrix(T_color_depth.data() + 16 * c);
    }
    g.depth_format =
        depth->dtype == io::DType::U16 ? DepthFormat::u16_millimetres : DepthFormat::f32_metres;
    g.depth_units_per_metre = units;
    g.out_height = H, g.out_width = W;
  }
  ADAPT3R_TRY(auto rig,
              SensorRig<float>::create(Span<const SensorCameraConfig<float>>(cfgs.data(), n)));
  ADAPT3R_TRY(auto rgb8, io::read_vector<std::uint8_t>(*color));
  std::vector<std::uint16_t> d16;
  std::vector<float> d32;
  if (depth->dtype == io::DType::U16) {
    ADAPT3R_TRY(d16, io::read_vector<std::uint16_t>(*depth));
  } else {
    ADAPT3R_TRY(d32, io::read_vector<float>(*depth));
  }
  std::vector<SensorFrame> frames(n);
  const std::size_t cs = Hc * Wc * 3, ds = Hd * Wd;
  for (std::size_t c = 0; c < n; ++c) {
    frames[c].rgb = Span<const std::uint8_t>(rgb8.data() + c * cs, cs);
    if (!d16.empty()) frames[c].depth_u16 = Span<const std::uint16_t>(d16.data() + c * ds, ds);
    if (!d32.empty()) frames[c].depth_f32 = Span<const float>(d32.data() + c * ds, ds);
  }
  const Status s = rig.prepare(Span<const SensorFrame>(frames.data(), n));
  if (!is_usable(s))
    return make_error(ErrorCode::invalid_argument,
                      path + ": the sensor frames cannot be prepared: " + to_string(s));

  io::SafetensorsWriter w;
  std::vector<VoidResult> r;
  r.push_back(w.add<std::uint8_t>("rgb", {n, H, W, 3}, rig.rgb()));
  r.push_back(w.add<float>("depth", {n, H, W}, rig.depth_m()));
  r.push_back(w.add<float>("intrinsics", {n, 3, 3}, rig.intrinsics()));
  if (!rig.distortion().empty()) {
    std::vector<std::int32_t> codes(n);
    for (std::size_t c = 0; c < n; ++c) codes[c] = rs2_distortion_code(rig.camera(c).lens().model);
    r.push_back(w.add<float>("distortion", {n, 5}, rig.distortion()));
    r.push_back(
        w.add<std::int32_t>("distortion_model", {n}, Span<const std::int32_t>(codes.data(), n)));
  }
  for (const io::TensorInfo& t : file.tensors())
    if (t.name.rfind("sensor.", 0) != 0) r.push_back(w.add_raw(t.name, t.dtype, t.shape, t.bytes));
  for (const auto& x : r)
    if (!x) return x.error();
  return w.serialize();
}

template <class Scalar>
int run(const std::string& model_path, const std::string& obs_path, const std::string& out_path,
        bool stages, int repeat, int threads, bool memory, const std::string& ply,
        const std::string& png, encoder::Arithmetic arithmetic, bool sensor) {
  const long long heap0 = heap_in_use();
  auto policy =
      policy::Policy<Scalar>::load(model_path, policy::PolicyOptions::for_arithmetic(arithmetic));
  if (!policy) return fail(model_path + ": " + policy.error().what());
  const long long heap1 = heap_in_use();
  const std::string rss_after_load = peak_rss();
  const auto& p = policy.value();
  const auto spec = encoder::observation_spec(p.encoder().config());
  Result<LoadedObservation> obs = make_error(ErrorCode::invalid_argument, "no observation");
  std::vector<std::byte> prepared;
  if (sensor) {
    const auto& ec = p.encoder().config();
    auto bytes = sensor_observation(obs_path, to_size(ec.height), to_size(ec.width));
    if (!bytes) return fail(obs_path + ": " + bytes.error().what());
    prepared = std::move(bytes).value();
    auto file = io::Safetensors::parse(Span<const std::byte>(prepared.data(), prepared.size()));
    if (!file) return fail(obs_path + ": " + file.error().what());
    obs = LoadedObservation{std::move(file).value(), {}, {}};
    auto view = read_observation(obs.value().file, spec, &obs.value().storage);
    if (!view) return fail(obs_path + ": " + view.error().what());
    obs.value().view = view.value();
  } else {
    obs = load_observation(obs_path, spec);
  }
  if (!obs) return fail(obs_path + ": " + obs.error().what());
  const long long heap2 = heap_in_use();
  auto w = p.make_workspace(threads);
  if (!w) return fail(w.error().what());
  const long long heap3 = heap_in_use();
  auto& ws = w.value();
  ws.encoder().record_attention = stages || !ply.empty() || !png.empty();
  const auto C = static_cast<std::uint64_t>(p.chunk_size()),
             A = static_cast<std::uint64_t>(p.action_dim());
  std::vector<Scalar> chunk(C * A);
  const Status s = p.predict_chunk(obs.value().view, ws, Span<Scalar>(chunk.data(), chunk.size()));
  if (!is_usable(s)) return fail(obs_path + ": the observation cannot be encoded: " + to_string(s));
  if (s != Status::ok)
    std::fprintf(stderr, "adapt3r-run: warning: %s (outputs are finite)\n", to_string(s));

  const auto to_f32 = [](Span<const Scalar> v) { return std::vector<float>(v.begin(), v.end()); };
  io::SafetensorsWriter out;
  const auto& e = ws.encoder();
  const auto actions = to_f32(Span<const Scalar>(chunk.data(), chunk.size()));
  const auto z = to_f32(e.perception());
  std::vector<VoidResult> r;
  r.push_back(out.add<float>("actions", {C, A}, Span<const float>(actions.data(), actions.size())));
  // actions_out: each row in the output representation (configs.md §1.7, no aggregation);
  // action_agg: what the first act() after a reset returns.
  const auto Ao = static_cast<std::uint64_t>(p.output_dim());
  std::vector<Scalar> rows_out(C * Ao), first(Ao);
  Status conv = Status::ok;
  for (std::uint64_t c = 0; c < C && conv == Status::ok; ++c)
    conv = p.to_output(chunk.data() + c * A, rows_out.data() + c * Ao);
  if (conv != Status::ok) return fail(obs_path + ": actions_out: " + to_string(conv));
  p.reset(ws);
  if (const Status a = p.act(obs.value().view, ws, Span<Scalar>(first.data(), first.size()));
      !is_usable(a))
    return fail(obs_path + ": action_agg: " + to_string(a));
  const auto actions_out = to_f32(Span<const Scalar>(rows_out.data(), rows_out.size()));
  const auto action_agg = to_f32(Span<const Scalar>(first.data(), first.size()));
  r.push_back(out.add<float>("actions_out", {C, Ao},
                             Span<const float>(actions_out.data(), actions_out.size())));
  r.push_back(
      out.add<float>("action_agg", {Ao}, Span<const float>(action_agg.data(), action_agg.size())));
  r.push_back(out.add<float>("z", {z.size()}, Span<const float>(z.data(), z.size())));
  if (stages) {
    const auto points = to_f32(e.points_world());
    const auto attention = to_f32(e.attention());
    const std::uint64_t N = e.mask().size(), P = e.fps_indices().size();
    r.push_back(out.add<float>("points", {N, 3}, Span<const float>(points.data(), points.size())));
    r.push_back(out.add<std::uint8_t>("mask", {N}, e.mask()));
    r.push_back(out.add<std::int64_t>("fps_indices", {P}, e.fps_indices()));
    r.push_back(out.add<float>("attention", {attention.size() / P, P},
                               Span<const float>(attention.data(), attention.size())));
    if (sensor) {  // the model input SensorRig made (depth: f32 metres)
      const Observation& v = obs.value().view;
      const std::uint64_t n = v.n_cam, H = v.height, W = v.width;
      r.push_back(out.add<std::uint8_t>("input_rgb", {n, H, W, 3}, v.rgb));
      r.push_back(out.add<float>("input_depth_m", {n, H, W}, v.depth_m));
      r.push_back(out.add<float>("input_intrinsics", {n, 3, 3}, v.intrinsics));
    }
  }
  r.push_back(out.set_metadata("model", model_path));
  r.push_back(out.set_metadata("observation", obs_path));
  r.push_back(out.set_metadata("status", to_string(s)));
  for (const auto& x : r)
    if (!x) return fail(x.error().what());
  if (auto wr = out.write_file(out_path); !wr) return fail(wr.error().what());
  const auto views = viz::stage_views(p.encoder().config(), obs.value().view, ws.encoder());
  if (!ply.empty())
    if (auto wr = viz::write_point_cloud_ply(ply, views); !wr) return fail(wr.error().what());
  if (!png.empty()) {
#if ADAPT3R_RUN_HAVE_PNG
    auto files = viz::write_attention_pngs(png, views);
    if (!files) return fail(files.error().what());
#else
    return fail("--png: this adapt3r-run was built without stb_image_write (Debian: libstb-dev)");
#endif
  }

  if (memory) {
    std::printf("memory: model file tensors   %s\n", file_tensor_bytes(model_path).c_str());
    std::printf("memory: weights (heap held by the loaded Policy)   %s\n",
                heap_delta(heap0, heap1).c_str());
    std::printf(
        "memory: workspace, %d thread(s)   %zu bytes (PolicyWorkspace::memory_bytes; heap delta "
        "%s)\n",
        ws.encoder().threads(), ws.memory_bytes(), heap_delta(heap2, heap3).c_str());
  }
  if (repeat > 0) {
    for (int i = 0; i < 3; ++i)
      (void)p.predict_chunk(obs.value().view, ws, Span<Scalar>(chunk.data(), chunk.size()));
    std::vector<double> ms(static_cast<std::size_t>(repeat));
    for (double& t : ms) {
      const auto t0 = std::chrono::steady_clock::now();
      (void)p.predict_chunk(obs.value().view, ws, Span<Scalar>(chunk.data(), chunk.size()));
      t = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    }
    std::sort(ms.begin(), ms.end());
    const auto pct = [&](double q) {
      return ms[std::min(ms.size() - 1,
                         static_cast<std::size_t>(q * static_cast<double>(ms.size())))];
    };
    std::printf(
        "latency over %d runs, %d thread(s): p50 %.3f ms  p95 %.3f ms  p99 %.3f ms  (%.1f Hz at "
        "p50)\n",
        repeat, ws.encoder().threads(), pct(0.50), pct(0.95), pct(0.99), 1000.0 / pct(0.50));
  }
  if (memory)
    std::printf("memory: peak RSS (VmHWM)   %s after load, %s at exit\n", rss_after_load.c_str(),
                peak_rss().c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string model, obs, out, ply, png;
  encoder::Arithmetic arithmetic = encoder::Arithmetic::cpu;
  bool stages = false, use_double = false, memory = false, sensor = false;
  int repeat = 0, threads = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
    if (a == "--model" || a == "--obs" || a == "--out" || a == "--repeat" || a == "--threads" ||
        a == "--ply" || a == "--png" || a == "--arithmetic") {
      const char* v = value();
      if (!v) return usage((a + " needs a value").c_str());
      if (a == "--model") model = v;
      if (a == "--obs") obs = v;
      if (a == "--out") out = v;
      if (a == "--ply") ply = v;
      if (a == "--png") png = v;
      if (a == "--arithmetic") {
        const auto parsed = encoder::parse_arithmetic(v);
        if (!parsed) return usage("--arithmetic needs cpu or cuda");
        arithmetic = *parsed;
      }
      if (a == "--repeat" || a == "--threads") {
        char* end = nullptr;
        const long n = std::strtol(v, &end, 10);
        if (end == v || *end != '\0' || n < (a == "--repeat" ? 0 : 1) || n > 1000000)
          return usage((a + " needs a positive integer").c_str());
        (a == "--repeat" ? repeat : threads) = static_cast<int>(n);
      }
    } else if (a == "--stages") {
      stages = true;
    } else if (a == "--sensor") {
      sensor = true;
    } else if (a == "--double") {
      use_double = true;
    } else if (a == "--memory") {
      memory = true;
    } else if (a == "--help" || a == "-h") {
      return usage("runs an exported Adapt3R policy on one observation");
    } else {
      return usage(("unknown argument '" + a + "'").c_str());
    }
  }
  if (model.empty() || obs.empty() || out.empty())
    return usage("--model, --obs and --out are required");
  return use_double ? run<double>(model, obs, out, stages, repeat, threads, memory, ply, png,
                                  arithmetic, sensor)
                    : run<float>(model, obs, out, stages, repeat, threads, memory, ply, png,
                                 arithmetic, sensor);
}
