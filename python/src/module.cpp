// SPDX-License-Identifier: MIT
// The `adapt3r._adapt3r` extension (pybind11): Policy, Observation, Status and the observation
// file functions. The Python package (python/adapt3r/__init__.py) re-exports it; docs/python.md
// documents it. Conventions:
// - Observations view the caller's numpy arrays when dtype, C order and alignment allow, and copy
//   (converting float64 to float32, say) otherwise; bytes are never reinterpreted as another dtype.
// - Load errors raise adapt3r.Error (a RuntimeError) with our message and `.code`; a bad
//   observation is a Status returned with zeros, as in C++.
// - The GIL is released while C++ runs. A Policy keeps one PolicyWorkspace per Python thread
//   (made on that thread's first call), so threads may share one Policy.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "adapt3r/io/safetensors_writer.hpp"
#include "adapt3r/observation/observation.hpp"
#include "adapt3r/policy/policy.hpp"
#include "adapt3r/version.hpp"
#include "adapt3r/viz/point_cloud_ply.hpp"
#if ADAPT3R_PYTHON_HAVE_PNG
#  include "adapt3r/interop/stb_png.hpp"
#endif

namespace py = pybind11;

namespace {

using adapt3r::Span;
using adapt3r::Status;
using PolicyF = adapt3r::policy::Policy<float>;
using WorkspaceF = adapt3r::policy::PolicyWorkspace<float>;

py::object& error_type() {
  static py::object type;  // set once at import; lives as long as the interpreter
  return type;
}

[[noreturn]] void raise(const adapt3r::Error& e, const std::string& context = {}) {
  py::object exc = error_type()(py::str(context.empty() ? e.what() : context + ": " + e.what()));
  exc.attr("code") = adapt3r::to_string(e.code);
  PyErr_SetObject(error_type().ptr(), exc.ptr());
  throw py::error_already_set();
}

[[noreturn]] void value_error(const std::string& what) { throw py::value_error(what); }

std::string shape_string(const py::array& a) {
  std::string s = "[";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + "]";
}

std::string dtype_string(const py::array& a) { return py::str(a.dtype()).cast<std::string>(); }

template <class T>
std::string dtype_name() {
  return py::str(py::dtype::of<T>()).cast<std::string>();
}

// An Observation over numpy arrays it keeps alive. `views` records, per tensor, whether it is the
// caller's own memory (true) or a converted copy.
class PyObservation {
 public:
  PyObservation() = default;

  // From a dict {name: array-like}: the file's tensor names (docs/python.md).
  static std::shared_ptr<PyObservation> from_dict(const py::dict& d) {
    auto o = std::make_shared<PyObservation>();
    o->build(d);
    return o;
  }

  // From a file: numpy views into the mapping (and the host-order copies where needed).
  static std::shared_ptr<PyObservation> from_file(const std::string& path,
                                                  const adapt3r::ObservationSpec& spec) {
    auto loaded = adapt3r::load_observation(path, spec);
    if (!loaded) raise(loaded.error(), path);
    auto o = std::make_shared<PyObservation>();
    o->loaded_ = std::make_shared<adapt3r::LoadedObservation>(std::move(loaded.value()));
    o->view_ = o->loaded_->view;
    o->expose_loaded();
    return o;
  }

  [[nodiscard]] const adapt3r::Observation& view() const noexcept { return view_; }

  [[nodiscard]] py::array get(const std::string& name) const {
    const auto it = arrays_.find(name);
    if (it == arrays_.end()) throw py::key_error(name);
    return it->second;
  }
  [[nodiscard]] bool is_view(const std::string& name) const {
    const auto it = is_view_.find(name);
    if (it == is_view_.end()) throw py::key_error(name);
    return it->second;
  }
  [[nodiscard]] std::vector<std::string> keys() const {
    std::vector<std::string> k;
    for (const auto& kv : arrays_) k.push_back(kv.first);
    return k;
  }
  [[nodiscard]] std::int64_t task_id() const noexcept { return view_.task_id; }

  void save(const std::string& path) const {
    adapt3r::io::SafetensorsWriter w;
    if (auto r = adapt3r::add_observation(w, view_); !r) raise(r.error(), path);
    if (auto r = w.write_file(path); !r) raise(r.error(), path);
  }

 private:
  // Returns `a` as a C-ordered, aligned array of T: the object itself when it already is one,
  // else a converted copy (only from dtypes of the same kind: float to float, int to int).
  template <class T>
  py::array_t<T> take(const std::string& name, const py::handle& value, const char* kinds) {
    py::array a = py::array::ensure(value);
    if (!a) value_error(name + ": expected an array");
    const char kind = a.dtype().kind();
    if (std::strchr(kinds, kind) == nullptr)
      throw py::type_error(name + ": expected dtype " + dtype_name<T>() + ", got " +
                           dtype_string(a));
    const bool exact = a.dtype().is(py::dtype::of<T>()) || a.dtype().equal(py::dtype::of<T>());
    // Integers convert only where every value survives (int32 → int64, not uint32 → uint16);
    // floats within their kind (float64 → float32 rounds, as any float32 input would).
    const char* casting = kind == 'f' ? "same_kind" : "safe";
    if (!exact && !py::module_::import("numpy")
                       .attr("can_cast")(a.dtype(), py::dtype::of<T>(), casting)
                       .template cast<bool>())
      throw py::type_error(name + ": expected dtype " + dtype_name<T>() + ", got " +
                           dtype_string(a) + " (converting would change values)");
    const bool aligned = reinterpret_cast<std::uintptr_t>(a.data()) % alignof(T) == 0;
    const bool c_order = (a.flags() & py::array::c_style) != 0;
    py::array_t<T> out;
    if (exact && aligned && c_order) {
      out = py::reinterpret_borrow<py::array_t<T>>(a);
      is_view_[name] = true;
    } else {
      out = py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(a);
      if (!out) value_error(name + ": cannot convert " + dtype_string(a));
      is_view_[name] = false;
    }
    arrays_[name] = out;
    return out;
  }

  static void expect_rank(const std::string& name, const py::array& a,
                          std::vector<py::ssize_t> shape, const std::string& layout) {
    bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
    for (std::size_t i = 0; ok && i < shape.size(); ++i)
      ok = shape[i] < 0 || a.shape(static_cast<py::ssize_t>(i)) == shape[i];
    if (!ok) value_error(name + ": expected shape " + layout + ", got " + shape_string(a));
  }

  template <class T>
  static Span<const T> span(const py::array_t<T>& a) {
    return Span<const T>(a.data(), static_cast<std::size_t>(a.size()));
  }

  void build(const py::dict& d) {
    const auto need = [&](const char* name) -> py::handle {
      if (!d.contains(name)) throw py::key_error(std::string(name) + ": required but missing");
      return d[name];
    };
    const auto rgb = take<std::uint8_t>("rgb", need("rgb"), "u");
    expect_rank("rgb", rgb, {-1, -1, -1, 3}, "[n_cam, H, W, 3]");
    view_.n_cam = static_cast<std::size_t>(rgb.shape(0));
    view_.height = static_cast<std::size_t>(rgb.shape(1));
    view_.width = static_cast<std::size_t>(rgb.shape(2));
    view_.rgb = span(rgb);
    const auto C = rgb.shape(0), H = rgb.shape(1), W = rgb.shape(2);

    py::array depth_in = py::array::ensure(need("depth"));
    if (!depth_in) value_error("depth: expected an array");
    if (depth_in.dtype().kind() != 'u' && depth_in.dtype().kind() != 'f')
      throw py::type_error("depth: expected dtype uint16 (millimetres) or float32 (metres), got " +
                           dtype_string(depth_in));
    if (depth_in.dtype().kind() == 'u') {
      const auto depth = take<std::uint16_t>("depth", depth_in, "u");
      expect_rank("depth", depth, {C, H, W}, "[n_cam, H, W]");
      view_.depth_format = adapt3r::DepthFormat::u16_millimetres;
      view_.depth_mm = span(depth);
    } else {
      const auto depth = take<float>("depth", depth_in, "f");
      expect_rank("depth", depth, {C, H, W}, "[n_cam, H, W]");
      view_.depth_format = adapt3r::DepthFormat::f32_metres;
      view_.depth_m = span(depth);
    }
    const auto K = take<float>("intrinsics", need("intrinsics"), "f");
    expect_rank("intrinsics", K, {C, 3, 3}, "[n_cam, 3, 3]");
    view_.intrinsics = span(K);
    const auto E = take<float>("extrinsics", need("extrinsics"), "f");
    expect_rank("extrinsics", E, {C, 4, 4}, "[n_cam, 4, 4]");
    view_.extrinsics = span(E);
    const auto hand = take<float>("hand_mat_inv", need("hand_mat_inv"), "f");
    expect_rank("hand_mat_inv", hand, {4, 4}, "[4, 4]");
    view_.hand_mat_inv = span(hand);

    const auto id =
        take<std::int64_t>("task_id", d.contains("task_id") ? d["task_id"] : py::int_(0), "iu");
    if (id.size() != 1) value_error("task_id: expected one integer, got shape " + shape_string(id));
    view_.task_id = *id.data();
    is_view_["task_id"] = false;  // the Observation holds it by value
    if (view_.task_id < 0)
      value_error("task_id: must be >= 0, got " + std::to_string(view_.task_id));

    for (const auto& item : d) {
      const std::string name = py::str(item.first).cast<std::string>();
      if (name == "rgb" || name == "depth" || name == "intrinsics" || name == "extrinsics" ||
          name == "hand_mat_inv" || name == "task_id")
        continue;
      if (name == "task_emb") {
        const auto t = take<float>(name, item.second, "f");
        expect_rank(name, t, {-1}, "[task_emb_dim]");
        view_.task_emb = span(t);
      } else if (name == "distortion") {  // a real sensor's lens: k1, k2, p1, p2, k3 per camera
        const auto t = take<float>(name, item.second, "f");
        expect_rank(name, t, {C, 5}, "[n_cam, 5]");
        view_.distortion = span(t);
      } else if (name == "distortion_model") {  // rs2_distortion codes, by value
        const auto t = take<std::int32_t>(name, item.second, "iu");
        expect_rank(name, t, {C}, "[n_cam]");
        if (t.size() > static_cast<py::ssize_t>(view_.distortion_model.size()))
          value_error(name + ": at most " + std::to_string(view_.distortion_model.size()) +
                      " cameras");
        for (py::ssize_t c = 0; c < t.size(); ++c)
          if (!adapt3r::distortion_model_from_rs2(
                  t.data()[c], view_.distortion_model[static_cast<std::size_t>(c)]))
            value_error(name + ": rs2_distortion " + std::to_string(t.data()[c]) +
                        " is not implemented (0 none, 2 inverse Brown-Conrady, 4 Brown-Conrady)");
        is_view_[name] = false;
      } else if (name == "hand_mat") {  // T_world_hand, for eecf policies
        const auto t = take<float>(name, item.second, "f");
        expect_rank(name, t, {4, 4}, "[4, 4]");
        view_.hand_mat = span(t);
      } else if (name == "noise") {
        const auto t = take<float>(name, item.second, "f");
        expect_rank(name, t, {-1, -1}, "[chunk, action_dim]");
        view_.noise = {t.data(), {std::size_t(t.shape(0)), std::size_t(t.shape(1)), 0, 0}, 2};
      } else if (name == "features") {
        const auto t = take<float>(name, item.second, "f");
        expect_rank(name, t, {C, -1, -1, -1}, "[n_cam, hidden, h, w]");
        view_.features = {t.data(),
                          {std::size_t(C), std::size_t(t.shape(1)), std::size_t(t.shape(2)),
                           std::size_t(t.shape(3))},
                          4};
      } else if (name == "depth_units_per_metre") {  // a scalar the Observation holds by value
        const auto t = take<float>(name, item.second, "f");
        if (t.size() != 1)
          value_error(name + ": expected one number, got shape " + shape_string(t));
        view_.depth_units_per_metre = *t.data();
        is_view_[name] = false;
      } else if (name == "fps_indices") {
        const auto t = take<std::int64_t>(name, item.second, "iu");
        expect_rank(name, t, {-1}, "[num_points]");
        view_.fps_indices = span(t);
      } else {  // proprioception, e.g. robot0_eef_pos
        if (view_.n_proprio == adapt3r::Observation::kMaxProprio)
          value_error(name + ": more than " + std::to_string(adapt3r::Observation::kMaxProprio) +
                      " proprio tensors");
        const auto t = take<float>(name, item.second, "f");
        expect_rank(name, t, {-1}, "[dim] (a proprioception vector)");
        names_.push_back(std::make_unique<std::string>(name));
        view_.proprio[view_.n_proprio++] = {*names_.back(), span(t)};
      }
    }
  }

  // Read-only numpy views of a loaded file's tensors; each keeps the file alive.
  void expose_loaded() {
    const py::capsule owner(new std::shared_ptr<adapt3r::LoadedObservation>(loaded_), [](void* p) {
      delete static_cast<std::shared_ptr<adapt3r::LoadedObservation>*>(p);
    });
    const adapt3r::io::Safetensors& file = loaded_->file;
    const auto add = [&](const std::string& name, auto s, std::vector<py::ssize_t> shape) {
      if (s.empty()) return;
      using T = std::remove_const_t<typename decltype(s)::value_type>;
      py::array_t<T> a(shape, s.data(), owner);
      a.attr("setflags")(py::arg("write") = false);
      arrays_[name] = a;
      // A view when it is the file's bytes; else a host-order copy in the ObservationStorage.
      const adapt3r::io::TensorInfo* t = file.find(name);
      is_view_[name] = t != nullptr && static_cast<const void*>(t->bytes.data()) ==
                                           static_cast<const void*>(s.data());
    };
    using S = py::ssize_t;
    const auto C = static_cast<S>(view_.n_cam), H = static_cast<S>(view_.height),
               W = static_cast<S>(view_.width);
    add("rgb", view_.rgb, {C, H, W, 3});
    if (view_.depth_format == adapt3r::DepthFormat::u16_millimetres)
      add("depth", view_.depth_mm, {C, H, W});
    else
      add("depth", view_.depth_m, {C, H, W});
    add("intrinsics", view_.intrinsics, {C, 3, 3});
    add("extrinsics", view_.extrinsics, {C, 4, 4});
    add("hand_mat_inv", view_.hand_mat_inv, {4, 4});
    add("hand_mat", view_.hand_mat, {4, 4});
    add("distortion", view_.distortion, {C, 5});
    if (!view_.distortion.empty()) {  // the codes are held by value, as the file wrote them
      py::array_t<std::int32_t> codes(C);
      for (S c = 0; c < C; ++c)
        codes.mutable_data()[c] =
            adapt3r::rs2_distortion_code(view_.distortion_model[static_cast<std::size_t>(c)]);
      arrays_["distortion_model"] = codes;
      is_view_["distortion_model"] = false;
    }
    add("task_emb", view_.task_emb, {static_cast<S>(view_.task_emb.size())});
    for (std::size_t i = 0; i < view_.n_proprio; ++i)
      add(std::string(view_.proprio[i].name), view_.proprio[i].values,
          {static_cast<S>(view_.proprio[i].values.size())});
    const auto& nz = view_.noise;
    if (!nz.empty())
      add("noise", nz.span(), {static_cast<S>(nz.shape[0]), static_cast<S>(nz.shape[1])});
    const auto& f = view_.features;
    if (!f.empty())
      add("features", f.span(),
          {C, static_cast<S>(f.shape[1]), static_cast<S>(f.shape[2]), static_cast<S>(f.shape[3])});
    add("fps_indices", view_.fps_indices, {static_cast<S>(view_.fps_indices.size())});
    py::array_t<std::int64_t> id(1);
    *id.mutable_data() = view_.task_id;
    arrays_["task_id"] = id;
    is_view_["task_id"] = false;  // the Observation holds it by value
    if (file.find("depth_units_per_metre") != nullptr) {
      py::array_t<float> units(1);
      *units.mutable_data() = view_.depth_units_per_metre;
      arrays_["depth_units_per_metre"] = units;
      is_view_["depth_units_per_metre"] = false;
    }
  }

  adapt3r::Observation view_;
  std::map<std::string, py::array> arrays_;
  std::map<std::string, bool> is_view_;
  std::vector<std::unique_ptr<std::string>> names_;  // proprio names the views point into
  std::shared_ptr<adapt3r::LoadedObservation> loaded_;
};

// A loaded policy and one workspace per Python thread.
class PyPolicy {
 public:
  PyPolicy(PolicyF p, int threads) : policy_(std::move(p)), threads_(threads) {}

  static std::shared_ptr<PyPolicy> load(const std::string& path, int threads,
                                        std::uint64_t noise_seed, const std::string& arithmetic) {
    if (threads < 1) value_error("threads: must be >= 1, got " + std::to_string(threads));
    const auto a = adapt3r::encoder::parse_arithmetic(arithmetic);
    if (!a) value_error("arithmetic: expected 'cpu' or 'cuda', got '" + arithmetic + "'");
    auto o = adapt3r::policy::PolicyOptions::for_arithmetic(*a);
    o.noise_seed = noise_seed;
    auto p = PolicyF::load(path, o);  // its errors start with the path already
    if (!p) raise(p.error());
    return std::make_shared<PyPolicy>(std::move(p.value()), threads);
  }

  [[nodiscard]] const PolicyF& policy() const noexcept { return policy_; }
  [[nodiscard]] int threads() const noexcept { return threads_; }

  // The calling thread's workspace, made on its first call (the only allocation of a thread).
  WorkspaceF& workspace() {
    const auto id = std::this_thread::get_id();
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = workspaces_.find(id);
    if (it == workspaces_.end()) {
      auto w = policy_.make_workspace(threads_);
      if (!w) raise(w.error());
      it = workspaces_.emplace(id, std::make_unique<WorkspaceF>(std::move(w.value()))).first;
    }
    return *it->second;
  }

  void reset() {
    WorkspaceF& w = workspace();
    policy_.reset(w);
  }

  std::pair<py::array_t<float>, Status> act(const PyObservation& obs) {
    WorkspaceF& w = workspace();
    py::array_t<float> out(policy_.output_dim());
    Span<float> action(out.mutable_data(), static_cast<std::size_t>(out.size()));
    Status s;
    {
      py::gil_scoped_release release;
      s = policy_.act(obs.view(), w, action);
    }
    return {out, s};
  }

  std::pair<py::array_t<float>, Status> predict_chunk(const PyObservation& obs) {
    WorkspaceF& w = workspace();
    py::array_t<float> out({policy_.chunk_size(), policy_.action_dim()});
    Span<float> chunk(out.mutable_data(), static_cast<std::size_t>(out.size()));
    Status s;
    {
      py::gil_scoped_release release;
      s = policy_.predict_chunk(obs.view(), w, chunk);
    }
    return {out, s};
  }

  // The normalised chunk of the calling thread's last query (what the head produced).
  py::array_t<float> last_chunk_normalized() {
    const Span<const float> c = workspace().chunk_normalized();
    py::array_t<float> out({policy_.chunk_size(), policy_.action_dim()});
    std::copy(c.begin(), c.end(), out.mutable_data());
    return out;
  }

  // The encoder alone on the calling thread's workspace, recording what encode() and
  // save_pictures() return (attention, stage times); act() and predict_chunk() run without that
  // work, as adapt3r-run does.
  Status run_encoder(const PyObservation& obs, WorkspaceF& w) {
    auto& e = w.encoder();
    e.record_attention = e.time_stages = true;
    Status s;
    {
      py::gil_scoped_release release;
      s = policy_.encoder().encode(obs.view(), e);
    }
    e.record_attention = e.time_stages = false;
    return s;
  }

  // Runs the encoder alone and returns its stages as numpy copies.
  py::dict encode(const PyObservation& obs) {
    WorkspaceF& w = workspace();
    const Status s = run_encoder(obs, w);
    const auto& e = w.encoder();
    const auto copy = [](auto span, std::vector<py::ssize_t> shape) {
      using T = std::remove_const_t<typename decltype(span)::value_type>;
      py::array_t<T> a(shape);
      std::copy(span.begin(), span.end(), a.mutable_data());
      return a;
    };
    const auto N = static_cast<py::ssize_t>(e.mask().size());
    const auto P = static_cast<py::ssize_t>(e.fps_indices().size());
    const auto ch = P > 0 ? static_cast<py::ssize_t>(e.point_features().size()) / P : 0;
    const auto heads = P > 0 ? static_cast<py::ssize_t>(e.attention().size()) / P : 0;
    const auto hidden = N > 0 ? static_cast<py::ssize_t>(e.features().size()) / N : 0;
    py::dict d;
    d["status"] = s;
    d["points_world"] = copy(e.points_world(), {N, 3});
    d["points_hand"] = copy(e.points_hand(), {N, 3});
    d["mask"] = copy(e.mask(), {N});
    d["features"] = copy(e.features(), {N, hidden});
    d["fps_indices"] = copy(e.fps_indices(), {P});
    d["point_features"] = copy(e.point_features(), {P, ch});
    d["attention"] = copy(e.attention(), {heads, P});
    d["z"] = copy(e.perception(), {static_cast<py::ssize_t>(e.perception().size())});
    d["lowdim"] = copy(e.lowdim(), {static_cast<py::ssize_t>(e.lowdim().size())});
    d["task_token"] = copy(e.task_token(), {static_cast<py::ssize_t>(e.task_token().size())});
    d["kept_points"] = e.kept_points();
    const auto& t = e.timings();
    py::dict ms;
    ms["geometry"] = t.geometry;
    ms["backbone"] = t.backbone;
    ms["sampling"] = t.sampling;
    ms["pooling"] = t.pooling;
    ms["tokens"] = t.tokens;
    ms["total"] = t.total();
    d["timings_ms"] = ms;
    return d;
  }

  // Encodes `obs` and writes the pictures adapt3r-run --ply/--png writes; returns the files.
  std::vector<std::string> save_pictures(const PyObservation& obs, const std::string& ply,
                                         const std::string& png) {
    WorkspaceF& w = workspace();
    (void)run_encoder(obs, w);
    const auto v = adapt3r::viz::stage_views(policy_.encoder().config(), obs.view(), w.encoder());
    std::vector<std::string> files;
    if (!ply.empty()) {
      if (auto r = adapt3r::viz::write_point_cloud_ply(ply, v); !r) raise(r.error());
      files.push_back(ply);
    }
    if (!png.empty()) {
#if ADAPT3R_PYTHON_HAVE_PNG
      auto r = adapt3r::viz::write_attention_pngs(png, v);
      if (!r) raise(r.error());
      for (const auto& f : r.value()) files.push_back(f);
#else
      raise({adapt3r::ErrorCode::unsupported,
             "png: built without stb_image_write (Debian: libstb-dev)"});
#endif
    }
    return files;
  }

  [[nodiscard]] adapt3r::ObservationSpec spec() const {
    return adapt3r::encoder::observation_spec(policy_.encoder().config());
  }

 private:
  PolicyF policy_;
  int threads_;
  std::mutex mutex_;
  std::map<std::thread::id, std::unique_ptr<WorkspaceF>> workspaces_;
};

}  // namespace

PYBIND11_MODULE(_adapt3r, m) {
  m.doc() = "adapt3r: run exported Adapt3R policies (C++, header-only) from Python";
  m.attr("__version__") = std::to_string(ADAPT3R_VERSION_MAJOR) + "." +
                          std::to_string(ADAPT3R_VERSION_MINOR) + "." +
                          std::to_string(ADAPT3R_VERSION_PATCH);
  error_type() = py::reinterpret_borrow<py::object>(
      PyErr_NewExceptionWithDoc("adapt3r.Error",
                                "A model or observation file could not be loaded; `code` is the "
                                "C++ ErrorCode's name, the message names the tensor or field.",
                                PyExc_RuntimeError, nullptr));
  m.attr("Error") = error_type();

  py::enum_<Status>(m, "Status", "What a call did; the C++ adapt3r::Status names.")
      .value("ok", Status::ok)
      .value("invalid_argument", Status::invalid_argument)
      .value("non_finite_input", Status::non_finite_input)
      .value("invalid_intrinsics", Status::invalid_intrinsics)
      .value("invalid_pose", Status::invalid_pose)
      .value("no_valid_depth", Status::no_valid_depth)
      .value("all_points_masked", Status::all_points_masked)
      .value("too_few_points", Status::too_few_points)
      .value("task_id_out_of_range", Status::task_id_out_of_range)
      .value("fully_masked", Status::fully_masked)
      .value("index_out_of_range", Status::index_out_of_range)
      .value("observation_mismatch", Status::observation_mismatch)
      .value("missing_input", Status::missing_input)
      .value("non_finite_output", Status::non_finite_output)
      .value("degenerate_rotation", Status::degenerate_rotation)
      .def_property_readonly(
          "usable", [](Status s) { return adapt3r::is_usable(s); },
          "True when the outputs are meaningful (ok or a degenerate but finite cloud).");

  py::class_<PyObservation, std::shared_ptr<PyObservation>>(
      m, "Observation",
      "One observation: camera images and poses, proprioception, task. Views the caller's numpy "
      "arrays where dtype, C order and alignment allow; copies otherwise.")
      .def(py::init(&PyObservation::from_dict), py::arg("tensors"),
           "From a dict of arrays named as in the observation file: rgb uint8 [n_cam, H, W, 3], "
           "depth uint16 mm or float32 m [n_cam, H, W], intrinsics [n_cam, 3, 3], extrinsics "
           "(T_world_camera) [n_cam, 4, 4], hand_mat_inv (T_hand_world) [4, 4], task_id, "
           "task_emb, proprioception vectors by name, optional hand_mat (T_world_hand, eecf "
           "policies), noise/features/fps_indices and "
           "depth_units_per_metre (uint16 depth units per metre, default 1000).")
      .def("__getitem__", &PyObservation::get, py::arg("name"))
      .def("keys", &PyObservation::keys)
      .def("is_view", &PyObservation::is_view, py::arg("name"),
           "True when the tensor is the caller's (or the file's) memory, False for a copy.")
      .def_property_readonly("task_id", &PyObservation::task_id)
      .def("save", &PyObservation::save, py::arg("path"),
           "Writes the observation file (safetensors) that load_observation and adapt3r-run read.");

  m.def(
      "load_observation",
      [](const std::string& path, const PyPolicy* policy) {
        return PyObservation::from_file(path, policy ? policy->spec() : adapt3r::ObservationSpec{});
      },
      py::arg("path"), py::arg("policy") = nullptr,
      "Reads an observation file; with `policy`, checked against what that model needs.");

  py::class_<PyPolicy, std::shared_ptr<PyPolicy>>(
      m, "Policy",
      "An exported Adapt3R policy. Each Python thread that calls it gets its own workspace "
      "(episode state included); several threads may share one Policy.")
      .def_static("load", &PyPolicy::load, py::arg("path"), py::arg("threads") = 1,
                  py::arg("noise_seed") = 0, py::arg("arithmetic") = "cpu",
                  "Loads a model file (tools/export_checkpoint.py). Raises adapt3r.Error naming "
                  "the field or tensor on a bad file. `threads`: participants per workspace. "
                  "`arithmetic`: 'cpu' (default) or 'cuda', which reproduces a CUDA evaluation of "
                  "the same checkpoint (CUDA's divisions and FPS tie rule).")
      .def("reset", &PyPolicy::reset, "Starts a new episode on the calling thread's workspace.")
      .def("act", &PyPolicy::act, py::arg("obs"),
           "One control step: (action float32 [action_dim], Status). Zeros when not usable.")
      .def("predict_chunk", &PyPolicy::predict_chunk, py::arg("obs"),
           "(chunk float32 [chunk_size, action_dim], Status): un-normalised, before aggregation.")
      .def("last_chunk_normalized", &PyPolicy::last_chunk_normalized,
           "The head's output of this thread's last act/predict_chunk, in the normalised action "
           "space [chunk_size, action_dim] (before un-normalising).")
      .def("encode", &PyPolicy::encode, py::arg("obs"),
           "Runs the encoder and returns its stages: points_world, points_hand [N, 3], mask [N], "
           "features [N, hidden], fps_indices [P], point_features [P, ch], attention [heads, P], "
           "z, lowdim, task_token, kept_points, timings_ms, status.")
      .def("save_pictures", &PyPolicy::save_pictures, py::arg("obs"), py::arg("ply") = "",
           py::arg("png") = "",
           "Encodes obs and writes what adapt3r-run --ply/--png writes: the kept cloud in the hand "
           "frame (PLY: colour, selected, attention) and each camera's attention picture "
           "(<png stem>_cam<c>.png). Returns the files written.")
      .def_property_readonly("head_type", [](const PyPolicy& p) { return p.policy().head_type(); })
      .def_property_readonly("chunk_size",
                             [](const PyPolicy& p) { return p.policy().chunk_size(); })
      .def_property_readonly("action_dim",
                             [](const PyPolicy& p) { return p.policy().action_dim(); })
      .def_property_readonly(
          "output_dim", [](const PyPolicy& p) { return p.policy().output_dim(); },
          "Width of act()'s action: action_dim, or action_dim - 3 when the policy converts a "
          "6-D rotation to axis-angle (abs_action).")
      .def_property_readonly("temporal_agg",
                             [](const PyPolicy& p) { return p.policy().temporal_agg(); })
      .def_property_readonly("threads", &PyPolicy::threads)
      .def_property_readonly("flops", [](const PyPolicy& p) { return p.policy().flops(); })
      .def_property_readonly(
          "workspace_bytes",
          [](const PyPolicy& p) { return p.policy().workspace_size(p.threads()).bytes(); })
      .def_property_readonly(
          "observation_spec",
          [](const PyPolicy& p) {
            const auto s = p.spec();
            py::dict d;
            d["n_cam"] = s.n_cam;
            d["height"] = s.height;
            d["width"] = s.width;
            py::dict proprio;
            for (const auto& q : s.proprio) proprio[py::str(q.name)] = q.dim;
            d["proprio"] = proprio;
            d["task_emb_dim"] = s.require_task_emb ? s.task_emb_dim : 0;
            return d;
          },
          "What an observation must hold for this model.");
}
