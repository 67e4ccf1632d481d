// SPDX-License-Identifier: MIT
// Tests for observation/: reading validates names, dtypes and shapes with errors naming the
// tensor; the bundled sample runs end to end and matches the numpy summary in its metadata.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "adapt3r/camera/depth.hpp"
#include "adapt3r/geometry/crop.hpp"
#include "adapt3r/geometry/deproject.hpp"
#include "adapt3r/geometry/fourier.hpp"
#include "adapt3r/io/safetensors_writer.hpp"
#include "adapt3r/observation/observation.hpp"

using namespace adapt3r;

namespace {
const std::string kSample =
    std::string(ADAPT3R_SOURCE_DIR) + "/data/sample/observation.safetensors";

// A minimal valid observation (2 cameras, 4x6), with one tensor replaced or dropped on request.
struct Builder {
  std::size_t C = 2, H = 4, W = 6;
  std::string drop;
  io::SafetensorsWriter w;

  template <class T>
  void add(const std::string& name, std::vector<std::uint64_t> shape) {
    if (name == drop) return;
    std::uint64_t n = 1;
    for (auto d : shape) n *= d;
    std::vector<T> v(n, T(1));
    REQUIRE(w.add<T>(name, std::move(shape), Span<const T>(v.data(), v.size())).ok());
  }
  void base(bool skip_depth = false) {
    add<std::uint8_t>("rgb", {C, H, W, 3});
    if (!skip_depth) add<std::uint16_t>("depth", {C, H, W});
    add<float>("intrinsics", {C, 3, 3});
    add<float>("extrinsics", {C, 4, 4});
    add<float>("hand_mat_inv", {4, 4});
    add<float>("robot0_eef_pos", {3});
    add<float>("robot0_gripper_qpos", {2});
    add<float>("task_emb", {512});
    add<std::int64_t>("task_id", {1});
  }
  std::vector<std::byte> bytes() const { return w.serialize(); }
};

// A parsed file and the copies a big-endian host needs; the views live as long as it does.
struct Held {
  std::optional<io::Safetensors> file;
  ObservationStorage storage;
  const io::Safetensors* operator->() const { return &*file; }
};

// The file owns a copy of the bytes, so the views stay valid as long as `keep_alive`.
Result<Observation> read(const std::vector<std::byte>& bytes, Held& keep_alive,
                         const ObservationSpec& spec = {}) {
  auto f = io::Safetensors::parse_copy(Span<const std::byte>(bytes.data(), bytes.size()));
  REQUIRE(f.ok());
  keep_alive.file.emplace(std::move(f).value());
  return read_observation(*keep_alive.file, spec, &keep_alive.storage);
}

void check_error(const Result<Observation>& r, ErrorCode code,
                 const std::vector<std::string>& words) {
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == code);
  const std::string msg = r.error().what();
  CAPTURE(msg);
  for (const auto& word : words) CHECK(msg.find(word) != std::string::npos);
}

std::vector<float> floats_meta(const io::Safetensors& f, const char* key) {
  const std::string* s = f.metadata_value(key);
  REQUIRE(s != nullptr);
  std::vector<float> v;
  const char* p = s->c_str();
  for (int i = 0; i < 3; ++i, ++p)
    v.push_back(static_cast<float>(std::strtod(p, const_cast<char**>(&p))));
  return v;
}
std::size_t int_meta(const io::Safetensors& f, const char* key) {
  const std::string* s = f.metadata_value(key);
  REQUIRE(s != nullptr);
  return std::stoul(*s);
}
}  // namespace

TEST_CASE("observation: a valid file gives views with the file's sizes and proprio keys") {
  Builder b;
  b.base();
  Held f;
  auto r = read(b.bytes(), f);
  REQUIRE(r.ok());
  const Observation& o = r.value();
  CHECK(o.n_cam == 2);
  CHECK(o.height == 4);
  CHECK(o.width == 6);
  CHECK(o.depth_format == DepthFormat::u16_millimetres);
  CHECK(o.depth_mm.size() == 48);
  CHECK(o.rgb.size() == 144);
  CHECK(o.n_proprio == 2);
  CHECK(o.find_proprio("robot0_eef_pos").size() == 3);
  CHECK(o.find_proprio("robot0_gripper_qpos").size() == 2);
  CHECK(o.task_emb.size() == 512);
  CHECK(o.task_id == 1);
  CHECK(o.noise.empty());
  // Views, not copies: the rgb view points into the file's buffer.
  CHECK(static_cast<const void*>(o.rgb.data()) ==
        static_cast<const void*>(f->find("rgb")->bytes.data()));
}

TEST_CASE("observation: float metre depth and the optional tensors are accepted") {
  Builder b;
  b.base(true);
  b.add<float>("depth", {2, 4, 6});
  b.add<float>("noise", {16, 7});
  b.add<float>("features", {2, 60, 2, 3});
  b.add<std::int64_t>("fps_indices", {5});
  Held f;
  ObservationSpec spec = ObservationSpec::libero();
  spec.height = 4;
  spec.width = 6;
  auto r = read(b.bytes(), f, spec);
  REQUIRE(r.ok());
  CHECK(r.value().depth_format == DepthFormat::f32_metres);
  CHECK(r.value().depth_m.size() == 48);
  CHECK(r.value().noise.shape[0] == 16);
  CHECK(r.value().noise.shape[1] == 7);
  CHECK(r.value().features.size() == 2 * 60 * 6);
  CHECK(r.value().fps_indices.size() == 5);
}

TEST_CASE("observation: missing tensors are named") {
  for (const char* name : {"rgb", "depth", "intrinsics", "extrinsics", "hand_mat_inv", "task_id"}) {
    Builder b;
    b.drop = name;
    b.base();
    Held f;
    CAPTURE(name);
    check_error(read(b.bytes(), f), ErrorCode::tensor_not_found,
                {std::string("'") + name + "'", "missing"});
  }
  Builder b;
  b.drop = "robot0_gripper_qpos";
  b.base();
  Held f;
  ObservationSpec spec;
  spec.proprio = ObservationSpec::libero().proprio;
  check_error(read(b.bytes(), f, spec), ErrorCode::tensor_not_found,
              {"'robot0_gripper_qpos'", "proprio"});
}

TEST_CASE("observation: wrong dtypes are reported with expected and actual") {
  {
    Builder b;
    b.base(true);
    b.add<std::int32_t>("depth", {2, 4, 6});
    Held f;
    check_error(read(b.bytes(), f), ErrorCode::dtype_mismatch, {"'depth'", "U16", "F32", "I32"});
  }
  {
    Builder b;
    b.drop = "intrinsics";
    b.base();
    b.drop.clear();
    b.add<double>("intrinsics", {2, 3, 3});
    Held f;
    check_error(read(b.bytes(), f), ErrorCode::dtype_mismatch,
                {"'intrinsics'", "expected dtype F32", "got F64"});
  }
}

TEST_CASE("observation: wrong or inconsistent shapes are reported with expected and actual") {
  {
    Builder b;
    b.drop = "intrinsics";
    b.base();
    b.drop.clear();
    b.add<float>("intrinsics", {2, 3, 4});
    Held f;
    check_error(read(b.bytes(), f), ErrorCode::shape_mismatch,
                {"'intrinsics'", "[2, 3, 3]", "[2, 3, 4]"});
  }
  {
    Builder b;  // three extrinsics for two cameras
    b.drop = "extrinsics";
    b.base();
    b.drop.clear();
    b.add<float>("extrinsics", {3, 4, 4});
    Held f;
    check_error(read(b.bytes(), f), ErrorCode::shape_mismatch,
                {"'extrinsics'", "[2, 4, 4]", "[3, 4, 4]"});
  }
  {
    Builder b;  // depth of another image size than rgb
    b.base(true);
    b.add<std::uint16_t>("depth", {2, 4, 5});
    Held f;
    check_error(read(b.bytes(), f), ErrorCode::shape_mismatch,
                {"'depth'", "[2, 4, 6]", "[2, 4, 5]"});
  }
  {
    Builder b;  // the LIBERO spec wants 128x128
    b.base();
    Held f;
    check_error(read(b.bytes(), f, ObservationSpec::libero()), ErrorCode::shape_mismatch,
                {"'rgb'", "[2, 128, 128, 3]", "[2, 4, 6, 3]"});
  }
  {
    Builder b;
    b.drop = "robot0_eef_pos";
    b.base();
    b.drop.clear();
    b.add<float>("robot0_eef_pos", {4});
    ObservationSpec spec;
    spec.proprio = {{"robot0_eef_pos", 3}, {"robot0_gripper_qpos", 2}};
    Held f;
    check_error(read(b.bytes(), f, spec), ErrorCode::shape_mismatch,
                {"'robot0_eef_pos'", "[3]", "[4]"});
  }
}

TEST_CASE("observation: unknown tensors are rejected unless allowed, and task_id must be >= 0") {
  {
    Builder b;
    b.base();
    b.add<std::int32_t>("mystery", {2, 2});
    Held f;
    check_error(read(b.bytes(), f), ErrorCode::unexpected_tensor, {"'mystery'", "I32", "[2, 2]"});
    ObservationSpec lenient;
    lenient.reject_unknown = false;
    Held g;
    CHECK(read(b.bytes(), g, lenient).ok());
  }
  {
    Builder b;
    b.drop = "task_id";
    b.base();
    const std::int64_t minus_one = -1;
    REQUIRE(b.w.add<std::int64_t>("task_id", {1}, Span<const std::int64_t>(&minus_one, 1)).ok());
    Held f;
    check_error(read(b.bytes(), f), ErrorCode::invalid_argument, {"'task_id'", "-1"});
  }
}

TEST_CASE("observation: depth_units_per_metre is read, written back and validated") {
  ObservationSpec spec = ObservationSpec::libero();
  spec.height = 4;
  spec.width = 6;
  {
    Builder b;
    b.base();
    Held f;
    auto r = read(b.bytes(), f, spec);
    REQUIRE(r.ok());
    CHECK(r.value().depth_units_per_metre == 1000.0f);  // absent: millimetres
  }
  const auto with_units = [&](float units, bool metres_depth) {
    Builder b;
    b.base(metres_depth);
    if (metres_depth) b.add<float>("depth", {2, 4, 6});
    REQUIRE(b.w.add<float>("depth_units_per_metre", {1}, Span<const float>(&units, 1)).ok());
    return b.bytes();
  };
  Held f;
  auto r = read(with_units(10000.0f, false), f, spec);
  REQUIRE(r.ok());
  CHECK(r.value().depth_units_per_metre == 10000.0f);
  io::SafetensorsWriter w;
  REQUIRE(add_observation(w, r.value()).ok());
  Held g;
  auto back = read(w.serialize(), g, spec);
  REQUIRE(back.ok());
  CHECK(back.value().depth_units_per_metre == 10000.0f);
  for (const float bad : {0.0f, -1.0f, std::numeric_limits<float>::infinity()}) {
    Held h;
    check_error(read(with_units(bad, false), h, spec), ErrorCode::invalid_argument,
                {"depth_units_per_metre", "finite and > 0"});
  }
  Held h;
  check_error(read(with_units(1000.0f, true), h, spec), ErrorCode::invalid_argument,
              {"depth_units_per_metre", "uint16 depth only"});  // metres need no units
}

TEST_CASE(
    "observation: a lens (librealsense's coefficients and rs2_distortion codes) and hand_mat are "
    "read, written back and validated") {
  ObservationSpec spec = ObservationSpec::libero();
  spec.height = 4;
  spec.width = 6;
  const auto with_lens = [](std::vector<std::int32_t> models, bool drop_models = false) {
    Builder b;
    b.base();
    const std::vector<float> k = {0.1f, -0.2f, 0.001f, 0.002f, 0.05f, 0, 0, 0, 0, 0};
    const std::vector<float> H = {1, 0, 0, 0, 0, -1, 0, 0, 0, 0, -1, 0.2f, 0, 0, 0, 1};
    REQUIRE(b.w.add<float>("distortion", {2, 5}, Span<const float>(k.data(), k.size())).ok());
    if (!drop_models)
      REQUIRE(b.w.add<std::int32_t>("distortion_model", {models.size()},
                                    Span<const std::int32_t>(models.data(), models.size()))
                  .ok());
    REQUIRE(b.w.add<float>("hand_mat", {4, 4}, Span<const float>(H.data(), H.size())).ok());
    return b.bytes();
  };
  Held f;
  auto r = read(with_lens({2, 0}), f, spec);
  REQUIRE(r.ok());
  const Observation& o = r.value();
  CHECK(o.distortion_model[0] == DistortionModel::inverse_brown_conrady);
  CHECK(o.distortion_model[1] == DistortionModel::none);
  const CameraSetup<float> cam = o.camera<float>(0);
  CHECK(cam.lens.model == DistortionModel::inverse_brown_conrady);
  CHECK(cam.lens.k1() == 0.1f);
  CHECK(cam.lens.k3() == 0.05f);
  CHECK(o.hand_mat.size() == 16);
  io::SafetensorsWriter w;
  REQUIRE(add_observation(w, o).ok());
  Held g;
  auto back = read(w.serialize(), g, spec);
  REQUIRE(back.ok());
  CHECK(back.value().distortion_model[0] == DistortionModel::inverse_brown_conrady);
  CHECK(std::equal(o.distortion.begin(), o.distortion.end(), back.value().distortion.begin()));
  CHECK(std::equal(o.hand_mat.begin(), o.hand_mat.end(), back.value().hand_mat.begin()));
  {
    Held h;  // rs2_distortion 1 (modified Brown-Conrady) is not implemented
    check_error(read(with_lens({1, 0}), h, spec), ErrorCode::invalid_argument,
                {"distortion_model", "camera 0", "rs2_distortion 1"});
  }
  {
    Held h;  // coefficients without their models
    check_error(read(with_lens({}, true), h, spec), ErrorCode::tensor_not_found,
                {"distortion_model"});
  }
  {
    Held h;  // one model for two cameras
    check_error(read(with_lens({2}), h, spec), ErrorCode::shape_mismatch, {"distortion_model"});
  }
}

TEST_CASE("observation: writing an observation and reading it back gives the same tensors") {
  auto loaded = load_observation(kSample, ObservationSpec::libero());
  REQUIRE(loaded.ok());
  const Observation& a = loaded.value().view;
  io::SafetensorsWriter w;
  REQUIRE(add_observation(w, a).ok());
  Held f;
  auto r = read(w.serialize(), f, ObservationSpec::libero());
  REQUIRE(r.ok());
  const Observation& b = r.value();
  CHECK(std::equal(a.rgb.begin(), a.rgb.end(), b.rgb.begin(), b.rgb.end()));
  CHECK(std::equal(a.depth_mm.begin(), a.depth_mm.end(), b.depth_mm.begin(), b.depth_mm.end()));
  CHECK(std::equal(a.extrinsics.begin(), a.extrinsics.end(), b.extrinsics.begin(),
                   b.extrinsics.end()));
  CHECK(std::equal(a.hand_mat_inv.begin(), a.hand_mat_inv.end(), b.hand_mat_inv.begin(),
                   b.hand_mat_inv.end()));
  CHECK(std::equal(a.task_emb.begin(), a.task_emb.end(), b.task_emb.begin(), b.task_emb.end()));
  CHECK(b.task_id == a.task_id);
  CHECK(b.n_proprio == a.n_proprio);
  const auto eef = b.find_proprio("robot0_eef_pos");
  CHECK(std::equal(eef.begin(), eef.end(), a.find_proprio("robot0_eef_pos").begin()));
  Observation bad = a;
  bad.height = 64;  // views no longer match the sizes
  io::SafetensorsWriter w2;
  const auto e = add_observation(w2, bad);
  REQUIRE_FALSE(e.ok());
  CHECK(e.error().message.find("'rgb'") != std::string::npos);
}

namespace {
// Distinct values per element, so a byte-swapped or shifted copy cannot pass for the original.
template <class T>
std::vector<T> ramp(std::size_t n, double step) {
  std::vector<T> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<T>(1.0 + step * static_cast<double>(i));
  return v;
}

// An observation with every multi-byte kind a view can hold: U16 depth, F32 tensors (required,
// proprio, task_emb, noise, features) and I64 fps_indices.
struct Varied {
  std::vector<std::uint8_t> rgb = ramp<std::uint8_t>(2 * 4 * 6 * 3, 1.0);
  std::vector<std::uint16_t> depth = ramp<std::uint16_t>(2 * 4 * 6, 257.0);
  std::vector<float> intrinsics = ramp<float>(18, 0.37), extrinsics = ramp<float>(32, -0.11),
                     hand = ramp<float>(16, 0.013), eef = ramp<float>(3, 0.5),
                     grip = ramp<float>(2, 0.25), emb = ramp<float>(512, -0.003),
                     noise = ramp<float>(16 * 7, 0.071), features = ramp<float>(2 * 5 * 2 * 3, 1.7);
  std::vector<std::int64_t> task_id{3}, fps = {4, 0, 47, 1LL << 40, 9};

  std::vector<std::byte> bytes() const {
    io::SafetensorsWriter w;
    const auto f32 = [&](const char* name, std::vector<std::uint64_t> shape,
                         const std::vector<float>& v) {
      REQUIRE(w.add<float>(name, std::move(shape), Span<const float>(v.data(), v.size())).ok());
    };
    REQUIRE(
        w.add<std::uint8_t>("rgb", {2, 4, 6, 3}, Span<const std::uint8_t>(rgb.data(), rgb.size()))
            .ok());
    REQUIRE(w.add<std::uint16_t>("depth", {2, 4, 6},
                                 Span<const std::uint16_t>(depth.data(), depth.size()))
                .ok());
    f32("intrinsics", {2, 3, 3}, intrinsics);
    f32("extrinsics", {2, 4, 4}, extrinsics);
    f32("hand_mat_inv", {4, 4}, hand);
    f32("robot0_eef_pos", {3}, eef);
    f32("robot0_gripper_qpos", {2}, grip);
    f32("task_emb", {512}, emb);
    f32("noise", {16, 7}, noise);
    f32("features", {2, 5, 2, 3}, features);
    REQUIRE(w.add<std::int64_t>("task_id", {1}, Span<const std::int64_t>(task_id.data(), 1)).ok());
    REQUIRE(
        w.add<std::int64_t>("fps_indices", {5}, Span<const std::int64_t>(fps.data(), fps.size()))
            .ok());
    return w.serialize();
  }
};

template <class T>
bool same(Span<const T> a, const std::vector<T>& b) {
  return std::equal(a.begin(), a.end(), b.begin(), b.end());
}

// Every value of `o` equals the source, whichever path (view or copy) produced it.
void check_values(const Observation& o, const Varied& v) {
  CHECK(same(o.rgb, v.rgb));
  CHECK(same(o.depth_mm, v.depth));
  CHECK(same(o.intrinsics, v.intrinsics));
  CHECK(same(o.extrinsics, v.extrinsics));
  CHECK(same(o.hand_mat_inv, v.hand));
  CHECK(same(o.find_proprio("robot0_eef_pos"), v.eef));
  CHECK(same(o.find_proprio("robot0_gripper_qpos"), v.grip));
  CHECK(same(o.task_emb, v.emb));
  CHECK(same(o.noise.span(), v.noise));
  CHECK(same(o.features.span(), v.features));
  CHECK(same(o.fps_indices, v.fps));
  CHECK(o.task_id == 3);
}

// The same file with one trailing space in its JSON header (which the format allows): the data
// buffer then starts one byte past an aligned address, so no multi-byte tensor can be aliased.
std::vector<std::byte> misalign(const std::vector<std::byte>& bytes) {
  std::uint64_t n = 0;
  for (std::size_t i = 0; i < 8; ++i)
    n |= std::uint64_t(std::to_integer<unsigned>(bytes[i])) << (8 * i);
  std::vector<std::byte> out(bytes.begin(), bytes.end());
  out.insert(out.begin() + static_cast<std::ptrdiff_t>(8 + n), std::byte{' '});
  for (std::size_t i = 0; i < 8; ++i) out[i] = static_cast<std::byte>(((n + 1) >> (8 * i)) & 0xffu);
  return out;
}

const void* address(Span<const float> s) { return s.data(); }
}  // namespace

TEST_CASE(
    "observation: data a view cannot alias are converted into owned storage with the same values") {
  const Varied v;
  const ObservationSpec spec = ObservationSpec::libero();
  ObservationSpec small = spec;
  small.height = 4;
  small.width = 6;

  // The writer's aligned file: zero-copy on a little-endian host, converted on a big-endian one.
  Held aligned;
  auto a = read(v.bytes(), aligned, small);
  REQUIRE_MESSAGE(a.ok(), (a.ok() ? std::string() : a.error().what()));
  check_values(a.value(), v);
  if (io::detail::host_is_little_endian()) {
    CHECK(aligned.storage.bytes() == 0);
    CHECK(address(a.value().intrinsics) == aligned->find("intrinsics")->bytes.data());
  } else {
    CHECK(aligned.storage.bytes() > 0);
  }

  // The misaligned file forces the conversion on every host.
  const std::vector<std::byte> odd = misalign(v.bytes());
  auto borrowed = io::Safetensors::parse(Span<const std::byte>(odd.data(), odd.size()));
  REQUIRE_MESSAGE(borrowed.ok(), (borrowed.ok() ? std::string() : borrowed.error().what()));
  const io::TensorInfo* intr = borrowed.value().find("intrinsics");
  REQUIRE(intr != nullptr);
  REQUIRE(reinterpret_cast<std::uintptr_t>(intr->bytes.data()) % alignof(float) != 0);

  // Without storage a view is all read_observation can give: the tensor is named, not misread.
  check_error(read_observation(borrowed.value(), small), ErrorCode::unsupported,
              {"'depth'", "ObservationStorage"});

  ObservationStorage storage;
  auto c = read_observation(borrowed.value(), small, &storage);
  REQUIRE_MESSAGE(c.ok(), (c.ok() ? std::string() : c.error().what()));
  check_values(c.value(), v);
  const std::size_t floats = 18 + 32 + 16 + 3 + 2 + 512 + 16 * 7 + 2 * 5 * 2 * 3;
  CHECK(storage.bytes() ==
        floats * sizeof(float) + 48 * sizeof(std::uint16_t) + 5 * sizeof(std::int64_t));
  CHECK(address(c.value().intrinsics) != intr->bytes.data());
  // Single bytes need no copy: rgb still views the caller's buffer.
  CHECK(static_cast<const void*>(c.value().rgb.data()) ==
        static_cast<const void*>(borrowed.value().find("rgb")->bytes.data()));

  // Reading again into the same storage replaces the copies instead of accumulating them.
  auto again = read_observation(borrowed.value(), small, &storage);
  REQUIRE(again.ok());
  CHECK(storage.bytes() ==
        floats * sizeof(float) + 48 * sizeof(std::uint16_t) + 5 * sizeof(std::int64_t));
  check_values(again.value(), v);
}

TEST_CASE("observation: a loaded misaligned file keeps valid views into its copies when moved") {
  const Varied v;
  ObservationSpec small = ObservationSpec::libero();
  small.height = 4;
  small.width = 6;
  const std::string path =
      std::string(ADAPT3R_TEST_BINARY_DIR) + "/observation_misaligned.safetensors";
  {
    const std::vector<std::byte> odd = misalign(v.bytes());
    std::FILE* out = std::fopen(path.c_str(), "wb");
    REQUIRE(out != nullptr);
    CHECK(std::fwrite(odd.data(), 1, odd.size(), out) == odd.size());
    REQUIRE(std::fclose(out) == 0);
  }
  auto loaded = load_observation(path, small);
  REQUIRE_MESSAGE(loaded.ok(), (loaded.ok() ? std::string() : loaded.error().what()));
  CHECK(loaded.value().storage.bytes() > 0);
  const void* before = address(loaded.value().view.task_emb);
  LoadedObservation moved = std::move(loaded).value();
  LoadedObservation again = std::move(moved);
  CHECK(address(again.view.task_emb) == before);
  CHECK(again.storage.f32.size() > 0);
  check_values(again.view, v);
}

TEST_CASE("observation: a missing file is an io error, not a crash") {
  auto r = load_observation("/nonexistent/observation.safetensors");
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::io_error);
}

TEST_CASE("sample: the bundled observation runs end to end and matches the numpy summary") {
  auto loaded = load_observation(kSample, ObservationSpec::libero());
  REQUIRE_MESSAGE(loaded.ok(), (loaded.ok() ? std::string() : loaded.error().what()));
  const io::Safetensors& file = loaded.value().file;
  const Observation& obs = loaded.value().view;
  REQUIRE(obs.depth_format == DepthFormat::u16_millimetres);
  const std::size_t C = 2, H = 128, W = 128, N = C * 32 * 32;

  for (std::size_t c = 0; c < C; ++c) {
    std::size_t with_depth = 0;
    for (std::size_t i = 0; i < H * W; ++i) with_depth += obs.depth_mm[c * H * W + i] != 0;
    const std::string key = "expected_valid_pixels_cam" + std::to_string(c);
    CHECK(with_depth == int_meta(file, key.c_str()));
  }
  std::vector<float> depth(C * H * W), world(N * 3), hand(N * 3), emb(N * 60);
  REQUIRE(decode_depth<float>(obs.depth_mm, Span<float>(depth), {}) == Status::ok);
  std::vector<CameraSetup<float>> cams = {obs.camera<float>(0), obs.camera<float>(1)};
  REQUIRE(deproject_to_world_resized(Span<const CameraSetup<float>>(cams.data(), C), H, W,
                                     Span<const float>(depth.data(), depth.size()), 32, 32,
                                     Span<float>(world), NearestRule::floor,
                                     DeprojectPrecision::reference_fp16) == Status::ok);
  Box3<float> box;
  const auto lo = floats_meta(file, "world_box_lo"), hi = floats_meta(file, "world_box_hi");
  box.lo = {lo[0], lo[1], lo[2]};
  box.hi = {hi[0], hi[1], hi[2]};
  std::vector<std::uint8_t> keep_world(N, 1), keep_hand(N, 1);
  const Span<const float> ws(world.data(), world.size());
  REQUIRE(crop_box(ws, box, Span<std::uint8_t>(keep_world)) == Status::ok);
  REQUIRE(crop_hand_box(ws, obs.T_hand_world<float>(), default_hand_box<float>(),
                        Span<std::uint8_t>(keep_hand)) == Status::ok);
  std::vector<std::uint8_t> keep(N);
  std::size_t n_world = 0, n_hand = 0, n_both = 0;
  Eigen::Vector3f bb_lo = Eigen::Vector3f::Constant(1e30f), bb_hi = -bb_lo;
  for (std::size_t k = 0; k < N; ++k) {
    keep[k] = keep_world[k] && keep_hand[k];
    n_world += keep_world[k];
    n_hand += keep_hand[k];
    n_both += keep[k];
    if (keep[k]) {
      const Eigen::Vector3f p(world[3 * k], world[3 * k + 1], world[3 * k + 2]);
      bb_lo = bb_lo.cwiseMin(p);
      bb_hi = bb_hi.cwiseMax(p);
      CHECK(box.contains(p.x(), p.y(), p.z()));
    }
  }
  CHECK(n_world == int_meta(file, "expected_kept_world_box"));
  CHECK(n_hand == int_meta(file, "expected_kept_hand_box"));
  CHECK(n_both == int_meta(file, "expected_kept_both"));
  CHECK(n_both > 0);
  CHECK(n_both < n_world);  // the hand box removes something the world box keeps
  const auto e_lo = floats_meta(file, "expected_kept_world_min"),
             e_hi = floats_meta(file, "expected_kept_world_max");
  for (int i = 0; i < 3; ++i) {
    CHECK(bb_lo[i] == e_lo[std::size_t(i)]);  // fp16 lattice values: exact
    CHECK(bb_hi[i] == e_hi[std::size_t(i)]);
  }
  REQUIRE(zero_masked(Span<float>(world), Span<const std::uint8_t>(keep.data(), N)) == Status::ok);
  const auto T = obs.T_hand_world<float>();
  REQUIRE(transform_points(T, ws, Span<float>(hand)) == Status::ok);
  REQUIRE(fourier_encode(Span<const float>(hand.data(), hand.size()), Span<float>(emb)) ==
          Status::ok);
  for (std::size_t k = 0; k < N; ++k) {
    if (keep[k]) continue;
    CHECK(hand[3 * k] == T.t.x());  // masked points sit at the world origin seen from the hand
    CHECK(hand[3 * k + 2] == T.t.z());
  }
  std::size_t finite = 0;
  for (float e : emb) finite += std::isfinite(e);
  CHECK(finite == emb.size());
  MESSAGE("sample: kept " << n_world << " (world box), " << n_hand << " (hand box), " << n_both
                          << " (both) of " << N << " points, as numpy");
}
