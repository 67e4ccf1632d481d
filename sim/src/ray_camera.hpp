// SPDX-License-Identifier: MIT
// A headless, CPU-only, deterministic RGB-D camera over MuJoCo's ray queries (mj_ray): one ray per
// pixel, through the pixel the observation format's intrinsics name (OpenCV axes, integer pixel
// index, cx = W/2, cy = H/2, f = (H/2) / tan(fovy/2) — the authors' LIBERO conventions), so our
// deprojection of the depth lands on the simulated surfaces (sim/tests/test_sim.cpp). Why rays and
// not MuJoCo's OpenGL renderer: docs/sim.md.
#pragma once

#include <mujoco/mujoco.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

namespace adapt3r::sim {

/// One camera's frame: RGB u8 [H, W, 3], depth in metres along the optical axis [H, W] (0 where
/// the ray hits nothing), K row-major [3, 3], T_world_camera row-major [4, 4] (OpenCV axes:
/// x right, y down, z forward).
struct CameraFrame {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;
  std::vector<float> depth_m;
  std::vector<int> geom;  ///< [H, W] the MuJoCo geom each pixel's ray hit, -1 for none
  std::array<float, 9> K{};
  std::array<float, 16> T_world_camera{};
};

/// The pose of MuJoCo camera `cam` in OpenCV axes: MuJoCo's camera looks along its −z with y up,
/// so R_world_cv = R_world_mj · diag(1, −1, −1).
inline std::array<double, 16> camera_pose_cv(const mjData* d, int cam) {
  const mjtNum* R = d->cam_xmat + 9 * cam;  // row-major, columns = camera axes in world
  const mjtNum* p = d->cam_xpos + 3 * cam;
  std::array<double, 16> T{};
  for (std::size_t r = 0; r < 3; ++r) {
    T[4 * r + 0] = R[3 * r + 0];
    T[4 * r + 1] = -R[3 * r + 1];
    T[4 * r + 2] = -R[3 * r + 2];
    T[4 * r + 3] = p[r];
  }
  T[15] = 1;
  return T;
}

namespace detail {

// Outward unit normal of geom g at world point x (analytic per primitive; +z for planes).
inline std::array<double, 3> geom_normal(const mjModel* m, const mjData* d, int g,
                                         const double* x) {
  const mjtNum* R = d->geom_xmat + 9 * g;
  const mjtNum* c = d->geom_xpos + 3 * g;
  const mjtNum* s = m->geom_size + 3 * g;
  double local[3], n[3] = {0, 0, 1};
  for (int j = 0; j < 3; ++j)
    local[j] = R[j] * (x[0] - c[0]) + R[3 + j] * (x[1] - c[1]) + R[6 + j] * (x[2] - c[2]);
  switch (m->geom_type[g]) {
    case mjGEOM_BOX: {
      int best = 0;
      double score = -1;
      for (int j = 0; j < 3; ++j) {
        const double v = std::fabs(local[j]) / s[j];
        if (v > score) score = v, best = j;
      }
      n[0] = n[1] = n[2] = 0;
      n[best] = local[best] < 0 ? -1 : 1;
      break;
    }
    case mjGEOM_CYLINDER: {
      const double radial = std::hypot(local[0], local[1]) / s[0];
      const double axial = std::fabs(local[2]) / s[1];
      if (axial >= radial) {
        n[0] = n[1] = 0;
        n[2] = local[2] < 0 ? -1 : 1;
      } else {
        const double r = std::hypot(local[0], local[1]);
        n[0] = local[0] / r, n[1] = local[1] / r, n[2] = 0;
      }
      break;
    }
    case mjGEOM_SPHERE: {
      const double r = std::sqrt(local[0] * local[0] + local[1] * local[1] + local[2] * local[2]);
      for (int j = 0; j < 3; ++j) n[j] = local[j] / r;
      break;
    }
    default:
      break;
  }
  return {R[0] * n[0] + R[1] * n[1] + R[2] * n[2], R[3] * n[0] + R[4] * n[1] + R[5] * n[2],
          R[6] * n[0] + R[7] * n[1] + R[8] * n[2]};
}

}  // namespace detail

/// Renders camera `cam` at width × height. Colour: the geom's rgba, Lambert-shaded by one fixed
/// directional light, the geom named "table" with a 5 cm checkerboard (so the table has texture
/// for the features). Deterministic: the same state gives the same bytes.
inline void render(const mjModel* m, const mjData* d, int cam, int width, int height,
                   CameraFrame& out) {
  out.width = width;
  out.height = height;
  const auto W = static_cast<std::size_t>(width), H = static_cast<std::size_t>(height);
  out.rgb.assign(W * H * 3, 0);
  out.depth_m.assign(W * H, 0.0f);
  out.geom.assign(W * H, -1);
  const double fovy = m->cam_fovy[cam] * M_PI / 180.0;
  const double f = 0.5 * height / std::tan(0.5 * fovy);
  const double cx = 0.5 * width, cy = 0.5 * height;
  out.K = {static_cast<float>(f),
           0,
           static_cast<float>(cx),
           0,
           static_cast<float>(f),
           static_cast<float>(cy),
           0,
           0,
           1};
  const std::array<double, 16> T = camera_pose_cv(d, cam);
  for (std::size_t i = 0; i < 16; ++i) out.T_world_camera[i] = static_cast<float>(T[i]);
  const int table = mj_name2id(m, mjOBJ_GEOM, "table");
  const double light_norm = std::sqrt(0.3 * 0.3 + 0.2 * 0.2 + 1.0);
  const double light[3] = {0.3 / light_norm, 0.2 / light_norm, 1.0 / light_norm};
  const mjtNum origin[3] = {T[3], T[7], T[11]};
  for (std::size_t v = 0; v < H; ++v)
    for (std::size_t u = 0; u < W; ++u) {
      const double dc[3] = {(static_cast<double>(u) - cx) / f, (static_cast<double>(v) - cy) / f,
                            1.0};
      const double len = std::sqrt(dc[0] * dc[0] + dc[1] * dc[1] + 1.0);
      mjtNum dir[3];
      for (std::size_t r = 0; r < 3; ++r)
        dir[r] = (T[4 * r] * dc[0] + T[4 * r + 1] * dc[1] + T[4 * r + 2] * dc[2]) / len;
      int geom = -1;
      const mjtNum t = mj_ray(m, d, origin, dir, nullptr, 1, -1, &geom);
      if (t < 0 || geom < 0) continue;  // nothing hit: depth 0 (invalid), black
      const std::size_t px = v * W + u;
      out.depth_m[px] = static_cast<float>(t / len);  // along the optical axis
      out.geom[px] = geom;
      const double x[3] = {origin[0] + t * dir[0], origin[1] + t * dir[1], origin[2] + t * dir[2]};
      const float* rgba = m->geom_rgba + 4 * geom;
      double shade = 1.0;
      if (geom == table && ((static_cast<long>(std::floor(x[0] / 0.05)) +
                             static_cast<long>(std::floor(x[1] / 0.05))) &
                            1))
        shade = 0.8;
      const std::array<double, 3> n = detail::geom_normal(m, d, geom, x);
      const double lambert = n[0] * light[0] + n[1] * light[1] + n[2] * light[2];
      shade *= 0.45 + 0.55 * (lambert > 0 ? lambert : 0);
      for (std::size_t c = 0; c < 3; ++c) {
        const double value = 255.0 * rgba[c] * shade;
        out.rgb[3 * px + c] = static_cast<std::uint8_t>(value < 0     ? 0
                                                        : value > 255 ? 255
                                                                      : std::lround(value));
      }
    }
}

}  // namespace adapt3r::sim
