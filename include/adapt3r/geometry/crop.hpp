// SPDX-License-Identifier: MIT
// Crop masks: a world axis-aligned box and the end-effector box, strict inequalities as the reference.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>

#include <Eigen/Core>

#include "adapt3r/config.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/geometry/rigid_transform.hpp"

namespace adapt3r {

/// An axis-aligned box; a point is inside iff lo < p < hi on every axis (STRICT, as the
/// reference's crop: points exactly on a face are outside, and NaN is never inside).
template <class Scalar>
struct Box3 {
  Eigen::Matrix<Scalar, 3, 1> lo = Eigen::Matrix<Scalar, 3, 1>::Constant(Scalar(-1));
  Eigen::Matrix<Scalar, 3, 1> hi = Eigen::Matrix<Scalar, 3, 1>::Constant(Scalar(1));

  /// Returns true iff lo < (x, y, z) < hi on every axis.
  [[nodiscard]] bool contains(Scalar x, Scalar y, Scalar z) const noexcept {
    // Bitwise, not short-circuit: six compares without branches (random clouds mispredict the
    // branches of a short-circuit version, and the crop loops can vectorise).
    const int inside = static_cast<int>(x > lo.x()) & static_cast<int>(y > lo.y()) &
                       static_cast<int>(z > lo.z()) & static_cast<int>(x < hi.x()) &
                       static_cast<int>(y < hi.y()) & static_cast<int>(z < hi.z());
    return inside != 0;
  }
};

/// Returns the reference's end-effector box in the hand frame: ((-1, -1, 0), (1, 1, 1)) metres
/// (the buffer `encoder.hand_frame_boundaries`), keeping the space in front of the gripper.
template <class Scalar>
[[nodiscard]] Box3<Scalar> default_hand_box() noexcept {
  Box3<Scalar> b;
  b.lo = {Scalar(-1), Scalar(-1), Scalar(0)};
  b.hi = {Scalar(1), Scalar(1), Scalar(1)};
  return b;
}

/// What happens to points a crop removes.
enum class MaskedPoints : std::uint8_t {
  zero_and_keep,  ///< multiplied by 0 and left in place: N is unchanged (the reference). Default.
  compact,        ///< removed; the kept points are packed in their original order
};

namespace detail {
[[nodiscard]] inline Status crop_status(Span<const std::uint8_t> keep) noexcept {
  for (std::uint8_t k : keep)
    if (k) return Status::ok;
  return keep.empty() ? Status::ok : Status::all_points_masked;
}
}  // namespace detail

/// keep[k] &= box.contains(p_k) for every point of the packed xyz array `points` (same frame as
/// the box, e.g. world). Initialise `keep` with the depth validity mask, or with 1s.
/// @return ok; all_points_masked if no point is kept (keep written); invalid_argument if
///         keep.size() * 3 != points.size() (nothing written).
template <class Scalar>
[[nodiscard]] Status crop_box(Span<const Scalar> points, const Box3<Scalar>& box,
                              Span<std::uint8_t> keep) noexcept {
  if (points.size() != keep.size() * 3) return Status::invalid_argument;
  const Scalar* p = points.data();
  for (std::size_t k = 0; k < keep.size(); ++k, p += 3)
    keep[k] = static_cast<std::uint8_t>(static_cast<int>(keep[k] != 0) &
                                        static_cast<int>(box.contains(p[0], p[1], p[2])));
  return detail::crop_status(keep);
}

/// keep[k] &= box_hand.contains(T_hand_world * p_k) for world points `points_world`, the point
/// transformed in RigidTransform's pinned float order (the reference crops in fp32 too).
/// @return as crop_box.
template <class Scalar>
[[nodiscard]] ADAPT3R_NO_FP_CONTRACT Status
crop_hand_box(Span<const Scalar> points_world, const RigidTransform<Scalar>& T_hand_world,
              const Box3<Scalar>& box_hand, Span<std::uint8_t> keep) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  if (points_world.size() != keep.size() * 3) return Status::invalid_argument;
  const auto& R = T_hand_world.R;
  const auto& t = T_hand_world.t;
  const Scalar* p = points_world.data();
  for (std::size_t k = 0; k < keep.size(); ++k, p += 3) {
    const Scalar x = p[0], y = p[1], z = p[2];
    const Scalar hx = ((x * R(0, 0) + y * R(0, 1)) + z * R(0, 2)) + t(0);
    const Scalar hy = ((x * R(1, 0) + y * R(1, 1)) + z * R(1, 2)) + t(1);
    const Scalar hz = ((x * R(2, 0) + y * R(2, 1)) + z * R(2, 2)) + t(2);
    keep[k] = static_cast<std::uint8_t>(static_cast<int>(keep[k] != 0) &
                                        static_cast<int>(box_hand.contains(hx, hy, hz)));
  }
  return detail::crop_status(keep);
}

/// Multiplies every masked point by 0, in place (the reference's `points * mask`: a negative
/// coordinate becomes -0, which no later stage distinguishes from +0). Non-finite coordinates
/// are set to +0 instead of inf*0 = NaN.
/// @return ok, or invalid_argument if keep.size() * 3 != points.size() (nothing written).
template <class Scalar>
[[nodiscard]] Status zero_masked(Span<Scalar> points, Span<const std::uint8_t> keep) noexcept {
  if (points.size() != keep.size() * 3) return Status::invalid_argument;
  Scalar* p = points.data();
  for (std::size_t k = 0; k < keep.size(); ++k, p += 3) {
    if (keep[k]) continue;
    for (int c = 0; c < 3; ++c) p[c] = std::isfinite(p[c]) ? p[c] * Scalar(0) : Scalar(0);
  }
  return Status::ok;
}

/// Copies the kept points, in order, to the front of `out` and sets *count to their number.
/// `out` needs room for every point (out.size() == points.size()); its tail is left untouched.
/// @return ok; all_points_masked if none is kept (*count = 0); invalid_argument on size mismatch.
template <class Scalar>
[[nodiscard]] Status compact_points(Span<const Scalar> points, Span<const std::uint8_t> keep,
                                    Span<Scalar> out, std::size_t* count) noexcept {
  ADAPT3R_ASSERT(count != nullptr, "compact_points: count is null");
  *count = 0;
  if (points.size() != keep.size() * 3 || out.size() != points.size())
    return Status::invalid_argument;
  std::size_t n = 0;
  for (std::size_t k = 0; k < keep.size(); ++k) {
    if (!keep[k]) continue;
    for (std::size_t c = 0; c < 3; ++c) out[3 * n + c] = points[3 * k + c];
    ++n;
  }
  *count = n;
  return n == 0 && !keep.empty() ? Status::all_points_masked : Status::ok;
}

}  // namespace adapt3r
