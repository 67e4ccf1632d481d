// SPDX-License-Identifier: MIT
// Tests for geometry/: SE(3) identities, deprojection of rendered surfaces, the nearest resize
// against PyTorch, crop strictness, masking, Fourier encoding.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "adapt3r/camera/depth.hpp"
#include "adapt3r/geometry/crop.hpp"
#include "adapt3r/geometry/deproject.hpp"
#include "adapt3r/geometry/fourier.hpp"
#include "adapt3r/geometry/resize.hpp"
#include "adapt3r/geometry/rigid_transform.hpp"
#include "geometry_fixture.hpp"
#include "geometry_test_support.hpp"

using namespace adapt3r;

namespace {
template <class Scalar>
constexpr double tol() {
  return sizeof(Scalar) == 4 ? 2e-5 : 1e-12;
}
template <class Scalar>
Span<const Scalar> cspan(const std::vector<Scalar>& v) {
  return Span<const Scalar>(v.data(), v.size());
}
}  // namespace

// ---- rigid transforms ----

TEST_CASE_TEMPLATE("rigid: T * T^-1 and T^-1 * T are the identity", Scalar, float, double) {
  std::mt19937 rng(1u);
  for (int trial = 0; trial < 50; ++trial) {
    CAPTURE(trial);
    const auto T = test::random_transform<Scalar>(rng, 2.0);
    const auto a = (T * T.inverse()).matrix();
    const auto b = (T.inverse() * T).matrix();
    CHECK((a - Eigen::Matrix<Scalar, 4, 4>::Identity()).cwiseAbs().maxCoeff() < tol<Scalar>() * 10);
    CHECK((b - Eigen::Matrix<Scalar, 4, 4>::Identity()).cwiseAbs().maxCoeff() < tol<Scalar>() * 10);
  }
}

TEST_CASE_TEMPLATE("rigid: composition is associative and (A B)^-1 = B^-1 A^-1", Scalar, float,
                   double) {
  std::mt19937 rng(2u);
  for (int trial = 0; trial < 50; ++trial) {
    CAPTURE(trial);
    const auto A = test::random_transform<Scalar>(rng), B = test::random_transform<Scalar>(rng),
               C = test::random_transform<Scalar>(rng);
    CHECK((((A * B) * C).matrix() - (A * (B * C)).matrix()).cwiseAbs().maxCoeff() <
          tol<Scalar>() * 10);
    CHECK(
        ((A * B).inverse().matrix() - (B.inverse() * A.inverse()).matrix()).cwiseAbs().maxCoeff() <
        tol<Scalar>() * 10);
    // p_a = T_a_b * p_b with T_a_c = T_a_b * T_b_c
    const Eigen::Matrix<Scalar, 3, 1> p(Scalar(0.3), Scalar(-1.2), Scalar(0.7));
    CHECK(((A * B) * p - A * (B * p)).cwiseAbs().maxCoeff() < tol<Scalar>() * 10);
    // the 4x4 matrix acts on homogeneous points like the transform
    const Eigen::Matrix<Scalar, 4, 1> ph(p.x(), p.y(), p.z(), Scalar(1));
    CHECK(((A.matrix() * ph).template head<3>() - A * p).cwiseAbs().maxCoeff() <
          tol<Scalar>() * 10);
  }
}

TEST_CASE_TEMPLATE("rigid: identity maps points exactly and from_matrix inverts matrix", Scalar,
                   float, double) {
  std::mt19937 rng(3u);
  const auto T = test::random_transform<Scalar>(rng);
  const Eigen::Matrix<Scalar, 4, 4, Eigen::RowMajor> m = T.matrix();
  const auto back = RigidTransform<Scalar>::from_matrix(m.data());
  CHECK(back.R == T.R);
  CHECK(back.t == T.t);
  const Eigen::Matrix<Scalar, 3, 1> p(Scalar(0.1), Scalar(0.2), Scalar(-0.3));
  CHECK(RigidTransform<Scalar>::identity() * p == p);
  CHECK(T.validate() == Status::ok);
}

TEST_CASE_TEMPLATE("rigid: validate rejects non-rigid and non-finite transforms", Scalar, float,
                   double) {
  RigidTransform<Scalar> T;
  T.R(0, 0) = Scalar(1.1);
  CHECK(T.validate() == Status::invalid_pose);
  T = RigidTransform<Scalar>::identity();
  T.R(0, 0) = T.R(1, 1) = Scalar(-1);
  T.R(2, 2) = Scalar(-1);  // a reflection: det = -1
  CHECK(T.validate() == Status::invalid_pose);
  T = RigidTransform<Scalar>::identity();
  T.t(1) = std::numeric_limits<Scalar>::quiet_NaN();
  CHECK(T.validate() == Status::invalid_pose);
}

TEST_CASE_TEMPLATE("rigid: transform_points equals operator* bit for bit, also in place", Scalar,
                   float, double) {
  std::mt19937 rng(4u);
  const auto T = test::random_transform<Scalar>(rng);
  std::uniform_real_distribution<double> u(-2, 2);
  std::vector<Scalar> p(300);
  for (auto& x : p) x = static_cast<Scalar>(u(rng));
  std::vector<Scalar> out(p.size());
  REQUIRE(transform_points(T, cspan(p), Span<Scalar>(out)) == Status::ok);
  for (std::size_t k = 0; k < 100; ++k) {
    const Eigen::Matrix<Scalar, 3, 1> q =
        T * Eigen::Matrix<Scalar, 3, 1>(p[3 * k], p[3 * k + 1], p[3 * k + 2]);
    CHECK(q.x() == out[3 * k]);
    CHECK(q.y() == out[3 * k + 1]);
    CHECK(q.z() == out[3 * k + 2]);
  }
  std::vector<Scalar> in_place = p;
  REQUIRE(transform_points(T, cspan(in_place), Span<Scalar>(in_place)) == Status::ok);
  CHECK(in_place == out);
  std::vector<Scalar> wrong(299);
  CHECK(transform_points(T, cspan(p), Span<Scalar>(wrong)) == Status::invalid_argument);
}

// ---- deprojection ----

TEST_CASE_TEMPLATE("deproject: a rendered plane and sphere deproject onto their surfaces", Scalar,
                   float, double) {
  const int H = 96, W = 128;
  for (const auto centre : {PixelCentre::integer_index, PixelCentre::half_offset}) {
    Pinhole<double> k;
    k.fx = 110;
    k.fy = 115;
    k.cx = 64;
    k.cy = 48;
    k.pixel_centre = centre;
    const auto T0 = test::look_at({1.2, -0.4, 1.1}, {0, 0, 0.05});
    const auto T1 = test::look_at({-0.3, 1.0, 0.9}, {0.1, 0, 0});
    const Eigen::Vector3d n(0, 0, 1);
    const Eigen::Vector3d sphere_c(0.05, 0.02, 0.12);
    const double sphere_r = 0.12;
    const auto plane = test::render_plane(k, T0, H, W, n, 0.0);
    const auto sphere = test::render_sphere(k, T1, H, W, sphere_c, sphere_r);
    std::vector<Scalar> depth(2 * H * W);
    for (std::size_t i = 0; i < plane.size(); ++i) {
      depth[i] = static_cast<Scalar>(plane[i]);
      depth[plane.size() + i] = static_cast<Scalar>(sphere[i]);
    }
    CameraSetup<Scalar> cams[2];
    for (int c = 0; c < 2; ++c) {
      cams[c].intrinsics.fx = Scalar(k.fx);
      cams[c].intrinsics.fy = Scalar(k.fy);
      cams[c].intrinsics.cx = Scalar(k.cx);
      cams[c].intrinsics.cy = Scalar(k.cy);
      cams[c].intrinsics.pixel_centre = centre;
      cams[c].T_world_camera = (c == 0 ? T0 : T1).cast<Scalar>();
    }
    std::vector<Scalar> world(2 * H * W * 3);
    REQUIRE(deproject_to_world(Span<const CameraSetup<Scalar>>(cams, 2), H, W, cspan(depth),
                               Span<Scalar>(world)) == Status::ok);
    double worst_plane = 0, worst_sphere = 0;
    std::size_t hits_plane = 0, hits_sphere = 0;
    for (std::size_t i = 0; i < plane.size(); ++i) {
      if (plane[i] > 0) {
        const Eigen::Vector3d p(world[3 * i], world[3 * i + 1], world[3 * i + 2]);
        worst_plane = std::max(worst_plane, std::abs(n.dot(p)) / plane[i]);
        ++hits_plane;
      }
      if (sphere[i] > 0) {
        const std::size_t j = plane.size() + i;  // camera 1 follows camera 0 (camera-major)
        const Eigen::Vector3d p(world[3 * j], world[3 * j + 1], world[3 * j + 2]);
        worst_sphere =
            std::max(worst_sphere, std::abs((p - sphere_c).norm() - sphere_r) / sphere[i]);
        ++hits_sphere;
      }
    }
    CAPTURE(static_cast<int>(centre));
    CHECK(hits_plane > std::size_t(H * W / 2));
    CHECK(hits_sphere > std::size_t(300));
    CHECK(worst_plane < 5 * tol<Scalar>());  // relative to depth
    CHECK(worst_sphere < 5 * tol<Scalar>());
  }
}

TEST_CASE_TEMPLATE("deproject: depth 0 lands on the camera centre and NaN never leaks", Scalar,
                   float, double) {
  std::mt19937 rng(5u);
  CameraSetup<Scalar> cam;
  cam.intrinsics.fx = cam.intrinsics.fy = Scalar(100);
  cam.intrinsics.cx = cam.intrinsics.cy = Scalar(2);
  cam.T_world_camera = test::random_transform<Scalar>(rng);
  std::vector<Scalar> depth = {0, 1, std::numeric_limits<Scalar>::quiet_NaN(),
                               std::numeric_limits<Scalar>::infinity()};
  std::vector<Scalar> world(12);
  CHECK(deproject_to_world(Span<const CameraSetup<Scalar>>(&cam, 1), 2, 2, cspan(depth),
                           Span<Scalar>(world)) == Status::non_finite_input);
  for (const std::size_t px : {std::size_t(0), std::size_t(2), std::size_t(3)}) {
    CHECK(world[3 * px] == cam.T_world_camera.t.x());
    CHECK(world[3 * px + 1] == cam.T_world_camera.t.y());
    CHECK(world[3 * px + 2] == cam.T_world_camera.t.z());
  }
  for (Scalar x : world) CHECK(std::isfinite(x));
}

TEST_CASE_TEMPLATE("deproject: invalid cameras and sizes are reported with zeroed outputs", Scalar,
                   float, double) {
  CameraSetup<Scalar> cam;
  cam.intrinsics.fx = Scalar(0);
  std::vector<Scalar> depth(4, Scalar(1)), world(12, Scalar(5));
  CHECK(deproject_to_world(Span<const CameraSetup<Scalar>>(&cam, 1), 2, 2, cspan(depth),
                           Span<Scalar>(world)) == Status::invalid_intrinsics);
  for (Scalar x : world) CHECK(x == Scalar(0));
  cam.intrinsics.fx = Scalar(1);
  cam.T_world_camera.t.x() = std::numeric_limits<Scalar>::infinity();
  CHECK(deproject_to_world(Span<const CameraSetup<Scalar>>(&cam, 1), 2, 2, cspan(depth),
                           Span<Scalar>(world)) == Status::invalid_pose);
  cam.T_world_camera.t.x() = 0;
  cam.lens.model = DistortionModel::brown_conrady;
  CHECK(deproject_to_world(Span<const CameraSetup<Scalar>>(&cam, 1), 2, 2, cspan(depth),
                           Span<Scalar>(world),
                           DeprojectPrecision::reference_fp16) == Status::invalid_argument);
  std::vector<Scalar> small(11);
  CHECK(deproject_to_world(Span<const CameraSetup<Scalar>>(&cam, 1), 2, 2, cspan(depth),
                           Span<Scalar>(small)) == Status::invalid_argument);
}

TEST_CASE_TEMPLATE("deproject: a distorted camera deprojects onto the rendered plane", Scalar,
                   float, double) {
  // Render through the lens: pixel -> undistorted ray (double) -> plane hit.
  const int H = 48, W = 64;
  Pinhole<double> k;
  k.fx = k.fy = 60;
  k.cx = 32;
  k.cy = 24;
  Distortion<double> lens;
  lens.model = DistortionModel::brown_conrady;
  lens.coeffs = {0.1, -0.2, 0.001, -0.0005, 0.05};
  const auto T = test::look_at({0.8, 0.1, 1.0}, {0, 0, 0});
  std::vector<Scalar> depth(H * W);
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const auto ray = deproject_pixel(k, lens, double(u), double(v), 1.0);  // z = 1
      const Eigen::Vector3d d = T.R * ray;
      depth[static_cast<std::size_t>(v * W + u)] = static_cast<Scalar>(-T.t.z() / d.z());
    }
  }
  CameraSetup<Scalar> cam;
  cam.intrinsics = Pinhole<Scalar>{Scalar(k.fx), Scalar(k.fy), Scalar(k.cx), Scalar(k.cy)};
  cam.lens.model = lens.model;
  for (std::size_t i = 0; i < 5; ++i) cam.lens.coeffs[i] = static_cast<Scalar>(lens.coeffs[i]);
  cam.T_world_camera = T.cast<Scalar>();
  std::vector<Scalar> world(H * W * 3);
  REQUIRE(deproject_to_world(Span<const CameraSetup<Scalar>>(&cam, 1), H, W, cspan(depth),
                             Span<Scalar>(world)) == Status::ok);
  double worst = 0;
  for (std::size_t i = 0; i < depth.size(); ++i)
    worst = std::max(worst, std::abs(double(world[3 * i + 2])));
  CHECK(worst < 10 * tol<Scalar>());
}

// ---- resize ----

TEST_CASE("resize: source indices equal PyTorch's F.interpolate for nearest and nearest-exact") {
  const std::string* pairs = test::geometry_fixture().metadata_value("resize_pairs");
  REQUIRE(pairs != nullptr);
  std::size_t compared = 0, start = 0;
  while (start < pairs->size()) {
    const std::size_t comma = std::min(pairs->find(',', start), pairs->size());
    const std::string pair = pairs->substr(start, comma - start);
    start = comma + 1;
    const std::size_t in = std::stoul(pair.substr(0, pair.find('_')));
    const std::size_t out = std::stoul(pair.substr(pair.find('_') + 1));
    for (const auto rule : {NearestRule::floor, NearestRule::centred}) {
      const std::string name =
          std::string("resize/") + (rule == NearestRule::floor ? "floor/" : "centred/") + pair;
      const auto expected = test::fixture_tensor<std::int64_t>(name.c_str());
      REQUIRE(expected.size() == out);
      for (std::size_t i = 0; i < out; ++i) {
        CAPTURE(name);
        CAPTURE(i);
        CHECK(nearest_source_index(i, in, out, rule) == static_cast<std::size_t>(expected[i]));
        ++compared;
      }
    }
  }
  MESSAGE("resize: " << compared << " source indices equal PyTorch 1.13's");
}

TEST_CASE_TEMPLATE("resize: 128 -> 32 picks the top-left pixel of each 4x4 block (centred: 4i + 2)",
                   Scalar, float, double) {
  const std::size_t n = 2, in = 128, out = 32;
  std::vector<Scalar> src(n * in * in * 3);
  for (std::size_t c = 0; c < n; ++c)
    for (std::size_t v = 0; v < in; ++v)
      for (std::size_t u = 0; u < in; ++u) {
        Scalar* p = &src[((c * in + v) * in + u) * 3];
        p[0] = Scalar(c);
        p[1] = Scalar(v);
        p[2] = Scalar(u);
      }
  std::vector<Scalar> dst(n * out * out * 3);
  for (const auto rule : {NearestRule::floor, NearestRule::centred}) {
    REQUIRE(resize_nearest(cspan(src), n, in, in, 3, Span<Scalar>(dst), out, out, rule) ==
            Status::ok);
    const std::size_t offset = rule == NearestRule::floor ? 0 : 2;
    for (std::size_t c = 0; c < n; ++c)
      for (std::size_t i = 0; i < out; ++i)
        for (std::size_t j = 0; j < out; ++j) {
          const Scalar* p = &dst[((c * out + i) * out + j) * 3];
          CHECK(p[0] == Scalar(c));
          CHECK(p[1] == Scalar(4 * i + offset));
          CHECK(p[2] == Scalar(4 * j + offset));
        }
  }
  std::vector<Scalar> wrong(10);
  CHECK(resize_nearest(cspan(src), n, in, in, 3, Span<Scalar>(wrong), out, out) ==
        Status::invalid_argument);
}

TEST_CASE_TEMPLATE(
    "resize: deprojecting only the kept pixels equals deproject then resize, bit for bit", Scalar,
    float, double) {
  std::mt19937 rng(6u);
  const std::size_t H = 128, W = 128, h = 32, w = 32;
  CameraSetup<Scalar> cams[2];
  for (auto& c : cams) {
    c.intrinsics = Pinhole<Scalar>{Scalar(154.5), Scalar(154.5), Scalar(64), Scalar(64)};
    c.T_world_camera = test::random_transform<Scalar>(rng);
  }
  std::uniform_real_distribution<double> d(0.2, 3.0);
  std::vector<Scalar> depth(2 * H * W);
  for (auto& x : depth) x = static_cast<Scalar>(d(rng));
  const Span<const CameraSetup<Scalar>> cam_span(cams, 2);
  for (const auto precision : {DeprojectPrecision::native, DeprojectPrecision::reference_fp16}) {
    for (const auto rule : {NearestRule::floor, NearestRule::centred}) {
      std::vector<Scalar> full(2 * H * W * 3), resized(2 * h * w * 3), direct(2 * h * w * 3);
      REQUIRE(deproject_to_world(cam_span, H, W, cspan(depth), Span<Scalar>(full), precision) ==
              Status::ok);
      REQUIRE(resize_nearest(cspan(full), 2, H, W, 3, Span<Scalar>(resized), h, w, rule) ==
              Status::ok);
      REQUIRE(deproject_to_world_resized(cam_span, H, W, cspan(depth), h, w, Span<Scalar>(direct),
                                         rule, precision) == Status::ok);
      CHECK(direct == resized);
    }
  }
}

// ---- crops ----

TEST_CASE_TEMPLATE("crop: points exactly on a box face are excluded, interior points kept", Scalar,
                   float, double) {
  Box3<Scalar> box;
  box.lo = {Scalar(-0.5), Scalar(-0.6), Scalar(0)};
  box.hi = {Scalar(0.5), Scalar(0.6), Scalar(2)};
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  const std::vector<Scalar> pts = {
      Scalar(0),
      Scalar(0),
      Scalar(1),  // inside
      Scalar(-0.5),
      Scalar(0),
      Scalar(1),  // on x = lo
      Scalar(0.5),
      Scalar(0),
      Scalar(1),  // on x = hi
      Scalar(0),
      Scalar(-0.6),
      Scalar(1),  // on y = lo
      Scalar(0),
      Scalar(0.6),
      Scalar(1),  // on y = hi
      Scalar(0),
      Scalar(0),
      Scalar(0),  // on z = lo (the camera centre at the origin)
      Scalar(0),
      Scalar(0),
      Scalar(2),  // on z = hi
      nan,
      Scalar(0),
      Scalar(1),  // NaN is never inside
      std::nextafter(Scalar(0.5), Scalar(0)),
      Scalar(0),
      Scalar(1),  // one ulp inside
  };
  std::vector<std::uint8_t> keep(9, 1);
  REQUIRE(crop_box(cspan(pts), box, Span<std::uint8_t>(keep)) == Status::ok);
  const std::vector<std::uint8_t> expected = {1, 0, 0, 0, 0, 0, 0, 0, 1};
  CHECK(keep == expected);
  std::vector<std::uint8_t> none(9, 0);
  CHECK(crop_box(cspan(pts), box, Span<std::uint8_t>(none)) == Status::all_points_masked);
}

TEST_CASE_TEMPLATE("crop: the hand box is tested in the hand frame, strictly", Scalar, float,
                   double) {
  RigidTransform<Scalar>
      T_hand_world;  // hand at world (1, 2, 3), axes aligned: p_hand = p_world - (1, 2, 3)
  T_hand_world.t = {Scalar(-1), Scalar(-2), Scalar(-3)};
  const auto box = default_hand_box<Scalar>();
  const std::vector<Scalar> pts = {Scalar(1), Scalar(2), Scalar(3.5),  // z_hand = 0.5: kept
                                   Scalar(1), Scalar(2), Scalar(3),    // z_hand = 0: on the face
                                   Scalar(1), Scalar(2), Scalar(2.5),  // behind the gripper
                                   Scalar(2), Scalar(2), Scalar(3.5),  // x_hand = 1: on the face
                                   Scalar(0), Scalar(0), Scalar(0)};   // far away
  std::vector<std::uint8_t> keep(5, 1);
  REQUIRE(crop_hand_box(cspan(pts), T_hand_world, box, Span<std::uint8_t>(keep)) == Status::ok);
  const std::vector<std::uint8_t> expected = {1, 0, 0, 0, 0};
  CHECK(keep == expected);
}

TEST_CASE_TEMPLATE("crop: masked points are multiplied by zero in place, or compacted in order",
                   Scalar, float, double) {
  std::vector<Scalar> pts = {Scalar(1),  Scalar(-2), Scalar(3),
                             Scalar(-4), Scalar(5),  Scalar(-6),
                             Scalar(7),  Scalar(8),  std::numeric_limits<Scalar>::infinity()};
  const std::vector<std::uint8_t> keep = {1, 0, 0};
  std::vector<Scalar> packed(pts.size(), Scalar(42));
  std::size_t count = 99;
  REQUIRE(compact_points(cspan(pts), Span<const std::uint8_t>(keep.data(), 3), Span<Scalar>(packed),
                         &count) == Status::ok);
  CHECK(count == 1);
  CHECK(packed[0] == Scalar(1));
  CHECK(packed[2] == Scalar(3));
  CHECK(packed[3] == Scalar(42));  // tail untouched
  REQUIRE(zero_masked(Span<Scalar>(pts), Span<const std::uint8_t>(keep.data(), 3)) == Status::ok);
  CHECK(pts[0] == Scalar(1));
  CHECK(pts[3] == Scalar(0));
  CHECK(std::signbit(pts[3]));  // -4 * 0 = -0, as the reference's points * mask
  CHECK(!std::signbit(pts[4]));
  CHECK(pts[8] == Scalar(0));  // inf * 0 would be NaN: written as 0
  CHECK(!std::isnan(pts[8]));
  const std::vector<std::uint8_t> none = {0, 0, 0};
  CHECK(compact_points(cspan(pts), Span<const std::uint8_t>(none.data(), 3), Span<Scalar>(packed),
                       &count) == Status::all_points_masked);
  CHECK(count == 0);
}

// ---- Fourier encoding ----

TEST_CASE_TEMPLATE(
    "fourier: reference layout is per axis [sin x L, cos x L] with frequencies 2^k, no pi", Scalar,
    float, double) {
  for (const int L : {1, 3, 10, 12}) {
    for (const auto variant : {FourierVariant::reference, FourierVariant::paper}) {
      const FourierEncoding enc{L, variant};
      const std::vector<Scalar> p = {Scalar(0.3), Scalar(-0.7), Scalar(0.05),
                                     Scalar(0.9), Scalar(0),    Scalar(-1)};
      std::vector<Scalar> out(2 * enc.output_dim());
      REQUIRE(fourier_encode(cspan(p), Span<Scalar>(out), enc) == Status::ok);
      double worst = 0;
      for (std::size_t k = 0; k < 2; ++k)
        for (std::size_t c = 0; c < 3; ++c)
          for (int f = 0; f < L; ++f) {
            // Oracle: the argument as the documented formula gives it in Scalar (exact for the
            // reference variant: a power-of-two scaling; for the paper variant (2^k * pi) and the
            // product are each rounded to Scalar), then sin/cos in long double.
            const Scalar freq = std::ldexp(Scalar(1), f);
            const Scalar pi = Scalar(3.14159265358979323846L);
            const Scalar arg = variant == FourierVariant::reference ? freq * p[3 * k + c]
                                                                    : (freq * pi) * p[3 * k + c];
            const long double a = static_cast<long double>(arg);
            const std::size_t base = k * enc.output_dim() + c * 2 * std::size_t(L) + std::size_t(f);
            worst = std::max(worst, double(std::abs(out[base] - static_cast<Scalar>(std::sin(a)))));
            worst = std::max(worst, double(std::abs(out[base + std::size_t(L)] -
                                                    static_cast<Scalar>(std::cos(a)))));
          }
      CAPTURE(L);
      CAPTURE(static_cast<int>(variant));
      CHECK(worst < 2 * std::numeric_limits<Scalar>::epsilon());
    }
  }
}

TEST_CASE("fourier: float encoding is within 2 ulp of PyTorch CPU's (hidden_dim 60)") {
  const auto p = test::fixture_tensor<float>("fourier_p");
  const auto ref = test::fixture_tensor<float>("fourier_ref");
  std::vector<float> out(ref.size());
  REQUIRE(fourier_encode(Span<const float>(p.data(), p.size()), Span<float>(out)) == Status::ok);
  double worst_ulp = 0;
  std::size_t exact = 0;
  for (std::size_t i = 0; i < out.size(); ++i) {
    const float spacing =
        std::max(std::abs(std::nextafter(ref[i], 2.0f) - ref[i]), 1.0f / (1 << 24));
    worst_ulp = std::max(worst_ulp, double(std::abs(out[i] - ref[i]) / spacing));
    exact += out[i] == ref[i];
  }
  CHECK(worst_ulp <= 2.0);
  MESSAGE("fourier: " << out.size() << " values, " << exact << " bit-equal to PyTorch, worst "
                      << worst_ulp << " ulp");
}

TEST_CASE_TEMPLATE(
    "fourier: non-finite coordinates give zeros and a status; bad sizes are rejected", Scalar,
    float, double) {
  const std::vector<Scalar> p = {Scalar(0.1), std::numeric_limits<Scalar>::quiet_NaN(),
                                 Scalar(0.2)};
  std::vector<Scalar> out(60, Scalar(9));
  CHECK(fourier_encode(cspan(p), Span<Scalar>(out)) == Status::non_finite_input);
  for (std::size_t i = 20; i < 40; ++i) CHECK(out[i] == Scalar(0));
  CHECK(out[0] == std::sin(Scalar(0.1)));
  std::vector<Scalar> small(59);
  CHECK(fourier_encode(cspan(p), Span<Scalar>(small)) == Status::invalid_argument);
  CHECK(fourier_encode(cspan(p), Span<Scalar>(out),
                       FourierEncoding{0, FourierVariant::reference}) == Status::invalid_argument);
  // 2^9 * max overflows to inf: never a NaN from sin(inf).
  const std::vector<Scalar> huge = {std::numeric_limits<Scalar>::max(), Scalar(0), Scalar(0)};
  CHECK(fourier_encode(cspan(huge), Span<Scalar>(out)) == Status::non_finite_input);
  for (Scalar x : out) CHECK(std::isfinite(x));
}

TEST_CASE("fourier: large arguments (L = 20, |p| = 1000) keep full accuracy") {
  const std::vector<float> p = {1000.0f, -3.5f, 0.25f};
  const FourierEncoding enc{20, FourierVariant::reference};  // arguments up to 2^19 * 1000
  std::vector<float> out(enc.output_dim());
  REQUIRE(fourier_encode(Span<const float>(p.data(), p.size()), Span<float>(out), enc) ==
          Status::ok);
  double worst = 0;
  for (std::size_t c = 0; c < 3; ++c)
    for (int f = 0; f < 20; ++f) {
      const long double a = std::ldexp(1.0L, f) * static_cast<long double>(p[c]);
      worst = std::max(
          worst, double(std::abs(out[c * 40 + std::size_t(f)] - static_cast<float>(std::sin(a)))));
      worst = std::max(worst, double(std::abs(out[c * 40 + 20 + std::size_t(f)] -
                                              static_cast<float>(std::cos(a)))));
    }
  CHECK(worst <= 2 * std::numeric_limits<float>::epsilon());
}
