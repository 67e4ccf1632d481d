// SPDX-License-Identifier: MIT
// Bit-exactness of the reference fp16 deprojection and the pinned hand-frame transform against
// an independent numpy computation (tools/fixtures/fixtures_geometry.py). This file is compiled
// with -ffp-contract=fast (and -march=native where available) so that an unguarded a*b+c would be
// contracted into an FMA and the comparison would fail. (The fp16 world transform is immune to
// contraction by construction: every product of two binary16 values is exact in float, so a
// fused and an unfused multiply-add round identically; the hand frame is not, and the last test
// shows that an FMA version differs from numpy.)
#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "adapt3r/camera/depth.hpp"
#include "adapt3r/core/float16.hpp"
#include "adapt3r/geometry/deproject.hpp"
#include "adapt3r/geometry/detail/half_round.hpp"
#include "adapt3r/geometry/rigid_transform.hpp"
#include "geometry_fixture.hpp"

using namespace adapt3r;

namespace {
constexpr std::size_t kCams = 2, kH = 128, kW = 128, kCamRows = 32;

template <class Scalar>
std::vector<CameraSetup<Scalar>> fixture_cameras() {
  const auto K = test::fixture_tensor<float>("K");
  const auto E = test::fixture_tensor<float>("E");
  std::vector<CameraSetup<Scalar>> cams(kCams);
  for (std::size_t c = 0; c < kCams; ++c) {
    Scalar k[9], e[16];
    for (int i = 0; i < 9; ++i) k[i] = static_cast<Scalar>(K[9 * c + std::size_t(i)]);
    for (int i = 0; i < 16; ++i) e[i] = static_cast<Scalar>(E[16 * c + std::size_t(i)]);
    cams[c].intrinsics = Pinhole<Scalar>::from_matrix(k);
    cams[c].T_world_camera = RigidTransform<Scalar>::from_matrix(e);
  }
  return cams;
}

// Depth in metres decoded as the reference does on CPU (float32 division by 1000).
template <class Scalar>
std::vector<Scalar> fixture_depth() {
  const auto mm = test::fixture_tensor<std::uint16_t>("depth_mm");
  std::vector<Scalar> depth(mm.size());
  std::vector<std::uint8_t> valid(mm.size());
  REQUIRE(decode_depth<Scalar>(Span<const std::uint16_t>(mm.data(), mm.size()), Span<Scalar>(depth),
                               Span<std::uint8_t>(valid)) == Status::ok);
  return depth;
}

// The binary16 value nearest to x (ties to even), rounding once from double (going through
// float would round twice). Finite, in-range x only.
float nearest_half(double x) {
  const std::uint16_t h = float_to_half_bits(static_cast<float>(x));
  float best = half_bits_to_float(h);
  for (const int step : {-1, 1}) {
    // neighbours of h in value order (sign-magnitude encoding: step the magnitude)
    const int mag = (h & 0x7fff) + ((h & 0x8000) ? -step : step);
    if (mag < 0 || mag > 0x7bff) continue;
    const float cand = half_bits_to_float(static_cast<std::uint16_t>((h & 0x8000) | mag));
    const double dc = std::abs(double(cand) - x), db = std::abs(double(best) - x);
    if (dc < db || (dc == db && (float_to_half_bits(cand) & 1u) == 0)) best = cand;
  }
  return best;
}

template <class Scalar>
std::size_t count_half_mismatches(const std::vector<Scalar>& ours,
                                  const std::vector<std::uint16_t>& expected, std::size_t n) {
  std::size_t bad = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const float f = static_cast<float>(ours[i]);
    bad +=
        round_to_half(f) != f || float_to_half_bits(f) != expected[i];  // a half, and the right one
  }
  return bad;
}
}  // namespace

TEST_CASE_TEMPLATE("fp16: camera-frame and world points equal numpy float16 bit for bit", Scalar,
                   float, double) {
  const auto cams = fixture_cameras<Scalar>();
  const auto depth = fixture_depth<Scalar>();
  const Span<const CameraSetup<Scalar>> cam_span(cams.data(), cams.size());
  const Span<const Scalar> depth_span(depth.data(), depth.size());

  const auto cam16 = test::fixture_half_bits("cam16");  // rows 0..31 of each camera
  std::vector<Scalar> cam(kCams * kH * kW * 3);
  REQUIRE(deproject_to_camera(cam_span, kH, kW, depth_span, Span<Scalar>(cam),
                              DeprojectPrecision::reference_fp16) == Status::ok);
  std::vector<Scalar> cam_rows;
  for (std::size_t c = 0; c < kCams; ++c)
    cam_rows.insert(cam_rows.end(), cam.begin() + std::ptrdiff_t(c * kH * kW * 3),
                    cam.begin() + std::ptrdiff_t((c * kH + kCamRows) * kW * 3));
  REQUIRE(cam_rows.size() == cam16.size());
  CHECK(count_half_mismatches(cam_rows, cam16, cam16.size()) == 0);

  const auto world16 = test::fixture_half_bits("world16");
  std::vector<Scalar> world(kCams * kH * kW * 3);
  REQUIRE(deproject_to_world(cam_span, kH, kW, depth_span, Span<Scalar>(world),
                             DeprojectPrecision::reference_fp16) == Status::ok);
  REQUIRE(world.size() == world16.size());
  CHECK(count_half_mismatches(world, world16, world16.size()) == 0);

  // The same rule must not be "one exact rounding": count where they differ, as numpy did.
  std::size_t double_rounding = 0;
  for (std::size_t c = 0; c < kCams; ++c) {
    for (std::size_t px = 0; px < kH * kW; ++px) {
      const Scalar* p = &cam[(c * kH * kW + px) * 3];
      for (int i = 0; i < 3; ++i) {
        const auto& T = cams[c].T_world_camera;
        const double exact = double(p[0]) * double(round_to_half(float(T.R(i, 0)))) +
                             double(p[1]) * double(round_to_half(float(T.R(i, 1)))) +
                             double(p[2]) * double(round_to_half(float(T.R(i, 2)))) +
                             double(round_to_half(float(T.t(i))));
        const float single = nearest_half(exact);
        double_rounding +=
            single != static_cast<float>(world[(c * kH * kW + px) * 3 + std::size_t(i)]);
      }
    }
  }
  CHECK(static_cast<long>(double_rounding) ==
        test::fixture_meta_int("world16_double_rounding_differences"));
  const std::string scalar = sizeof(Scalar) == 4 ? "float" : "double";
  MESSAGE("fp16 reference path ("
          << scalar << "): " << world16.size() << " world values and " << cam16.size()
          << " camera-frame values compared bit for bit with numpy float16, 0 differ; "
          << double_rounding << " world values differ from a single exact rounding");
}

TEST_CASE("fp16: the resized fast path gives the same bits as the fixture at the kept pixels") {
  const auto cams = fixture_cameras<float>();
  const auto depth = fixture_depth<float>();
  const auto world16 = test::fixture_half_bits("world16");
  std::vector<float> small(kCams * 32 * 32 * 3);
  REQUIRE(deproject_to_world_resized(Span<const CameraSetup<float>>(cams.data(), cams.size()), kH,
                                     kW, Span<const float>(depth.data(), depth.size()), 32, 32,
                                     Span<float>(small), NearestRule::floor,
                                     DeprojectPrecision::reference_fp16) == Status::ok);
  std::size_t bad = 0;
  for (std::size_t c = 0; c < kCams; ++c)
    for (std::size_t i = 0; i < 32; ++i)
      for (std::size_t j = 0; j < 32; ++j)
        for (std::size_t d = 0; d < 3; ++d)
          bad += float_to_half_bits(small[((c * 32 + i) * 32 + j) * 3 + d]) !=
                 world16[((c * kH + 4 * i) * kW + 4 * j) * 3 + d];
  CHECK(bad == 0);
}

TEST_CASE(
    "hand frame: the pinned float order equals numpy's ((x*m0 + y*m1) + z*m2) + m3 bit for bit") {
  const auto T_m = test::fixture_tensor<float>("hand_T");
  const auto in = test::fixture_tensor<float>("hand_in");
  const auto expected = test::fixture_tensor<float>("hand_out");
  const auto T = RigidTransform<float>::from_matrix(T_m.data());
  std::vector<float> out(in.size());
  REQUIRE(transform_points(T, Span<const float>(in.data(), in.size()), Span<float>(out)) ==
          Status::ok);
  std::size_t bad = 0, bad_op = 0, fma_differ = 0;
  for (std::size_t i = 0; i < out.size(); ++i) bad += !test::same_bits(out[i], expected[i]);
  for (std::size_t k = 0; k < in.size() / 3; ++k) {
    const Eigen::Vector3f q = T * Eigen::Vector3f(in[3 * k], in[3 * k + 1], in[3 * k + 2]);
    for (int c = 0; c < 3; ++c) {
      bad_op += !test::same_bits(q(c), expected[3 * k + std::size_t(c)]);
      const float fused = std::fma(in[3 * k + 2], T.R(c, 2),
                                   std::fma(in[3 * k + 1], T.R(c, 1), in[3 * k] * T.R(c, 0))) +
                          T.t(c);
      fma_differ += !test::same_bits(fused, expected[3 * k + std::size_t(c)]);
    }
  }
  CHECK(bad == 0);
  CHECK(bad_op == 0);
  CHECK(fma_differ > 0);  // the comparison is sensitive to contraction
  MESSAGE("hand frame: " << out.size()
                         << " float values bit-equal to numpy; an FMA version differs in "
                         << fma_differ);
}

TEST_CASE(
    "fp16: the fast rounding equals core round_to_half at every exponent and rounding boundary") {
  // Every sign and exponent (including subnormal floats, inf and NaN) x the top 10 mantissa bits
  // x low-bit patterns at and around each binary16 rounding boundary (bit 12 is the half point
  // for normal halves; subnormal halves round at other bits, covered by the low patterns too).
  const std::uint32_t lows[] = {0x0000u, 0x0001u, 0x0fffu, 0x1000u, 0x1001u, 0x1fffu, 0x07ffu,
                                0x0800u, 0x0801u, 0x03ffu, 0x0400u, 0x0401u, 0x1555u, 0x0aaau};
  std::size_t compared = 0, bad = 0;
  for (std::uint32_t hi = 0; hi < (1u << 19); ++hi) {  // sign, 8 exponent bits, 10 mantissa bits
    for (const std::uint32_t lo : lows) {
      const std::uint32_t bits = (hi << 13) | lo;
      const float f = detail::bits_float(bits);
      bad +=
          detail::float_bits(detail::round_to_half_fast(f)) != detail::float_bits(round_to_half(f));
      ++compared;
    }
  }
  std::mt19937 rng(8u);
  for (int i = 0; i < 2000000; ++i) {
    const float f = detail::bits_float(static_cast<std::uint32_t>(rng()));
    bad +=
        detail::float_bits(detail::round_to_half_fast(f)) != detail::float_bits(round_to_half(f));
    ++compared;
  }
  CHECK(bad == 0);
  MESSAGE("fast binary16 rounding: " << compared << " floats compared with core round_to_half, "
                                     << bad << " differ");
}
