// SPDX-License-Identifier: MIT
// The authors' rotation conversion for absolute actions (configs.md §1.3–§1.6, their copy of
// pytorch3d's transforms): the network's 6-D rotation → matrix (Gram–Schmidt) → quaternion →
// axis-angle, the representation the environment receives.
#pragma once

#include <cmath>
#include <cstddef>

#include "adapt3r/config.hpp"
#include "adapt3r/core/status.hpp"

namespace adapt3r::policy {

/// Below this sine of the angle between the two 6-D vectors (or with either shorter than
/// kMinRotationVector) the Gram–Schmidt result is decided by rounding (configs.md §1.3: at
/// sin 1e-4 two correct float32 implementations differ by 1.8e-3), so it is reported instead.
inline constexpr double kMinRotation6dSine = 1e-4;
inline constexpr double kMinRotationVector = 1e-6;

/// d = (a1, a2) → R with rows b1, b2, b3 (row-major): b1 = a1/max(|a1|, 1e-12),
/// b2 = normalise(a2 − (b1·a2) b1) with the same clamp, b3 = b1 × b2 (the authors' order).
/// @return ok; non_finite_input for a NaN/inf entry; degenerate_rotation when a vector is
///   shorter than kMinRotationVector or sin∠(a1, a2) < kMinRotation6dSine. R is zeros unless ok.
template <class T>
[[nodiscard]] Status rotation_6d_to_matrix(const T* d, T* R) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  for (int i = 0; i < 9; ++i) R[i] = T(0);
  for (int i = 0; i < 6; ++i)
    if (!std::isfinite(d[i])) return Status::non_finite_input;
  const T* a1 = d;
  const T* a2 = d + 3;
  const T n1 = std::sqrt(a1[0] * a1[0] + a1[1] * a1[1] + a1[2] * a1[2]);
  const T n2 = std::sqrt(a2[0] * a2[0] + a2[1] * a2[1] + a2[2] * a2[2]);
  if (!(n1 >= T(kMinRotationVector)) || !(n2 >= T(kMinRotationVector)))
    return Status::degenerate_rotation;
  const T c1 = n1 > T(1e-12) ? n1 : T(1e-12);
  const T b1[3] = {a1[0] / c1, a1[1] / c1, a1[2] / c1};
  const T dot = b1[0] * a2[0] + b1[1] * a2[1] + b1[2] * a2[2];
  const T c[3] = {a2[0] - dot * b1[0], a2[1] - dot * b1[1], a2[2] - dot * b1[2]};
  const T nc = std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
  if (!(nc >= T(kMinRotation6dSine) * n2)) return Status::degenerate_rotation;
  const T cc = nc > T(1e-12) ? nc : T(1e-12);
  const T b2[3] = {c[0] / cc, c[1] / cc, c[2] / cc};
  const T b3[3] = {b1[1] * b2[2] - b1[2] * b2[1], b1[2] * b2[0] - b1[0] * b2[2],
                   b1[0] * b2[1] - b1[1] * b2[0]};
  for (int j = 0; j < 3; ++j) R[j] = b1[j], R[3 + j] = b2[j], R[6 + j] = b3[j];
  return Status::ok;
}

/// R (row-major) → quaternion (w, x, y, z) as pytorch3d's matrix_to_quaternion: the candidate of
/// the largest sqrt(t_k) (first on ties), divided by 2·max(q_k, 0.1), not re-normalised, then
/// negated if w < 0 (−0.0 is not flipped). configs.md §1.4.
template <class T>
void matrix_to_quaternion(const T* R, T* q) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  const T m00 = R[0], m01 = R[1], m02 = R[2], m10 = R[3], m11 = R[4], m12 = R[5], m20 = R[6],
          m21 = R[7], m22 = R[8];
  const T t[4] = {T(1) + m00 + m11 + m22, T(1) + m00 - m11 - m22, T(1) - m00 + m11 - m22,
                  T(1) - m00 - m11 + m22};
  T qa[4];
  for (int k = 0; k < 4; ++k) qa[k] = t[k] > T(0) ? std::sqrt(t[k]) : T(0);
  int best = 0;
  for (int k = 1; k < 4; ++k)
    if (qa[k] > qa[best]) best = k;
  const T sq = qa[best] * qa[best];
  T cand[4];
  switch (best) {
    case 0:
      cand[0] = sq, cand[1] = m21 - m12, cand[2] = m02 - m20, cand[3] = m10 - m01;
      break;
    case 1:
      cand[0] = m21 - m12, cand[1] = sq, cand[2] = m10 + m01, cand[3] = m02 + m20;
      break;
    case 2:
      cand[0] = m02 - m20, cand[1] = m10 + m01, cand[2] = sq, cand[3] = m12 + m21;
      break;
    default:
      cand[0] = m10 - m01, cand[1] = m20 + m02, cand[2] = m21 + m12, cand[3] = sq;
      break;
  }
  const T den = T(2) * (qa[best] > T(0.1) ? qa[best] : T(0.1));
  const bool flip = cand[0] / den < T(0);
  for (int i = 0; i < 4; ++i) {
    const T v = cand[i] / den;
    q[i] = flip ? -v : v;
  }
}

/// Quaternion (w ≥ 0, x, y, z) → axis-angle r = v / (0.5·sinc(h/π)), h = atan2(|v|, w): the angle
/// 2h in [0, π] times the axis (configs.md §1.5). r = 2v at h = 0.
template <class T>
void quaternion_to_axis_angle(const T* q, T* r) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  const T n = std::sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  const T h = std::atan2(n, q[0]);
  const T s = h == T(0) ? T(0.5) : T(0.5) * (std::sin(h) / h);
  for (int i = 0; i < 3; ++i) r[i] = q[1 + i] / s;
}

/// The whole conversion of one 6-D rotation to axis-angle, in T (the authors run it in float64
/// after aggregation and in float32 without; configs.md §1.2).
/// @return as rotation_6d_to_matrix; r is zeros unless ok.
template <class T>
[[nodiscard]] Status rotation_6d_to_axis_angle(const T* d, T* r) noexcept {
  T R[9], q[4];
  const Status s = rotation_6d_to_matrix(d, R);
  if (s != Status::ok) {
    r[0] = r[1] = r[2] = T(0);
    return s;
  }
  matrix_to_quaternion(R, q);
  quaternion_to_axis_angle(q, r);
  return Status::ok;
}

}  // namespace adapt3r::policy
