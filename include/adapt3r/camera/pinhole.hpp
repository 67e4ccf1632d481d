// SPDX-License-Identifier: MIT
// Pinhole intrinsics (fx, fy, cx, cy) read from a 3x3 K, with an explicit pixel-centre convention.
#pragma once

#include <cmath>
#include <cstdint>

#include <Eigen/Core>

#include "adapt3r/config.hpp"
#include "adapt3r/core/status.hpp"

namespace adapt3r {

/// Which continuous pixel coordinate the integer index (column u, row v) stands for.
enum class PixelCentre : std::uint8_t {
  /// Pixel (u, v) sits at coordinate (u, v): the Adapt3R reference (its meshgrid of integer
  /// indices) and OpenCV/librealsense. The default.
  integer_index,
  /// Pixel (u, v) sits at (u + 0.5, v + 0.5): the convention of renderers that put the image
  /// corner at 0 (gsplat, some NeRF code).
  half_offset,
};

/// Pinhole intrinsics in pixels: u = fx * x / z + cx, v = fy * y / z + cy (OpenCV camera axes:
/// x right, y down, z forward). Skew is not modelled (the reference ignores K[0][1]).
template <class Scalar>
struct Pinhole {
  Scalar fx = Scalar(1);
  Scalar fy = Scalar(1);
  Scalar cx = Scalar(0);
  Scalar cy = Scalar(0);
  PixelCentre pixel_centre = PixelCentre::integer_index;

  /// Returns the intrinsics of a row-major 3x3 K (fx = K[0][0], cx = K[0][2], fy = K[1][1],
  /// cy = K[1][2], as the reference reads them). No validation: call validate().
  /// @pre K_row_major points to 9 values.
  [[nodiscard]] static Pinhole from_matrix(
      const Scalar* K_row_major, PixelCentre centre = PixelCentre::integer_index) noexcept {
    ADAPT3R_ASSERT(K_row_major != nullptr, "Pinhole::from_matrix: K_row_major is null");
    Pinhole p;
    p.fx = K_row_major[0];
    p.cx = K_row_major[2];
    p.fy = K_row_major[4];
    p.cy = K_row_major[5];
    p.pixel_centre = centre;
    return p;
  }

  /// Returns `ok`, or `invalid_intrinsics` if a focal length is not finite and positive or a
  /// principal point is not finite.
  [[nodiscard]] Status validate() const noexcept {
    const bool focal_ok =
        std::isfinite(fx) && std::isfinite(fy) && fx > Scalar(0) && fy > Scalar(0);
    const bool centre_ok = std::isfinite(cx) && std::isfinite(cy);
    return focal_ok && centre_ok ? Status::ok : Status::invalid_intrinsics;
  }

  /// Returns the continuous pixel coordinate of integer index `i` under `pixel_centre`.
  [[nodiscard]] Scalar pixel_coordinate(int i) const noexcept {
    // Exact in float for |i| < 2^23, so the reference's float(u) is reproduced.
    return pixel_centre == PixelCentre::integer_index ? static_cast<Scalar>(i)
                                                      : static_cast<Scalar>(i) + Scalar(0.5);
  }

  /// Returns the camera-frame point at continuous pixel (u, v) and depth z (metres along the
  /// optical axis): x = ((u - cx) * z) / fx, y = ((v - cy) * z) / fy, in that order of operations
  /// (the reference's), so float results equal the reference's fp32 values before its fp16 store.
  [[nodiscard]] ADAPT3R_NO_FP_CONTRACT Eigen::Matrix<Scalar, 3, 1> deproject(
      Scalar u, Scalar v, Scalar depth_m) const noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    return {((u - cx) * depth_m) / fx, ((v - cy) * depth_m) / fy, depth_m};
  }

  /// Returns the continuous pixel (u, v) of camera-frame point p (p.z() != 0).
  [[nodiscard]] Eigen::Matrix<Scalar, 2, 1> project(
      const Eigen::Matrix<Scalar, 3, 1>& p) const noexcept {
    return {fx * (p.x() / p.z()) + cx, fy * (p.y() / p.z()) + cy};
  }
};

using Pinholef = Pinhole<float>;
using Pinholed = Pinhole<double>;

}  // namespace adapt3r
