// SPDX-License-Identifier: MIT
// Observation: the typed, non-owning view of one time step (images, cameras, hand pose, proprio,
// task) and its validated reading from a safetensors file or buffer.
//
// Tensor names, dtypes and shapes (n = cameras, H x W = image size, row 0 = top):
//   rgb            U8  [n, H, W, 3]
//   depth          U16 [n, H, W] millimetres (0 = no reading)  or  F32 [n, H, W] metres
//   intrinsics     F32 [n, 3, 3]  K in pixels
//   extrinsics     F32 [n, 4, 4]  T_world_camera (OpenCV camera axes)
//   hand_mat_inv   F32 [4, 4]     T_hand_world
//   hand_mat       F32 [4, 4]     optional: T_world_hand as the robot reports it (eecf policies)
//   distortion     F32 [n, 5]     optional: lens coefficients k1, k2, p1, p2, k3 (librealsense order)
//   distortion_model I32 [n]      with distortion: rs2_distortion per camera (0 none,
//                                 2 inverse Brown-Conrady, 4 Brown-Conrady)
//   <proprio key>  F32 [d]        raw, un-normalised, named as in the checkpoint
//                                 (robot0_eef_pos [3], robot0_gripper_qpos [2], ...)
//   task_emb       F32 [512]      CLIP text embedding of the instruction (LIBERO checkpoints)
//   task_id        I64 [1]        row of encoder.boundaries (and of the task Embedding)
//   noise          F32 [chunk, action_dim]  optional: Diffusion Policy's initial sample
//   features       F32 [n, hidden, h, w]    optional: FPN output from the user's own backbone
//   fps_indices    I64 [p]                  optional: injected sampling
//
// Lifetime: an Observation only points at memory it does not own (a file's mapping, a caller's
// buffers, or an ObservationStorage holding converted copies where the file's bytes cannot be
// aliased: a big-endian host, misaligned data); LoadedObservation bundles the file, the storage and
// the view. Thread-safety: immutable views.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "adapt3r/camera/distortion.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/geometry/deproject.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/io/safetensors_writer.hpp"

namespace adapt3r {

/// A non-owning view of a dense row-major tensor of rank <= 4.
template <class T>
struct TensorView {
  const T* data = nullptr;
  std::array<std::size_t, 4> shape{};
  int rank = 0;

  [[nodiscard]] bool empty() const noexcept { return data == nullptr; }
  [[nodiscard]] std::size_t size() const noexcept {
    if (data == nullptr) return 0;
    std::size_t n = 1;
    for (int i = 0; i < rank; ++i) n *= shape[to_size(i)];
    return n;
  }
  [[nodiscard]] Span<const T> span() const noexcept { return Span<const T>(data, size()); }
};

/// One named proprioception vector (float32, raw).
struct ProprioView {
  std::string_view name;
  Span<const float> values;
};

/// How the depth image is stored.
enum class DepthFormat : std::uint8_t { u16_millimetres, f32_metres };

/// One observation, as views. Fill it from read_observation() or point it at your own buffers.
struct Observation {
  static constexpr std::size_t kMaxProprio = 8;

  std::size_t n_cam = 0, height = 0, width = 0;
  Span<const std::uint8_t> rgb;  ///< [n_cam, H, W, 3]
  DepthFormat depth_format = DepthFormat::u16_millimetres;
  Span<const std::uint16_t> depth_mm;  ///< [n_cam, H, W] when u16_millimetres
  /// u16 depth units per metre: 1000 for millimetres (the reference's, the default); a RealSense
  /// D4xx reports its depth scale in metres per unit (0.001 on a D435, 0.0001 on a D405): this is
  /// its inverse. Finite and > 0, else encode() gives observation_mismatch. Unused for f32 metres.
  float depth_units_per_metre = 1000.0f;
  Span<const float> depth_m;       ///< [n_cam, H, W] when f32_metres
  Span<const float> intrinsics;    ///< [n_cam, 3, 3], row-major K
  Span<const float> extrinsics;    ///< [n_cam, 4, 4], row-major T_world_camera
  Span<const float> hand_mat_inv;  ///< [4, 4], row-major T_hand_world
  /// Optional [4, 4], row-major T_world_hand: eecf policies turn their actions into the world
  /// frame with it. The authors' wrappers cast it from float64 separately from hand_mat_inv, so it
  /// is not the float inverse of that (configs.md §2.1).
  Span<const float> hand_mat;
  /// Optional per-camera lens (a real sensor's; the authors' renders have none): coefficients
  /// [n_cam, 5] and models, librealsense's layout (Distortion in camera/distortion.hpp). The
  /// encoder undistorts each pixel before deprojecting it.
  Span<const float> distortion;
  std::array<DistortionModel, 8> distortion_model{};  ///< per camera, with `distortion`
  std::array<ProprioView, kMaxProprio> proprio{};
  std::size_t n_proprio = 0;
  Span<const float> task_emb;  ///< [task_emb_dim], may be empty
  std::int64_t task_id = 0;
  TensorView<float> noise;               ///< optional [chunk, action_dim]
  TensorView<float> features;            ///< optional [n_cam, hidden, h, w]
  Span<const std::int64_t> fps_indices;  ///< optional [p]

  /// Returns the proprio vector named `name`, or an empty span.
  [[nodiscard]] Span<const float> find_proprio(std::string_view name) const noexcept {
    for (std::size_t i = 0; i < n_proprio; ++i)
      if (proprio[i].name == name) return proprio[i].values;
    return {};
  }

  /// Writes camera c's setup (K, its lens if the observation has one, T_world_camera) as Scalar.
  /// @pre c < n_cam
  template <class Scalar>
  [[nodiscard]] CameraSetup<Scalar> camera(
      std::size_t c, PixelCentre centre = PixelCentre::integer_index) const noexcept {
    ADAPT3R_ASSERT(c < n_cam, "Observation::camera: camera index out of range");
    Scalar k[9], e[16];
    for (std::size_t i = 0; i < 9; ++i) k[i] = static_cast<Scalar>(intrinsics[9 * c + i]);
    for (std::size_t i = 0; i < 16; ++i) e[i] = static_cast<Scalar>(extrinsics[16 * c + i]);
    CameraSetup<Scalar> cam;
    cam.intrinsics = Pinhole<Scalar>::from_matrix(k, centre);
    cam.T_world_camera = RigidTransform<Scalar>::from_matrix(e);
    if (distortion.size() == 5 * n_cam && c < distortion_model.size()) {
      cam.lens.model = distortion_model[c];
      for (std::size_t i = 0; i < 5; ++i)
        cam.lens.coeffs[i] = static_cast<Scalar>(distortion[5 * c + i]);
    }
    return cam;
  }

  /// Returns T_hand_world as Scalar.
  template <class Scalar>
  [[nodiscard]] RigidTransform<Scalar> T_hand_world() const noexcept {
    ADAPT3R_ASSERT(hand_mat_inv.size() == 16, "Observation::T_hand_world: hand_mat_inv not set");
    Scalar m[16];
    for (std::size_t i = 0; i < 16; ++i) m[i] = static_cast<Scalar>(hand_mat_inv[i]);
    return RigidTransform<Scalar>::from_matrix(m);
  }
};

/// A proprio key a model requires, with its length.
struct ProprioSpec {
  std::string name;
  std::size_t dim = 0;
};

/// What read_observation requires. Zero sizes mean "whatever the file says" (then checked for
/// consistency across tensors).
struct ObservationSpec {
  std::size_t n_cam = 0, height = 0, width = 0;
  /// Required proprio keys. If empty, every other rank-1 F32 tensor is taken as proprio.
  std::vector<ProprioSpec> proprio;
  bool require_task_emb = false;
  std::size_t task_emb_dim = 512;
  /// Reject tensors that are neither known nor listed proprio keys (unexpected_tensor).
  bool reject_unknown = true;

  /// The LIBERO-style spec of the reference checkpoints: two 128x128 cameras, robot0_eef_pos [3],
  /// robot0_gripper_qpos [2], task_emb [512].
  [[nodiscard]] static ObservationSpec libero() {
    ObservationSpec s;
    s.n_cam = 2;
    s.height = s.width = 128;
    s.proprio = {{"robot0_eef_pos", 3}, {"robot0_gripper_qpos", 2}};
    s.require_task_emb = true;
    return s;
  }
};

/// Owned, host-order copies of the tensors a view cannot alias (multi-byte tensors on a big-endian
/// host, misaligned data). Empty when every tensor was aliased. Moving it keeps the views valid:
/// each copy is a heap buffer that a move hands over unchanged.
struct ObservationStorage {
  std::vector<std::vector<float>> f32;
  std::vector<std::uint16_t> depth_mm;
  std::vector<std::int64_t> fps_indices;

  /// Bytes held by the copies (0 on the zero-copy path).
  [[nodiscard]] std::size_t bytes() const noexcept {
    std::size_t n =
        depth_mm.size() * sizeof(std::uint16_t) + fps_indices.size() * sizeof(std::int64_t);
    for (const auto& v : f32) n += v.size() * sizeof(float);
    return n;
  }
  void clear() noexcept {
    f32.clear();
    depth_mm.clear();
    fps_indices.clear();
  }
};

namespace detail {
inline Error obs_error(ErrorCode code, const std::string& tensor, const std::string& what) {
  return make_error(code, "observation tensor '" + tensor + "': " + what);
}

inline VoidResult obs_dtype(const io::TensorInfo& t, io::DType expected) {
  if (t.dtype == expected) return Ok{};
  return obs_error(ErrorCode::dtype_mismatch, t.name,
                   "expected dtype " + std::string(io::dtype_name(expected)) + ", got " +
                       std::string(io::dtype_name(t.dtype)));
}

// The buffer of `storage` that receives a copy of a tensor of element type T.
template <class T>
std::vector<T>& obs_slot(ObservationStorage& storage) {
  if constexpr (std::is_same_v<T, float>) {
    return storage.f32.emplace_back();
  } else if constexpr (std::is_same_v<T, std::uint16_t>) {
    return storage.depth_mm;
  } else {
    static_assert(std::is_same_v<T, std::int64_t>, "obs_slot: no storage for this element type");
    return storage.fps_indices;
  }
}

// A view of t's elements: into the file when it can alias them, else into a host-order copy in
// `storage` (made by the reader's own conversion); without storage that case is unsupported.
template <class T>
Result<const T*> obs_view(const io::TensorInfo& t, ObservationStorage* storage) {
  ADAPT3R_RETURN_IF_ERROR(obs_dtype(t, io::dtype_of_v<T>));
  if (const T* p = io::zero_copy<T>(t); p != nullptr || t.numel == 0) return p;
  if (storage == nullptr)
    return obs_error(ErrorCode::unsupported, t.name,
                     "data cannot be viewed in place on this host (big-endian, or misaligned); "
                     "read it with load_observation or pass an ObservationStorage to convert it");
  if (t.numel > std::numeric_limits<std::size_t>::max() / sizeof(T))
    return obs_error(ErrorCode::validation_overflow, t.name, "too large for this host");
  std::vector<T>& copy = obs_slot<T>(*storage);
  copy.resize(to_size(t.numel));
  ADAPT3R_RETURN_IF_ERROR(io::read_into<T>(t, Span<T>(copy.data(), copy.size())));
  return static_cast<const T*>(copy.data());
}

// Checks t's shape against `expected`, where 0 entries are wildcards bound on first use.
inline VoidResult obs_shape(const io::TensorInfo& t, std::vector<std::size_t*> dims,
                            std::vector<std::size_t> fixed = {}) {
  std::vector<std::uint64_t> expected;
  bool ok = t.shape.size() == dims.size() + fixed.size();
  for (std::size_t i = 0; ok && i < dims.size(); ++i) {
    const std::uint64_t actual = t.shape[i];
    if (*dims[i] == 0 && actual > 0) *dims[i] = to_size(actual);
    ok = actual == *dims[i];
  }
  for (std::size_t i = 0; ok && i < fixed.size(); ++i) ok = t.shape[dims.size() + i] == fixed[i];
  if (ok) return Ok{};
  std::string e = "[";
  for (std::size_t i = 0; i < dims.size() + fixed.size(); ++i) {
    if (i) e += ", ";
    const std::size_t v = i < dims.size() ? *dims[i] : fixed[i - dims.size()];
    e += v == 0 ? std::string("?") : std::to_string(v);
  }
  e += "]";
  return obs_error(ErrorCode::shape_mismatch, t.name,
                   "expected shape " + e + ", got " + io::shape_to_string(t.shape));
}

inline bool obs_known_name(std::string_view n) {
  for (const char* k : {"rgb", "depth", "intrinsics", "extrinsics", "hand_mat_inv", "hand_mat",
                        "distortion", "distortion_model", "task_emb", "task_id", "noise",
                        "features", "fps_indices", "depth_units_per_metre"})
    if (n == k) return true;
  return false;
}
}  // namespace detail

/// Builds a validated Observation viewing the tensors of `file` (which must outlive it). Tensors
/// the file cannot lend in host order (big-endian host, misaligned data) are converted into
/// `storage`, cleared first, which must then outlive the Observation too; with storage == nullptr
/// they are an `unsupported` error instead. Errors name the tensor with expected and actual
/// dtype/shape: tensor_not_found for a missing required tensor, dtype_mismatch, shape_mismatch,
/// unexpected_tensor (reject_unknown), invalid_argument for a task_id < 0.
[[nodiscard]] inline Result<Observation> read_observation(const io::Safetensors& file,
                                                          const ObservationSpec& spec,
                                                          ObservationStorage* storage) {
  if (storage != nullptr) storage->clear();
  Observation obs;
  obs.n_cam = spec.n_cam;
  obs.height = spec.height;
  obs.width = spec.width;
  const auto missing = [](const std::string& name) {
    return detail::obs_error(ErrorCode::tensor_not_found, name, "required but missing");
  };
  // A float tensor's view after its shape check; dims with value 0 bind to the file's size.
  const auto read_f32 = [storage](const io::TensorInfo& t, std::vector<std::size_t*> dims,
                                  std::vector<std::size_t> fixed) -> Result<Span<const float>> {
    ADAPT3R_RETURN_IF_ERROR(detail::obs_shape(t, std::move(dims), std::move(fixed)));
    ADAPT3R_TRY(auto p, detail::obs_view<float>(t, storage));
    return Span<const float>(p, to_size(t.numel));
  };

  // rgb binds n_cam, H, W; every other image-shaped tensor must agree.
  const io::TensorInfo* rgb = file.find("rgb");
  if (rgb == nullptr) return missing("rgb");
  ADAPT3R_RETURN_IF_ERROR(detail::obs_shape(*rgb, {&obs.n_cam, &obs.height, &obs.width}, {3}));
  ADAPT3R_RETURN_IF_ERROR(detail::obs_dtype(*rgb, io::DType::U8));
  // Single bytes: zero_copy aliases them whatever the host's byte order or the alignment.
  obs.rgb = Span<const std::uint8_t>(io::zero_copy<std::uint8_t>(*rgb), to_size(rgb->numel));

  const io::TensorInfo* depth = file.find("depth");
  if (depth == nullptr) return missing("depth");
  ADAPT3R_RETURN_IF_ERROR(detail::obs_shape(*depth, {&obs.n_cam, &obs.height, &obs.width}));
  if (depth->dtype == io::DType::U16) {
    obs.depth_format = DepthFormat::u16_millimetres;
    ADAPT3R_TRY(auto p, detail::obs_view<std::uint16_t>(*depth, storage));
    obs.depth_mm = Span<const std::uint16_t>(p, to_size(depth->numel));
  } else if (depth->dtype == io::DType::F32) {
    obs.depth_format = DepthFormat::f32_metres;
    ADAPT3R_TRY(auto p, detail::obs_view<float>(*depth, storage));
    obs.depth_m = Span<const float>(p, to_size(depth->numel));
  } else {
    return detail::obs_error(ErrorCode::dtype_mismatch, "depth",
                             "expected dtype U16 (millimetres) or F32 (metres), got " +
                                 std::string(io::dtype_name(depth->dtype)));
  }

  if (const io::TensorInfo* t = file.find("depth_units_per_metre")) {
    ADAPT3R_RETURN_IF_ERROR(detail::obs_shape(*t, {}, {1}));
    ADAPT3R_RETURN_IF_ERROR(detail::obs_dtype(*t, io::DType::F32));
    float units = 0;
    ADAPT3R_RETURN_IF_ERROR(io::read_into<float>(*t, Span<float>(&units, 1)));
    if (!(units > 0.0f) || !std::isfinite(units))
      return detail::obs_error(ErrorCode::invalid_argument, "depth_units_per_metre",
                               "must be finite and > 0, got " + std::to_string(units));
    if (obs.depth_format != DepthFormat::u16_millimetres)
      return detail::obs_error(ErrorCode::invalid_argument, "depth_units_per_metre",
                               "applies to uint16 depth only; this depth is F32 metres");
    obs.depth_units_per_metre = units;
  }

  struct Required {
    const char* name;
    Span<const float>* out;
    bool per_camera;
    std::vector<std::size_t> fixed;
  };
  for (const Required& r : {Required{"intrinsics", &obs.intrinsics, true, {3, 3}},
                            Required{"extrinsics", &obs.extrinsics, true, {4, 4}},
                            Required{"hand_mat_inv", &obs.hand_mat_inv, false, {4, 4}}}) {
    const io::TensorInfo* t = file.find(r.name);
    if (t == nullptr) return missing(r.name);
    std::vector<std::size_t*> dims;
    if (r.per_camera) dims.push_back(&obs.n_cam);
    ADAPT3R_TRY(*r.out, read_f32(*t, dims, r.fixed));
  }

  const io::TensorInfo* task_id = file.find("task_id");
  if (task_id == nullptr) return missing("task_id");
  ADAPT3R_RETURN_IF_ERROR(detail::obs_shape(*task_id, {}, {1}));
  ADAPT3R_RETURN_IF_ERROR(detail::obs_dtype(*task_id, io::DType::I64));
  // A scalar the Observation holds by value: read it in host order, no view needed.
  std::int64_t id = 0;
  ADAPT3R_RETURN_IF_ERROR(io::read_into<std::int64_t>(*task_id, Span<std::int64_t>(&id, 1)));
  if (id < 0)
    return detail::obs_error(ErrorCode::invalid_argument, "task_id",
                             "must be >= 0, got " + std::to_string(id));
  obs.task_id = id;

  if (const io::TensorInfo* t = file.find("task_emb")) {
    std::size_t dim = spec.task_emb_dim;
    ADAPT3R_TRY(obs.task_emb, read_f32(*t, {&dim}, {}));
  } else if (spec.require_task_emb) {
    return missing("task_emb");
  }
  if (const io::TensorInfo* t = file.find("hand_mat")) {
    ADAPT3R_TRY(obs.hand_mat, read_f32(*t, {}, {4, 4}));
  }
  const io::TensorInfo* lens = file.find("distortion");
  const io::TensorInfo* lens_model = file.find("distortion_model");
  if ((lens == nullptr) != (lens_model == nullptr))
    return missing(lens == nullptr ? "distortion" : "distortion_model");
  if (lens != nullptr) {
    ADAPT3R_TRY(obs.distortion, read_f32(*lens, {&obs.n_cam}, {5}));
    ADAPT3R_RETURN_IF_ERROR(detail::obs_shape(*lens_model, {&obs.n_cam}));
    ADAPT3R_RETURN_IF_ERROR(detail::obs_dtype(*lens_model, io::DType::I32));
    if (obs.n_cam > obs.distortion_model.size())
      return detail::obs_error(ErrorCode::invalid_argument, "distortion_model",
                               "at most " + std::to_string(obs.distortion_model.size()) +
                                   " cameras carry a lens, got " + std::to_string(obs.n_cam));
    std::array<std::int32_t, 8> codes{};
    ADAPT3R_RETURN_IF_ERROR(
        io::read_into<std::int32_t>(*lens_model, Span<std::int32_t>(codes.data(), obs.n_cam)));
    for (std::size_t c = 0; c < obs.n_cam; ++c)
      if (!distortion_model_from_rs2(codes[c], obs.distortion_model[c]))
        return detail::obs_error(ErrorCode::invalid_argument, "distortion_model",
                                 "camera " + std::to_string(c) + ": rs2_distortion " +
                                     std::to_string(codes[c]) +
                                     " is not implemented (0 none, 2 inverse Brown-Conrady, 4 "
                                     "Brown-Conrady)");
  }
  if (const io::TensorInfo* t = file.find("noise")) {
    std::size_t chunk = 0, action_dim = 0;
    ADAPT3R_TRY(auto v, read_f32(*t, {&chunk, &action_dim}, {}));
    obs.noise = TensorView<float>{v.data(), {chunk, action_dim, 0, 0}, 2};
  }
  if (const io::TensorInfo* t = file.find("features")) {
    std::size_t hidden = 0, h = 0, w = 0;
    ADAPT3R_TRY(auto v, read_f32(*t, {&obs.n_cam, &hidden, &h, &w}, {}));
    obs.features = TensorView<float>{v.data(), {obs.n_cam, hidden, h, w}, 4};
  }
  if (const io::TensorInfo* t = file.find("fps_indices")) {
    std::size_t count = 0;
    ADAPT3R_RETURN_IF_ERROR(detail::obs_shape(*t, {&count}));
    ADAPT3R_TRY(auto p, detail::obs_view<std::int64_t>(*t, storage));
    obs.fps_indices = Span<const std::int64_t>(p, to_size(t->numel));
  }

  // Proprio: the listed keys, or (no list) every remaining rank-1 F32 tensor.
  const auto add_proprio = [&](const io::TensorInfo& t, std::size_t dim) -> VoidResult {
    if (obs.n_proprio == Observation::kMaxProprio)
      return detail::obs_error(
          ErrorCode::unsupported, t.name,
          "more than " + std::to_string(Observation::kMaxProprio) + " proprio tensors");
    ADAPT3R_TRY(auto v, read_f32(t, {&dim}, {}));
    obs.proprio[obs.n_proprio++] = ProprioView{t.name, v};
    return Ok{};
  };
  for (const ProprioSpec& p : spec.proprio) {
    const io::TensorInfo* t = file.find(p.name);
    if (t == nullptr)
      return detail::obs_error(ErrorCode::tensor_not_found, p.name, "required proprio key missing");
    ADAPT3R_RETURN_IF_ERROR(add_proprio(*t, p.dim));
  }
  for (const io::TensorInfo& t : file.tensors()) {
    if (detail::obs_known_name(t.name)) continue;
    bool listed = false;
    for (const ProprioSpec& p : spec.proprio) listed = listed || p.name == t.name;
    if (listed) continue;
    if (spec.proprio.empty() && t.dtype == io::DType::F32 && t.shape.size() == 1) {
      ADAPT3R_RETURN_IF_ERROR(add_proprio(t, 0));
    } else if (spec.reject_unknown) {
      return detail::obs_error(ErrorCode::unexpected_tensor, t.name,
                               "not an observation tensor (dtype " +
                                   std::string(io::dtype_name(t.dtype)) + ", shape " +
                                   io::shape_to_string(t.shape) + ")");
    }
  }
  return obs;
}

/// read_observation without storage: views only, so on a big-endian host (or for misaligned
/// data) every multi-byte tensor is an `unsupported` error; load_observation converts instead.
[[nodiscard]] inline Result<Observation> read_observation(const io::Safetensors& file,
                                                          const ObservationSpec& spec = {}) {
  return read_observation(file, spec, nullptr);
}

/// A file, the copies its bytes needed on this host, and the Observation viewing both. Move-only
/// (the views stay valid when moved: the mapping and the copies' heap buffers do not move).
struct LoadedObservation {
  io::Safetensors file;
  Observation view;
  ObservationStorage storage;
};

/// Opens `path` and reads it with read_observation into the result's own storage, so it works on
/// every host; errors as read_observation's, or the reader's for a malformed file.
[[nodiscard]] inline Result<LoadedObservation> load_observation(const std::string& path,
                                                                const ObservationSpec& spec = {}) {
  ADAPT3R_TRY(auto file, io::Safetensors::open(path));
  LoadedObservation out{std::move(file), {}, {}};
  ADAPT3R_TRY(out.view, read_observation(out.file, spec, &out.storage));
  return out;
}

/// Adds every tensor of `obs` to `writer` under the format's names (copies; the writer owns them),
/// so an observation assembled from the caller's buffers can be recorded and read back.
/// @returns the writer's error (duplicate name, size mismatch) or invalid_argument if a required
///          view's size does not match n_cam, height and width.
[[nodiscard]] inline VoidResult add_observation(io::SafetensorsWriter& writer,
                                                const Observation& obs) {
  using Shape = std::vector<std::uint64_t>;
  const std::uint64_t n = obs.n_cam, h = obs.height, w = obs.width;
  const auto sized = [](const char* name, std::size_t actual,
                        std::uint64_t expected) -> VoidResult {
    if (actual == expected) return Ok{};
    return detail::obs_error(ErrorCode::invalid_argument, name,
                             "view holds " + std::to_string(actual) + " values, the sizes need " +
                                 std::to_string(expected));
  };
  const bool u16 = obs.depth_format == DepthFormat::u16_millimetres;
  for (const VoidResult& r :
       {sized("rgb", obs.rgb.size(), n * h * w * 3),
        sized("depth", u16 ? obs.depth_mm.size() : obs.depth_m.size(), n * h * w),
        sized("intrinsics", obs.intrinsics.size(), n * 9),
        sized("extrinsics", obs.extrinsics.size(), n * 16),
        sized("hand_mat_inv", obs.hand_mat_inv.size(), 16),
        sized("hand_mat", obs.hand_mat.empty() ? 16 : obs.hand_mat.size(), 16)})
    if (!r) return r;
  std::vector<VoidResult> results;
  results.push_back(writer.add<std::uint8_t>("rgb", Shape{n, h, w, 3}, obs.rgb));
  results.push_back(u16 ? writer.add<std::uint16_t>("depth", Shape{n, h, w}, obs.depth_mm)
                        : writer.add<float>("depth", Shape{n, h, w}, obs.depth_m));
  results.push_back(writer.add<float>("intrinsics", Shape{n, 3, 3}, obs.intrinsics));
  results.push_back(writer.add<float>("extrinsics", Shape{n, 4, 4}, obs.extrinsics));
  results.push_back(writer.add<float>("hand_mat_inv", Shape{4, 4}, obs.hand_mat_inv));
  if (!obs.hand_mat.empty())
    results.push_back(writer.add<float>("hand_mat", Shape{4, 4}, obs.hand_mat));
  std::array<std::int32_t, 8> codes{};
  if (!obs.distortion.empty()) {
    if (obs.distortion.size() != n * 5 || n > codes.size())
      return detail::obs_error(ErrorCode::invalid_argument, "distortion",
                               "view holds " + std::to_string(obs.distortion.size()) +
                                   " values, the sizes need " + std::to_string(n * 5));
    for (std::size_t c = 0; c < n; ++c) codes[c] = rs2_distortion_code(obs.distortion_model[c]);
    results.push_back(writer.add<float>("distortion", Shape{n, 5}, obs.distortion));
    results.push_back(writer.add<std::int32_t>("distortion_model", Shape{n},
                                               Span<const std::int32_t>(codes.data(), obs.n_cam)));
  }
  results.push_back(
      writer.add<std::int64_t>("task_id", Shape{1}, Span<const std::int64_t>(&obs.task_id, 1)));
  if (!obs.task_emb.empty())
    results.push_back(writer.add<float>("task_emb", Shape{obs.task_emb.size()}, obs.task_emb));
  for (std::size_t i = 0; i < obs.n_proprio; ++i)
    results.push_back(writer.add<float>(std::string(obs.proprio[i].name),
                                        Shape{obs.proprio[i].values.size()},
                                        obs.proprio[i].values));
  if (!obs.noise.empty())
    results.push_back(writer.add<float>("noise", Shape{obs.noise.shape[0], obs.noise.shape[1]},
                                        obs.noise.span()));
  if (!obs.features.empty())
    results.push_back(writer.add<float>("features",
                                        Shape{obs.features.shape[0], obs.features.shape[1],
                                              obs.features.shape[2], obs.features.shape[3]},
                                        obs.features.span()));
  if (!obs.fps_indices.empty())
    results.push_back(
        writer.add<std::int64_t>("fps_indices", Shape{obs.fps_indices.size()}, obs.fps_indices));
  if (u16 && obs.depth_units_per_metre != 1000.0f)
    results.push_back(writer.add<float>("depth_units_per_metre", Shape{1},
                                        Span<const float>(&obs.depth_units_per_metre, 1)));
  for (const VoidResult& r : results)
    if (!r) return r;
  return Ok{};
}

}  // namespace adapt3r
