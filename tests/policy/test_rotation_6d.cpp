// SPDX-License-Identifier: MIT
// The 6-D → axis-angle conversion of absolute actions (policy/rotation_6d.hpp, configs.md §1.3–
// §1.6), checked against rotations built another way (Rodrigues' formula, Eigen), in float and
// double: the round trip of random rotations, the exact 180° cases, the Gram–Schmidt order, and
// a status with zeros for degenerate or non-finite 6-D inputs.
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <random>
#include <type_traits>

#include "adapt3r/policy/rotation_6d.hpp"

using namespace adapt3r;
using policy::rotation_6d_to_axis_angle;

namespace {

// R = exp([r]x), in double.
Eigen::Matrix3d rodrigues(const double* r) {
  const Eigen::Vector3d v(r[0], r[1], r[2]);
  const double th = v.norm();
  if (th == 0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(th, v / th).toRotationMatrix();
}

// |A - B| (Frobenius): about sqrt(8)·sin(angle/2) for rotations, and exact near 0, unlike the
// angle from acos(trace).
double distance(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) { return (a - b).norm(); }

}  // namespace

TEST_CASE_TEMPLATE(
    "a rotation's first two rows, scaled and skewed, come back as its axis-angle (angle in [0, "
    "pi])",
    T, float, double) {
  std::mt19937_64 g(7);
  std::normal_distribution<double> n(0, 1);
  std::uniform_real_distribution<double> u(0.2, 3.0);
  const double tol = std::is_same_v<T, float> ? 2e-6 : 1e-12;
  for (int k = 0; k < 2000; ++k) {
    const Eigen::Quaterniond q = Eigen::Quaterniond(n(g), n(g), n(g), n(g)).normalized();
    const Eigen::Matrix3d R = q.toRotationMatrix();
    // The second vector only has to span the plane with the first (Gram–Schmidt keeps a1).
    const double s1 = u(g), s2 = u(g), mix = n(g);
    T d[6];
    for (int j = 0; j < 3; ++j) {
      d[j] = static_cast<T>(s1 * R(0, j));
      d[3 + j] = static_cast<T>(s2 * R(1, j) + mix * R(0, j));
    }
    T r[3];
    REQUIRE(rotation_6d_to_axis_angle(d, r) == Status::ok);
    const double rd[3] = {r[0], r[1], r[2]};
    const double th = std::sqrt(rd[0] * rd[0] + rd[1] * rd[1] + rd[2] * rd[2]);
    CHECK(th <= M_PI + 1e-6);
    CHECK(distance(rodrigues(rd), R) <= tol);
  }
}

TEST_CASE_TEMPLATE(
    "the identity is zero, and the exact half turns keep the largest component positive", T, float,
    double) {
  const T pi = static_cast<T>(M_PI);
  struct Case {
    T d[6];
    T want[3];
  };
  const Case cases[] = {{{1, 0, 0, 0, 1, 0}, {0, 0, 0}},
                        {{1, 0, 0, 0, -1, 0}, {pi, 0, 0}},   // diag(1, -1, -1)
                        {{-1, 0, 0, 0, 1, 0}, {0, pi, 0}},   // diag(-1, 1, -1)
                        {{-1, 0, 0, 0, -1, 0}, {0, 0, pi}},  // diag(-1, -1, 1)
                        {{0, 1, 0, -1, 0, 0}, {0, 0, -pi / 2}}};
  for (const Case& c : cases) {
    T r[3];
    REQUIRE(rotation_6d_to_axis_angle(c.d, r) == Status::ok);
    for (int i = 0; i < 3; ++i)
      CHECK(static_cast<double>(r[i]) == doctest::Approx(c.want[i]).epsilon(1e-6));
  }
}

TEST_CASE_TEMPLATE("Gram-Schmidt keeps the first vector's direction, whatever the second's length",
                   T, float, double) {
  // a1 along x; a2 in the x-y plane at any length: the rotation is the identity.
  for (double len : {1e-3, 1.0, 1e3}) {
    const T d[6] = {2, 0, 0, static_cast<T>(0.7 * len), static_cast<T>(len), 0};
    T r[3];
    REQUIRE(rotation_6d_to_axis_angle(d, r) == Status::ok);
    for (T v : r) CHECK(std::abs(static_cast<double>(v)) <= 1e-7);
  }
}

TEST_CASE_TEMPLATE("a zero, parallel or non-finite 6-D rotation is a status with zeros, never NaN",
                   T, float, double) {
  const T nan = std::numeric_limits<T>::quiet_NaN(), inf = std::numeric_limits<T>::infinity();
  struct Case {
    T d[6];
    Status want;
  };
  const Case cases[] = {
      {{0, 0, 0, 0, 1, 0}, Status::degenerate_rotation},        // a1 = 0
      {{1, 2, 3, 0, 0, 0}, Status::degenerate_rotation},        // a2 = 0
      {{1, 2, 3, 2, 4, 6}, Status::degenerate_rotation},        // parallel
      {{1, 2, 3, -1, -2, -3}, Status::degenerate_rotation},     // antiparallel
      {{1, 0, 0, 1, T(1e-6), 0}, Status::degenerate_rotation},  // sin 1e-6 < 1e-4
      {{1, 0, 0, 0, nan, 0}, Status::non_finite_input},
      {{inf, 0, 0, 0, 1, 0}, Status::non_finite_input},
  };
  for (const Case& c : cases) {
    T r[3] = {1, 1, 1};
    CHECK(rotation_6d_to_axis_angle(c.d, r) == c.want);
    for (T v : r) CHECK(v == T(0));
  }
  const T barely[6] = {1, 0, 0, 1, T(1e-3), 0};  // sin 1e-3: decided, so converted
  T r[3];
  CHECK(rotation_6d_to_axis_angle(barely, r) == Status::ok);
}
