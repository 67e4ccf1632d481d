// SPDX-License-Identifier: MIT
// The main job: runs a whole Adapt3R policy (encoder + action head) on the bundled sample
// observation and prints what each stage produced, the action chunk and the latency.
//
//   02_sample_pipeline [--head act|baku|diffusion_policy] [--model M.safetensors]
//                      [--demo-dir DIR] [--threads T] [observation.safetensors]
//
// Without --model it uses UNTRAINED demo weights (deterministic random values written by our
// own code into DIR/demo_<head>.safetensors on first use; no Python, no checkpoint): the numbers
// show the pipeline works and how fast it is, the actions mean nothing.
#include <sys/stat.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "adapt3r/model/demo_model.hpp"
#include "adapt3r/observation/observation.hpp"
#include "adapt3r/policy/policy.hpp"

using namespace adapt3r;

namespace {

int fail(const std::string& what) {
  std::fprintf(stderr, "02_sample_pipeline: %s\n", what.c_str());
  return 1;
}

bool exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

double median_ms(const policy::Policy<float>& p, const Observation& obs,
                 policy::PolicyWorkspace<float>& w, int runs) {
  std::vector<float> chunk(static_cast<std::size_t>(p.chunk_size() * p.action_dim()));
  for (int i = 0; i < 3; ++i)
    (void)p.predict_chunk(obs, w, Span<float>(chunk.data(), chunk.size()));
  std::vector<double> ms;
  for (int i = 0; i < runs; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    (void)p.predict_chunk(obs, w, Span<float>(chunk.data(), chunk.size()));
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  std::string head = "act", model, demo_dir = ".", obs_path = "data/sample/observation.safetensors";
  int threads = 2;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--head" && has_value)
      head = argv[++i];
    else if (a == "--model" && has_value)
      model = argv[++i];
    else if (a == "--demo-dir" && has_value)
      demo_dir = argv[++i];
    else if (a == "--threads" && has_value)
      threads = std::max(1, std::atoi(argv[++i]));
    else if (a.rfind("--", 0) == 0)
      return fail("unknown or incomplete option '" + a + "'");
    else
      obs_path = a;
  }
  if (head != "act" && head != "baku" && head != "diffusion_policy")
    return fail("--head must be act, baku or diffusion_policy");

  if (model.empty()) {
    model = demo_dir + "/demo_" + head + ".safetensors";
    if (!exists(model)) {
      std::printf("writing UNTRAINED demo weights (deterministic, seed 1) to %s ...\n",
                  model.c_str());
      auto r = model::write_demo_model(model, model::demo_config(head), 1,
                                       [](model::WeightStore& ws) -> VoidResult {
                                         ADAPT3R_RETURN_IF_ERROR(policy::Policy<float>::load(ws));
                                         return Ok{};
                                       });
      if (!r) return fail(r.error().what());
    }
  }
  auto loaded = policy::Policy<float>::load(model);
  if (!loaded) return fail(model + ": " + loaded.error().what());
  const policy::Policy<float>& p = loaded.value();
  const auto& cfg = p.encoder().config();
  auto obs_file = load_observation(obs_path, encoder::observation_spec(cfg));
  if (!obs_file) return fail(obs_path + ": " + obs_file.error().what());
  const Observation& obs = obs_file.value().view;
  std::printf("model %s (%s head, chunk %td x %td)%s\n", model.c_str(), head.c_str(),
              p.chunk_size(), p.action_dim(),
              model.find("/demo_") != std::string::npos ? "  [UNTRAINED demo weights]" : "");
  std::printf("observation %s: %zu cameras %zux%zu, task_id %lld\n", obs_path.c_str(), obs.n_cam,
              obs.height, obs.width, static_cast<long long>(obs.task_id));

  auto ws = p.make_workspace(threads);
  if (!ws) return fail(ws.error().what());
  policy::PolicyWorkspace<float>& w = ws.value();
  w.time_stages(true);
  std::vector<float> chunk(static_cast<std::size_t>(p.chunk_size() * p.action_dim()));
  Status s = Status::ok;
  for (int i = 0; i < 3; ++i) s = p.predict_chunk(obs, w, Span<float>(chunk.data(), chunk.size()));
  if (!is_usable(s)) return fail(std::string("the observation cannot be encoded: ") + to_string(s));

  const auto& e = w.encoder();
  std::printf("\nencoder (status %s)\n", to_string(s));
  std::printf(
      "  points: %zu (%td cameras x %td x %td feature cells), kept by the crops: %td, sampled: "
      "%zu\n",
      e.mask().size(), cfg.n_cam(), cfg.feature_height(), cfg.feature_width(), e.kept_points(),
      e.fps_indices().size());
  const auto z = e.perception();
  double norm = 0, lo = z[0], hi = z[0];
  for (float v : z) {
    norm += static_cast<double>(v) * v;
    lo = std::min(lo, static_cast<double>(v));
    hi = std::max(hi, static_cast<double>(v));
  }
  std::printf("  z: %zu values, |z| %.4f, min %.4f, max %.4f, first [%.4f %.4f %.4f %.4f]\n",
              z.size(), std::sqrt(norm), lo, hi, z[0], z[1], z[2], z[3]);
  const auto& t = e.timings();
  std::printf(
      "  stage times (ms, %d thread%s): geometry %.3f, backbone+FPN %.3f, sampling %.3f, tokens "
      "%.3f, pooling %.3f\n",
      e.threads(), e.threads() > 1 ? "s" : "", t.geometry, t.backbone, t.sampling, t.tokens,
      t.pooling);
  std::printf("  encoder %.3f ms, head %.3f ms\n", w.timings().encode, w.timings().head);

  std::printf("\naction chunk [%td x %td] (un-normalised, before temporal aggregation):\n",
              p.chunk_size(), p.action_dim());
  for (std::ptrdiff_t r = 0; r < p.chunk_size(); ++r) {
    std::printf("  %2td:", r);
    for (std::ptrdiff_t a = 0; a < p.action_dim(); ++a)
      std::printf(" %8.4f", chunk[static_cast<std::size_t>(r * p.action_dim() + a)]);
    std::printf("\n");
  }
  std::vector<float> action(static_cast<std::size_t>(p.output_dim()));
  p.reset(w);
  s = p.act(obs, w, Span<float>(action.data(), action.size()));
  std::printf("first action of an episode (temporal aggregation %s): [",
              p.temporal_agg() ? "on" : "off");
  for (float v : action) std::printf(" %.4f", v);
  std::printf(" ]\n");

  const double ms = median_ms(p, obs, w, 20);
  std::printf(
      "\nlatency RGB-D -> action chunk, median of 20: %.2f ms (%.1f Hz) on %d thread%s, %.2f GFLOP "
      "per query\n",
      ms, 1000.0 / ms, e.threads(), e.threads() > 1 ? "s" : "", p.flops() * 1e-9);
  return 0;
}
