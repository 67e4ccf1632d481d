// SPDX-License-Identifier: MIT
// Benchmarks of the per-frame geometry: depth decoding, deprojection (native and reference fp16,
// full and resized), crops, transforms, Fourier encoding, the whole frame, and a naive
// Eigen-per-pixel deprojection baseline in the same binary.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdint>
#include <random>
#include <vector>

#include <Eigen/Geometry>

#include "adapt3r/camera/depth.hpp"
#include "adapt3r/geometry/crop.hpp"
#include "adapt3r/geometry/deproject.hpp"
#include "adapt3r/geometry/fourier.hpp"
#include "adapt3r/geometry/resize.hpp"
#include "adapt3r/geometry/rigid_transform.hpp"

using namespace adapt3r;

namespace {
constexpr std::size_t C = 2, H = 128, W = 128, h = 32, w = 32;

template <class Scalar>
struct Frame {
  std::vector<std::uint16_t> depth_mm = std::vector<std::uint16_t>(C * H * W);
  std::vector<Scalar> depth_m = std::vector<Scalar>(C * H * W);
  std::vector<std::uint8_t> valid = std::vector<std::uint8_t>(C * H * W);
  CameraSetup<Scalar> cams[C];
  RigidTransform<Scalar> T_hand_world;
  Frame() {
    std::mt19937 rng(11u);
    std::uniform_int_distribution<int> mm(0, 2500);
    for (auto& d : depth_mm) d = static_cast<std::uint16_t>(mm(rng));
    (void)decode_depth<Scalar>(Span<const std::uint16_t>(depth_mm.data(), depth_mm.size()),
                               Span<Scalar>(depth_m), {});
    for (std::size_t c = 0; c < C; ++c) {
      cams[c].intrinsics = Pinhole<Scalar>{Scalar(154.5), Scalar(154.5), Scalar(64), Scalar(64)};
      const Eigen::Quaternion<Scalar> q(Eigen::AngleAxis<Scalar>(
          Scalar(0.3) + Scalar(c), Eigen::Matrix<Scalar, 3, 1>(1, 2, 3).normalized()));
      cams[c].T_world_camera.R = q.toRotationMatrix();
      cams[c].T_world_camera.t = {Scalar(0.5), Scalar(-0.2), Scalar(1.0)};
    }
    T_hand_world.t = {Scalar(-0.1), Scalar(0.0), Scalar(0.4)};
  }
  Span<const CameraSetup<Scalar>> cameras() const {
    return Span<const CameraSetup<Scalar>>(cams, C);
  }
  Span<const Scalar> depth() const { return Span<const Scalar>(depth_m.data(), depth_m.size()); }
};

template <class Scalar>
std::vector<Scalar> random_points(std::size_t n) {
  std::mt19937 rng(12u);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Scalar> p(3 * n);
  for (auto& x : p) x = static_cast<Scalar>(u(rng));
  return p;
}
}  // namespace

template <class Scalar>
void BM_decode_depth_u16(benchmark::State& state) {
  Frame<Scalar> f;
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        decode_depth<Scalar>(Span<const std::uint16_t>(f.depth_mm.data(), f.depth_mm.size()),
                             Span<Scalar>(f.depth_m), Span<std::uint8_t>(f.valid)));
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(C * H * W));
}

template <class Scalar>
void BM_deproject_full(benchmark::State& state) {
  Frame<Scalar> f;
  const auto precision = static_cast<DeprojectPrecision>(state.range(0));
  std::vector<Scalar> out(C * H * W * 3);
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        deproject_to_world(f.cameras(), H, W, f.depth(), Span<Scalar>(out), precision));
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetLabel(precision == DeprojectPrecision::native ? "native" : "reference_fp16");
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(C * H * W));
}

template <class Scalar>
void BM_deproject_then_resize(benchmark::State& state) {
  Frame<Scalar> f;
  const auto precision = static_cast<DeprojectPrecision>(state.range(0));
  std::vector<Scalar> full(C * H * W * 3), out(C * h * w * 3);
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        deproject_to_world(f.cameras(), H, W, f.depth(), Span<Scalar>(full), precision));
    benchmark::DoNotOptimize(resize_nearest(Span<const Scalar>(full.data(), full.size()), C, H, W,
                                            3, Span<Scalar>(out), h, w));
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetLabel(precision == DeprojectPrecision::native ? "native" : "reference_fp16");
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(C * h * w));
}

template <class Scalar>
void BM_deproject_resized(benchmark::State& state) {
  Frame<Scalar> f;
  const auto precision = static_cast<DeprojectPrecision>(state.range(0));
  std::vector<Scalar> out(C * h * w * 3);
  for (auto _ : state) {
    benchmark::DoNotOptimize(deproject_to_world_resized(
        f.cameras(), H, W, f.depth(), h, w, Span<Scalar>(out), NearestRule::floor, precision));
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetLabel(precision == DeprojectPrecision::native ? "native" : "reference_fp16");
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(C * h * w));
}

// Baseline: what one writes with Eigen directly (K^-1 [u v 1] d, then an Isometry3 per pixel).
template <class Scalar>
void BM_naive_eigen_deproject_full(benchmark::State& state) {
  Frame<Scalar> f;
  std::vector<Scalar> out(C * H * W * 3);
  for (auto _ : state) {
    for (std::size_t c = 0; c < C; ++c) {
      Eigen::Matrix<Scalar, 3, 3> K;
      K << f.cams[c].intrinsics.fx, 0, f.cams[c].intrinsics.cx, 0, f.cams[c].intrinsics.fy,
          f.cams[c].intrinsics.cy, 0, 0, 1;
      const Eigen::Matrix<Scalar, 3, 3> K_inv = K.inverse();
      Eigen::Transform<Scalar, 3, Eigen::Isometry> T =
          Eigen::Transform<Scalar, 3, Eigen::Isometry>::Identity();
      T.linear() = f.cams[c].T_world_camera.R;
      T.translation() = f.cams[c].T_world_camera.t;
      for (std::size_t v = 0; v < H; ++v)
        for (std::size_t u = 0; u < W; ++u) {
          const Scalar d = f.depth_m[(c * H + v) * W + u];
          const Eigen::Matrix<Scalar, 3, 1> p =
              T * (K_inv * Eigen::Matrix<Scalar, 3, 1>(Scalar(u), Scalar(v), 1) * d);
          Eigen::Map<Eigen::Matrix<Scalar, 3, 1>> dst(&out[((c * H + v) * W + u) * 3]);
          dst = p;
        }
    }
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(C * H * W));
}

template <class Scalar>
void BM_transform_points(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const auto p = random_points<Scalar>(n);
  std::vector<Scalar> out(p.size());
  Frame<Scalar> f;
  for (auto _ : state) {
    benchmark::DoNotOptimize(transform_points(
        f.cams[0].T_world_camera, Span<const Scalar>(p.data(), p.size()), Span<Scalar>(out)));
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * state.range(0));
}

template <class Scalar>
void BM_crops(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const auto p = random_points<Scalar>(n);
  std::vector<std::uint8_t> keep(n);
  Frame<Scalar> f;
  Box3<Scalar> box;
  box.lo = {Scalar(-0.5), Scalar(-0.6), Scalar(0)};
  box.hi = {Scalar(0.5), Scalar(0.6), Scalar(2)};
  const auto hand_box = default_hand_box<Scalar>();
  const Span<const Scalar> ps(p.data(), p.size());
  for (auto _ : state) {
    std::fill(keep.begin(), keep.end(), std::uint8_t{1});
    benchmark::DoNotOptimize(crop_box(ps, box, Span<std::uint8_t>(keep)));
    benchmark::DoNotOptimize(crop_hand_box(ps, f.T_hand_world, hand_box, Span<std::uint8_t>(keep)));
    benchmark::DoNotOptimize(keep.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * state.range(0));
}

template <class Scalar>
void BM_fourier_encode_L10(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const auto p = random_points<Scalar>(n);
  std::vector<Scalar> out(n * 60);
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        fourier_encode(Span<const Scalar>(p.data(), p.size()), Span<Scalar>(out)));
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * state.range(0));
}

// One frame as the reference runs it: decode, fp16 deprojection of the kept pixels, both crops,
// zero the masked points, hand frame, Fourier encoding of all 2048 points.
template <class Scalar>
void BM_frame_reference_pipeline(benchmark::State& state) {
  Frame<Scalar> f;
  const std::size_t N = C * h * w;
  std::vector<Scalar> pts(N * 3), hand(N * 3), emb(N * 60);
  std::vector<std::uint8_t> keep(N);
  Box3<Scalar> box;
  box.lo = {Scalar(-0.5), Scalar(-0.6), Scalar(0)};
  box.hi = {Scalar(0.5), Scalar(0.6), Scalar(2)};
  const auto hand_box = default_hand_box<Scalar>();
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        decode_depth<Scalar>(Span<const std::uint16_t>(f.depth_mm.data(), f.depth_mm.size()),
                             Span<Scalar>(f.depth_m), {}));
    benchmark::DoNotOptimize(deproject_to_world_resized(f.cameras(), H, W, f.depth(), h, w,
                                                        Span<Scalar>(pts), NearestRule::floor,
                                                        DeprojectPrecision::reference_fp16));
    std::fill(keep.begin(), keep.end(), std::uint8_t{1});
    const Span<const Scalar> ps(pts.data(), pts.size());
    benchmark::DoNotOptimize(crop_box(ps, box, Span<std::uint8_t>(keep)));
    benchmark::DoNotOptimize(crop_hand_box(ps, f.T_hand_world, hand_box, Span<std::uint8_t>(keep)));
    benchmark::DoNotOptimize(
        zero_masked(Span<Scalar>(pts), Span<const std::uint8_t>(keep.data(), N)));
    benchmark::DoNotOptimize(transform_points(f.T_hand_world, ps, Span<Scalar>(hand)));
    benchmark::DoNotOptimize(
        fourier_encode(Span<const Scalar>(hand.data(), hand.size()), Span<Scalar>(emb)));
    benchmark::DoNotOptimize(emb.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}

BENCHMARK_TEMPLATE(BM_decode_depth_u16, float);
BENCHMARK_TEMPLATE(BM_decode_depth_u16, double);
BENCHMARK_TEMPLATE(BM_deproject_full, float)->Arg(0)->Arg(1);
BENCHMARK_TEMPLATE(BM_deproject_full, double)->Arg(0)->Arg(1);
BENCHMARK_TEMPLATE(BM_naive_eigen_deproject_full, float);
BENCHMARK_TEMPLATE(BM_naive_eigen_deproject_full, double);
BENCHMARK_TEMPLATE(BM_deproject_then_resize, float)->Arg(0)->Arg(1);
BENCHMARK_TEMPLATE(BM_deproject_resized, float)->Arg(0)->Arg(1);
BENCHMARK_TEMPLATE(BM_deproject_resized, double)->Arg(0)->Arg(1);
BENCHMARK_TEMPLATE(BM_transform_points, float)->RangeMultiplier(8)->Range(64, 1 << 15);
BENCHMARK_TEMPLATE(BM_transform_points, double)->RangeMultiplier(8)->Range(64, 1 << 15);
BENCHMARK_TEMPLATE(BM_crops, float)->RangeMultiplier(8)->Range(64, 1 << 15);
BENCHMARK_TEMPLATE(BM_crops, double)->RangeMultiplier(8)->Range(64, 1 << 15);
BENCHMARK_TEMPLATE(BM_fourier_encode_L10, float)->Arg(2048);
BENCHMARK_TEMPLATE(BM_fourier_encode_L10, double)->Arg(2048);
BENCHMARK_TEMPLATE(BM_frame_reference_pipeline, float);
BENCHMARK_TEMPLATE(BM_frame_reference_pipeline, double);
