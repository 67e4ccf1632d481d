// SPDX-License-Identifier: MIT
// Tests for camera/sensor_frame.hpp: the numpy reference's outputs on three RealSense-like cameras
// (tests/data/camera/sensor_frames.safetensors, tools/fixtures/sensor_frames.py), size and set-up
// errors, no allocation per frame, and properties that need no fixture (identity, block means,
// registration of coincident and translated cameras). Its own executable: it replaces the
// global operator new to count allocations.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include "adapt3r/camera/sensor_frame.hpp"

#include "nn/fixture.hpp"
#include "support/allocation_counter.hpp"

using namespace adapt3r;

namespace {

// ---- The fixture ----------------------------------------------------------------------------

const fixture::File& file() {
  static const fixture::File f("camera/sensor_frames.safetensors");
  return f;
}

template <class T>
std::vector<T> tensor(const std::string& name) {
  return file().get<T>(name);
}

long meta_int(const std::string& key) { return std::stol(file().meta(key)); }

// ---- The fixture's integer-defined frames (tools/fixtures/sensor_frames.py, bit for bit) -----

std::uint32_t hash32(std::size_t x, std::size_t y, std::int64_t seed) {
  std::uint32_t h = (static_cast<std::uint32_t>(x) * 0x9E3779B1u) ^
                    (static_cast<std::uint32_t>(y) * 0x85EBCA77u) ^
                    static_cast<std::uint32_t>(static_cast<std::uint64_t>(seed) * 0xC2B2AE3Du);
  h ^= h >> 15;
  h *= 0x2C1B3C6Du;
  h ^= h >> 12;
  h *= 0x297A2D39u;
  h ^= h >> 15;
  return h;
}

std::int64_t clamp_i64(std::int64_t v, std::int64_t lo, std::int64_t hi) {
  return std::min(std::max(v, lo), hi);
}

// p = [H, W, tile, seed, line_period]
std::vector<std::uint8_t> color_scene(const std::vector<std::int64_t>& p) {
  const std::size_t H = to_size(p[0]), W = to_size(p[1]);
  const std::int64_t tile = p[2], seed = p[3], period = p[4];
  std::vector<std::uint8_t> rgb(H * W * 3);
  for (std::size_t y = 0; y < H; ++y) {
    for (std::size_t x = 0; x < W; ++x) {
      const std::int64_t h = hash32(x, y, seed), X = static_cast<std::int64_t>(x),
                         Y = static_cast<std::int64_t>(y);
      const bool checker = ((X / tile + Y / tile) & 1) == 1;
      std::int64_t c[3] = {(checker ? 210 : 40) + (h & 63) - 32,
                           X * 255 / static_cast<std::int64_t>(W - 1) + ((h >> 8) & 31) - 16,
                           Y * 255 / static_cast<std::int64_t>(H - 1) + ((h >> 16) & 31) - 16};
      for (std::int64_t& v : c) {
        if (X % period == 0) v = 255;
        if (Y % period == 7) v = 0;
        rgb[(y * W + x) * 3 + to_size(&v - c)] = static_cast<std::uint8_t>(clamp_i64(v, 0, 255));
      }
    }
  }
  return rgb;
}

// p = [H W seed wall_num wall_den wall_ax wall_ay floor_row floor_num floor_k box_x0 box_y0
//      box_x1 box_y1 box_z box_slope shadow_w dropout_mod noise_amp z_max]
std::vector<std::int64_t> depth_units(const std::vector<std::int64_t>& p) {
  const std::size_t H = to_size(p[0]), W = to_size(p[1]);
  std::vector<std::int64_t> z(H * W);
  for (std::size_t y = 0; y < H; ++y) {
    for (std::size_t x = 0; x < W; ++x) {
      const std::int64_t X = static_cast<std::int64_t>(x), Y = static_cast<std::int64_t>(y);
      const std::int64_t h = hash32(x, y, p[2]);
      std::int64_t v = p[3] / (p[4] + p[5] * X + p[6] * Y);
      if (Y > p[7]) v = std::min(v, p[8] / std::max((Y - p[7]) * p[9], std::int64_t(1)));
      const bool box = X >= p[10] && X < p[12] && Y >= p[11] && Y < p[13];
      if (box) v = std::min(v, p[14] + (X - p[10]) * p[15] / 64);
      v += (h >> 8) % (2 * p[18] + 1) - p[18];
      const bool band = X >= p[10] - p[16] && X < p[10] && Y >= p[11] && Y < p[13];
      if (band || h % p[17] == 0 || v > p[19]) v = 0;
      z[y * W + x] = clamp_i64(v, 0, 65535);
    }
  }
  return z;
}

// f = [units, seed2, nan_mod, neg_mod, inf_mod]
std::vector<float> depth_f32_scene(const std::vector<std::int64_t>& p,
                                   const std::vector<std::int64_t>& f) {
  const std::vector<std::int64_t> z = depth_units(p);
  const std::size_t W = to_size(p[1]);
  std::vector<float> m(z.size());
  for (std::size_t i = 0; i < z.size(); ++i) {
    const std::int64_t h = hash32(i % W, i / W, f[1]);
    const float v = static_cast<float>(z[i]) / static_cast<float>(f[0]);
    m[i] = h % f[2] == 1   ? std::numeric_limits<float>::quiet_NaN()
           : h % f[3] == 2 ? -v
           : h % f[4] == 3 ? std::numeric_limits<float>::infinity()
                           : v;
  }
  return m;
}

// [sum, sum of v * (i % 1009 + 1)] as the generator computes them (float: bit patterns).
template <class T>
std::vector<std::int64_t> checksum(const std::vector<T>& v) {
  std::int64_t s = 0, w = 0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    std::int64_t x;
    if constexpr (std::is_same_v<T, float>) {
      std::uint32_t bits;
      std::memcpy(&bits, &v[i], 4);
      x = bits;
    } else {
      x = static_cast<std::int64_t>(v[i]);
    }
    s += x;
    w += x * static_cast<std::int64_t>(i % 1009 + 1);
  }
  return {s, w};
}

std::vector<std::int64_t> first_two(const std::vector<std::int64_t>& v, std::size_t at) {
  return {v.at(at), v.at(at + 1)};
}

template <class Scalar>
Distortion<Scalar> lens_of(std::int64_t rs2_code, const std::vector<float>& c) {
  Distortion<Scalar> d;
  REQUIRE(distortion_model_from_rs2(static_cast<std::int32_t>(rs2_code), d.model));
  for (std::size_t i = 0; i < 5; ++i) d.coeffs[i] = static_cast<Scalar>(c[i]);
  return d;
}

template <class Scalar>
Pinhole<Scalar> pinhole_of(const std::vector<float>& K) {
  Scalar k[9];
  for (std::size_t i = 0; i < 9; ++i) k[i] = static_cast<Scalar>(K[i]);
  return Pinhole<Scalar>::from_matrix(k);
}

// One fixture camera: its set-up and frames.
template <class Scalar>
struct FixtureCamera {
  SensorCameraConfig<Scalar> cfg;
  std::vector<std::uint8_t> rgb;
  std::vector<std::uint16_t> depth_u16;
  std::vector<float> depth_f32;

  SensorFrame frame() const { return {rgb, depth_u16, depth_f32}; }
};

template <class Scalar>
FixtureCamera<Scalar> fixture_camera(const std::string& cam) {
  const std::vector<std::int64_t> c = tensor<std::int64_t>(cam + "/config");
  REQUIRE(c.size() == 12);
  FixtureCamera<Scalar> f;
  SensorCameraConfig<Scalar>& cfg = f.cfg;
  cfg.color.height = to_size(c[0]);
  cfg.color.width = to_size(c[1]);
  cfg.depth.height = to_size(c[2]);
  cfg.depth.width = to_size(c[3]);
  cfg.out_height = to_size(c[4]);
  cfg.out_width = to_size(c[5]);
  cfg.depth_aligned = c[6] != 0;
  cfg.depth_format = c[7] != 0 ? DepthFormat::f32_metres : DepthFormat::u16_millimetres;
  cfg.fit = c[8] != 0 ? FitMode::center_crop : FitMode::stretch;
  cfg.color_resize = c[9] != 0 ? ColorResize::bilinear : ColorResize::area;
  cfg.color.intrinsics = pinhole_of<Scalar>(tensor<float>(cam + "/K_color"));
  cfg.color.lens = lens_of<Scalar>(c[10], tensor<float>(cam + "/lens_color"));
  cfg.depth.intrinsics = pinhole_of<Scalar>(tensor<float>(cam + "/K_depth"));
  cfg.depth.lens = lens_of<Scalar>(c[11], tensor<float>(cam + "/lens_depth"));
  cfg.depth_units_per_metre =
      static_cast<Scalar>(tensor<float>(cam + "/depth_units_per_metre").at(0));
  if (!cfg.depth_aligned) {
    const std::vector<float> T = tensor<float>(cam + "/T_color_depth");
    Scalar m[16];
    for (std::size_t i = 0; i < 16; ++i) m[i] = static_cast<Scalar>(T[i]);
    cfg.T_color_depth = RigidTransform<Scalar>::from_matrix(m);
  }
  f.rgb = color_scene(tensor<std::int64_t>(cam + "/color_scene"));
  const std::vector<std::int64_t> dp = tensor<std::int64_t>(cam + "/depth_scene");
  const std::vector<std::int64_t> sums = tensor<std::int64_t>(cam + "/checksums");
  CHECK_MESSAGE(checksum(f.rgb) == first_two(sums, 0),
                cam << ": the rebuilt colour frame differs from the generator's");
  if (cfg.depth_format == DepthFormat::f32_metres) {
    f.depth_f32 = depth_f32_scene(dp, tensor<std::int64_t>(cam + "/depth_f32_scene"));
    CHECK_MESSAGE(checksum(f.depth_f32) == first_two(sums, 2),
                  cam << ": the rebuilt depth frame differs from the generator's");
  } else {
    for (const std::int64_t v : depth_units(dp))
      f.depth_u16.push_back(static_cast<std::uint16_t>(v));
    CHECK_MESSAGE(checksum(f.depth_u16) == first_two(sums, 2),
                  cam << ": the rebuilt depth frame differs from the generator's");
  }
  return f;
}

template <class Scalar>
std::string tag() {
  return std::is_same_v<Scalar, float> ? "f32" : "f64";
}

// Depth comparison: readings present in one and not the other, and the largest difference where
// both have one (with the count beyond `tol`).
struct DepthDiff {
  std::size_t mask_mismatch = 0, beyond_tol = 0, both = 0;
  double max_abs = 0;
};
template <class A, class B>
DepthDiff compare_depth(const A* got, const B* want, std::size_t n, double tol) {
  DepthDiff d;
  for (std::size_t i = 0; i < n; ++i) {
    const bool g = got[i] > 0, w = want[i] > 0;
    if (g != w) ++d.mask_mismatch;
    if (!g || !w) continue;
    ++d.both;
    const double e = std::abs(static_cast<double>(got[i]) - static_cast<double>(want[i]));
    d.max_abs = std::max(d.max_abs, e);
    if (e > tol * static_cast<double>(want[i])) ++d.beyond_tol;
  }
  return d;
}

}  // namespace

// Boundary cases allowed in the registration: 0.1 % of pixels may hold another surface's or no
// reading (a rounding of floor(p + 0.5) flipped by the last bit of a projection that another
// compiler contracts or evaluates in another order); the reported counts are 0 on x86-64.
constexpr double kBoundaryShare = 1e-3;

TEST_CASE_TEMPLATE("sensor_frame: three RealSense-like cameras equal the numpy reference", Scalar,
                   float, double) {
  // Relative depth tolerance where both have a reading: a few ulps of Scalar.
  const double tol = std::is_same_v<Scalar, float> ? 1e-6 : 1e-13;
  for (const std::string cam : {"a", "b", "c"}) {
    CAPTURE(cam);
    FixtureCamera<Scalar> f = fixture_camera<Scalar>(cam);
    auto made = SensorCamera<Scalar>::create(f.cfg);
    REQUIRE_MESSAGE(made.ok(), (made.ok() ? "" : made.error().what()));
    SensorCamera<Scalar> sc = std::move(made).value();
    const std::size_t H = f.cfg.out_height, W = f.cfg.out_width;
    std::vector<std::uint8_t> rgb(H * W * 3);
    std::vector<float> depth(H * W);
    CHECK(sc.prepare(f.frame(), rgb, depth) == Status::ok);

    const std::string p = cam + "/" + tag<Scalar>() + "/";
    const std::vector<std::uint8_t> want_rgb = tensor<std::uint8_t>(p + "rgb");
    std::size_t rgb_diff = 0;
    int rgb_max = 0;
    for (std::size_t i = 0; i < rgb.size(); ++i) {
      const int e = std::abs(int(rgb[i]) - int(want_rgb[i]));
      rgb_diff += e != 0 ? 1u : 0u;
      rgb_max = std::max(rgb_max, e);
    }
    // Exact but for rounding ties a last-bit difference could flip (the fixture counts them).
    CHECK(rgb_max <= 1);
    CHECK(static_cast<long>(rgb_diff) <= meta_int(p + "rgb_ties"));

    const std::vector<Scalar> want_K = tensor<Scalar>(p + "K");
    const Pinhole<Scalar>& K = sc.intrinsics();
    const double K_err =
        std::max({std::abs(double(K.fx - want_K[0])), std::abs(double(K.cx - want_K[2])),
                  std::abs(double(K.fy - want_K[4])), std::abs(double(K.cy - want_K[5]))});
    CHECK(K.fx == want_K[0]);
    CHECK(K.cx == want_K[2]);
    CHECK(K.fy == want_K[4]);
    CHECK(K.cy == want_K[5]);
    for (std::size_t i = 0; i < 5; ++i) CHECK(sc.lens().coeffs[i] == f.cfg.color.lens.coeffs[i]);

    const std::vector<float> want_depth = tensor<float>(p + "depth_m");
    const DepthDiff dd = compare_depth(depth.data(), want_depth.data(), depth.size(), tol);
    CHECK(double(dd.mask_mismatch) <= kBoundaryShare * double(depth.size()));
    CHECK(double(dd.beyond_tol) <= kBoundaryShare * double(depth.size()));
    for (const float v : depth) REQUIRE(std::isfinite(v));

    std::string reg_report = "aligned";
    if (!f.cfg.depth_aligned) {
      const std::vector<std::int64_t> rows = tensor<std::int64_t>(cam + "/registered_rows");
      const std::vector<Scalar> want_reg = tensor<Scalar>(p + "registered");
      const std::size_t Wc = f.cfg.color.width, first = to_size(rows[0]), count = to_size(rows[1]);
      REQUIRE(want_reg.size() == count * Wc);
      const Span<const Scalar> reg = sc.registered_depth();
      REQUIRE(reg.size() == Wc * f.cfg.color.height);
      const DepthDiff rd =
          compare_depth(reg.data() + first * Wc, want_reg.data(), want_reg.size(), tol);
      CHECK(double(rd.mask_mismatch) <= kBoundaryShare * double(want_reg.size()));
      CHECK(double(rd.beyond_tol) <= kBoundaryShare * double(want_reg.size()));
      reg_report = "registered rows " + std::to_string(first) + "+" + std::to_string(count) +
                   ": mask mismatches " + std::to_string(rd.mask_mismatch) + " of " +
                   std::to_string(want_reg.size()) + ", max |dz| " + exact_text(rd.max_abs) +
                   " m over " + std::to_string(rd.both) + ", beyond tol " +
                   std::to_string(rd.beyond_tol);
    }
    MESSAGE(cam << " " << tag<Scalar>() << ": rgb " << rgb_diff << " of " << rgb.size()
                << " values differ (max " << rgb_max << ", ties " << meta_int(p + "rgb_ties")
                << "); K max |err| " << K_err << "; depth mask mismatches " << dd.mask_mismatch
                << " of " << depth.size() << ", max |dz| " << dd.max_abs << " m over " << dd.both
                << ", beyond tol " << dd.beyond_tol << "; " << reg_report);
  }
}

TEST_CASE_TEMPLATE("sensor_frame: a frame of another size is invalid_argument with zeroed outputs",
                   Scalar, float, double) {
  FixtureCamera<Scalar> f = fixture_camera<Scalar>("a");  // set up for 848x480 depth
  SensorCamera<Scalar> sc = SensorCamera<Scalar>::create(f.cfg).value();
  const std::size_t H = f.cfg.out_height, W = f.cfg.out_width;
  std::vector<std::uint8_t> rgb(H * W * 3);
  std::vector<float> depth(H * W);
  const auto zeroed = [&] {
    return std::all_of(rgb.begin(), rgb.end(), [](std::uint8_t v) { return v == 0; }) &&
           std::all_of(depth.begin(), depth.end(), [](float v) { return v == 0.0f; });
  };
  const auto dirty = [&] {
    std::fill(rgb.begin(), rgb.end(), std::uint8_t(7));
    std::fill(depth.begin(), depth.end(), 1.5f);
  };
  std::vector<std::uint16_t> depth_720p(1280 * 720, 1000);
  dirty();
  CHECK(sc.prepare({f.rgb, depth_720p, {}}, rgb, depth) == Status::invalid_argument);
  CHECK(zeroed());
  dirty();
  const std::vector<std::uint8_t> rgb_small(320 * 240 * 3, 100);
  CHECK(sc.prepare({rgb_small, f.depth_u16, {}}, rgb, depth) == Status::invalid_argument);
  CHECK(zeroed());
  dirty();
  const std::vector<float> as_f32(f.depth_u16.begin(), f.depth_u16.end());
  CHECK(sc.prepare({f.rgb, {}, as_f32}, rgb, depth) == Status::invalid_argument);  // u16 set up
  CHECK(zeroed());
  std::vector<float> depth_short(H * W - 1, 1.5f);
  dirty();
  CHECK(sc.prepare(f.frame(), rgb, depth_short) == Status::invalid_argument);
  CHECK(std::all_of(rgb.begin(), rgb.end(), [](std::uint8_t v) { return v == 0; }));
  CHECK(std::all_of(depth_short.begin(), depth_short.end(), [](float v) { return v == 0.0f; }));
  // The same helper then takes a right frame.
  CHECK(sc.prepare(f.frame(), rgb, depth) == Status::ok);
}

TEST_CASE_TEMPLATE("sensor_frame: no depth reading left is no_valid_depth, colour still written",
                   Scalar, float, double) {
  for (const std::string cam : {"a", "b"}) {
    FixtureCamera<Scalar> f = fixture_camera<Scalar>(cam);
    std::fill(f.depth_u16.begin(), f.depth_u16.end(), std::uint16_t(0));
    SensorCamera<Scalar> sc = SensorCamera<Scalar>::create(f.cfg).value();
    std::vector<std::uint8_t> rgb(f.cfg.out_height * f.cfg.out_width * 3);
    std::vector<float> depth(f.cfg.out_height * f.cfg.out_width, 1.5f);
    CHECK(sc.prepare(f.frame(), rgb, depth) == Status::no_valid_depth);
    CHECK(std::all_of(depth.begin(), depth.end(), [](float v) { return v == 0.0f; }));
    CHECK(rgb == tensor<std::uint8_t>(cam + "/" + tag<Scalar>() + "/rgb"));
  }
}

namespace {
template <class Scalar>
std::string setup_error(const SensorCameraConfig<Scalar>& cfg) {
  auto r = SensorCamera<Scalar>::create(cfg);
  if (r.ok()) return "created";
  CHECK(r.error().code == ErrorCode::invalid_argument);
  return r.error().message;
}
bool has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}
}  // namespace

TEST_CASE_TEMPLATE("sensor_frame: set-up errors name the field with expected and actual values",
                   Scalar, float, double) {
  const SensorCameraConfig<Scalar> good = fixture_camera<Scalar>("a").cfg;
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  CHECK(setup_error(good) == "created");
  {
    auto c = good;
    c.depth_aligned = true;
    CHECK(setup_error(c) ==
          "sensor_frame: depth size 848x480 must equal colour size 640x480 when "
          "depth is aligned");
  }
  {
    auto c = good;
    c.T_color_depth.reset();
    CHECK(has(setup_error(c), "T_color_depth is required when depth is not aligned"));
    c.depth_aligned = true;
    c.depth.width = 640;
    CHECK(setup_error(c) == "created");  // aligned needs no T
  }
  {
    auto c = good;
    c.T_color_depth->R(0, 0) *= Scalar(1.01);
    CHECK(has(setup_error(c), "T_color_depth must be a rigid transform"));
    c = good;
    c.T_color_depth->t(2) = nan;
    CHECK(has(setup_error(c), "non-finite translation"));
  }
  {
    auto c = good;
    c.color.width = 0;
    CHECK(has(setup_error(c), "colour size 0x480 must be positive"));
    c = good;
    c.out_height = 0;
    CHECK(has(setup_error(c), "output size 128x0 must be positive"));
    c = good;
    c.depth.height = 40000;
    CHECK(has(setup_error(c), "depth size 848x40000 must be positive and at most 32768"));
  }
  {
    auto c = good;
    c.color.intrinsics.fx = nan;
    CHECK(has(setup_error(c), "color.intrinsics: fx, fy must be finite and > 0"));
    CHECK(has(setup_error(c), "fx=nan"));
    c = good;
    c.depth.intrinsics.fy = Scalar(-421);
    CHECK(has(setup_error(c), "depth.intrinsics: fx, fy must be finite and > 0"));
    CHECK(has(setup_error(c), "fy=-421"));
    c = good;
    c.color.intrinsics.pixel_centre = PixelCentre::half_offset;
    CHECK(has(setup_error(c), "color.intrinsics.pixel_centre must be integer_index"));
  }
  {
    auto c = good;
    c.color.lens.coeffs[1] = std::numeric_limits<Scalar>::infinity();
    CHECK(has(setup_error(c), "color.lens: coefficient k2 must be finite, got inf"));
    c = good;
    c.depth.lens.coeffs[4] = nan;
    CHECK(has(setup_error(c), "depth.lens: coefficient k3 must be finite, got nan"));
  }
  {
    auto c = good;
    c.depth_units_per_metre = Scalar(0);
    CHECK(has(setup_error(c), "depth_units_per_metre must be finite and > 0"));
    c.depth_format = DepthFormat::f32_metres;  // unused for float metres
    CHECK(setup_error(c) == "created");
  }
  {
    auto c = good;
    c.fit = FitMode::center_crop;
    c.out_height = 1000;
    c.out_width = 1;
    CHECK(has(setup_error(c),
              "center_crop: colour 640x480 has no whole-pixel window of the "
              "output's aspect ratio 1x1000 (it rounds to 0x480)"));
  }
}

TEST_CASE_TEMPLATE("sensor_frame: prepare allocates nothing", Scalar, float, double) {
  for (const std::string cam : {"a", "b", "c"}) {
    CAPTURE(cam);
    FixtureCamera<Scalar> f = fixture_camera<Scalar>(cam);
    for (const ColorResize mode : {ColorResize::area, ColorResize::bilinear}) {
      f.cfg.color_resize = mode;
      SensorCamera<Scalar> sc = SensorCamera<Scalar>::create(f.cfg).value();
      std::vector<std::uint8_t> rgb(f.cfg.out_height * f.cfg.out_width * 3);
      std::vector<float> depth(f.cfg.out_height * f.cfg.out_width);
      const SensorFrame frame = f.frame();
      Status s = Status::invalid_argument;
      CHECK(test::allocations_during([&] { s = sc.prepare(frame, rgb, depth); }) == 0);
      CHECK(s == Status::ok);
      CHECK(test::allocations_during([&] { s = sc.prepare({}, rgb, depth); }) == 0);
      CHECK(s == Status::invalid_argument);
    }
  }
}

// ---- Properties that hold without the fixture ----------------------------------------------

namespace {
template <class Scalar>
SensorCameraConfig<Scalar> aligned_config(std::size_t H, std::size_t W, std::size_t out_h,
                                          std::size_t out_w) {
  SensorCameraConfig<Scalar> c;
  c.color.height = c.depth.height = H;
  c.color.width = c.depth.width = W;
  c.color.intrinsics = Pinhole<Scalar>{Scalar(301.25), Scalar(300.5), Scalar(161.3), Scalar(118.7),
                                       PixelCentre::integer_index};
  c.color.lens.model = DistortionModel::inverse_brown_conrady;
  c.color.lens.coeffs = {Scalar(-0.05), Scalar(0.06), Scalar(0.001), Scalar(-0.001), Scalar(-0.02)};
  c.depth_aligned = true;
  c.out_height = out_h;
  c.out_width = out_w;
  return c;
}

std::vector<std::uint8_t> noise_rgb(std::size_t n, std::int64_t seed) {
  std::vector<std::uint8_t> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<std::uint8_t>(hash32(i, 0, seed) & 255u);
  return v;
}
}  // namespace

TEST_CASE_TEMPLATE("sensor_frame: same-size aligned input is returned as is, K unchanged", Scalar,
                   float, double) {
  const std::size_t H = 48, W = 64;
  const std::vector<std::uint8_t> rgb = noise_rgb(H * W * 3, 5);
  std::vector<std::uint16_t> raw(H * W);
  for (std::size_t i = 0; i < raw.size(); ++i)
    raw[i] = static_cast<std::uint16_t>(i % 7 == 0 ? 0 : 300 + hash32(i, 1, 6) % 9000);
  for (const ColorResize mode : {ColorResize::area, ColorResize::bilinear}) {
    for (const FitMode fit : {FitMode::stretch, FitMode::center_crop}) {
      auto cfg = aligned_config<Scalar>(H, W, H, W);
      cfg.color_resize = mode;
      cfg.fit = fit;
      cfg.depth_units_per_metre = Scalar(10000);
      SensorCamera<Scalar> sc = SensorCamera<Scalar>::create(cfg).value();
      std::vector<std::uint8_t> out(H * W * 3);
      std::vector<float> depth(H * W);
      CHECK(sc.prepare({rgb, raw, {}}, out, depth) == Status::ok);
      CHECK(out == rgb);
      for (std::size_t i = 0; i < raw.size(); ++i)
        CHECK(depth[i] == static_cast<float>(static_cast<Scalar>(raw[i]) / Scalar(10000)));
      const Pinhole<Scalar>& K = sc.intrinsics();
      CHECK(K.fx == cfg.color.intrinsics.fx);
      CHECK(K.fy == cfg.color.intrinsics.fy);
      CHECK(K.cx == cfg.color.intrinsics.cx);
      CHECK(K.cy == cfg.color.intrinsics.cy);
      CHECK(sc.lens().model == cfg.color.lens.model);
      CHECK(sc.lens().coeffs == cfg.color.lens.coeffs);
      CHECK(sc.registered_depth().empty());
    }
  }
}

TEST_CASE_TEMPLATE("sensor_frame: an integer-factor area resize is the rounded block mean", Scalar,
                   float, double) {
  const std::size_t H = 48, W = 64, f = 4, h = H / f, w = W / f;
  const std::vector<std::uint8_t> rgb = noise_rgb(H * W * 3, 9);
  const std::vector<std::uint16_t> raw(H * W, 1234);
  SensorCamera<Scalar> sc =
      SensorCamera<Scalar>::create(aligned_config<Scalar>(H, W, h, w)).value();
  std::vector<std::uint8_t> out(h * w * 3);
  std::vector<float> depth(h * w);
  REQUIRE(sc.prepare({rgb, raw, {}}, out, depth) == Status::ok);
  std::size_t ties = 0;
  for (std::size_t i = 0; i < h; ++i) {
    for (std::size_t j = 0; j < w; ++j) {
      for (std::size_t c = 0; c < 3; ++c) {
        unsigned sum = 0;
        for (std::size_t y = f * i; y < f * (i + 1); ++y)
          for (std::size_t x = f * j; x < f * (j + 1); ++x) sum += rgb[(y * W + x) * 3 + c];
        ties += sum % 16 == 8 ? 1u : 0u;
        CHECK(out[(i * w + j) * 3 + c] == static_cast<std::uint8_t>(std::nearbyint(sum / 16.0)));
      }
    }
  }
  MESSAGE("block means: " << ties << " of " << out.size() << " are ties (rounded to even)");
  // fx scales by 1/4; cx by the pixel-centre rule.
  const Pinhole<Scalar>& K = sc.intrinsics();
  CHECK(K.fx == Scalar(301.25) * Scalar(0.25));
  CHECK(K.cx == (Scalar(161.3) + Scalar(0.5)) * Scalar(0.25) - Scalar(0.5));
  CHECK(sc.window().width == W);
}

TEST_CASE("sensor_frame: center_crop takes the largest centred window of the output's aspect") {
  auto cfg = aligned_config<float>(480, 640, 96, 160);
  cfg.fit = FitMode::center_crop;
  const CropWindow w = SensorCamera<float>::create(cfg).value().window();
  CHECK(w.x0 == 0);
  CHECK(w.y0 == 48);
  CHECK(w.width == 640);
  CHECK(w.height == 384);
  cfg.out_height = 56;  // 72 x 56 from 640 x 480: 617.14 columns, rounded down
  cfg.out_width = 72;
  const CropWindow v = SensorCamera<float>::create(cfg).value().window();
  CHECK(v.width == 617);
  CHECK(v.height == 480);
  CHECK(v.x0 == 11);
  CHECK(v.y0 == 0);
}

namespace {
// Unaligned set-up whose depth camera equals the colour camera: same size and K, no lens.
template <class Scalar>
SensorCameraConfig<Scalar> coincident_config(std::size_t H, std::size_t W) {
  SensorCameraConfig<Scalar> c;
  c.color.height = c.depth.height = H;
  c.color.width = c.depth.width = W;
  c.color.intrinsics = c.depth.intrinsics = Pinhole<Scalar>{
      Scalar(500), Scalar(500), Scalar(31.5), Scalar(23.5), PixelCentre::integer_index};
  c.T_color_depth = RigidTransform<Scalar>::identity();
  c.out_height = H;
  c.out_width = W;
  return c;
}
}  // namespace

TEST_CASE_TEMPLATE("sensor_frame: coincident cameras reproduce aligned depth away from its edges",
                   Scalar, float, double) {
  // Blocks of constant depth with holes: floor(p + 0.5) of a corner that lands on a
  // half-integer may go either way, so each colour pixel takes the minimum over 1 to 3
  // neighbours per axis (the header's caveat): exact where that neighbourhood is constant.
  const std::size_t H = 48, W = 64;
  std::vector<std::uint16_t> raw(H * W);
  for (std::size_t y = 0; y < H; ++y)
    for (std::size_t x = 0; x < W; ++x)
      raw[y * W + x] = static_cast<std::uint16_t>(
          (x / 8 + y / 8) % 5 == 4 ? 0 : 500 + 137 * ((x / 8 * 3 + y / 8) % 7));
  auto cfg = coincident_config<Scalar>(H, W);
  SensorCamera<Scalar> sc = SensorCamera<Scalar>::create(cfg).value();
  std::vector<std::uint8_t> rgb_in(H * W * 3, 9), rgb(H * W * 3);
  std::vector<float> depth(H * W);
  REQUIRE(sc.prepare({rgb_in, raw, {}}, rgb, depth) == Status::ok);
  const Span<const Scalar> reg = sc.registered_depth();
  std::size_t interior = 0, edge = 0, edge_differs = 0;
  for (std::size_t y = 1; y + 1 < H; ++y) {
    for (std::size_t x = 1; x + 1 < W; ++x) {
      const Scalar own = static_cast<Scalar>(raw[y * W + x]) / Scalar(1000);
      bool constant = true;
      Scalar lo = std::numeric_limits<Scalar>::infinity();
      for (std::size_t v = y - 1; v <= y + 1; ++v)
        for (std::size_t u = x - 1; u <= x + 1; ++u) {
          constant = constant && raw[v * W + u] == raw[y * W + x];
          if (raw[v * W + u] != 0)
            lo = std::min(lo, static_cast<Scalar>(raw[v * W + u]) / Scalar(1000));
        }
      const Scalar got = reg[y * W + x];
      if (constant) {
        ++interior;
        CHECK(got == own);  // z is exact: R = I, t = 0
      } else {
        ++edge;
        edge_differs += got != own ? 1u : 0u;
        if (raw[y * W + x] != 0) CHECK((got >= lo && got <= own));
        if (got != 0) CHECK(got >= lo);
      }
    }
  }
  MESSAGE("coincident cameras: " << interior << " interior pixels exact; " << edge_differs << " of "
                                 << edge << " pixels beside a depth edge or hole differ");
  CHECK(interior > 0);
}

TEST_CASE_TEMPLATE("sensor_frame: a pure translation shifts a fronto-parallel plane by f t / z",
                   Scalar, float, double) {
  const std::size_t H = 48, W = 64;
  auto cfg = coincident_config<Scalar>(H, W);
  cfg.T_color_depth->t = {Scalar(0.01), Scalar(0), Scalar(0)};  // 500 px * 0.01 m / 1 m = 5 px
  const std::vector<std::uint16_t> raw(H * W, 1000);            // 1 m everywhere
  SensorCamera<Scalar> sc = SensorCamera<Scalar>::create(cfg).value();
  std::vector<std::uint8_t> rgb_in(H * W * 3, 9), rgb(H * W * 3);
  std::vector<float> depth(H * W);
  REQUIRE(sc.prepare({rgb_in, raw, {}}, rgb, depth) == Status::ok);
  const Span<const Scalar> reg = sc.registered_depth();
  for (std::size_t y = 1; y < H; ++y) {
    for (std::size_t x = 0; x < W; ++x) {
      CAPTURE(x);
      CAPTURE(y);
      if (x < 4) CHECK(reg[y * W + x] == Scalar(0));  // uncovered by the shift
      if (x >= 6) CHECK(reg[y * W + x] == Scalar(1));
    }
  }
}

TEST_CASE_TEMPLATE("sensor_rig: fills an Observation's image fields for two cameras", Scalar, float,
                   double) {
  FixtureCamera<Scalar> a = fixture_camera<Scalar>("a");
  FixtureCamera<Scalar> b = fixture_camera<Scalar>("b");
  b.cfg.out_height = a.cfg.out_height;  // one image size per Observation
  b.cfg.out_width = a.cfg.out_width;
  const std::vector<SensorCameraConfig<Scalar>> cfgs = {a.cfg, b.cfg};
  auto made = SensorRig<Scalar>::create(cfgs);
  REQUIRE(made.ok());
  SensorRig<Scalar> rig = std::move(made).value();
  const std::vector<SensorFrame> frames = {a.frame(), b.frame()};
  Status s = Status::invalid_argument;
  CHECK(test::allocations_during([&] { s = rig.prepare(frames); }) == 0);
  CHECK(s == Status::ok);
  Observation obs;
  rig.fill(obs);
  const std::size_t H = a.cfg.out_height, W = a.cfg.out_width;
  CHECK(obs.n_cam == 2);
  CHECK(obs.height == H);
  CHECK(obs.width == W);
  CHECK(obs.depth_format == DepthFormat::f32_metres);
  REQUIRE(obs.rgb.size() == 2 * H * W * 3);
  REQUIRE(obs.depth_m.size() == 2 * H * W);
  REQUIRE(obs.intrinsics.size() == 18);
  REQUIRE(obs.distortion.size() == 10);
  CHECK(obs.distortion_model[0] == DistortionModel::inverse_brown_conrady);
  CHECK(obs.distortion_model[1] == DistortionModel::brown_conrady);
  // Each camera's slice is what its own helper writes.
  for (std::size_t c = 0; c < 2; ++c) {
    FixtureCamera<Scalar>& f = c == 0 ? a : b;
    SensorCamera<Scalar> sc = SensorCamera<Scalar>::create(f.cfg).value();
    std::vector<std::uint8_t> rgb(H * W * 3);
    std::vector<float> depth(H * W);
    CHECK(sc.prepare(f.frame(), rgb, depth) == Status::ok);
    CHECK(std::equal(rgb.begin(), rgb.end(), obs.rgb.data() + c * H * W * 3));
    CHECK(std::equal(depth.begin(), depth.end(), obs.depth_m.data() + c * H * W));
    const Pinhole<float> k = Pinhole<float>::from_matrix(obs.intrinsics.data() + 9 * c);
    CHECK(k.fx == static_cast<float>(sc.intrinsics().fx));
    CHECK(k.fy == static_cast<float>(sc.intrinsics().fy));
    CHECK(k.cx == static_cast<float>(sc.intrinsics().cx));
    CHECK(k.cy == static_cast<float>(sc.intrinsics().cy));
    CHECK(obs.intrinsics[9 * c + 8] == 1.0f);
    for (std::size_t i = 0; i < 5; ++i)
      CHECK(obs.distortion[5 * c + i] == static_cast<float>(f.cfg.color.lens.coeffs[i]));
  }
  // A bad frame for one camera zeroes that camera only.
  const std::vector<SensorFrame> bad = {a.frame(), SensorFrame{}};
  CHECK(rig.prepare(bad) == Status::invalid_argument);
  CHECK(std::all_of(obs.depth_m.data() + H * W, obs.depth_m.data() + 2 * H * W,
                    [](float v) { return v == 0.0f; }));
  CHECK(std::any_of(obs.depth_m.data(), obs.depth_m.data() + H * W, [](float v) { return v > 0; }));
  CHECK(rig.prepare(Span<const SensorFrame>(frames.data(), 1)) == Status::invalid_argument);

  // Set-up errors: another output size, a camera's own error.
  std::vector<SensorCameraConfig<Scalar>> wrong = cfgs;
  wrong[1].out_width = 96;
  auto r = SensorRig<Scalar>::create(wrong);
  REQUIRE(!r.ok());
  CHECK(r.error().message ==
        "sensor_rig: camera 1 output size 96x128 must equal camera 0's 128x128 (an Observation "
        "has one image size)");
  wrong = cfgs;
  wrong[1].depth_units_per_metre = Scalar(-1);
  auto e = SensorRig<Scalar>::create(wrong);
  REQUIRE(!e.ok());
  CHECK(has(e.error().message, "sensor_rig: camera 1: sensor_frame: depth_units_per_metre"));
  CHECK(!SensorRig<Scalar>::create({}).ok());
}
