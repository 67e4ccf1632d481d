// SPDX-License-Identifier: MIT
// Tests for camera/: pinhole conventions, distortion against librealsense's formulas, depth and
// colour decoding (every depth-policy case, both division modes).
#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "../geometry/geometry_fixture.hpp"
#include "adapt3r/camera/color.hpp"
#include "adapt3r/camera/depth.hpp"
#include "adapt3r/camera/distortion.hpp"
#include "adapt3r/camera/pinhole.hpp"

using namespace adapt3r;

namespace {

// ---- An independent oracle: librealsense rsutil's float formulas, rewritten for the test ----
struct RsIntrinsics {
  float ppx, ppy, fx, fy;
  int model;  // 0 none, 1 brown_conrady, 2 inverse_brown_conrady
  float coeffs[5];
};

void rs_project(float pixel[2], const RsIntrinsics& in, const float point[3]) {
  float x = point[0] / point[2], y = point[1] / point[2];
  const float* c = in.coeffs;
  if (in.model == 2) {
    const float r2 = x * x + y * y;
    const float f = 1 + c[0] * r2 + c[1] * r2 * r2 + c[4] * r2 * r2 * r2;
    x *= f;
    y *= f;
    const float dx = x + 2 * c[2] * x * y + c[3] * (r2 + 2 * x * x);
    const float dy = y + 2 * c[3] * x * y + c[2] * (r2 + 2 * y * y);
    x = dx;
    y = dy;
  } else if (in.model == 1) {
    const float r2 = x * x + y * y;
    const float f = 1 + c[0] * r2 + c[1] * r2 * r2 + c[4] * r2 * r2 * r2;
    const float dx = x * f + 2 * c[2] * x * y + c[3] * (r2 + 2 * x * x);
    const float dy = y * f + 2 * c[3] * x * y + c[2] * (r2 + 2 * y * y);
    x = dx;
    y = dy;
  }
  pixel[0] = x * in.fx + in.ppx;
  pixel[1] = y * in.fy + in.ppy;
}

void rs_deproject(float point[3], const RsIntrinsics& in, const float pixel[2], float depth) {
  float x = (pixel[0] - in.ppx) / in.fx;
  float y = (pixel[1] - in.ppy) / in.fy;
  const float xo = x, yo = y;
  const float* c = in.coeffs;
  if (in.model != 0) {
    for (int i = 0; i < 10; i++) {
      const float r2 = x * x + y * y;
      const float icdist = 1.0f / (1 + ((c[4] * r2 + c[1]) * r2 + c[0]) * r2);
      const float xq = in.model == 2 ? x / icdist : x;
      const float yq = in.model == 2 ? y / icdist : y;
      const float delta_x = 2 * c[2] * xq * yq + c[3] * (r2 + 2 * xq * xq);
      const float delta_y = 2 * c[3] * xq * yq + c[2] * (r2 + 2 * yq * yq);
      x = (xo - delta_x) * icdist;
      y = (yo - delta_y) * icdist;
    }
  }
  point[0] = depth * x;
  point[1] = depth * y;
  point[2] = depth;
}

// A D435-class colour stream (inverse Brown-Conrady in librealsense) and an OpenCV-calibrated
// RGB-D camera (Brown-Conrady): the coefficient magnitudes the 1e-4 px requirement is about.
constexpr float kCommonCoeffs[2][5] = {{0.18009f, -0.53418f, -0.00139f, 0.00012f, 0.47073f},
                                       {0.0905f, -0.2121f, 0.0011f, -0.0007f, 0.0957f}};
constexpr int kWidth = 1280, kHeight = 720;
constexpr float kFx = 904.17f, kFy = 905.16f, kCx = 643.72f, kCy = 357.82f;

template <class Scalar>
Distortion<Scalar> make_lens(DistortionModel model, const float* c) {
  Distortion<Scalar> d;
  d.model = model;
  for (int i = 0; i < 5; ++i) d.coeffs[static_cast<std::size_t>(i)] = static_cast<Scalar>(c[i]);
  return d;
}

template <class Scalar>
Pinhole<Scalar> make_pinhole() {
  const Scalar K[9] = {Scalar(kFx), 0, Scalar(kCx), 0, Scalar(kFy), Scalar(kCy), 0, 0, 1};
  return Pinhole<Scalar>::from_matrix(K);
}

// Largest |distort(undistort(pixel)) - pixel| over every 4th pixel of the image, in pixels.
template <class Scalar>
double max_round_trip_error_px(const Distortion<Scalar>& lens) {
  const Pinhole<Scalar> k = make_pinhole<Scalar>();
  double worst = 0;
  for (int v = 0; v < kHeight; v += 4) {
    for (int u = 0; u < kWidth; u += 4) {
      const auto p = deproject_pixel(k, lens, Scalar(u), Scalar(v), Scalar(2));
      const auto px = project_point(k, lens, p);
      worst = std::max(worst, std::hypot(double(px.x()) - u, double(px.y()) - v));
    }
  }
  return worst;
}

}  // namespace

TEST_CASE_TEMPLATE("pinhole: reads fx, fy, cx, cy from K as the reference does", Scalar, float,
                   double) {
  const Scalar K[9] = {Scalar(154.5), Scalar(7), Scalar(64), 0, Scalar(150.25),
                       Scalar(63),    0,         0,          1};
  const auto k = Pinhole<Scalar>::from_matrix(K);
  CHECK(k.fx == Scalar(154.5));
  CHECK(k.fy == Scalar(150.25));
  CHECK(k.cx == Scalar(64));
  CHECK(k.cy == Scalar(63));
  CHECK(k.validate() == Status::ok);
}

TEST_CASE_TEMPLATE("pinhole: invalid focal lengths and centres are reported", Scalar, float,
                   double) {
  Pinhole<Scalar> k;
  k.fx = 0;
  CHECK(k.validate() == Status::invalid_intrinsics);
  k.fx = -1;
  CHECK(k.validate() == Status::invalid_intrinsics);
  k.fx = std::numeric_limits<Scalar>::quiet_NaN();
  CHECK(k.validate() == Status::invalid_intrinsics);
  k.fx = 1;
  k.cy = std::numeric_limits<Scalar>::infinity();
  CHECK(k.validate() == Status::invalid_intrinsics);
}

TEST_CASE_TEMPLATE("pinhole: the pixel-centre option shifts coordinates by exactly half a pixel",
                   Scalar, float, double) {
  Pinhole<Scalar> k;
  k.fx = k.fy = Scalar(100);
  k.cx = k.cy = Scalar(64);
  CHECK(k.pixel_coordinate(64) == Scalar(64));
  const auto centre = k.deproject(k.pixel_coordinate(64), k.pixel_coordinate(64), Scalar(2));
  CHECK(centre.x() == Scalar(0));
  CHECK(centre.y() == Scalar(0));
  k.pixel_centre = PixelCentre::half_offset;
  CHECK(k.pixel_coordinate(64) == Scalar(64.5));
  const auto shifted = k.deproject(k.pixel_coordinate(64), k.pixel_coordinate(0), Scalar(2));
  CHECK(shifted.x() == Scalar(0.01));
  CHECK(shifted.y() == Scalar(((Scalar(0.5) - 64) * 2) / 100));
}

TEST_CASE_TEMPLATE("pinhole: project inverts deproject", Scalar, float, double) {
  Pinhole<Scalar> k;
  k.fx = Scalar(154.5);
  k.fy = Scalar(160);
  k.cx = Scalar(64);
  k.cy = Scalar(60);
  for (int v = 0; v < 128; v += 9) {
    for (int u = 0; u < 128; u += 7) {
      const auto p = k.deproject(Scalar(u), Scalar(v), Scalar(1.7));
      const auto px = k.project(p);
      CHECK(std::abs(px.x() - Scalar(u)) < Scalar(1e-4));
      CHECK(std::abs(px.y() - Scalar(v)) < Scalar(1e-4));
    }
  }
}

TEST_CASE("distortion: distort and undistort equal librealsense's rsutil formulas (float)") {
  const Pinhole<float> k = make_pinhole<float>();
  for (int m = 1; m <= 2; ++m) {
    for (const auto& c : kCommonCoeffs) {
      const DistortionModel model =
          m == 1 ? DistortionModel::brown_conrady : DistortionModel::inverse_brown_conrady;
      const Distortion<float> lens = make_lens<float>(model, c);
      RsIntrinsics rs{kCx, kCy, kFx, kFy, m, {c[0], c[1], c[2], c[3], c[4]}};
      double worst_project = 0, worst_deproject = 0;
      for (int v = 0; v < kHeight; v += 16) {
        for (int u = 0; u < kWidth; u += 16) {
          const float pixel[2] = {float(u), float(v)};
          float expected_point[3];
          rs_deproject(expected_point, rs, pixel, 1.5f);
          const auto p = deproject_pixel(k, lens, float(u), float(v), 1.5f);
          worst_deproject = std::max({worst_deproject, double(std::abs(p.x() - expected_point[0])),
                                      double(std::abs(p.y() - expected_point[1]))});
          float expected_pixel[2];
          rs_project(expected_pixel, rs, expected_point);
          const auto px = project_point(k, lens, p);
          worst_project = std::max({worst_project, double(std::abs(px.x() - expected_pixel[0])),
                                    double(std::abs(px.y() - expected_pixel[1]))});
        }
      }
      CAPTURE(m);
      // Same formulas; only the float rounding of reassociated terms (our radial factor is in
      // Horner form, rsutil's projection is not) may differ.
      CHECK(worst_deproject < 2e-6);  // metres at 1.5 m
      CHECK(worst_project < 3e-4);    // pixels: a few float ulps at 1280 px (1.2e-4)
      MESSAGE("vs rsutil, model " << m << ", k1 " << c[0] << ": deproject " << worst_deproject
                                  << " m, project " << worst_project << " px");
    }
  }
}

TEST_CASE_TEMPLATE(
    "distortion: round trip within 1e-4 px over the image for common RGB-D coefficients", Scalar,
    float, double) {
  for (const auto model :
       {DistortionModel::brown_conrady, DistortionModel::inverse_brown_conrady}) {
    for (const auto& c : kCommonCoeffs) {
      const double err = max_round_trip_error_px(make_lens<Scalar>(model, c));
      CAPTURE(static_cast<int>(model));
      CAPTURE(c[0]);
      // float: 1e-4 px is below one float ulp at x = 1280 (1.2e-4), so allow float's own spacing.
      CHECK(err < (sizeof(Scalar) == 4 ? 4e-4 : 1e-4));
      const std::string scalar = sizeof(Scalar) == 4 ? "float" : "double";
      MESSAGE("round trip max error (px), model " << static_cast<int>(model) << ", k1 " << c[0]
                                                  << ", " << scalar << ": " << err);
    }
  }
}

TEST_CASE(
    "distortion: ten iterations lose accuracy for strong barrel distortion (errors reported)") {
  // Larger magnitudes than RGB-D cameras, in double (float adds its own ~2e-4 px):
  // strong pincushion still converges; moderate barrel leaves ~1e-2 px at the corners; strong
  // barrel has no inverse at this image's corners (the radial factor folds), and the fixed-point
  // iteration diverges there, as librealsense's does.
  struct Case {
    float c[5];
    double lo, hi;  // the measured error must lie in [lo, hi)
  };
  const Case cases[3] = {{{0.50f, -0.90f, 0.003f, 0.002f, 0.60f}, 0.0, 1e-6},
                         {{-0.30f, 0.09f, 0.001f, -0.001f, -0.01f}, 1e-3, 0.1},
                         {{-0.45f, 0.25f, 0.0f, 0.0f, -0.08f}, 1.0, HUGE_VAL}};
  for (const auto& k : cases) {
    for (const auto model :
         {DistortionModel::brown_conrady, DistortionModel::inverse_brown_conrady}) {
      const double err = max_round_trip_error_px(make_lens<double>(model, k.c));
      MESSAGE("large coefficients k1 " << k.c[0] << " k2 " << k.c[1] << " k3 " << k.c[4]
                                       << ", model " << static_cast<int>(model)
                                       << ": max round-trip error " << err << " px");
      CHECK(err >= k.lo);
      CHECK(err < k.hi);
    }
  }
}

TEST_CASE_TEMPLATE("distortion: none is the identity and matches Pinhole::deproject exactly",
                   Scalar, float, double) {
  const Pinhole<Scalar> k = make_pinhole<Scalar>();
  const Distortion<Scalar> none;
  const auto a = deproject_pixel(k, none, Scalar(17), Scalar(300), Scalar(0.731));
  const auto b = k.deproject(Scalar(17), Scalar(300), Scalar(0.731));
  CHECK(a == b);
}

// ---- depth ----

TEST_CASE_TEMPLATE("depth: u16 millimetres convert by true division by 1000 by default", Scalar,
                   float, double) {
  const std::vector<std::uint16_t> raw = {0, 1, 999, 1000, 1234, 65535};
  std::vector<Scalar> depth(raw.size());
  std::vector<std::uint8_t> valid(raw.size());
  REQUIRE(decode_depth<Scalar>(Span<const std::uint16_t>(raw), Span<Scalar>(depth),
                               Span<std::uint8_t>(valid)) == Status::ok);
  for (std::size_t i = 0; i < raw.size(); ++i) {
    CHECK(depth[i] == Scalar(raw[i]) / Scalar(1000));
    CHECK(valid[i] == 1);  // reference policy: 0 mm is a point at the camera centre
  }
}

TEST_CASE("depth: CPU and GPU division match numpy/PyTorch for every u8 and probed u16 value") {
  const auto probe = test::fixture_tensor<std::uint16_t>("u16_probe");
  const auto cpu = test::fixture_tensor<float>("u16_cpu");
  const auto gpu = test::fixture_tensor<float>("u16_gpu");
  std::vector<float> ours(probe.size());
  DepthDecoding<float> opt;
  REQUIRE(decode_depth<float>(Span<const std::uint16_t>(probe), Span<float>(ours), {}, opt) ==
          Status::ok);
  std::size_t equal = 0;
  for (std::size_t i = 0; i < probe.size(); ++i) equal += test::same_bits(ours[i], cpu[i]);
  CHECK(equal == probe.size());
  opt.division = DivisionMode::reciprocal_product;
  REQUIRE(decode_depth<float>(Span<const std::uint16_t>(probe), Span<float>(ours), {}, opt) ==
          Status::ok);
  equal = 0;
  for (std::size_t i = 0; i < probe.size(); ++i) equal += test::same_bits(ours[i], gpu[i]);
  CHECK(equal == probe.size());

  // Over all 65 536 u16 values the two modes differ where numpy says (encoder.md: 38 850).
  std::vector<std::uint16_t> all(65536);
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<std::uint16_t>(i);
  std::vector<float> a(all.size()), b(all.size());
  REQUIRE(decode_depth<float>(Span<const std::uint16_t>(all), Span<float>(a), {},
                              DepthDecoding<float>{}) == Status::ok);
  REQUIRE(decode_depth<float>(Span<const std::uint16_t>(all), Span<float>(b), {}, opt) ==
          Status::ok);
  long differ = 0;
  for (std::size_t i = 0; i < all.size(); ++i) differ += a[i] != b[i];
  CHECK(differ == test::fixture_meta_int("u16_division_differences"));

  const auto u8_cpu = test::fixture_tensor<float>("u8_cpu");
  const auto u8_gpu = test::fixture_tensor<float>("u8_gpu");
  std::vector<std::uint8_t> bytes(256);
  for (std::size_t i = 0; i < 256; ++i) bytes[i] = static_cast<std::uint8_t>(i);
  std::vector<float> rgb_cpu(256), rgb_gpu(256);
  REQUIRE(decode_rgb<float>(Span<const std::uint8_t>(bytes), Span<float>(rgb_cpu)) == Status::ok);
  REQUIRE(decode_rgb<float>(Span<const std::uint8_t>(bytes), Span<float>(rgb_gpu),
                            DivisionMode::reciprocal_product) == Status::ok);
  long u8_differ = 0;
  for (std::size_t i = 0; i < 256; ++i) {
    CHECK(test::same_bits(rgb_cpu[i], u8_cpu[i]));
    CHECK(test::same_bits(rgb_gpu[i], u8_gpu[i]));
    u8_differ += rgb_cpu[i] != rgb_gpu[i];
  }
  CHECK(u8_differ == test::fixture_meta_int("u8_division_differences"));
  MESSAGE("division modes differ on " << differ << " of 65536 u16 values and " << u8_differ
                                      << " of 256 u8 values (numpy agrees)");
}

TEST_CASE_TEMPLATE("depth: reference policy keeps 0 and negatives, flags NaN and inf", Scalar,
                   float, double) {
  const float nan = std::numeric_limits<float>::quiet_NaN(),
              inf = std::numeric_limits<float>::infinity();
  const std::vector<float> raw = {0.0f, -0.5f, 0.8f, nan, inf, -inf, 100.0f};
  std::vector<Scalar> depth(raw.size());
  std::vector<std::uint8_t> valid(raw.size());
  REQUIRE(decode_depth<Scalar>(Span<const float>(raw), Span<Scalar>(depth),
                               Span<std::uint8_t>(valid)) == Status::ok);
  const std::vector<std::uint8_t> expected_valid = {1, 1, 1, 0, 0, 0, 1};
  CHECK(valid == expected_valid);
  CHECK(depth[0] == Scalar(0));
  CHECK(depth[1] == Scalar(-0.5));
  CHECK(depth[2] == Scalar(0.8f));
  for (std::size_t i = 3; i < 6; ++i) CHECK(depth[i] == Scalar(0));  // never NaN downstream
  CHECK(depth[6] == Scalar(100));
}

TEST_CASE_TEMPLATE("depth: flag_invalid flags 0, negatives, beyond max range and non-finite",
                   Scalar, float, double) {
  const float nan = std::numeric_limits<float>::quiet_NaN(),
              inf = std::numeric_limits<float>::infinity();
  const std::vector<float> raw = {0.0f, -0.5f, 0.8f, nan, inf, 3.0f, 3.5f, 1e-6f};
  std::vector<Scalar> depth(raw.size());
  std::vector<std::uint8_t> valid(raw.size());
  DepthDecoding<Scalar> opt;
  opt.policy = DepthPolicy::flag_invalid;
  opt.max_range_m = Scalar(3);
  REQUIRE(decode_depth<Scalar>(Span<const float>(raw), Span<Scalar>(depth),
                               Span<std::uint8_t>(valid), opt) == Status::ok);
  const std::vector<std::uint8_t> expected_valid = {0, 0, 1, 0, 0, 1, 0, 1};  // 3.0 == max is kept
  CHECK(valid == expected_valid);
  for (std::size_t i = 0; i < raw.size(); ++i) {
    CHECK(std::isfinite(depth[i]));
    if (!valid[i]) CHECK(depth[i] == Scalar(0));
  }
  // u16: 0 mm is the only invalid reading within range.
  const std::vector<std::uint16_t> mm = {0, 1, 2999, 3000, 3001};
  std::vector<Scalar> d16(mm.size());
  std::vector<std::uint8_t> v16(mm.size());
  REQUIRE(decode_depth<Scalar>(Span<const std::uint16_t>(mm), Span<Scalar>(d16),
                               Span<std::uint8_t>(v16), opt) == Status::ok);
  const std::vector<std::uint8_t> expected16 = {0, 1, 1, 1, 0};
  CHECK(v16 == expected16);
}

TEST_CASE_TEMPLATE("depth: float images in millimetres use float_units_per_metre", Scalar, float,
                   double) {
  const std::vector<float> raw = {1234.0f, 0.0f};
  std::vector<Scalar> depth(raw.size());
  DepthDecoding<Scalar> opt;
  opt.float_units_per_metre = Scalar(1000);
  REQUIRE(decode_depth<Scalar>(Span<const float>(raw), Span<Scalar>(depth), {}, opt) == Status::ok);
  CHECK(depth[0] == Scalar(1234) / Scalar(1000));
}

TEST_CASE_TEMPLATE("depth: an image with no valid reading and bad arguments are reported", Scalar,
                   float, double) {
  const std::vector<std::uint16_t> zeros(5, 0);
  std::vector<Scalar> depth(5, Scalar(7));
  std::vector<std::uint8_t> valid(5, 1);
  DepthDecoding<Scalar> opt;
  opt.policy = DepthPolicy::flag_invalid;
  CHECK(decode_depth<Scalar>(Span<const std::uint16_t>(zeros), Span<Scalar>(depth),
                             Span<std::uint8_t>(valid), opt) == Status::no_valid_depth);
  for (std::size_t i = 0; i < 5; ++i) {
    CHECK(depth[i] == Scalar(0));
    CHECK(valid[i] == 0);
  }
  std::vector<Scalar> short_out(4);
  CHECK(decode_depth<Scalar>(Span<const std::uint16_t>(zeros), Span<Scalar>(short_out), {}, opt) ==
        Status::invalid_argument);
  opt.u16_units_per_metre = Scalar(0);
  CHECK(decode_depth<Scalar>(Span<const std::uint16_t>(zeros), Span<Scalar>(depth), {}, opt) ==
        Status::invalid_argument);
}
