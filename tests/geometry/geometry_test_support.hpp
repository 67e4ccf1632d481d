// SPDX-License-Identifier: MIT
// Test helper: random rigid transforms and ray-cast depth images of analytic scenes.
#pragma once

#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Geometry>

#include "adapt3r/camera/pinhole.hpp"
#include "adapt3r/geometry/rigid_transform.hpp"

namespace adapt3r::test {

/// A uniformly random rotation (from a normalised Gaussian quaternion) and a translation in
/// [-scale, scale]^3.
template <class Scalar>
RigidTransform<Scalar> random_transform(std::mt19937& rng, double scale = 1.0) {
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(-scale, scale);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  q.normalize();
  RigidTransform<Scalar> T;
  T.R = q.toRotationMatrix().cast<Scalar>();
  T.t = Eigen::Vector3d(u(rng), u(rng), u(rng)).cast<Scalar>();
  return T;
}

/// A camera at `eye` looking at `target` (OpenCV axes: z forward, y down, x right), as T_world_camera.
inline RigidTransform<double> look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                                      const Eigen::Vector3d& up = Eigen::Vector3d::UnitZ()) {
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = z.cross(up).normalized();
  const Eigen::Vector3d y = z.cross(x);
  RigidTransform<double> T;
  T.R.col(0) = x;
  T.R.col(1) = y;
  T.R.col(2) = z;
  T.t = eye;
  return T;
}

/// Ray-casts depth (z along the optical axis, metres; 0 where the ray misses) of the world plane
/// n . p = c, in double, for pixel coordinates given by `k`.
inline std::vector<double> render_plane(const Pinhole<double>& k,
                                        const RigidTransform<double>& T_world_camera, int height,
                                        int width, const Eigen::Vector3d& n, double c) {
  std::vector<double> depth(static_cast<std::size_t>(height * width), 0.0);
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      const Eigen::Vector3d dir_c((k.pixel_coordinate(u) - k.cx) / k.fx,
                                  (k.pixel_coordinate(v) - k.cy) / k.fy, 1);
      const Eigen::Vector3d dir_w = T_world_camera.R * dir_c;
      const double denom = n.dot(dir_w);
      if (std::abs(denom) < 1e-12) continue;
      const double t = (c - n.dot(T_world_camera.t)) / denom;  // depth, since dir_c.z == 1
      if (t > 0) depth[static_cast<std::size_t>(v * width + u)] = t;
    }
  }
  return depth;
}

/// Ray-casts depth of a world sphere (centre, radius): the nearest positive hit, 0 on a miss.
inline std::vector<double> render_sphere(const Pinhole<double>& k,
                                         const RigidTransform<double>& T_world_camera, int height,
                                         int width, const Eigen::Vector3d& centre, double radius) {
  std::vector<double> depth(static_cast<std::size_t>(height * width), 0.0);
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      const Eigen::Vector3d dir_c((k.pixel_coordinate(u) - k.cx) / k.fx,
                                  (k.pixel_coordinate(v) - k.cy) / k.fy, 1);
      const Eigen::Vector3d d = T_world_camera.R * dir_c;
      const Eigen::Vector3d o = T_world_camera.t - centre;
      const double a = d.dot(d), b = 2 * o.dot(d), cc = o.dot(o) - radius * radius;
      const double disc = b * b - 4 * a * cc;
      if (disc < 0) continue;
      const double t = (-b - std::sqrt(disc)) / (2 * a);
      if (t > 0) depth[static_cast<std::size_t>(v * width + u)] = t;
    }
  }
  return depth;
}

}  // namespace adapt3r::test
