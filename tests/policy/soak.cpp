// SPDX-License-Identifier: MIT
// Soak: many Policy::act calls on randomized valid and invalid observations. Checks that every
// call returns the expected kind of status, that no action is ever NaN/inf, that invalid input
// gives zeros, and that the resident set stays flat (second half of the run); prints latency p50/p99.
//
//   adapt3r_soak [--calls N] [--size reduced|paper] [--head act|baku|diffusion_policy] [--threads T]
//
// reduced: 2 cameras 16×16, 16 of 32 points (the sample downsampled 8×), pooling width 64, ACT with
// one encoder and one decoder layer; paper: the released sizes at
// 128×128 and 512 points. Weights: untrained demo weights (model/demo_model.hpp). Exit 1 on any
// violated check.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#include "adapt3r/model/demo_model.hpp"
#include "adapt3r/observation/observation.hpp"
#include "adapt3r/policy/policy.hpp"

using namespace adapt3r;

namespace {

long resident_pages() {
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  if (!f) return -1;
  long size = 0, resident = -1;
  if (std::fscanf(f, "%ld %ld", &size, &resident) != 2) resident = -1;
  std::fclose(f);
  return resident;
}

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto at = s.find(from);
  if (at == std::string::npos) {
    std::fprintf(stderr, "soak: config has no '%s'\n", from.c_str());
    std::exit(2);
  }
  return s.replace(at, from.size(), to);
}

// The observation's buffers, owned, so a step can perturb them.
struct Buffers {
  std::size_t n_cam = 0, H = 0, W = 0;
  std::vector<std::uint8_t> rgb;
  std::vector<std::uint16_t> depth;
  std::vector<float> K, E, hand, eef, grip, task;
  Observation view() const {
    Observation o;
    o.n_cam = n_cam;
    o.height = H;
    o.width = W;
    o.rgb = Span<const std::uint8_t>(rgb.data(), rgb.size());
    o.depth_mm = Span<const std::uint16_t>(depth.data(), depth.size());
    o.intrinsics = Span<const float>(K.data(), K.size());
    o.extrinsics = Span<const float>(E.data(), E.size());
    o.hand_mat_inv = Span<const float>(hand.data(), hand.size());
    o.proprio[0] = ProprioView{"robot0_eef_pos", Span<const float>(eef.data(), eef.size())};
    o.proprio[1] = ProprioView{"robot0_gripper_qpos", Span<const float>(grip.data(), grip.size())};
    o.n_proprio = 2;
    o.task_emb = Span<const float>(task.data(), task.size());
    return o;
  }
};

Buffers from_sample(const Observation& s, std::size_t step) {
  Buffers b;
  b.n_cam = s.n_cam;
  b.H = s.height / step;
  b.W = s.width / step;
  for (std::size_t c = 0; c < s.n_cam; ++c)
    for (std::size_t y = 0; y < b.H; ++y)
      for (std::size_t x = 0; x < b.W; ++x) {
        const std::size_t src = (c * s.height + y * step) * s.width + x * step;
        b.depth.push_back(s.depth_mm[src]);
        for (int k = 0; k < 3; ++k) b.rgb.push_back(s.rgb[3 * src + static_cast<std::size_t>(k)]);
      }
  b.K.assign(s.intrinsics.begin(), s.intrinsics.end());
  for (std::size_t c = 0; c < s.n_cam; ++c)
    for (std::size_t i = 0; i < 6; ++i)
      b.K[9 * c + i] /= static_cast<float>(step);  // rows fx..cy of K
  b.E.assign(s.extrinsics.begin(), s.extrinsics.end());
  b.hand.assign(s.hand_mat_inv.begin(), s.hand_mat_inv.end());
  b.eef.assign(s.find_proprio("robot0_eef_pos").begin(), s.find_proprio("robot0_eef_pos").end());
  b.grip.assign(s.find_proprio("robot0_gripper_qpos").begin(),
                s.find_proprio("robot0_gripper_qpos").end());
  b.task.assign(s.task_emb.begin(), s.task_emb.end());
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  long calls = 10000;
  std::string size = "reduced", head = "act";
  int threads = 1;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--calls")
      calls = std::atol(argv[i + 1]);
    else if (a == "--size")
      size = argv[i + 1];
    else if (a == "--head")
      head = argv[i + 1];
    else if (a == "--threads")
      threads = std::atoi(argv[i + 1]);
    else
      return std::fprintf(stderr, "soak: unknown option %s\n", a.c_str()), 2;
  }
  std::string cfg = model::demo_config(head);
  const std::size_t step = size == "paper" ? 1 : 8;
  if (step == 8) {
    cfg = replace(cfg, "\"image_size\": [128, 128]", "\"image_size\": [16, 16]");
    cfg = replace(cfg, "\"num_points\": 512", "\"num_points\": 16");
    cfg = replace(cfg, "\"extractor\": {\"hidden_dim\": 256", "\"extractor\": {\"hidden_dim\": 64");
    if (head == "act") {  // a one-layer ACT: the soak is about robustness, not the head's width
      cfg = replace(cfg, "\"enc_layers\": 4", "\"enc_layers\": 1");
      cfg = replace(cfg, "\"dec_layers\": 7", "\"dec_layers\": 1");
      cfg = replace(cfg, "\"dim_feedforward\": 1024", "\"dim_feedforward\": 256");
    }
  }
  auto rec = model::WeightStore::recorder(
      cfg, [](std::string_view name, const std::vector<std::uint64_t>& shape, Span<float> out) {
        model::demo_values(name, shape, 1, out);
      });
  if (!rec) return std::fprintf(stderr, "soak: %s\n", rec.error().what().c_str()), 1;
  auto loaded = policy::Policy<float>::load(rec.value());
  if (!loaded) return std::fprintf(stderr, "soak: %s\n", loaded.error().what().c_str()), 1;
  const policy::Policy<float>& p = loaded.value();
  auto sample =
      load_observation(std::string(ADAPT3R_SOURCE_DIR) + "/data/sample/observation.safetensors",
                       ObservationSpec::libero());
  if (!sample) return std::fprintf(stderr, "soak: %s\n", sample.error().what().c_str()), 1;
  const Buffers base = from_sample(sample.value().view, step);
  Buffers b = base;
  auto ws = p.make_workspace(threads);
  if (!ws) return 1;
  std::vector<float> action(static_cast<std::size_t>(p.action_dim()));
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);

  long bad_status = 0, non_finite = 0, nonzero_on_error = 0, invalid = 0, usable_warnings = 0;
  // Touched up front: filling a merely reserved buffer would itself grow the resident set.
  std::vector<double> ms(static_cast<std::size_t>(calls), 0.0);
  const std::vector<std::uint16_t> zeros(b.depth.size(), 0);
  long rss_start = 0, rss_mid = 0;
  const long warm_up = std::min(calls / 10, 1000L);
  for (long i = 0; i < calls; ++i) {
    if (i == warm_up) rss_start = resident_pages();  // every kind of call has run by now
    if (i == calls / 2) rss_mid = resident_pages();
    b.eef = base.eef;
    b.K = base.K;
    b.hand = base.hand;
    b.task = base.task;
    for (float& v : b.eef) v += 0.05f * u(rng);
    b.hand[3] += 0.02f * u(rng);
    b.hand[7] += 0.02f * u(rng);
    const int kind = static_cast<int>(rng() % 20);  // 0..3: invalid input of some kind, 4: no depth
    Observation o = b.view();
    Status expected = Status::ok;
    if (kind == 0) {
      b.eef[1] = std::nanf("");
      expected = Status::non_finite_input;
    } else if (kind == 1) {
      b.K[0] = -b.K[0];
      expected = Status::invalid_intrinsics;
    } else if (kind == 2) {
      o.task_id = 1000;
      expected = Status::task_id_out_of_range;
    } else if (kind == 3) {
      b.hand[0] *= 3.0f;
      expected = Status::invalid_pose;
    } else if (kind == 4) {
      o.depth_mm = Span<const std::uint16_t>(zeros.data(), zeros.size());
      expected = Status::no_valid_depth;
    }
    if (i % 500 == 0) p.reset(ws.value());
    const auto t0 = std::chrono::steady_clock::now();
    const Status s = p.act(o, ws.value(), Span<float>(action.data(), action.size()));
    ms[static_cast<std::size_t>(i)] =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    for (float a : action) non_finite += !std::isfinite(a);
    if (expected == Status::ok ? !is_usable(s) : s != expected) ++bad_status;
    if (!is_usable(s)) {
      ++invalid;
      for (float a : action) nonzero_on_error += a != 0.0f;
    } else if (s != Status::ok) {
      ++usable_warnings;
    }
  }
  const long rss_end = resident_pages();
  std::sort(ms.begin(), ms.end());
  const auto pct = [&](double q) {
    return ms[std::min(ms.size() - 1,
                       static_cast<std::size_t>(q * static_cast<double>(ms.size())))];
  };
  const long page_kb = sysconf(_SC_PAGESIZE) / 1024;
  std::printf(
      "soak %s %s, %d thread(s): %ld calls (%ld invalid, %ld usable warnings): latency p50 %.3f "
      "ms, p99 %.3f ms, "
      "max %.3f ms; RSS %ld kB -> %ld kB -> %ld kB; %ld unexpected statuses, %ld non-finite "
      "values, %ld non-zero actions on error\n",
      head.c_str(), size.c_str(), threads, calls, invalid, usable_warnings, pct(0.5), pct(0.99),
      ms.back(), rss_start * page_kb, rss_mid * page_kb, rss_end * page_kb, bad_status, non_finite,
      nonzero_on_error);
  // Resident memory must be flat over the second half; the first half may see a one-time step of
  // pages touched for the first time (bounded at 1 MB).
  const bool rss_ok = rss_end <= rss_mid && (rss_end - rss_start) * page_kb <= 1024;
  const bool ok = bad_status == 0 && non_finite == 0 && nonzero_on_error == 0 && rss_ok;
  if (!ok) std::printf("soak: FAILED\n");
  return ok ? 0 : 1;
}
