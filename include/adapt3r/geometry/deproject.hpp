// SPDX-License-Identifier: MIT
// Multi-camera deprojection of depth images into one organized world point map [n_cam, H, W, 3].
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>

#include <Eigen/Core>

#include "adapt3r/camera/distortion.hpp"
#include "adapt3r/camera/pinhole.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/float16.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/geometry/detail/half_round.hpp"
#include "adapt3r/geometry/resize.hpp"
#include "adapt3r/geometry/rigid_transform.hpp"

namespace adapt3r {

/// One camera: intrinsics, lens and pose T_world_camera (p_world = T_world_camera * p_camera,
/// OpenCV camera axes: x right, y down, z forward).
template <class Scalar>
struct CameraSetup {
  Pinhole<Scalar> intrinsics;
  Distortion<Scalar> lens;
  RigidTransform<Scalar> T_world_camera;
};

/// The arithmetic of the deprojection.
enum class DeprojectPrecision : std::uint8_t {
  /// Scalar throughout: camera point ((u - cx) * z) / fx ..., world point in RigidTransform's
  /// pinned order. With float this is the reference's fp32 arithmetic without its fp16 stores.
  native,
  /// The reference's fp16 quirk, bit for bit (encoder.md 2.2-2.3 and corrections 2 and 6): the
  /// camera point is computed in float (subtract, multiply, divide) and rounded to binary16; the
  /// pose is rounded to binary16; the world point accumulates in float
  /// `((x*E0 + y*E1) + z*E2) + E3` per row and is rounded to binary16 once. Computed in float
  /// whatever Scalar is (outputs are binary16 values, exact in any Scalar). Requires
  /// DistortionModel::none (the reference has no lens model).
  reference_fp16,
};

namespace detail {

// Per-camera constants of the deprojection, in the arithmetic of the chosen precision.
template <class Scalar>
struct DeprojectCamera {
  Pinhole<Scalar> k;
  Distortion<Scalar> lens;
  Scalar r[9];
  Scalar t[3];
};

template <class Scalar>
[[nodiscard]] Status check_camera(const CameraSetup<Scalar>& cam,
                                  DeprojectPrecision precision) noexcept {
  if (cam.intrinsics.validate() != Status::ok) return Status::invalid_intrinsics;
  for (const Scalar k : cam.lens.coeffs)  // a NaN coefficient would make every point NaN
    if (!std::isfinite(k)) return Status::invalid_intrinsics;
  if (!cam.T_world_camera.R.allFinite() || !cam.T_world_camera.t.allFinite())
    return Status::invalid_pose;
  if (precision == DeprojectPrecision::reference_fp16 && cam.lens.model != DistortionModel::none)
    return Status::invalid_argument;
  return Status::ok;
}

template <class Scalar>
[[nodiscard]] DeprojectCamera<float> fp16_camera(const CameraSetup<Scalar>& cam) noexcept {
  DeprojectCamera<float> c;
  c.k.fx = static_cast<float>(cam.intrinsics.fx);
  c.k.fy = static_cast<float>(cam.intrinsics.fy);
  c.k.cx = static_cast<float>(cam.intrinsics.cx);
  c.k.cy = static_cast<float>(cam.intrinsics.cy);
  c.k.pixel_centre = cam.intrinsics.pixel_centre;
  // The reference casts the fp32 pose to fp16 (`transform.to(dtype=pcd.dtype)`).
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j)
      c.r[3 * i + j] = round_to_half(static_cast<float>(cam.T_world_camera.R(i, j)));
    c.t[i] = round_to_half(static_cast<float>(cam.T_world_camera.t(i)));
  }
  return c;
}

template <class Scalar>
[[nodiscard]] DeprojectCamera<Scalar> native_camera(const CameraSetup<Scalar>& cam) noexcept {
  DeprojectCamera<Scalar> c;
  c.k = cam.intrinsics;
  c.lens = cam.lens;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) c.r[3 * i + j] = cam.T_world_camera.R(i, j);
    c.t[i] = cam.T_world_camera.t(i);
  }
  return c;
}

// One pixel: camera point (and world point if World). `Work` is the arithmetic type (float in
// fp16 mode). Returns false if an output is not finite (then that output is written as 0).
template <class Work, bool Fp16, bool Lens, bool World, class Scalar>
ADAPT3R_NO_FP_CONTRACT inline bool deproject_pixel_into(const DeprojectCamera<Work>& c, Work u,
                                                        Work v, Work d, Scalar* out) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  Work p[3];
  if constexpr (Lens) {
    const Eigen::Matrix<Work, 3, 1> q = deproject_pixel(c.k, c.lens, u, v, d);
    p[0] = q.x();
    p[1] = q.y();
    p[2] = q.z();
  } else {
    p[0] = ((u - c.k.cx) * d) / c.k.fx;  // the reference's order: subtract, multiply, divide
    p[1] = ((v - c.k.cy) * d) / c.k.fy;
    p[2] = d;
  }
  if constexpr (Fp16) {
    for (Work& x : p) x = round_to_half_fast(x);
  }
  bool finite = true;
  for (int i = 0; i < 3; ++i) {
    Work w = p[i];
    if constexpr (World) {
      w = ((p[0] * c.r[3 * i] + p[1] * c.r[3 * i + 1]) + p[2] * c.r[3 * i + 2]) + c.t[i];
      if constexpr (Fp16) w = round_to_half_fast(w);
    }
    // fp16 overflow (|x| >= 65520) or huge float depth: never an inf/NaN in the output.
    const bool ok = std::isfinite(w);
    finite = finite && ok;
    out[i] = ok ? static_cast<Scalar>(w) : Scalar(0);
  }
  return finite;
}

// Deprojects the out_h x out_w pixels (row_of(i), col_of(j)) of one camera's in_w-wide depth
// image. Returns false if a depth or an output was not finite.
template <class Work, bool Fp16, bool Lens, bool World, class Scalar, class RowFn, class ColFn>
ADAPT3R_NO_FP_CONTRACT inline bool deproject_grid(const DeprojectCamera<Work>& c,
                                                  const Scalar* depth_m, std::size_t in_w,
                                                  std::size_t out_h, std::size_t out_w,
                                                  RowFn row_of, ColFn col_of,
                                                  Scalar* out) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  bool all_finite = true;
  for (std::size_t i = 0; i < out_h; ++i) {
    const std::size_t v = row_of(i);
    const Work vf = c.k.pixel_coordinate(static_cast<int>(v));
    const Scalar* row = depth_m + v * in_w;
    for (std::size_t j = 0; j < out_w; ++j) {
      const std::size_t u = col_of(j);
      Work d = static_cast<Work>(row[u]);
      const bool finite_depth = std::isfinite(d);
      d = finite_depth ? d : Work(0);  // a non-finite reading lands on the camera centre
      const bool ok = deproject_pixel_into<Work, Fp16, Lens, World>(
          c, c.k.pixel_coordinate(static_cast<int>(u)), vf, d, out);
      all_finite = all_finite && finite_depth && ok;
      out += 3;
    }
  }
  return all_finite;
}

// The common case, one full row without a lens model, written as a flat loop the compiler can
// vectorise: same arithmetic as deproject_pixel_into.
template <class Work, bool Fp16, bool World, class Scalar>
ADAPT3R_NO_FP_CONTRACT inline bool deproject_row(const DeprojectCamera<Work>& c,
                                                 const Scalar* depth_m, std::size_t n, Work v,
                                                 Scalar* ADAPT3R_RESTRICT out) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  const Work offset = c.k.pixel_centre == PixelCentre::integer_index ? Work(0) : Work(0.5);
  const Work cx = c.k.cx, fx = c.k.fx, fy = c.k.fy;
  const Work y_num = v - c.k.cy;
  const Work r00 = c.r[0], r01 = c.r[1], r02 = c.r[2], r10 = c.r[3], r11 = c.r[4], r12 = c.r[5];
  const Work r20 = c.r[6], r21 = c.r[7], r22 = c.r[8], t0 = c.t[0], t1 = c.t[1], t2 = c.t[2];
  int bad = 0;
  for (std::size_t u = 0; u < n; ++u) {
    Work d = static_cast<Work>(depth_m[u]);
    const bool finite_depth = std::isfinite(d);
    d = finite_depth ? d : Work(0);
    // pixel_coordinate(u) - cx: float(u) + 0 is float(u) exactly, so this is the reference's
    // u - cx. (int, not size_t, to float: the conversion SIMD units have.)
    Work x = (((static_cast<Work>(static_cast<int>(u)) + offset) - cx) * d) / fx;
    Work y = (y_num * d) / fy;
    Work z = d;
    if constexpr (Fp16) {
      x = round_to_half_fast(x);
      y = round_to_half_fast(y);
      z = round_to_half_fast(z);
    }
    Work o0 = x, o1 = y, o2 = z;
    if constexpr (World) {
      o0 = ((x * r00 + y * r01) + z * r02) + t0;
      o1 = ((x * r10 + y * r11) + z * r12) + t1;
      o2 = ((x * r20 + y * r21) + z * r22) + t2;
      if constexpr (Fp16) {
        o0 = round_to_half_fast(o0);
        o1 = round_to_half_fast(o1);
        o2 = round_to_half_fast(o2);
      }
    }
    // Bitwise, not short-circuit: no control flow, so the loop vectorises.
    const bool finite = (static_cast<int>(std::isfinite(o0)) & static_cast<int>(std::isfinite(o1)) &
                         static_cast<int>(std::isfinite(o2))) != 0;
    bad |= static_cast<int>(!finite_depth) | static_cast<int>(!finite);
    out[3 * u] = finite ? static_cast<Scalar>(o0) : Scalar(0);
    out[3 * u + 1] = finite ? static_cast<Scalar>(o1) : Scalar(0);
    out[3 * u + 2] = finite ? static_cast<Scalar>(o2) : Scalar(0);
  }
  return bad == 0;
}

template <class Work, bool Fp16, bool World, bool Identity, class Scalar, class RowFn, class ColFn>
inline bool deproject_camera(const DeprojectCamera<Work>& c, const Scalar* depth_m,
                             std::size_t in_w, std::size_t out_h, std::size_t out_w, RowFn row_of,
                             ColFn col_of, Scalar* out) noexcept {
  if (!Fp16 && c.lens.model != DistortionModel::none)
    return deproject_grid<Work, Fp16, true, World>(c, depth_m, in_w, out_h, out_w, row_of, col_of,
                                                   out);
  if constexpr (Identity) {
    bool ok = true;
    for (std::size_t v = 0; v < out_h; ++v) {
      const bool row_ok = deproject_row<Work, Fp16, World>(
          c, depth_m + v * in_w, in_w, c.k.pixel_coordinate(static_cast<int>(v)),
          out + v * in_w * 3);
      ok = ok && row_ok;
    }
    return ok;
  }
  return deproject_grid<Work, Fp16, false, World>(c, depth_m, in_w, out_h, out_w, row_of, col_of,
                                                  out);
}

template <bool World, bool Identity, class Scalar, class RowFn, class ColFn>
[[nodiscard]] Status deproject_dispatch(Span<const CameraSetup<Scalar>> cameras, std::size_t height,
                                        std::size_t width, Span<const Scalar> depth_m,
                                        std::size_t out_h, std::size_t out_w, RowFn row_of,
                                        ColFn col_of, Span<Scalar> points,
                                        DeprojectPrecision precision) noexcept {
  const std::size_t n = cameras.size();
  if (n == 0 || height == 0 || width == 0 || depth_m.size() != n * height * width ||
      points.size() != n * out_h * out_w * 3)
    return Status::invalid_argument;
  Status status = Status::ok;
  for (std::size_t c = 0; c < n; ++c) {
    const Status s = check_camera(cameras[c], precision);
    if (s != Status::ok) status = s;
  }
  if (status != Status::ok) {
    for (Scalar& p : points) p = Scalar(0);  // documented fallback: zeros, never garbage
    return status;
  }
  bool all_finite = true;
  for (std::size_t c = 0; c < n; ++c) {
    const Scalar* depth = depth_m.data() + c * height * width;
    Scalar* out = points.data() + c * out_h * out_w * 3;
    const bool ok =
        precision == DeprojectPrecision::reference_fp16
            ? deproject_camera<float, true, World, Identity>(fp16_camera(cameras[c]), depth, width,
                                                             out_h, out_w, row_of, col_of, out)
            : deproject_camera<Scalar, false, World, Identity>(
                  native_camera(cameras[c]), depth, width, out_h, out_w, row_of, col_of, out);
    all_finite = all_finite && ok;
  }
  return all_finite ? Status::ok : Status::non_finite_input;
}

}  // namespace detail

/// Deprojects n_cam = cameras.size() depth images (metres, [n_cam, height, width] row-major,
/// row 0 = top) into the organized world point map points_world [n_cam, height, width, 3]
/// (camera-major, then row-major: the reference's point order), p_world = T_world_camera * p_camera.
/// Pixel (u, v) is deprojected at the coordinate its camera's PixelCentre gives. Every pixel is
/// deprojected, including depth 0 (it lands on the camera centre, as in the reference): validity
/// is the decoder's mask (camera/depth.hpp), applied by the crops.
/// Allocation-free; thread-compatible (distinct outputs may be filled concurrently).
/// @return ok; non_finite_input if a depth was NaN/inf (that pixel is deprojected as depth 0) or
///         an output coordinate overflowed (binary16 beyond 65504, or float; written as 0);
///         invalid_intrinsics / invalid_pose if a camera's K, lens coefficients or pose are not
///         finite (all outputs 0);
///         invalid_argument for mismatched sizes, or a lens model with reference_fp16.
template <class Scalar>
[[nodiscard]] Status deproject_to_world(
    Span<const CameraSetup<Scalar>> cameras, std::size_t height, std::size_t width,
    Span<const Scalar> depth_m, Span<Scalar> points_world,
    DeprojectPrecision precision = DeprojectPrecision::native) noexcept {
  const auto identity = [](std::size_t i) { return i; };
  return detail::deproject_dispatch<true, true>(cameras, height, width, depth_m, height, width,
                                                identity, identity, points_world, precision);
}

/// Deprojects into camera-frame point maps (each camera's points in its own frame; the pose is
/// not used). Same contract as deproject_to_world; with reference_fp16 these are the reference's
/// fp16 camera-frame values.
template <class Scalar>
[[nodiscard]] Status deproject_to_camera(
    Span<const CameraSetup<Scalar>> cameras, std::size_t height, std::size_t width,
    Span<const Scalar> depth_m, Span<Scalar> points_camera,
    DeprojectPrecision precision = DeprojectPrecision::native) noexcept {
  const auto identity = [](std::size_t i) { return i; };
  return detail::deproject_dispatch<false, true>(cameras, height, width, depth_m, height, width,
                                                 identity, identity, points_camera, precision);
}

/// Deprojects only the pixels a nearest resize to out_h x out_w would keep, writing
/// [n_cam, out_h, out_w, 3]: identical to deproject_to_world followed by resize_nearest (each
/// pixel is computed independently), at out_h*out_w/(height*width) of the cost (1/16 at 128 -> 32).
template <class Scalar>
[[nodiscard]] Status deproject_to_world_resized(
    Span<const CameraSetup<Scalar>> cameras, std::size_t height, std::size_t width,
    Span<const Scalar> depth_m, std::size_t out_h, std::size_t out_w, Span<Scalar> points_world,
    NearestRule rule = NearestRule::floor,
    DeprojectPrecision precision = DeprojectPrecision::native) noexcept {
  if (out_h == 0 || out_w == 0) return Status::invalid_argument;
  const auto row_of = [=](std::size_t i) { return nearest_source_index(i, height, out_h, rule); };
  const auto col_of = [=](std::size_t j) { return nearest_source_index(j, width, out_w, rule); };
  return detail::deproject_dispatch<true, false>(cameras, height, width, depth_m, out_h, out_w,
                                                 row_of, col_of, points_world, precision);
}

}  // namespace adapt3r
