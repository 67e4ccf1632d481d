// SPDX-License-Identifier: MIT
// The per-frame geometry functions allocate nothing: checked two ways, with Eigen's malloc guard
// (EIGEN_RUNTIME_NO_MALLOC, tests are built without NDEBUG) and with a counting global
// operator new/delete replacement for this executable.
#include <doctest/doctest.h>

#include <cstdint>
#include <cstdlib>
#include <new>
#include <random>
#include <vector>

#include "adapt3r/camera/color.hpp"
#include "adapt3r/camera/depth.hpp"
#include "adapt3r/geometry/crop.hpp"
#include "adapt3r/geometry/deproject.hpp"
#include "adapt3r/geometry/fourier.hpp"
#include "adapt3r/geometry/resize.hpp"
#include "adapt3r/geometry/rigid_transform.hpp"

#include "support/allocation_counter.hpp"

using namespace adapt3r;

TEST_CASE_TEMPLATE("no allocation: one frame of decode, deproject, resize, crop, transform, encode",
                   Scalar, float, double) {
  constexpr std::size_t C = 2, H = 128, W = 128, h = 32, w = 32;
  std::mt19937 rng(7u);
  std::uniform_int_distribution<int> mm(0, 3000);
  std::vector<std::uint16_t> depth_mm(C * H * W);
  for (auto& d : depth_mm) d = static_cast<std::uint16_t>(mm(rng));
  std::vector<float> depth_f(depth_mm.begin(), depth_mm.end());
  std::vector<std::uint8_t> rgb(C * H * W * 3, 200), valid(C * H * W), valid32(C * h * w),
      keep(C * h * w);
  std::vector<Scalar> rgb_f(rgb.size()), depth_m(C * H * W), full(C * H * W * 3),
      pts(C * h * w * 3), pts2(C * h * w * 3), hand(C * h * w * 3), packed(C * h * w * 3),
      emb(C * h * w * 60);
  CameraSetup<Scalar> cams[C];
  for (auto& c : cams) {
    c.intrinsics = Pinhole<Scalar>{Scalar(154.5), Scalar(154.5), Scalar(64), Scalar(64)};
    c.T_world_camera.t = {Scalar(0), Scalar(0), Scalar(1)};
  }
  const Span<const CameraSetup<Scalar>> cam_span(cams, C);
  RigidTransform<Scalar> T_hand_world;
  T_hand_world.t = {Scalar(0.1), Scalar(0), Scalar(-0.5)};
  Box3<Scalar> world_box;
  world_box.lo = {Scalar(-0.5), Scalar(-0.6), Scalar(0)};
  world_box.hi = {Scalar(0.5), Scalar(0.6), Scalar(2)};
  const auto hand_box = default_hand_box<Scalar>();
  DepthDecoding<Scalar> opt;
  opt.policy = DepthPolicy::flag_invalid;
  std::size_t count = 0;
  const auto cs = [](const auto& v) {
    return Span<const typename std::decay_t<decltype(v)>::value_type>(v.data(), v.size());
  };

  int failures = 0;
  const auto ok = [&failures](Status s) {
    failures += (s != Status::ok && s != Status::non_finite_input);
  };
  const long news_before = adapt3r::test::allocation_count();
  Eigen::internal::set_is_malloc_allowed(false);
  for (int frame = 0; frame < 3; ++frame) {
    ok(decode_rgb<Scalar>(cs(rgb), Span<Scalar>(rgb_f)));
    ok(decode_depth<Scalar>(cs(depth_f), Span<Scalar>(depth_m), Span<std::uint8_t>(valid), opt));
    ok(decode_depth<Scalar>(cs(depth_mm), Span<Scalar>(depth_m), Span<std::uint8_t>(valid), opt));
    for (const auto precision : {DeprojectPrecision::native, DeprojectPrecision::reference_fp16}) {
      ok(deproject_to_world(cam_span, H, W, cs(depth_m), Span<Scalar>(full), precision));
      ok(deproject_to_camera(cam_span, H, W, cs(depth_m), Span<Scalar>(full), precision));
      ok(deproject_to_world_resized(cam_span, H, W, cs(depth_m), h, w, Span<Scalar>(pts2),
                                    NearestRule::floor, precision));
    }
    ok(resize_nearest(cs(full), C, H, W, 3, Span<Scalar>(pts), h, w));
    ok(resize_nearest(cs(valid), C, H, W, 1, Span<std::uint8_t>(valid32), h, w));
    keep = valid32;  // same size: no reallocation
    (void)crop_box(cs(pts), world_box, Span<std::uint8_t>(keep));
    (void)crop_hand_box(cs(pts), T_hand_world, hand_box, Span<std::uint8_t>(keep));
    (void)compact_points(cs(pts), cs(keep), Span<Scalar>(packed), &count);
    ok(zero_masked(Span<Scalar>(pts), cs(keep)));
    ok(transform_points(T_hand_world, cs(pts), Span<Scalar>(hand)));
    ok(fourier_encode(cs(hand), Span<Scalar>(emb)));
  }
  Eigen::internal::set_is_malloc_allowed(true);
  const long news = adapt3r::test::allocation_count() - news_before;
  CHECK(failures == 0);
  CHECK(news == 0);
}

TEST_CASE("no allocation: the counting operator new does count (the check can fail)") {
  const long before = adapt3r::test::allocation_count();
  std::vector<int>* volatile p =
      new std::vector<int>(3);  // volatile: the allocation cannot be elided
  delete p;
  CHECK(adapt3r::test::allocation_count() - before >= 1);
}
