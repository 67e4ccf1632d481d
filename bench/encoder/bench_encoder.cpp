// SPDX-License-Identifier: MIT
// The whole Adapt3R encoder and its stages at the reference configuration (2 cameras 128×128,
// hidden 60, 512 points, pooling hidden 256 / 4 heads), on 1 and 2 threads, with the weights and
// observation of the parity fixture tests/data/encoder/e2e_reference.*. bench/compare_encoder.py
// times the PyTorch reference on the same files in the same run.
//
// Names: encoder/<stage>/threads:<t>, stage ∈ deproject_crop, backbone_camera, fpn_camera, fps,
// pooling, encode.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "adapt3r/camera/depth.hpp"
#include "adapt3r/encoder/adapt3r_encoder.hpp"
#include "adapt3r/geometry/crop.hpp"
#include "adapt3r/geometry/deproject.hpp"
#include "adapt3r/observation/observation.hpp"

namespace {

using namespace adapt3r;
using Encoder = encoder::Adapt3REncoder<float>;

struct Setup {
  Encoder encoder;
  LoadedObservation obs;
};

const Setup& setup() {
  static const Setup s = [] {
    auto ws =
        model::WeightStore::open(ADAPT3R_BENCH_DATA_DIR "/encoder/e2e_reference.model.safetensors");
    if (!ws) std::abort();
    auto enc = Encoder::load(ws.value());
    auto obs = load_observation(ADAPT3R_BENCH_DATA_DIR "/encoder/e2e_reference.obs.safetensors");
    if (!enc || !obs) std::abort();
    return Setup{std::move(enc).value(), std::move(obs).value()};
  }();
  return s;
}

encoder::EncoderWorkspace<float> workspace(int threads) {
  auto w = setup().encoder.make_workspace(threads);
  if (!w) std::abort();
  if (setup().encoder.encode(setup().obs.view, w.value()) != Status::ok) std::abort();
  return std::move(w).value();
}

void BM_deproject_crop(benchmark::State& state) {
  const Setup& s = setup();
  const Observation& obs = s.obs.view;
  const std::size_t C = obs.n_cam, H = obs.height, W = obs.width, N = C * (H / 4) * (W / 4);
  std::vector<float> depth(C * H * W), world(N * 3), hand(N * 3);
  std::vector<std::uint8_t> keep(N);
  std::vector<CameraSetup<float>> cams;
  for (std::size_t c = 0; c < C; ++c) cams.push_back(obs.camera<float>(c));
  const RigidTransform<float> T_hand_world = obs.T_hand_world<float>();
  // The fixture's crop boxes: the world box row of its task_id and the hand box.
  auto ws =
      model::WeightStore::open(ADAPT3R_BENCH_DATA_DIR "/encoder/e2e_reference.model.safetensors");
  if (!ws) std::abort();
  const auto rows = static_cast<std::uint64_t>(s.encoder.config().boundary_rows);
  auto boxes = ws.value().load_vector<float>("encoder.boundaries", {rows, 2, 3});
  auto hand_lim = ws.value().load_vector<float>("encoder.hand_frame_boundaries", {2, 3});
  if (!boxes || !hand_lim) std::abort();
  const float* b = boxes.value().data() + 6 * obs.task_id;
  Box3<float> box, hand_box;
  box.lo = Eigen::Vector3f(b[0], b[1], b[2]);
  box.hi = Eigen::Vector3f(b[3], b[4], b[5]);
  hand_box.lo = Eigen::Vector3f(hand_lim.value()[0], hand_lim.value()[1], hand_lim.value()[2]);
  hand_box.hi = Eigen::Vector3f(hand_lim.value()[3], hand_lim.value()[4], hand_lim.value()[5]);
  for (auto _ : state) {
    (void)decode_depth<float>(obs.depth_mm, Span<float>(depth), Span<std::uint8_t>());
    (void)deproject_to_world_resized(Span<const CameraSetup<float>>(cams.data(), C), H, W,
                                     Span<const float>(depth), H / 4, W / 4, Span<float>(world),
                                     NearestRule::floor, DeprojectPrecision::reference_fp16);
    std::fill(keep.begin(), keep.end(), std::uint8_t(1));
    (void)crop_box(Span<const float>(world), box, Span<std::uint8_t>(keep));
    (void)crop_hand_box(Span<const float>(world), T_hand_world, hand_box, Span<std::uint8_t>(keep));
    (void)zero_masked(Span<float>(world), Span<const std::uint8_t>(keep));
    (void)transform_points(T_hand_world, Span<const float>(world), Span<float>(hand));
    benchmark::DoNotOptimize(hand.data());
  }
}

void BM_backbone_camera(benchmark::State& state) {
  const Setup& s = setup();
  const int threads = static_cast<int>(state.range(0));
  ThreadPool pool(threads);
  const auto& bb = s.encoder.image_backbone();
  const std::ptrdiff_t H = 128, W = 128;
  auto ws = Workspace::create(bb.workspace_size(H, W, threads).bytes());
  if (!ws) std::abort();
  const adapt3r::Span<std::byte> memory = ws.value().memory();
  std::vector<float> x(3 * 128 * 128), l1(256 * 32 * 32);
  for (auto _ : state) {
    (void)backbone::clip_normalize<float>(
        Span<const std::uint8_t>(s.obs.view.rgb.data(), 3 * 128 * 128), H, W, Span<float>(x));
    bb.forward(x.data(), H, W, l1.data(), memory, &pool);
    benchmark::DoNotOptimize(l1.data());
  }
}

void BM_fpn_camera(benchmark::State& state) {
  const Setup& s = setup();
  const int threads = static_cast<int>(state.range(0));
  ThreadPool pool(threads);
  const auto& fpn = s.encoder.feature_pyramid();
  auto ws = Workspace::create(fpn.workspace_size(32, 32, threads).bytes());
  if (!ws) std::abort();
  const adapt3r::Span<std::byte> memory = ws.value().memory();
  std::vector<float> l1(256 * 32 * 32, 0.5f), out(60 * 32 * 32);
  for (auto _ : state) {
    fpn.forward(l1.data(), 32, 32, out.data(), memory, &pool);
    benchmark::DoNotOptimize(out.data());
  }
}

// As the encoder runs it: the workspace's pool splits the cloud (sample(..., pool)).
void BM_fps(benchmark::State& state) {
  const auto w = workspace(static_cast<int>(state.range(0)));
  const auto feats = w.features();
  const std::ptrdiff_t N = static_cast<std::ptrdiff_t>(w.mask().size()), D = 60, M = 512;
  sampling::FarthestPointSampler<float> sampler(N, 30);
  std::vector<std::int64_t> idx(M);
  for (auto _ : state) {
    auto r = sampler.sample(sampling::PointsView<float>(feats.data(), N, 30, D, 1), M,
                            Span<std::int64_t>(idx), {}, {}, w.pool());
    benchmark::DoNotOptimize(r.written);
  }
}

void BM_pooling(benchmark::State& state) {
  const Setup& s = setup();
  const int threads = static_cast<int>(state.range(0));
  auto w = workspace(threads);
  const auto& ex = s.encoder.extractor();
  const std::size_t M = 512;
  auto mask = std::make_unique<bool[]>(M);
  for (std::size_t m = 0; m < M; ++m)
    mask[m] = w.mask()[static_cast<std::size_t>(w.fps_indices()[m])] != 0;
  auto scratch =
      Workspace::create(ex.workspace_size(static_cast<std::ptrdiff_t>(M), threads).bytes());
  if (!scratch) std::abort();
  std::vector<float> z(256);
  for (auto _ : state) {
    (void)ex.forward(w.point_features().data(), static_cast<std::ptrdiff_t>(M), mask.get(),
                     z.data(), scratch.value().memory(), w.pool());
    benchmark::DoNotOptimize(z.data());
  }
}

void BM_encode(benchmark::State& state) {
  const Setup& s = setup();
  auto w = workspace(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    const Status st = s.encoder.encode(s.obs.view, w);
    benchmark::DoNotOptimize(st);
  }
  state.counters["GFLOP/s"] =
      benchmark::Counter(s.encoder.flops() * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

}  // namespace

BENCHMARK(BM_deproject_crop)
    ->Name("encoder/deproject_crop")
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_backbone_camera)
    ->Name("encoder/backbone_camera")
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_fpn_camera)
    ->Name("encoder/fpn_camera")
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_fps)
    ->Name("encoder/fps")
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_pooling)
    ->Name("encoder/pooling")
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_encode)
    ->Name("encoder/encode")
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
