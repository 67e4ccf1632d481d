// SPDX-License-Identifier: MIT
// Loads the bundled sample observation, deprojects both cameras (the reference fp16 path), resizes
// to 32x32, crops (world box and end-effector box), moves to the hand frame, Fourier-encodes, and
// prints a summary. Usage: 02_sample_pipeline [observation.safetensors]
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "adapt3r/camera/depth.hpp"
#include "adapt3r/geometry/crop.hpp"
#include "adapt3r/geometry/deproject.hpp"
#include "adapt3r/geometry/fourier.hpp"
#include "adapt3r/geometry/resize.hpp"
#include "adapt3r/observation/observation.hpp"

using namespace adapt3r;

namespace {
// Parses "x,y,z" metadata; keeps `fallback` when the key is absent.
Eigen::Vector3f vec3_meta(const io::Safetensors& file, const char* key, Eigen::Vector3f fallback) {
  const std::string* s = file.metadata_value(key);
  if (s == nullptr) return fallback;
  const char* p = s->c_str();
  for (int i = 0; i < 3; ++i, ++p) fallback[i] = std::strtof(p, const_cast<char**>(&p));
  return fallback;
}
void print_bbox(const char* label, const std::vector<float>& pts, const std::vector<std::uint8_t>& keep) {
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = -lo;
  for (std::size_t k = 0; k < keep.size(); ++k)
    if (keep[k]) {
      lo = lo.cwiseMin(Eigen::Vector3f(pts[3 * k], pts[3 * k + 1], pts[3 * k + 2]));
      hi = hi.cwiseMax(Eigen::Vector3f(pts[3 * k], pts[3 * k + 1], pts[3 * k + 2]));
    }
  std::printf("  bounding box (%s): min (%.4f, %.4f, %.4f)  max (%.4f, %.4f, %.4f) m\n", label, lo.x(), lo.y(),
              lo.z(), hi.x(), hi.y(), hi.z());
}
int fail(const std::string& what) {
  std::fprintf(stderr, "02_sample_pipeline: %s\n", what.c_str());
  return 1;
}
}  // namespace

int main(int argc, char** argv) {
  const std::string path = argc > 1 ? argv[1] : "data/sample/observation.safetensors";
  auto loaded = load_observation(path, ObservationSpec::libero());
  if (!loaded) return fail(loaded.error().what());
  const Observation& obs = loaded.value().view;
  const std::size_t C = obs.n_cam, H = obs.height, W = obs.width, h = 32, w = 32, N = C * h * w;
  std::printf("%s: %zu cameras, %zux%zu, task_id %lld\n", path.c_str(), C, H, W, static_cast<long long>(obs.task_id));

  // Depth: u16 mm -> metres by float division. Reference policy: 0 mm stays a point at the camera
  // centre, and only the crops remove it (every reading is "valid", so `valid` is all ones).
  std::vector<float> depth_m(C * H * W);
  std::vector<std::uint8_t> valid(C * H * W);
  if (obs.depth_format != DepthFormat::u16_millimetres) return fail("this example expects u16 depth");
  if (decode_depth<float>(obs.depth_mm, Span<float>(depth_m), Span<std::uint8_t>(valid)) != Status::ok)
    return fail("depth decoding failed");
  std::vector<CameraSetup<float>> cams;
  std::vector<std::uint8_t> has_reading(C * H * W);
  for (std::size_t c = 0; c < C; ++c) {
    cams.push_back(obs.camera<float>(c));
    std::size_t with_depth = 0;
    for (std::size_t i = 0; i < H * W; ++i) {
      has_reading[c * H * W + i] = obs.depth_mm[c * H * W + i] != 0;
      with_depth += has_reading[c * H * W + i];
    }
    std::printf("  camera %zu: %zu points, %zu with a depth reading\n", c, H * W, with_depth);
  }

  // Deproject only the pixels the 128 -> 32 nearest resize keeps (identical to full + resize).
  std::vector<float> world(N * 3), hand(N * 3), emb(N * 60);
  std::vector<std::uint8_t> reading32(N), keep_world(N, 1), keep_hand(N, 1), keep(N);
  if (deproject_to_world_resized(Span<const CameraSetup<float>>(cams.data(), C), H, W,
                                 Span<const float>(depth_m.data(), depth_m.size()), h, w, Span<float>(world),
                                 NearestRule::floor, DeprojectPrecision::reference_fp16) != Status::ok)
    return fail("deprojection failed");
  if (resize_nearest(Span<const std::uint8_t>(has_reading.data(), has_reading.size()), C, H, W, 1,
                     Span<std::uint8_t>(reading32), h, w) != Status::ok)
    return fail("resize failed");
  std::size_t valid32 = 0;
  for (auto v : reading32) valid32 += v;

  Box3<float> world_box;
  world_box.lo = vec3_meta(loaded.value().file, "world_box_lo", {-0.5f, -0.6f, 0.0f});
  world_box.hi = vec3_meta(loaded.value().file, "world_box_hi", {0.5f, 0.6f, 2.0f});
  const auto T_hand_world = obs.T_hand_world<float>();
  const Span<const float> world_span(world.data(), world.size());
  (void)crop_box(world_span, world_box, Span<std::uint8_t>(keep_world));
  (void)crop_hand_box(world_span, T_hand_world, default_hand_box<float>(), Span<std::uint8_t>(keep_hand));
  std::size_t n_world = 0, n_hand = 0, n_both = 0, n_no_reading = 0;
  for (std::size_t k = 0; k < N; ++k) {
    keep[k] = keep_world[k] && keep_hand[k];
    n_world += keep_world[k];
    n_hand += keep_hand[k];
    n_both += keep[k];
    n_no_reading += keep[k] && !reading32[k];
  }
  std::printf("  resized to %zux%zu: %zu points, %zu with a depth reading\n", h, w, N, valid32);
  std::printf("  kept by the world box (%.2f,%.2f,%.2f)-(%.2f,%.2f,%.2f): %zu\n", world_box.lo.x(), world_box.lo.y(),
              world_box.lo.z(), world_box.hi.x(), world_box.hi.y(), world_box.hi.z(), n_world);
  std::printf("  kept by the end-effector box (-1,-1,0)-(1,1,1) in the hand frame: %zu\n", n_hand);
  std::printf("  kept by both: %zu (of which without a depth reading: %zu)\n", n_both, n_no_reading);
  if (n_both == 0) return fail("every point was cropped");
  print_bbox("world, kept", world, keep);

  // Reference order: zero the masked points, then move everything to the hand frame and encode.
  if (zero_masked(Span<float>(world), Span<const std::uint8_t>(keep.data(), N)) != Status::ok ||
      transform_points(T_hand_world, world_span, Span<float>(hand)) != Status::ok ||
      fourier_encode(Span<const float>(hand.data(), hand.size()), Span<float>(emb)) != Status::ok)
    return fail("transform or encoding failed");
  print_bbox("hand frame, kept", hand, keep);
  double sum = 0;
  for (float e : emb) sum += e;
  std::printf("  Fourier encoding: %zu x 60 values (L = 10, reference layout), sum %.6f\n", N, sum);
  return 0;
}
