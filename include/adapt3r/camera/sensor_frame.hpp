// SPDX-License-Identifier: MIT
// Real-sensor input: one RGB-D camera's native colour and depth frames (a RealSense D4xx's) turned
// into that camera's model input: u8 RGB, float32 metres registered to colour, K at the model's size.
//
// Semantics (tools/reference/sensor_frame.py transcribes them; tests/camera/test_sensor_frame.cpp
// holds the two to each other). Sizes are written width x height, as librealsense names streams.
//  * Window. `stretch` uses the whole colour frame. `center_crop` uses the largest centred window
//    of the output's aspect ratio, its size rounded down to whole pixels and its offset
//    floor((frame - window) / 2): whole-pixel offsets keep the K update exact.
//  * Colour. `area` (default) is torch's F.interpolate(mode="area") = adaptive_avg_pool2d: output
//    i averages source [floor(i·in/out), ceil((i+1)·in/out)) with equal weights, per axis; as an
//    integer window sum, then / rows, then / columns. It antialiases (640 -> 128 keeps no alias of
//    the texture). `bilinear` is F.interpolate(mode="bilinear", align_corners=False,
//    antialias=False): source src = max((i + 0.5)·in/out - 0.5, 0) in Scalar, value
//    (a·wx0 + b·wx1)·wy0 + (c·wx0 + d·wx1)·wy1. Both in Scalar from the u8 values, then rounded
//    half to even (std::nearbyint, default rounding mode) and clamped to [0, 255].
//  * Intrinsics. Pixel u sits at coordinate u (PixelCentre::integer_index, librealsense's). With
//    s = out / window per axis, fx' = fx·s and cx' = ((cx - x0) + 0.5)·s - 0.5: the pixel-centre
//    alignment both resize modes use. An axis that is not scaled keeps cx - x0 exactly. The lens
//    coefficients act on normalised coordinates (x/z, y/z), which no resize changes, so they pass
//    through unchanged (lens()).
//  * Depth. Registered to colour at the native colour size (below; skipped when aligned), then
//    picked by nearest with the centre rule, source floor((i + 0.5)·in/out) clamped (OpenCV
//    INTER_NEAREST_EXACT; resize.hpp's NearestRule::centred, PyTorch's float arithmetic). Never
//    averaged: the mean of a near and a far reading is a point in mid-air (a flying pixel).
//    Output float32 metres, 0 = no reading (DepthFormat::f32_metres): u16 raw /
//    depth_units_per_metre in Scalar; f32 NaN, ±inf and values <= 0 become 0 (decode_depth).
//  * Registration (librealsense's rs2::align to colour). Each depth pixel (x, y) with a reading d:
//    its corners (x - 0.5, y - 0.5) and (x + 0.5, y + 0.5) deprojected at depth d with the depth
//    camera's K and lens, mapped by T_color_depth (p_color = T_color_depth * p_depth), projected
//    into the colour camera through its lens, each coordinate rounded by floor(p + 0.5); every
//    colour pixel of the rectangle between the two (inclusive, clipped to the image) keeps the
//    smallest value written to it, so the nearer surface occludes. One deliberate difference from
//    librealsense: the value is the colour-frame z of the pixel's centre point, not the raw
//    reading, because the encoder deprojects these pixels with the colour camera. Points with a
//    colour-frame z <= 0 (behind the colour camera) are skipped. A point is d times the ray
//    deproject_pixel(u, v, 1), computed once at set-up: undistortion does not depend on depth.
//    Caveat of the rounding rule (librealsense's scalar path): when both cameras share a pixel
//    grid, corners land on half-integers and floor(p + 0.5) decides on the last bit, so identical
//    cameras give each colour pixel the minimum over 1 to 3 neighbours per axis, not the input.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "adapt3r/camera/depth.hpp"
#include "adapt3r/camera/distortion.hpp"
#include "adapt3r/camera/pinhole.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/finite.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/geometry/resize.hpp"
#include "adapt3r/geometry/rigid_transform.hpp"
#include "adapt3r/observation/observation.hpp"

namespace adapt3r {

/// How the output's aspect ratio is met.
enum class FitMode : std::uint8_t {
  stretch,      ///< scale each axis on its own: the whole field of view (the default)
  center_crop,  ///< crop the largest centred window of the output's aspect ratio, then scale
};

/// How colour is resized.
enum class ColorResize : std::uint8_t {
  area,      ///< torch F.interpolate(mode="area"): antialiased box average (the default)
  bilinear,  ///< torch F.interpolate(mode="bilinear", align_corners=False, antialias=False)
};

/// One sensor stream's calibration at its native size (rs2_intrinsics: width, height, fx, fy,
/// ppx, ppy, model, coeffs).
template <class Scalar>
struct SensorStream {
  std::size_t height = 0, width = 0;
  Pinhole<Scalar> intrinsics;  ///< PixelCentre::integer_index (librealsense's convention)
  Distortion<Scalar> lens;
};

/// One RGB-D camera's set-up, fixed for its lifetime.
template <class Scalar>
struct SensorCameraConfig {
  SensorStream<Scalar> color;
  /// With depth_aligned only its size is read: the colour K and lens apply to aligned depth.
  SensorStream<Scalar> depth;
  /// The depth frames are already registered to colour (rs2::align on the camera, a D405's
  /// shared sensor); the depth size must then equal the colour size.
  bool depth_aligned = false;
  /// p_color = T_color_depth * p_depth (rs2_extrinsics from depth to color). Required unless
  /// depth_aligned.
  std::optional<RigidTransform<Scalar>> T_color_depth;
  DepthFormat depth_format = DepthFormat::u16_millimetres;
  /// u16 units per metre, the inverse of the device's depth scale (D435: 1000, D405: 10 000).
  Scalar depth_units_per_metre = Scalar(1000);
  std::size_t out_height = 0, out_width = 0;  ///< the model's image size (any positive size)
  FitMode fit = FitMode::stretch;
  ColorResize color_resize = ColorResize::area;
};

/// One camera's frames at their native sizes: views of the caller's buffers.
struct SensorFrame {
  Span<const std::uint8_t> rgb;         ///< [Hc, Wc, 3], row 0 = top, R G B
  Span<const std::uint16_t> depth_u16;  ///< [Hd, Wd] raw units, with DepthFormat::u16_millimetres
  Span<const float> depth_f32;          ///< [Hd, Wd] metres, with DepthFormat::f32_metres
};

/// The colour pixels the output covers: columns [x0, x0 + width), rows [y0, y0 + height).
struct CropWindow {
  std::size_t x0 = 0, y0 = 0, width = 0, height = 0;
};

namespace detail {
// Largest side accepted: products of sizes stay far from size_t limits on 32-bit hosts.
inline constexpr std::size_t kSensorMaxSide = std::size_t(1) << 15;

inline Error sensor_error(const std::string& what) {
  return make_error(ErrorCode::invalid_argument, "sensor_frame: " + what);
}
inline std::string sensor_size(std::size_t width, std::size_t height) {
  return std::to_string(width) + "x" + std::to_string(height);
}

inline VoidResult sensor_check_size(const char* name, std::size_t width, std::size_t height) {
  if (width > 0 && height > 0 && width <= kSensorMaxSide && height <= kSensorMaxSide) return Ok{};
  return sensor_error(std::string(name) + " size " + sensor_size(width, height) +
                      " must be positive and at most " + std::to_string(kSensorMaxSide) +
                      " per side");
}

// K and lens of a stream the helper projects or deprojects with.
template <class Scalar>
VoidResult sensor_check_camera(const char* name, const SensorStream<Scalar>& s) {
  const Pinhole<Scalar>& k = s.intrinsics;
  if (k.validate() != Status::ok)
    return sensor_error(
        std::string(name) +
        ".intrinsics: fx, fy must be finite and > 0 and cx, cy finite, got fx=" + exact_text(k.fx) +
        " fy=" + exact_text(k.fy) + " cx=" + exact_text(k.cx) + " cy=" + exact_text(k.cy));
  if (k.pixel_centre != PixelCentre::integer_index)
    return sensor_error(std::string(name) +
                        ".intrinsics.pixel_centre must be integer_index (pixel u at coordinate u, "
                        "librealsense's), got half_offset");
  static constexpr const char* kCoeff[5] = {"k1", "k2", "p1", "p2", "k3"};
  for (std::size_t i = 0; i < 5; ++i)
    if (!std::isfinite(s.lens.coeffs[i]))
      return sensor_error(std::string(name) + ".lens: coefficient " + kCoeff[i] +
                          " must be finite, got " + exact_text(s.lens.coeffs[i]));
  if (s.lens.undistort_iterations < 0)
    return sensor_error(std::string(name) + ".lens.undistort_iterations must be >= 0, got " +
                        std::to_string(s.lens.undistort_iterations));
  return Ok{};
}

// One output axis's source cells. area: cells [i0, i1). bilinear: cells i0 and i1 with weights
// w0 and w1. Indices are absolute (the window's offset added).
template <class Scalar>
struct SensorTap {
  std::size_t i0 = 0, i1 = 0;
  Scalar w0 = Scalar(1), w1 = Scalar(0);
};

template <class Scalar>
std::vector<SensorTap<Scalar>> sensor_axis_taps(ColorResize mode, std::size_t offset,
                                                std::size_t n_in, std::size_t n_out) {
  std::vector<SensorTap<Scalar>> taps(n_out);
  for (std::size_t i = 0; i < n_out; ++i) {
    SensorTap<Scalar>& t = taps[i];
    if (mode == ColorResize::area) {
      const std::uint64_t in = n_in, out = n_out;
      t.i0 = offset + static_cast<std::size_t>(i * in / out);
      t.i1 = offset + static_cast<std::size_t>(((i + 1) * in + out - 1) / out);
      continue;
    }
    const auto b =
        BilinearTap<Scalar>::at(static_cast<std::ptrdiff_t>(i), static_cast<std::ptrdiff_t>(n_in),
                                static_cast<std::ptrdiff_t>(n_out));
    t.i0 = offset + to_size(b.i0);
    t.i1 = offset + to_size(b.i1);
    t.w0 = b.l0;
    t.w1 = b.l1;
  }
  return taps;
}

// (f, c) of one axis at the output size: see the header comment.
template <class Scalar>
ADAPT3R_NO_FP_CONTRACT std::pair<Scalar, Scalar> sensor_scale_axis(Scalar f, Scalar c,
                                                                   std::size_t offset,
                                                                   std::size_t n_in,
                                                                   std::size_t n_out) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  const Scalar shifted = c - static_cast<Scalar>(offset);
  if (n_in == n_out) return {f, shifted};
  const Scalar s = static_cast<Scalar>(n_out) / static_cast<Scalar>(n_in);
  return {f * s, (shifted + Scalar(0.5)) * s - Scalar(0.5)};
}

template <class Scalar>
[[nodiscard]] std::uint8_t sensor_to_u8(Scalar v) noexcept {
  const Scalar r = std::nearbyint(v);
  return static_cast<std::uint8_t>(r < Scalar(0) ? Scalar(0) : r > Scalar(255) ? Scalar(255) : r);
}
}  // namespace detail

/// One RGB-D camera's native frames to its model input (the header comment has the semantics).
///
/// create() validates the set-up and allocates every buffer (the native-size decoded and
/// registered depth, the undistorted rays, the resize tables); prepare() is noexcept and
/// allocation-free. Thread-safety: prepare() writes this object's buffers, so one thread per
/// object at a time; distinct objects are independent.
///
/// Example:
///   SensorCameraConfig<float> cfg;   // colour/depth K, lens, sizes from rs2_intrinsics
///   cfg.T_color_depth = T;           // from rs2_extrinsics depth -> color
///   cfg.out_height = cfg.out_width = 128;
///   auto cam = SensorCamera<float>::create(cfg).value_or_throw();
///   Status s = cam.prepare({rgb, depth_u16, {}}, rgb_128, depth_m_128);
template <class Scalar>
class SensorCamera {
 public:
  /// Returns the helper, or an invalid_argument Error naming the field with the expected and
  /// actual values: a zero or oversized size, aligned depth of another size than colour, a
  /// missing or non-rigid T_color_depth (RigidTransform::validate, 1e-4), a non-finite or
  /// non-positive focal length, a non-finite principal point or lens coefficient, a half_offset
  /// pixel centre, a depth_units_per_metre that is not finite and > 0 (u16 depth), a centre
  /// crop that leaves no pixel.
  [[nodiscard]] static Result<SensorCamera> create(const SensorCameraConfig<Scalar>& config) {
    const SensorCameraConfig<Scalar>& c = config;
    ADAPT3R_RETURN_IF_ERROR(detail::sensor_check_size("colour", c.color.width, c.color.height));
    ADAPT3R_RETURN_IF_ERROR(detail::sensor_check_size("depth", c.depth.width, c.depth.height));
    ADAPT3R_RETURN_IF_ERROR(detail::sensor_check_size("output", c.out_width, c.out_height));
    ADAPT3R_RETURN_IF_ERROR(detail::sensor_check_camera("color", c.color));
    if (c.depth_aligned) {
      if (c.depth.width != c.color.width || c.depth.height != c.color.height)
        return detail::sensor_error(
            "depth size " + detail::sensor_size(c.depth.width, c.depth.height) +
            " must equal colour size " + detail::sensor_size(c.color.width, c.color.height) +
            " when depth is aligned");
    } else {
      ADAPT3R_RETURN_IF_ERROR(detail::sensor_check_camera("depth", c.depth));
      if (!c.T_color_depth)
        return detail::sensor_error(
            "T_color_depth is required when depth is not aligned (p_color = T_color_depth * "
            "p_depth)");
      if (const RigidTransform<Scalar>& T = *c.T_color_depth; T.validate() != Status::ok) {
        using Matrix3 = typename RigidTransform<Scalar>::Matrix3;
        const Scalar e = (T.R.transpose() * T.R - Matrix3::Identity()).cwiseAbs().maxCoeff();
        return detail::sensor_error(
            "T_color_depth must be a rigid transform with finite entries (|R^T R - I| and "
            "|det R - 1| within 1e-4), got max |R^T R - I| = " +
            exact_text(e) + (T.t.allFinite() ? "" : " and a non-finite translation"));
      }
    }
    if (c.depth_format == DepthFormat::u16_millimetres &&
        !(c.depth_units_per_metre > Scalar(0) && std::isfinite(c.depth_units_per_metre)))
      return detail::sensor_error(
          "depth_units_per_metre must be finite and > 0 (D435: 1000, D405: 10000), got " +
          exact_text(c.depth_units_per_metre));

    SensorCamera cam;
    cam.cfg_ = c;
    CropWindow& w = cam.win_;
    w = {0, 0, c.color.width, c.color.height};
    if (c.fit == FitMode::center_crop) {
      const std::uint64_t Wc = c.color.width, Hc = c.color.height, W = c.out_width,
                          H = c.out_height;
      if (Wc * H >= Hc * W) {
        w.width = static_cast<std::size_t>(Hc * W / H);
      } else {
        w.height = static_cast<std::size_t>(Wc * H / W);
      }
      if (w.width == 0 || w.height == 0)
        return detail::sensor_error(
            "center_crop: colour " + detail::sensor_size(c.color.width, c.color.height) +
            " has no whole-pixel window of the output's aspect ratio " +
            detail::sensor_size(c.out_width, c.out_height) + " (it rounds to " +
            detail::sensor_size(w.width, w.height) + ")");
      w.x0 = (c.color.width - w.width) / 2;
      w.y0 = (c.color.height - w.height) / 2;
    }
    const Pinhole<Scalar>& K = c.color.intrinsics;
    const auto [fx, cx] = detail::sensor_scale_axis(K.fx, K.cx, w.x0, w.width, c.out_width);
    const auto [fy, cy] = detail::sensor_scale_axis(K.fy, K.cy, w.y0, w.height, c.out_height);
    cam.K_ = Pinhole<Scalar>{fx, fy, cx, cy, PixelCentre::integer_index};

    cam.taps_x_ = detail::sensor_axis_taps<Scalar>(c.color_resize, w.x0, w.width, c.out_width);
    cam.taps_y_ = detail::sensor_axis_taps<Scalar>(c.color_resize, w.y0, w.height, c.out_height);
    cam.near_x_.resize(c.out_width);
    cam.near_y_.resize(c.out_height);
    for (std::size_t j = 0; j < c.out_width; ++j)
      cam.near_x_[j] = w.x0 + nearest_source_index(j, w.width, c.out_width, NearestRule::centred);
    for (std::size_t i = 0; i < c.out_height; ++i)
      cam.near_y_[i] = w.y0 + nearest_source_index(i, w.height, c.out_height, NearestRule::centred);

    cam.decoding_.u16_units_per_metre = c.depth_units_per_metre;
    cam.decoding_.float_units_per_metre = Scalar(1);
    cam.decoding_.policy = DepthPolicy::flag_invalid;  // 0, negatives, NaN, inf: no reading
    cam.decoded_.assign(c.depth.width * c.depth.height, Scalar(0));
    if (!c.depth_aligned) {
      cam.registered_.assign(c.color.width * c.color.height, Scalar(0));
      cam.build_rays();
    }
    return Result<SensorCamera>(std::move(cam));
  }

  /// Writes the model input of one frame: rgb_out [H, W, 3] u8 and depth_m_out [H, W] float32
  /// metres (0 = no reading), H x W = the configured output size. The depth span of the other
  /// DepthFormat is not read.
  /// @return ok; no_valid_depth if no output pixel has a reading (outputs written);
  ///   invalid_argument if a buffer's size differs from the set-up's (e.g. a 1280x720 depth frame
  ///   for a helper set up for 848x480): then both outputs are zeroed.
  [[nodiscard]] Status prepare(const SensorFrame& frame, Span<std::uint8_t> rgb_out,
                               Span<float> depth_m_out) noexcept {
    const SensorCameraConfig<Scalar>& c = cfg_;
    const bool u16 = c.depth_format == DepthFormat::u16_millimetres;
    const std::size_t n_depth = c.depth.width * c.depth.height;
    const bool sizes_ok = frame.rgb.size() == c.color.width * c.color.height * 3 &&
                          (u16 ? frame.depth_u16.size() : frame.depth_f32.size()) == n_depth &&
                          rgb_out.size() == c.out_width * c.out_height * 3 &&
                          depth_m_out.size() == c.out_width * c.out_height;
    if (!sizes_ok) {
      std::fill(rgb_out.begin(), rgb_out.end(), std::uint8_t(0));
      std::fill(depth_m_out.begin(), depth_m_out.end(), 0.0f);
      return Status::invalid_argument;
    }
    if (c.color_resize == ColorResize::area) {
      resize_area(frame.rgb.data(), rgb_out.data());
    } else {
      resize_bilinear(frame.rgb.data(), rgb_out.data());
    }
    // Sizes and scale were checked: the status says only whether any reading is valid, which
    // the output count below decides instead.
    const Span<Scalar> decoded(decoded_);
    if (u16) {
      (void)decode_depth<Scalar>(frame.depth_u16, decoded, {}, decoding_);
    } else {
      (void)decode_depth<Scalar>(frame.depth_f32, decoded, {}, decoding_);
    }
    if (!c.depth_aligned) register_depth();
    const std::size_t valid = pick_depth(depth_m_out.data());
    return valid == 0 ? Status::no_valid_depth : Status::ok;
  }

  [[nodiscard]] const SensorCameraConfig<Scalar>& config() const noexcept { return cfg_; }
  /// K at the output size (PixelCentre::integer_index).
  [[nodiscard]] const Pinhole<Scalar>& intrinsics() const noexcept { return K_; }
  /// The colour lens, unchanged by the resize (normalised coordinates).
  [[nodiscard]] const Distortion<Scalar>& lens() const noexcept { return cfg_.color.lens; }
  /// The colour pixels the output covers.
  [[nodiscard]] CropWindow window() const noexcept { return win_; }
  [[nodiscard]] std::size_t out_height() const noexcept { return cfg_.out_height; }
  [[nodiscard]] std::size_t out_width() const noexcept { return cfg_.out_width; }
  /// The last prepare()'s depth registered to the native colour image [Hc, Wc] (colour-frame
  /// z in metres, 0 = no reading); empty when depth is aligned.
  [[nodiscard]] Span<const Scalar> registered_depth() const noexcept {
    return {registered_.data(), registered_.size()};
  }

 private:
  SensorCamera() = default;

  // Rays at depth 1 of the depth pixels' corners [(Hd + 1) x (Wd + 1)] and centres [Hd x Wd].
  void build_rays() {
    const SensorStream<Scalar>& d = cfg_.depth;
    const std::size_t Hd = d.height, Wd = d.width;
    corner_rays_.resize((Hd + 1) * (Wd + 1) * 2);
    centre_rays_.resize(Hd * Wd * 2);
    const auto ray = [&](Scalar u, Scalar v, Scalar* out) {
      const Eigen::Matrix<Scalar, 3, 1> p = deproject_pixel(d.intrinsics, d.lens, u, v, Scalar(1));
      out[0] = p.x();
      out[1] = p.y();
    };
    for (std::size_t y = 0; y <= Hd; ++y)
      for (std::size_t x = 0; x <= Wd; ++x)
        ray(static_cast<Scalar>(x) - Scalar(0.5), static_cast<Scalar>(y) - Scalar(0.5),
            &corner_rays_[2 * (y * (Wd + 1) + x)]);
    for (std::size_t y = 0; y < Hd; ++y)
      for (std::size_t x = 0; x < Wd; ++x)
        ray(static_cast<Scalar>(x), static_cast<Scalar>(y), &centre_rays_[2 * (y * Wd + x)]);
  }

  ADAPT3R_NO_FP_CONTRACT void resize_area(const std::uint8_t* rgb,
                                          std::uint8_t* out) const noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    const std::size_t Wc = cfg_.color.width;
    for (const detail::SensorTap<Scalar>& ty : taps_y_) {
      const Scalar rows = static_cast<Scalar>(ty.i1 - ty.i0);
      for (const detail::SensorTap<Scalar>& tx : taps_x_) {
        const Scalar cols = static_cast<Scalar>(tx.i1 - tx.i0);
        std::uint64_t sum[3] = {0, 0, 0};  // exact: no rounding before the two divisions
        for (std::size_t y = ty.i0; y < ty.i1; ++y) {
          const std::uint8_t* p = rgb + (y * Wc + tx.i0) * 3;
          for (std::size_t x = tx.i0; x < tx.i1; ++x, p += 3) {
            sum[0] += p[0];
            sum[1] += p[1];
            sum[2] += p[2];
          }
        }
        for (std::size_t ch = 0; ch < 3; ++ch)
          *out++ = detail::sensor_to_u8((static_cast<Scalar>(sum[ch]) / rows) / cols);
      }
    }
  }

  ADAPT3R_NO_FP_CONTRACT void resize_bilinear(const std::uint8_t* rgb,
                                              std::uint8_t* out) const noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    const std::size_t Wc = cfg_.color.width;
    for (const detail::SensorTap<Scalar>& ty : taps_y_) {
      const std::uint8_t* r0 = rgb + ty.i0 * Wc * 3;
      const std::uint8_t* r1 = rgb + ty.i1 * Wc * 3;
      for (const detail::SensorTap<Scalar>& tx : taps_x_) {
        const std::size_t a = tx.i0 * 3, b = tx.i1 * 3;
        for (std::size_t ch = 0; ch < 3; ++ch) {
          const Scalar top =
              static_cast<Scalar>(r0[a + ch]) * tx.w0 + static_cast<Scalar>(r0[b + ch]) * tx.w1;
          const Scalar bottom =
              static_cast<Scalar>(r1[a + ch]) * tx.w0 + static_cast<Scalar>(r1[b + ch]) * tx.w1;
          *out++ = detail::sensor_to_u8(top * ty.w0 + bottom * ty.w1);
        }
      }
    }
  }

  ADAPT3R_NO_FP_CONTRACT void register_depth() noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
    std::fill(registered_.begin(), registered_.end(), Scalar(0));
    const RigidTransform<Scalar>& T = *cfg_.T_color_depth;
    const Pinhole<Scalar>& K = cfg_.color.intrinsics;
    const Distortion<Scalar>& lens = cfg_.color.lens;
    const std::size_t Hd = cfg_.depth.height, Wd = cfg_.depth.width, Wc = cfg_.color.width;
    const Scalar u_max = static_cast<Scalar>(Wc - 1);
    const Scalar v_max = static_cast<Scalar>(cfg_.color.height - 1);
    const Scalar half = Scalar(0.5), zero = Scalar(0);
    for (std::size_t y = 0; y < Hd; ++y) {
      for (std::size_t x = 0; x < Wd; ++x) {
        const Scalar d = decoded_[y * Wd + x];
        if (!(d > zero)) continue;
        const Scalar* a = &corner_rays_[2 * (y * (Wd + 1) + x)];
        const Scalar* b = &corner_rays_[2 * ((y + 1) * (Wd + 1) + x + 1)];
        const Scalar* m = &centre_rays_[2 * (y * Wd + x)];
        const Vector3 pa = T * Vector3(a[0] * d, a[1] * d, d);
        const Vector3 pb = T * Vector3(b[0] * d, b[1] * d, d);
        // The centre's colour-frame z alone, in RigidTransform's pinned order.
        const Scalar z =
            (((m[0] * d) * T.R(2, 0) + (m[1] * d) * T.R(2, 1)) + d * T.R(2, 2)) + T.t(2);
        if (!(pa.z() > zero && pb.z() > zero && z > zero && std::isfinite(z))) continue;
        const Eigen::Matrix<Scalar, 2, 1> qa = project_point(K, lens, pa);
        const Eigen::Matrix<Scalar, 2, 1> qb = project_point(K, lens, pb);
        const Scalar ua = std::floor(qa.x() + half), va = std::floor(qa.y() + half);
        const Scalar ub = std::floor(qb.x() + half), vb = std::floor(qb.y() + half);
        if (!(std::isfinite(ua) && std::isfinite(va) && std::isfinite(ub) && std::isfinite(vb)))
          continue;
        const Scalar u_lo = std::min(ua, ub), u_hi = std::max(ua, ub);
        const Scalar v_lo = std::min(va, vb), v_hi = std::max(va, vb);
        if (u_hi < zero || u_lo > u_max || v_hi < zero || v_lo > v_max) continue;
        const auto u0 = static_cast<std::size_t>(std::max(u_lo, zero));
        const auto u1 = static_cast<std::size_t>(std::min(u_hi, u_max));
        const auto v0 = static_cast<std::size_t>(std::max(v_lo, zero));
        const auto v1 = static_cast<std::size_t>(std::min(v_hi, v_max));
        for (std::size_t v = v0; v <= v1; ++v) {
          Scalar* row = registered_.data() + v * Wc;
          for (std::size_t u = u0; u <= u1; ++u)
            if (row[u] == zero || z < row[u]) row[u] = z;
        }
      }
    }
  }

  // Nearest pick of the native colour-size depth into the output; returns the readings kept.
  std::size_t pick_depth(float* out) const noexcept {
    const std::vector<Scalar>& src = cfg_.depth_aligned ? decoded_ : registered_;
    const std::size_t Wc = cfg_.color.width;
    constexpr Scalar kFloatMax = static_cast<Scalar>(std::numeric_limits<float>::max());
    std::size_t valid = 0;
    for (const std::size_t y : near_y_) {
      const Scalar* row = src.data() + y * Wc;
      for (const std::size_t x : near_x_) {
        const Scalar d = row[x];
        // Beyond float's range (double Scalar only) is no reading rather than inf.
        const float v = d > Scalar(0) && d <= kFloatMax ? static_cast<float>(d) : 0.0f;
        *out++ = v;
        valid += v > 0.0f ? 1u : 0u;
      }
    }
    return valid;
  }

  SensorCameraConfig<Scalar> cfg_;
  CropWindow win_;
  Pinhole<Scalar> K_;
  DepthDecoding<Scalar> decoding_;
  std::vector<detail::SensorTap<Scalar>> taps_x_, taps_y_;
  std::vector<std::size_t> near_x_, near_y_;  // absolute colour column / row of each output pixel
  std::vector<Scalar> decoded_;               // [Hd, Wd] metres
  std::vector<Scalar> registered_;            // [Hc, Wc] colour-frame z; unaligned only
  std::vector<Scalar> corner_rays_, centre_rays_;
};

/// Several cameras into one Observation's image fields: contiguous rgb [n, H, W, 3], depth_m
/// [n, H, W] (f32 metres), intrinsics [n, 3, 3] and, when a camera has a lens, distortion
/// [n, 5] with its models. Every camera must have the same output size (an Observation has
/// one). Extrinsics (T_world_camera, of the colour camera: depth is registered to it), the hand
/// pose, proprio and task are the caller's. Thread-safety: as SensorCamera.
template <class Scalar>
class SensorRig {
 public:
  /// Observation::distortion_model's capacity.
  static constexpr std::size_t kMaxCameras = 8;
  static_assert(kMaxCameras == std::tuple_size_v<decltype(Observation::distortion_model)>,
                "SensorRig: one lens model slot per camera");

  /// Returns the rig, or an invalid_argument Error: no cameras or more than kMaxCameras,
  /// cameras with different output sizes, or a camera's own set-up error ("camera 1: ...").
  [[nodiscard]] static Result<SensorRig> create(Span<const SensorCameraConfig<Scalar>> cameras) {
    if (cameras.empty() || cameras.size() > kMaxCameras)
      return make_error(ErrorCode::invalid_argument,
                        "sensor_rig: 1 to " + std::to_string(kMaxCameras) + " cameras, got " +
                            std::to_string(cameras.size()));
    SensorRig rig;
    rig.height_ = cameras[0].out_height;
    rig.width_ = cameras[0].out_width;
    const std::size_t n = cameras.size(), hw = rig.height_ * rig.width_;
    for (std::size_t c = 0; c < n; ++c) {
      const SensorCameraConfig<Scalar>& cfg = cameras[c];
      if (cfg.out_height != rig.height_ || cfg.out_width != rig.width_)
        return make_error(ErrorCode::invalid_argument,
                          "sensor_rig: camera " + std::to_string(c) + " output size " +
                              detail::sensor_size(cfg.out_width, cfg.out_height) +
                              " must equal camera 0's " +
                              detail::sensor_size(rig.width_, rig.height_) +
                              " (an Observation has one image size)");
      auto cam = SensorCamera<Scalar>::create(cfg);
      if (!cam)
        return make_error(cam.error().code,
                          "sensor_rig: camera " + std::to_string(c) + ": " + cam.error().message);
      rig.cams_.push_back(std::move(cam).value());
    }
    rig.rgb_.assign(n * hw * 3, 0);
    rig.depth_m_.assign(n * hw, 0.0f);
    rig.intrinsics_.assign(n * 9, 0.0f);
    bool any_lens = false;
    for (std::size_t c = 0; c < n; ++c) {
      const Pinhole<Scalar>& k = rig.cams_[c].intrinsics();
      float* K = &rig.intrinsics_[9 * c];
      K[0] = static_cast<float>(k.fx);
      K[2] = static_cast<float>(k.cx);
      K[4] = static_cast<float>(k.fy);
      K[5] = static_cast<float>(k.cy);
      K[8] = 1.0f;
      rig.models_[c] = rig.cams_[c].lens().model;
      any_lens = any_lens || rig.models_[c] != DistortionModel::none;
    }
    // Without any lens the Observation carries none, so the encoder keeps its reference path.
    if (any_lens) {
      rig.distortion_.assign(n * 5, 0.0f);
      for (std::size_t c = 0; c < n; ++c)
        for (std::size_t i = 0; i < 5; ++i)
          rig.distortion_[5 * c + i] = static_cast<float>(rig.cams_[c].lens().coeffs[i]);
    }
    return Result<SensorRig>(std::move(rig));
  }

  /// Prepares frames[c] for camera c into the rig's buffers.
  /// @return invalid_argument if frames.size() differs from the camera count (every output
  ///   zeroed) or any camera's frame has another size than its set-up (that camera's outputs
  ///   zeroed); else no_valid_depth if some camera has no depth reading left; else ok.
  [[nodiscard]] Status prepare(Span<const SensorFrame> frames) noexcept {
    if (frames.size() != cams_.size()) {
      std::fill(rgb_.begin(), rgb_.end(), std::uint8_t(0));
      std::fill(depth_m_.begin(), depth_m_.end(), 0.0f);
      return Status::invalid_argument;
    }
    const std::size_t hw = height_ * width_;
    Status worst = Status::ok;
    for (std::size_t c = 0; c < cams_.size(); ++c) {
      const Status s =
          cams_[c].prepare(frames[c], Span<std::uint8_t>(rgb_).subspan(c * hw * 3, hw * 3),
                           Span<float>(depth_m_).subspan(c * hw, hw));
      if (s == Status::invalid_argument || worst == Status::ok) worst = s;
    }
    return worst;
  }

  /// Points obs's image fields at the rig's buffers: n_cam, height, width, rgb, depth_format
  /// (f32_metres), depth_m, intrinsics, and distortion with distortion_model when a camera has a
  /// lens (else none). The views stay valid while the rig lives; prepare() overwrites them.
  void fill(Observation& obs) const noexcept {
    obs.n_cam = cams_.size();
    obs.height = height_;
    obs.width = width_;
    obs.rgb = Span<const std::uint8_t>(rgb_.data(), rgb_.size());
    obs.depth_format = DepthFormat::f32_metres;
    obs.depth_mm = {};
    obs.depth_m = Span<const float>(depth_m_.data(), depth_m_.size());
    obs.intrinsics = Span<const float>(intrinsics_.data(), intrinsics_.size());
    obs.distortion = Span<const float>(distortion_.data(), distortion_.size());
    for (std::size_t c = 0; c < obs.distortion_model.size(); ++c)
      obs.distortion_model[c] = c < cams_.size() ? models_[c] : DistortionModel::none;
  }

  [[nodiscard]] std::size_t size() const noexcept { return cams_.size(); }
  /// @pre c < size()
  [[nodiscard]] const SensorCamera<Scalar>& camera(std::size_t c) const noexcept {
    ADAPT3R_ASSERT(c < cams_.size(), "SensorRig::camera: index out of range");
    return cams_[c];
  }
  [[nodiscard]] Span<const std::uint8_t> rgb() const noexcept { return {rgb_.data(), rgb_.size()}; }
  [[nodiscard]] Span<const float> depth_m() const noexcept {
    return {depth_m_.data(), depth_m_.size()};
  }
  [[nodiscard]] Span<const float> intrinsics() const noexcept {
    return {intrinsics_.data(), intrinsics_.size()};
  }
  /// Empty when no camera has a lens.
  [[nodiscard]] Span<const float> distortion() const noexcept {
    return {distortion_.data(), distortion_.size()};
  }

 private:
  SensorRig() = default;

  std::vector<SensorCamera<Scalar>> cams_;
  std::vector<std::uint8_t> rgb_;
  std::vector<float> depth_m_, intrinsics_, distortion_;
  std::array<DistortionModel, kMaxCameras> models_{};
  std::size_t height_ = 0, width_ = 0;
};

}  // namespace adapt3r
