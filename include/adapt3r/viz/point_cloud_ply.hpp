// SPDX-License-Identifier: MIT
// The kept point cloud as a PLY file (ASCII, opens in Open3D, MeshLab and CloudCompare): every
// point the crops kept, in the hand frame, with its pixel's colour and two properties: `selected`
// (1 for the FPS-selected points) and `attention` (their pooling weight averaged over the heads,
// 0 for the others). Off the control loop: it allocates and writes a file.
#pragma once

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "adapt3r/core/result.hpp"
#include "adapt3r/viz/attention_overlay.hpp"

namespace adapt3r::viz {

/// Writes `v`'s kept cloud to `path`. Errors: invalid_argument for inconsistent views, io_error
/// naming the file when it cannot be written.
template <class Scalar>
[[nodiscard]] VoidResult write_point_cloud_ply(const std::string& path,
                                               const StageViews<Scalar>& v) {
  if (v.validate() != Status::ok)
    return make_error(ErrorCode::invalid_argument,
                      path + ": the stage views are inconsistent (sizes or FPS indices)");
  const std::size_t N = v.cloud_points(), gh = v.grid_height, gw = v.grid_width;
  std::vector<double> attention(N, 0.0);
  std::vector<unsigned char> selected(N, 0);
  for (std::size_t k = 0; k < v.fps_indices.size(); ++k) {
    const auto i = static_cast<std::size_t>(v.fps_indices[k]);
    selected[i] = 1;
    attention[i] = static_cast<double>(v.mean_attention(k));
  }
  std::size_t kept = 0;
  for (std::size_t i = 0; i < N; ++i) kept += v.mask[i] != 0;
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "w"),
                                                          &std::fclose);
  if (!f) return make_error(ErrorCode::io_error, path + ": cannot open for writing");
  std::fprintf(f.get(),
               "ply\nformat ascii 1.0\ncomment adapt3r: kept points in the hand frame\n"
               "element vertex %zu\nproperty float x\nproperty float y\nproperty float z\n"
               "property uchar red\nproperty uchar green\nproperty uchar blue\n"
               "property uchar selected\nproperty float attention\nend_header\n",
               kept);
  for (std::size_t i = 0; i < N; ++i) {
    if (v.mask[i] == 0) continue;
    const auto [py, px] = v.source_pixel(i);
    const std::uint8_t* c =
        v.rgb.data() + ((i / (gh * gw)) * v.height * v.width + py * v.width + px) * 3;
    std::fprintf(f.get(), "%.9g %.9g %.9g %u %u %u %u %.9g\n",
                 static_cast<double>(v.points_hand[3 * i]),
                 static_cast<double>(v.points_hand[3 * i + 1]),
                 static_cast<double>(v.points_hand[3 * i + 2]), c[0], c[1], c[2],
                 static_cast<unsigned>(selected[i]), attention[i]);
  }
  if (std::ferror(f.get())) return make_error(ErrorCode::io_error, path + ": write failed");
  return Ok{};
}

}  // namespace adapt3r::viz
