// SPDX-License-Identifier: MIT
// Rigid transforms T_a_b (p_a = T_a_b * p_b): compose, invert, apply to points in a pinned order.
#pragma once

#include <cmath>
#include <cstddef>

#include <Eigen/Core>

#include "adapt3r/config.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"

namespace adapt3r {

/// A rigid transform T_a_b = [R t; 0 1] mapping frame-b coordinates to frame a:
/// p_a = T_a_b * p_b = R p_b + t, and T_a_c = T_a_b * T_b_c.
///
/// Points are mapped in a pinned float evaluation order, per output row i,
/// `((x * R(i,0) + y * R(i,1)) + z * R(i,2)) + t(i)`, never fused into FMAs: this is the order
/// encoder.md's corrections fix for the hand frame (no order is canonical, the reference's own
/// einsum differs from it in about 15 % of coordinates; ours is fixed so results are portable).
template <class Scalar>
struct RigidTransform {
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix4 = Eigen::Matrix<Scalar, 4, 4>;

  Matrix3 R = Matrix3::Identity();
  Vector3 t = Vector3::Zero();

  [[nodiscard]] static RigidTransform identity() noexcept { return {}; }

  /// Returns the transform of a row-major 4x4 homogeneous matrix (the bottom row is not read).
  /// @pre m_row_major points to 16 values.
  [[nodiscard]] static RigidTransform from_matrix(const Scalar* m_row_major) noexcept {
    ADAPT3R_ASSERT(m_row_major != nullptr, "RigidTransform::from_matrix: m_row_major is null");
    RigidTransform T;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) T.R(i, j) = m_row_major[4 * i + j];
      T.t(i) = m_row_major[4 * i + 3];
    }
    return T;
  }

  /// Returns the 4x4 homogeneous matrix [R t; 0 0 0 1].
  [[nodiscard]] Matrix4 matrix() const noexcept {
    Matrix4 m = Matrix4::Identity();
    m.template topLeftCorner<3, 3>() = R;
    m.template topRightCorner<3, 1>() = t;
    return m;
  }

  /// Returns T_b_a = [R^T, -R^T t] (exact inverse for a rotation R).
  [[nodiscard]] RigidTransform inverse() const noexcept {
    RigidTransform inv;
    inv.R = R.transpose();
    inv.t = -(inv.R * t);
    return inv;
  }

  /// Returns T_a_c = T_a_b * T_b_c.
  [[nodiscard]] RigidTransform operator*(const RigidTransform& T_b_c) const noexcept {
    RigidTransform T_a_c;
    T_a_c.R = R * T_b_c.R;
    T_a_c.t = R * T_b_c.t + t;
    return T_a_c;
  }

  /// Returns p_a = T_a_b * p_b in the pinned order (see the class comment).
  [[nodiscard]] ADAPT3R_NO_FP_CONTRACT Vector3 operator*(const Vector3& p_b) const noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    Vector3 p_a;
    for (int i = 0; i < 3; ++i)
      p_a(i) = ((p_b.x() * R(i, 0) + p_b.y() * R(i, 1)) + p_b.z() * R(i, 2)) + t(i);
    return p_a;
  }

  /// Returns `ok` if every entry is finite and R is a rotation within `tol` (|R^T R - I| and
  /// |det R - 1| entrywise), else invalid_pose. A float32 pose read from a file passes with
  /// tol = 1e-4 (the default).
  [[nodiscard]] Status validate(Scalar tol = Scalar(1e-4)) const noexcept {
    if (!R.allFinite() || !t.allFinite()) return Status::invalid_pose;
    const Matrix3 e = R.transpose() * R - Matrix3::Identity();
    // det R = R.col(0) · (R.col(1) × R.col(2)), written out so only Eigen/Core is needed.
    const Scalar det = R(0, 0) * (R(1, 1) * R(2, 2) - R(2, 1) * R(1, 2)) -
                       R(1, 0) * (R(0, 1) * R(2, 2) - R(2, 1) * R(0, 2)) +
                       R(2, 0) * (R(0, 1) * R(1, 2) - R(1, 1) * R(0, 2));
    if (e.cwiseAbs().maxCoeff() > tol || std::abs(det - Scalar(1)) > tol)
      return Status::invalid_pose;
    return Status::ok;
  }

  /// Returns this transform with scalar type `Other` (entrywise static_cast).
  template <class Other>
  [[nodiscard]] RigidTransform<Other> cast() const noexcept {
    RigidTransform<Other> T;
    T.R = R.template cast<Other>();
    T.t = t.template cast<Other>();
    return T;
  }
};

using RigidTransformf = RigidTransform<float>;
using RigidTransformd = RigidTransform<double>;

/// Writes p_a = T_a_b * p_b for every point of a packed xyz array (point k at [3k, 3k+3)), in
/// the pinned order. `p_a` may alias `p_b` exactly (in place); partial overlap is not allowed.
/// @return ok, or invalid_argument if the sizes differ or are not a multiple of 3 (nothing written).
template <class Scalar>
[[nodiscard]] ADAPT3R_NO_FP_CONTRACT Status transform_points(const RigidTransform<Scalar>& T_a_b,
                                                             Span<const Scalar> p_b,
                                                             Span<Scalar> p_a) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  if (p_a.size() != p_b.size() || p_b.size() % 3 != 0) return Status::invalid_argument;
  const Scalar r00 = T_a_b.R(0, 0), r01 = T_a_b.R(0, 1), r02 = T_a_b.R(0, 2), t0 = T_a_b.t(0);
  const Scalar r10 = T_a_b.R(1, 0), r11 = T_a_b.R(1, 1), r12 = T_a_b.R(1, 2), t1 = T_a_b.t(1);
  const Scalar r20 = T_a_b.R(2, 0), r21 = T_a_b.R(2, 1), r22 = T_a_b.R(2, 2), t2 = T_a_b.t(2);
  const std::size_t n = p_b.size() / 3;
  const Scalar* in = p_b.data();
  Scalar* out = p_a.data();
  for (std::size_t k = 0; k < n; ++k) {
    const Scalar x = in[3 * k], y = in[3 * k + 1], z = in[3 * k + 2];
    out[3 * k] = ((x * r00 + y * r01) + z * r02) + t0;
    out[3 * k + 1] = ((x * r10 + y * r11) + z * r12) + t1;
    out[3 * k + 2] = ((x * r20 + y * r21) + z * r22) + t2;
  }
  return Status::ok;
}

}  // namespace adapt3r
