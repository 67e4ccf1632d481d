// SPDX-License-Identifier: MIT
// Brown-Conrady and inverse Brown-Conrady lens distortion, librealsense's layout and iteration count.
#pragma once

#include <array>
#include <cstdint>

#include <Eigen/Core>

#include "adapt3r/camera/pinhole.hpp"
#include "adapt3r/config.hpp"

namespace adapt3r {

/// Distortion models, named and parameterised as librealsense's `rs2_distortion`.
enum class DistortionModel : std::uint8_t {
  none,                   ///< ideal pinhole (the Adapt3R reference: MuJoCo renders)
  brown_conrady,          ///< OpenCV's radial-tangential model (RS2_DISTORTION_BROWN_CONRADY)
  inverse_brown_conrady,  ///< RS2_DISTORTION_INVERSE_BROWN_CONRADY: tangential terms on the
                          ///< radially scaled point (the RealSense D4xx colour-stream model)
};

/// librealsense's `rs2_distortion` code of a model (RS2_DISTORTION_NONE 0,
/// INVERSE_BROWN_CONRADY 2, BROWN_CONRADY 4): how observation files store it.
[[nodiscard]] constexpr std::int32_t rs2_distortion_code(DistortionModel m) noexcept {
  return m == DistortionModel::none ? 0 : m == DistortionModel::inverse_brown_conrady ? 2 : 4;
}

/// The model of rs2_distortion `code`; false for the codes not implemented here (1 modified
/// Brown-Conrady, 3 F-theta, 5 Kannala-Brandt, anything else).
[[nodiscard]] constexpr bool distortion_model_from_rs2(std::int32_t code,
                                                       DistortionModel& out) noexcept {
  if (code != 0 && code != 2 && code != 4) return false;
  out = code == 0   ? DistortionModel::none
        : code == 2 ? DistortionModel::inverse_brown_conrady
                    : DistortionModel::brown_conrady;
  return true;
}

/// A distortion model with coefficients in librealsense's order: k1, k2, p1, p2, k3.
///
/// `distort` maps an ideal normalised point (x/z, y/z) to the distorted one (what
/// rs2_project_point_to_pixel applies); `undistort` inverts it by the fixed-point iteration of
/// rs2_deproject_pixel_to_point, `undistort_iterations` times (librealsense: 10, "determined
/// empirically"). The iteration converges for the coefficient magnitudes of RGB-D cameras;
/// tests/camera report the round-trip error for larger ones. Every function here evaluates in
/// the written order without FMA contraction, so hosts with and without FMA (aarch64, x86 with
/// -march=native) give the same bits as the numpy references.
template <class Scalar>
struct Distortion {
  DistortionModel model = DistortionModel::none;
  std::array<Scalar, 5> coeffs{};  ///< k1, k2, p1, p2, k3
  int undistort_iterations = 10;

  [[nodiscard]] Scalar k1() const noexcept { return coeffs[0]; }
  [[nodiscard]] Scalar k2() const noexcept { return coeffs[1]; }
  [[nodiscard]] Scalar p1() const noexcept { return coeffs[2]; }
  [[nodiscard]] Scalar p2() const noexcept { return coeffs[3]; }
  [[nodiscard]] Scalar k3() const noexcept { return coeffs[4]; }

  /// Returns the radial factor 1 + k1 r^2 + k2 r^4 + k3 r^6 (Horner form).
  [[nodiscard]] ADAPT3R_NO_FP_CONTRACT Scalar radial(Scalar r2) const noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    return Scalar(1) + ((k3() * r2 + k2()) * r2 + k1()) * r2;
  }

  /// Returns the distorted normalised point of the ideal normalised point n.
  [[nodiscard]] ADAPT3R_NO_FP_CONTRACT Eigen::Matrix<Scalar, 2, 1> distort(
      const Eigen::Matrix<Scalar, 2, 1>& n) const noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    const Scalar x = n.x(), y = n.y();
    const Scalar r2 = x * x + y * y;
    const Scalar f = radial(r2);
    switch (model) {
      case DistortionModel::none:
        return n;
      case DistortionModel::brown_conrady:
        return tangential(x * f, y * f, x, y, r2);
      case DistortionModel::inverse_brown_conrady: {
        const Scalar xf = x * f, yf = y * f;
        return tangential(xf, yf, xf, yf, r2);
      }
    }
    return n;
  }

  /// Returns the ideal normalised point whose distortion is d (fixed-point iteration).
  [[nodiscard]] ADAPT3R_NO_FP_CONTRACT Eigen::Matrix<Scalar, 2, 1> undistort(
      const Eigen::Matrix<Scalar, 2, 1>& d) const noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    if (model == DistortionModel::none) return d;
    Scalar x = d.x(), y = d.y();
    for (int it = 0; it < undistort_iterations; ++it) {
      const Scalar r2 = x * x + y * y;
      const Scalar inv_f = Scalar(1) / radial(r2);
      // Brown-Conrady's tangential terms use the ideal point, the inverse model the scaled one.
      const Scalar tx = model == DistortionModel::brown_conrady ? x : x / inv_f;
      const Scalar ty = model == DistortionModel::brown_conrady ? y : y / inv_f;
      const Eigen::Matrix<Scalar, 2, 1> shift = tangential(Scalar(0), Scalar(0), tx, ty, r2);
      x = (d.x() - shift.x()) * inv_f;
      y = (d.y() - shift.y()) * inv_f;
    }
    return {x, y};
  }

 private:
  // (bx, by) + the tangential offset evaluated at (tx, ty) with radius^2 r2.
  [[nodiscard]] ADAPT3R_NO_FP_CONTRACT Eigen::Matrix<Scalar, 2, 1> tangential(
      Scalar bx, Scalar by, Scalar tx, Scalar ty, Scalar r2) const noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    return {bx + Scalar(2) * p1() * tx * ty + p2() * (r2 + Scalar(2) * tx * tx),
            by + Scalar(2) * p2() * tx * ty + p1() * (r2 + Scalar(2) * ty * ty)};
  }
};

/// Returns the continuous pixel of camera-frame point p (p.z() > 0) through `lens`.
template <class Scalar>
[[nodiscard]] ADAPT3R_NO_FP_CONTRACT Eigen::Matrix<Scalar, 2, 1> project_point(
    const Pinhole<Scalar>& intrinsics, const Distortion<Scalar>& lens,
    const Eigen::Matrix<Scalar, 3, 1>& p) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  const Eigen::Matrix<Scalar, 2, 1> d = lens.distort({p.x() / p.z(), p.y() / p.z()});
  return {intrinsics.fx * d.x() + intrinsics.cx, intrinsics.fy * d.y() + intrinsics.cy};
}

/// Returns the camera-frame point seen at continuous pixel (u, v) with depth z = depth_m.
/// With DistortionModel::none this is exactly Pinhole::deproject (same operation order).
template <class Scalar>
[[nodiscard]] ADAPT3R_NO_FP_CONTRACT Eigen::Matrix<Scalar, 3, 1> deproject_pixel(
    const Pinhole<Scalar>& intrinsics, const Distortion<Scalar>& lens, Scalar u, Scalar v,
    Scalar depth_m) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  if (lens.model == DistortionModel::none) return intrinsics.deproject(u, v, depth_m);
  const Eigen::Matrix<Scalar, 2, 1> n =
      lens.undistort({(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy});
  return {n.x() * depth_m, n.y() * depth_m, depth_m};
}

}  // namespace adapt3r
