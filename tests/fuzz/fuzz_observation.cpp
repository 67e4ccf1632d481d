// SPDX-License-Identifier: MIT
// libFuzzer target: arbitrary bytes as an observation file → read_observation (zero-copy and with
// an ObservationStorage for converted copies) with the LIBERO
// spec and with a one-camera spec of any size; an accepted observation then goes through the
// geometry stage that consumes it: depth decoding, deprojection to world of every camera (native
// at full size, the reference fp16 path resized to H/4 x W/4), world-box and hand-box crops,
// zeroing, the hand-frame transform and the Fourier encoding.
// Invariants beyond "no crash, no UB": every call returns a status; every value written to an
// output (depth, points, masks, encoding) is finite whatever the status (NaN never leaks out).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "adapt3r/camera/depth.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/geometry/crop.hpp"
#include "adapt3r/geometry/deproject.hpp"
#include "adapt3r/geometry/fourier.hpp"
#include "adapt3r/geometry/rigid_transform.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/observation/observation.hpp"
#include "fuzz_support.hpp"

using namespace adapt3r;
using adapt3r_fuzz::all_finite;
using adapt3r_fuzz::require;

namespace {

// Images above this many pixels per camera are read but not deprojected (keeps inputs fast).
constexpr std::size_t kMaxPixels = 256 * 256;

void check_mask(const std::vector<std::uint8_t>& keep, Status s) {
  std::size_t kept = 0;
  for (std::uint8_t k : keep) {
    require(k == 0 || k == 1, "crop masks are 0/1");
    kept += k;
  }
  require(s == Status::ok || s == Status::all_points_masked, "crop status");
  require((s == Status::all_points_masked) == (kept == 0 && !keep.empty()),
          "all_points_masked iff none kept");
}

void geometry_stage(const Observation& obs) {
  const std::size_t C = obs.n_cam, H = obs.height, W = obs.width, pixels = C * H * W;
  if (C == 0 || H * W > kMaxPixels) return;
  std::vector<float> depth_m(pixels);
  std::vector<std::uint8_t> valid(pixels);
  DepthDecoding<float> dd;
  dd.u16_units_per_metre = obs.depth_units_per_metre;  // the reader accepts only finite, > 0
  require(obs.depth_units_per_metre > 0.0f && std::isfinite(obs.depth_units_per_metre),
          "depth_units_per_metre finite and > 0");
  const Status ds =
      obs.depth_format == DepthFormat::u16_millimetres
          ? decode_depth<float>(obs.depth_mm, Span<float>(depth_m), Span<std::uint8_t>(valid), dd)
          : decode_depth<float>(obs.depth_m, Span<float>(depth_m), Span<std::uint8_t>(valid), dd);
  require(ds == Status::ok || ds == Status::no_valid_depth, "decode_depth status");
  require(all_finite(depth_m.data(), depth_m.size()), "decoded depth finite");

  std::vector<CameraSetup<float>> cams;
  for (std::size_t c = 0; c < C; ++c) cams.push_back(obs.camera<float>(c));
  const Span<const CameraSetup<float>> cam_span(cams.data(), cams.size());
  const Span<const float> depth_span(depth_m.data(), depth_m.size());
  const auto T_hand_world = obs.T_hand_world<float>();
  Box3<float> world_box;
  world_box.lo = {-0.5f, -0.6f, 0.0f};
  world_box.hi = {0.5f, 0.6f, 2.0f};

  // Native precision, full size.
  std::vector<float> world(pixels * 3);
  const Status s_full = deproject_to_world(cam_span, H, W, depth_span, Span<float>(world));
  require(s_full == Status::ok || s_full == Status::non_finite_input ||
              s_full == Status::invalid_intrinsics || s_full == Status::invalid_pose,
          "deproject_to_world status");
  require(all_finite(world.data(), world.size()), "world points finite (native)");
  std::vector<std::uint8_t> keep(valid);
  check_mask(keep, crop_box(Span<const float>(world.data(), world.size()), world_box,
                            Span<std::uint8_t>(keep)));

  // The reference's fp16 path (native with a lens, as the encoder) on the pixels a nearest
  // resize to H/4 x W/4 keeps, then the rest of the stage the encoder runs on them.
  const std::size_t h = H >= 4 ? H / 4 : 1, w = W >= 4 ? W / 4 : 1, n = C * h * w;
  std::vector<float> small(n * 3), hand(n * 3), emb(n * 60);
  bool lens = false;
  for (const CameraSetup<float>& cam : cams) lens |= cam.lens.model != DistortionModel::none;
  const Status s_fp16 = deproject_to_world_resized(
      cam_span, H, W, depth_span, h, w, Span<float>(small), NearestRule::floor,
      lens ? DeprojectPrecision::native : DeprojectPrecision::reference_fp16);
  require(s_fp16 == Status::ok || s_fp16 == Status::non_finite_input ||
              s_fp16 == Status::invalid_intrinsics || s_fp16 == Status::invalid_pose,
          "deproject_to_world_resized status");
  require(all_finite(small.data(), small.size()), "world points finite (fp16)");
  const Span<const float> small_span(small.data(), small.size());
  std::vector<std::uint8_t> keep_world(n, 1), keep_hand(n, 1), keep_both(n);
  check_mask(keep_world, crop_box(small_span, world_box, Span<std::uint8_t>(keep_world)));
  check_mask(keep_hand, crop_hand_box(small_span, T_hand_world, default_hand_box<float>(),
                                      Span<std::uint8_t>(keep_hand)));
  for (std::size_t k = 0; k < n; ++k) keep_both[k] = keep_world[k] & keep_hand[k];
  require(
      zero_masked(Span<float>(small), Span<const std::uint8_t>(keep_both.data(), n)) == Status::ok,
      "zero_masked");
  require(all_finite(small.data(), small.size()), "zeroed points finite");
  require(transform_points(T_hand_world, small_span, Span<float>(hand)) == Status::ok,
          "transform_points");
  const Status fe = fourier_encode(Span<const float>(hand.data(), hand.size()), Span<float>(emb));
  require(fe == Status::ok || fe == Status::non_finite_input, "fourier_encode status");
  require(all_finite(emb.data(), emb.size()), "Fourier encoding finite");
}

void check_accepted(const Observation& obs, const ObservationSpec& spec) {
  if (spec.n_cam) require(obs.n_cam == spec.n_cam, "n_cam as the spec");
  if (spec.height)
    require(obs.height == spec.height && obs.width == spec.width, "size as the spec");
  const std::size_t pixels = obs.n_cam * obs.height * obs.width;
  require(obs.rgb.size() == pixels * 3, "rgb size");
  require((obs.depth_format == DepthFormat::u16_millimetres ? obs.depth_mm.size()
                                                            : obs.depth_m.size()) == pixels,
          "depth size");
  require(obs.intrinsics.size() == obs.n_cam * 9 && obs.extrinsics.size() == obs.n_cam * 16,
          "camera sizes");
  require(obs.hand_mat_inv.size() == 16, "hand_mat_inv size");
  require(obs.task_id >= 0, "task_id >= 0");
  require(obs.n_proprio <= Observation::kMaxProprio, "proprio count");
  for (const ProprioSpec& p : spec.proprio)
    require(obs.find_proprio(p.name).size() == p.dim, "proprio dims");
  if (spec.require_task_emb) require(obs.task_emb.size() == spec.task_emb_dim, "task_emb size");
}

void run(const io::Safetensors& file, const ObservationSpec& spec) {
  // With storage, tensors that cannot be aliased (libFuzzer's buffers are often misaligned) are
  // converted into copies; without it they are `unsupported`. Anything accepted zero-copy must
  // also be accepted with storage.
  ObservationStorage storage;
  auto copied = read_observation(file, spec, &storage);
  auto viewed = read_observation(file, spec);
  if (viewed) require(copied.ok(), "accepted zero-copy but rejected with storage");
  if (!viewed) require(!viewed.error().message.empty(), "read_observation error message");
  if (!copied) {
    require(!copied.error().message.empty(), "read_observation error message");
    return;
  }
  check_accepted(copied.value(), spec);
  geometry_stage(copied.value());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  auto file =
      io::Safetensors::parse(Span<const std::byte>(reinterpret_cast<const std::byte*>(data), size));
  if (!file) return 0;  // the container itself: fuzz_safetensors' job
  static const ObservationSpec libero = ObservationSpec::libero();
  static const ObservationSpec one_camera = [] {
    ObservationSpec s;  // one camera of any size, any proprio, no task embedding required
    s.n_cam = 1;
    return s;
  }();
  run(file.value(), libero);
  run(file.value(), one_camera);
  return 0;
}
