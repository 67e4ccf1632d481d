// SPDX-License-Identifier: MIT
// adapt3r-sim: the simulated "lift the cube" task (docs/sim.md).
//
//   adapt3r-sim demos --n N --seed S --out demos.hdf5      scripted demonstrations (robomimic HDF5)
//   adapt3r-sim replay demos.hdf5 --episode K --png DIR    the stored camera frames as PNG files
//   adapt3r-sim obs --seed S --out obs.safetensors         one observation for adapt3r-run
//   adapt3r-sim eval --model M --episodes N --seed S [--camera-shift-deg A] [--camera-height-m H]
//                    [--threads T] [--video DIR] [--episode-png FILE] [--json FILE]
//                    [--temporal-agg on|off] [--action-horizon N]
//                                                         a policy in the loop (Policy::act)
//
// Common option: --scene FILE.xml (default: the installed sim/assets/lift_cube.xml).
// Exit status: 0 ok, 1 a file or the physics failed (one line on stderr naming it), 2 bad usage.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "adapt3r/interop/stb_png.hpp"
#include "adapt3r/io/json.hpp"
#include "adapt3r/viz/attention_overlay.hpp"
#include "src/closed_loop.hpp"
#include "src/demo_recorder.hpp"
#include "src/episode.hpp"
#include "src/lift_cube_env.hpp"

using namespace adapt3r::sim;

namespace {

int usage(const std::string& msg) {
  std::fprintf(
      stderr,
      "adapt3r-sim: %s\nusage:\n"
      "  adapt3r-sim demos --n N --seed S --out demos.hdf5 [--scene FILE.xml]\n"
      "  adapt3r-sim replay demos.hdf5 --episode K --png DIR\n"
      "  adapt3r-sim obs --seed S --out obs.safetensors [--scene FILE.xml]\n"
      "  adapt3r-sim eval --model M --episodes N --seed S [--camera-shift-deg A]\n"
      "                   [--camera-height-m H] [--threads T] [--video DIR] [--episode-png FILE]\n"
      "                   [--json FILE] [--temporal-agg on|off] [--action-horizon N]\n"
      "                   [--scene FILE.xml]\n",
      msg.c_str());
  return 2;
}

int fail(const std::string& what) {
  std::fprintf(stderr, "adapt3r-sim: %s\n", what.c_str());
  return 1;
}

bool parse_int(const char* s, long lo, long hi, long& out) {
  char* end = nullptr;
  out = std::strtol(s, &end, 10);
  return end != s && *end == '\0' && out >= lo && out <= hi;
}

int demos(long n, long seed, const std::string& out, const std::string& scene) {
  auto loaded = LiftCubeEnv::load(scene);
  if (!loaded) return fail(loaded.error().message);
  LiftCubeEnv& env = loaded.value();
  DemoWriter writer;
  const std::string env_args =
      "{\"env_name\": \"adapt3r_lift_cube\", \"type\": 1, \"env_kwargs\": {\"scene\": " +
      adapt3r::io::json_quote(scene) +
      ", \"control_freq\": 20, \"camera_names\": [\"agentview\", \"robot0_eye_in_hand\"], "
      "\"camera_heights\": 128, \"camera_widths\": 128, \"action\": \"delta eef position x 0.05 m "
      "+ "
      "gripper\"}}";
  if (auto r = writer.open(out, env_args); !r) return fail(r.error().message);
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<StepRecord> steps;
  long successes = 0, kept = 0, kept_steps = 0;
  std::string failures;
  for (long k = 0; k < n; ++k) {
    const EpisodeStatus s = record_expert_episode(env, static_cast<std::uint64_t>(seed + k), steps);
    const bool ok = s == EpisodeStatus::success;
    successes += ok;
    // Demonstrations are the successful episodes (robomimic keeps only those).
    if (ok) {
      if (auto r = writer.add_demo(steps, true); !r) return fail(r.error().message);
      ++kept;
      kept_steps += static_cast<long>(steps.size());
    } else {
      const auto cube = env.cube_pos();
      char line[160];
      std::snprintf(line, sizeof line,
                    "\n  seed %ld: %s after %d steps, cube at (%.3f, %.3f, %.3f)", seed + k,
                    to_string(s), env.steps(), cube[0], cube[1], cube[2]);
      failures += line;
    }
    const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::fprintf(stderr,
                 "\rdemos: episode %ld/%ld, %ld successful (%.1f %%), %.1f s, ETA %.0f s   ", k + 1,
                 n, successes, 100.0 * static_cast<double>(successes) / static_cast<double>(k + 1),
                 sec, sec / static_cast<double>(k + 1) * static_cast<double>(n - k - 1));
  }
  std::fprintf(stderr, "\n");
  if (!writer.close()) return fail(out + ": closing the HDF5 file failed");
  const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf(
      "expert success %ld of %ld episodes (%.1f %%); wrote %ld demonstrations (%.1f steps on "
      "average) to %s in %.1f s%s%s\n",
      successes, n, 100.0 * static_cast<double>(successes) / static_cast<double>(n), kept,
      kept ? static_cast<double>(kept_steps) / static_cast<double>(kept) : 0.0, out.c_str(), sec,
      failures.empty() ? "" : "\nfailed episodes:", failures.c_str());
  return 0;
}

int replay(const std::string& file, long episode, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return fail(dir + ": cannot create the directory: " + ec.message());
  int written = 0;
  for (const char* cam : {"agentview", "robot0_eye_in_hand"}) {
    std::vector<std::uint8_t> img;
    std::array<hsize_t, 4> d{};
    if (auto r =
            read_demo_images(file, static_cast<int>(episode), std::string(cam) + "_image", img, d);
        !r)
      return fail(r.error().message);
    const std::size_t frame = static_cast<std::size_t>(d[1] * d[2] * 3);
    for (hsize_t t = 0; t < d[0]; ++t) {
      char name[64];
      std::snprintf(name, sizeof name, "/%s_%04llu.png", cam, static_cast<unsigned long long>(t));
      auto r = adapt3r::viz::write_png(
          dir + name, static_cast<std::size_t>(d[2]), static_cast<std::size_t>(d[1]),
          adapt3r::Span<const std::uint8_t>(img.data() + t * frame, frame));
      if (!r) return fail(r.error().message);
      ++written;
    }
  }
  std::printf("wrote %d PNG files to %s\n", written, dir.c_str());
  return 0;
}

int obs(long seed, const std::string& out, const std::string& scene) {
  auto loaded = LiftCubeEnv::load(scene);
  if (!loaded) return fail(loaded.error().message);
  LiftCubeEnv& env = loaded.value();
  env.reset(static_cast<std::uint64_t>(seed));
  if (env.status() == EpisodeStatus::unstable) return fail("the physics became unstable in reset");
  if (auto r = write_observation(out, snapshot(env)); !r)
    return fail(out + ": " + r.error().what());
  std::printf("wrote %s (seed %ld)\n", out.c_str(), seed);
  return 0;
}

/// A contact sheet of one episode: per step the attention picture of every camera (a column),
/// written as one PNG of every k-th step and the last, columns left to right.
class Strip {
 public:
  template <class Scalar>
  bool add(const adapt3r::viz::StageViews<Scalar>& v) {
    w_ = v.width, h_ = v.height, n_cam_ = v.n_cam;
    std::vector<std::uint8_t> col(n_cam_ * h_ * w_ * 3);
    for (std::size_t c = 0; c < n_cam_; ++c)
      if (adapt3r::viz::draw_attention(
              v, c, adapt3r::Span<std::uint8_t>(col.data() + c * h_ * w_ * 3, h_ * w_ * 3)) !=
          adapt3r::Status::ok)
        return false;
    columns_.push_back(std::move(col));
    return true;
  }
  [[nodiscard]] adapt3r::VoidResult write(const std::string& path, std::size_t every) const {
    std::vector<std::size_t> keep;
    for (std::size_t t = 0; t < columns_.size(); t += every) keep.push_back(t);
    if (!columns_.empty() && keep.back() != columns_.size() - 1)
      keep.push_back(columns_.size() - 1);
    const std::size_t gap = 3, W = keep.size() * (w_ + gap) - (keep.empty() ? 0 : gap);
    const std::size_t H = n_cam_ * (h_ + gap) - (n_cam_ ? gap : 0);
    std::vector<std::uint8_t> img(W * H * 3, 255);
    for (std::size_t k = 0; k < keep.size(); ++k)
      for (std::size_t c = 0; c < n_cam_; ++c)
        for (std::size_t y = 0; y < h_; ++y)
          std::copy_n(columns_[keep[k]].data() + ((c * h_ + y) * w_) * 3, w_ * 3,
                      img.data() + ((c * (h_ + gap) + y) * W + k * (w_ + gap)) * 3);
    return adapt3r::viz::write_png(path, W, H,
                                   adapt3r::Span<const std::uint8_t>(img.data(), img.size()));
  }

 private:
  std::size_t w_ = 0, h_ = 0, n_cam_ = 0;
  std::vector<std::vector<std::uint8_t>> columns_;
};

struct EvalArgs {
  std::string model, video, json, strip;
  long episodes = 10, seed = 0, threads = 1;
  double shift_deg = 0, height_m = 0;
  adapt3r::policy::PolicyOptions options;  // the execution overrides; unset: the model file's
};

int eval(const EvalArgs& a, const std::string& scene) {
  auto loaded = LiftCubeEnv::load(scene);
  if (!loaded) return fail(loaded.error().message);
  LiftCubeEnv& env = loaded.value();
  if (!move_camera(env.mutable_model(), "agentview", a.shift_deg, a.height_m))
    return fail(scene + ": no world camera named 'agentview' to move");
  auto policy = adapt3r::policy::Policy<float>::load(a.model, a.options);
  if (!policy) return fail(policy.error().what());
  const auto& p = policy.value();
  if (p.output_dim() < 4)
    return fail(a.model + ": action_dim " + std::to_string(p.output_dim()) +
                ", the task needs at least 4 (delta position, gripper)");
  auto w = p.make_workspace(static_cast<int>(a.threads));
  if (!w) return fail(w.error().what());
  w.value().encoder().record_attention = !a.video.empty() || !a.strip.empty();
  if (!a.video.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(a.video, ec);
    if (ec) return fail(a.video + ": cannot create the directory: " + ec.message());
  }
  int episode = -1, step = 0;
  std::string video_error;
  Strip strip;
  const auto on_step = [&](const LiftCubeEnv& e, const adapt3r::Observation& obs,
                           const adapt3r::policy::PolicyWorkspace<float>& ws) {
    if (e.steps() == 0) ++episode, step = 0;  // the first step of an episode
    const bool to_video = !a.video.empty() && video_error.empty();
    const bool to_strip = !a.strip.empty() && episode == 0;
    if (to_video || to_strip) {
      const auto views = adapt3r::viz::stage_views(p.encoder().config(), obs, ws.encoder());
      if (to_video) {
        char name[96];
        std::snprintf(name, sizeof name, "/episode%03d_step%03d.png", episode, step);
        if (auto r = adapt3r::viz::write_attention_pngs(a.video + name, views); !r)
          video_error = r.error().message;
      }
      if (to_strip && !strip.add(views))
        video_error = a.strip + ": the stage views are inconsistent";
    }
    ++step;
  };
  const auto t0 = std::chrono::steady_clock::now();
  const EvalResult r = evaluate(env, p, w.value(), static_cast<int>(a.episodes),
                                static_cast<std::uint64_t>(a.seed), on_step);
  if (!video_error.empty()) return fail(video_error);
  if (!a.strip.empty()) {
    if (auto w2 = strip.write(a.strip, 3); !w2) return fail(w2.error().message);
    std::printf(
        "wrote %s: the first episode (seed %ld), every 3rd step, attention drawn over "
        "each camera\n",
        a.strip.c_str(), a.seed);
  }
  const double period_ms = 1000.0 * env.control_period_s();
  const std::string execution =
      p.temporal_agg()
          ? "temporal aggregation over " + std::to_string(p.chunk_size()) + "-step chunks"
          : std::to_string(p.action_horizon()) + " action(s) of each " +
                std::to_string(p.chunk_size()) + "-step chunk per query";
  std::printf(
      "%s: %d of %d episodes succeeded (%.1f %%); agentview moved %.1f deg around the table, "
      "%+.3f m up; %d unstable, %d unusable steps (held still); %s\n"
      "latency of Policy::act over %zu steps, %ld thread(s): p50 %.2f ms, p99 %.2f ms = %.1f %% "
      "and %.1f %% of the %.0f ms control period; %.1f s in all\n",
      a.model.c_str(), r.successes, r.episodes,
      100.0 * static_cast<double>(r.successes) / static_cast<double>(r.episodes), a.shift_deg,
      a.height_m, r.unstable, r.unusable_steps, execution.c_str(), r.latency_ms.size(), a.threads,
      r.percentile(0.5), r.percentile(0.99), 100.0 * r.percentile(0.5) / period_ms,
      100.0 * r.percentile(0.99) / period_ms, period_ms,
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  if (!a.json.empty()) {
    // One object, for scripts (tools/train/viewpoint_sweep.py): what the lines above say.
    std::FILE* f = std::fopen(a.json.c_str(), "w");
    if (!f) return fail(a.json + ": cannot open for writing");
    std::string outcomes;
    for (std::size_t i = 0; i < r.outcome.size(); ++i)
      outcomes += (i ? ", " : "") + adapt3r::io::json_quote(to_string(r.outcome[i]));
    std::fprintf(f,
                 "{\"model\": %s, \"episodes\": %d, \"successes\": %d, \"seed\": %ld, "
                 "\"camera_shift_deg\": %.17g, \"camera_height_m\": %.17g, \"unstable\": %d, "
                 "\"unusable_steps\": %d, \"threads\": %ld, \"act_calls\": %zu, "
                 "\"latency_ms_p50\": %.6g, \"latency_ms_p99\": %.6g, \"control_period_ms\": %.6g, "
                 "\"temporal_agg\": %s, \"action_horizon\": %td, \"outcomes\": [%s]}\n",
                 adapt3r::io::json_quote(a.model).c_str(), r.episodes, r.successes, a.seed,
                 a.shift_deg, a.height_m, r.unstable, r.unusable_steps, a.threads,
                 r.latency_ms.size(), r.percentile(0.5), r.percentile(0.99), period_ms,
                 p.temporal_agg() ? "true" : "false", p.action_horizon(), outcomes.c_str());
    if (std::fclose(f) != 0) return fail(a.json + ": write failed");
  }
  return 0;
}

bool parse_double(const char* s, double lo, double hi, double& out) {
  char* end = nullptr;
  out = std::strtod(s, &end);
  return end != s && *end == '\0' && std::isfinite(out) && out >= lo && out <= hi;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) return usage("a subcommand is required");
  const std::string cmd = argv[1];
  std::string out, png, scene = ADAPT3R_SIM_SCENE, file;
  long n = -1, seed = 0, episode = -1;
  EvalArgs ev;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--model" || a == "--video" || a == "--json" || a == "--episode-png") {
      if (!has_value) return usage(a + " needs a value");
      (a == "--model"   ? ev.model
       : a == "--video" ? ev.video
       : a == "--json"  ? ev.json
                        : ev.strip) = argv[++i];
    } else if (a == "--episodes" || a == "--threads") {
      if (!has_value) return usage(a + " needs a value");
      if (!parse_int(argv[++i], 1, 100000, a == "--episodes" ? ev.episodes : ev.threads))
        return usage(a + ": expected a positive integer, got '" + argv[i] + "'");
    } else if (a == "--temporal-agg") {
      if (!has_value) return usage(a + " needs a value");
      const std::string v = argv[++i];
      if (v != "on" && v != "off") return usage(a + ": expected 'on' or 'off', got '" + v + "'");
      ev.options.temporal_agg = v == "on";
    } else if (a == "--action-horizon") {
      long h = 0;
      if (!has_value) return usage(a + " needs a value");
      if (!parse_int(argv[++i], 1, 1 << 16, h))
        return usage(a + ": expected a positive integer, got '" + argv[i] + "'");
      ev.options.action_horizon = h;
    } else if (a == "--camera-shift-deg" || a == "--camera-height-m") {
      if (!has_value) return usage(a + " needs a value");
      const bool deg = a == "--camera-shift-deg";
      if (!parse_double(argv[++i], deg ? -180 : -0.3, deg ? 180 : 0.5,
                        deg ? ev.shift_deg : ev.height_m))
        return usage(a + ": expected a number in " + (deg ? "[-180, 180]" : "[-0.3, 0.5]") +
                     ", got '" + argv[i] + "'");
    } else if (a == "--n" || a == "--seed" || a == "--episode") {
      if (!has_value) return usage(a + " needs a value");
      long& dst = a == "--n" ? n : a == "--seed" ? seed : episode;
      if (!parse_int(argv[++i], a == "--seed" ? 0 : (a == "--n" ? 1 : 0), 100000000, dst))
        return usage(a + ": expected a non-negative integer, got '" + argv[i] + "'");
    } else if (a == "--out" || a == "--png" || a == "--scene") {
      if (!has_value) return usage(a + " needs a value");
      (a == "--out" ? out : a == "--png" ? png : scene) = argv[++i];
    } else if (a.rfind("--", 0) != 0 && file.empty()) {
      file = a;
    } else {
      return usage("unknown argument '" + a + "'");
    }
  }
  if (cmd == "demos") {
    if (n < 1 || out.empty()) return usage("demos needs --n N and --out FILE");
    return demos(n, seed, out, scene);
  }
  if (cmd == "replay") {
    if (file.empty() || episode < 0 || png.empty())
      return usage("replay needs a file, --episode K and --png DIR");
    return replay(file, episode, png);
  }
  if (cmd == "eval") {
    if (ev.model.empty()) return usage("eval needs --model M");
    ev.seed = seed;
    return eval(ev, scene);
  }
  if (cmd == "obs") {
    if (out.empty()) return usage("obs needs --out FILE");
    return obs(seed, out, scene);
  }
  return usage("unknown subcommand '" + cmd + "'");
}
