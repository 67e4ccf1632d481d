// SPDX-License-Identifier: MIT
// Demonstrations in robomimic's HDF5 layout (the one LIBERO ships and the authors' loaders read;
// docs/sim.md lists every dataset): /data/demo_<k>/{actions, dones, rewards, states,
// obs/<key>}, per-demo attribute num_samples, /data attributes total and env_args. Written through
// Debian's HDF5 C library with object time tracking off, so the same episodes give the same bytes;
// the image and depth datasets deflate-compressed.
#pragma once

#include <hdf5.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "adapt3r/core/result.hpp"
#include "lift_cube_env.hpp"

namespace adapt3r::sim {

/// One control step's record: what the cameras and proprioception showed, then the action taken.
struct StepRecord {
  CameraFrame agentview, eye_in_hand;
  std::array<double, 3> eef_pos{};
  std::array<double, 2> gripper_qpos{};
  std::array<double, 16> T_world_hand{};
  std::array<double, 4> action{};
  std::vector<double> state;  // qpos then qvel
};

/// uint16 millimetres as the authors' wrapper makes them: metres × 1000, truncated (astype).
inline std::uint16_t depth_to_mm(float depth_m) {
  const double mm = static_cast<double>(depth_m) * 1000.0;
  return mm <= 0 ? 0 : mm >= 65535.0 ? 65535 : static_cast<std::uint16_t>(mm);
}

/// The 4×4 inverse of a rigid transform, in double (the authors' hand_mat_inv is computed in
/// float64 and then cast).
inline std::array<double, 16> rigid_inverse(const std::array<double, 16>& T) {
  std::array<double, 16> out{};
  for (std::size_t r = 0; r < 3; ++r) {
    for (std::size_t c = 0; c < 3; ++c) out[4 * r + c] = T[4 * c + r];
    out[4 * r + 3] = -(T[r] * T[3] + T[4 + r] * T[7] + T[8 + r] * T[11]);
  }
  out[15] = 1;
  return out;
}

class DemoWriter {
 public:
  DemoWriter() = default;
  DemoWriter(const DemoWriter&) = delete;
  DemoWriter& operator=(const DemoWriter&) = delete;
  ~DemoWriter() { close(); }

  /// Creates (truncates) `path`. Errors name the file.
  VoidResult open(const std::string& path, const std::string& env_args_json) {
    path_ = path;
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // our messages, not HDF5's stack dumps
    file_ = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    if (file_ < 0) return make_error(ErrorCode::io_error, path + ": cannot create the HDF5 file");
    gcpl_ = H5Pcreate(H5P_GROUP_CREATE);
    H5Pset_obj_track_times(gcpl_, false);
    dcpl_ = H5Pcreate(H5P_DATASET_CREATE);
    H5Pset_obj_track_times(dcpl_, false);
    data_ = H5Gcreate2(file_, "data", H5P_DEFAULT, gcpl_, H5P_DEFAULT);
    env_args_ = env_args_json;
    if (data_ < 0) return make_error(ErrorCode::io_error, path + ": cannot create group /data");
    return Ok{};
  }

  /// Appends one demonstration.
  VoidResult add_demo(const std::vector<StepRecord>& steps, bool success) {
    const std::string name = "demo_" + std::to_string(demos_);
    const hid_t g = H5Gcreate2(data_, name.c_str(), H5P_DEFAULT, gcpl_, H5P_DEFAULT);
    const hid_t obs = H5Gcreate2(g, "obs", H5P_DEFAULT, gcpl_, H5P_DEFAULT);
    const auto T = static_cast<hsize_t>(steps.size());
    const hsize_t H = static_cast<hsize_t>(steps.empty() ? 0 : steps[0].agentview.height);
    const hsize_t W = static_cast<hsize_t>(steps.empty() ? 0 : steps[0].agentview.width);
    bool ok = g >= 0 && obs >= 0 && T > 0;
    const auto cam = [&](const char* key, auto frame_of) {
      std::vector<std::uint8_t> rgb;
      std::vector<std::uint16_t> depth;
      std::vector<double> K, E;
      for (const StepRecord& s : steps) {
        const CameraFrame& f = frame_of(s);
        rgb.insert(rgb.end(), f.rgb.begin(), f.rgb.end());
        for (float d : f.depth_m) depth.push_back(depth_to_mm(d));
        K.insert(K.end(), f.K.begin(), f.K.end());
        E.insert(E.end(), f.T_world_camera.begin(), f.T_world_camera.end());
      }
      const std::string k = key;
      ok = ok && write(obs, k + "_image", H5T_NATIVE_UINT8, {T, H, W, 3}, rgb.data());
      ok = ok && write(obs, k + "_depth", H5T_NATIVE_UINT16, {T, H, W, 1}, depth.data());
      ok = ok && write(obs, k + "_intrinsic", H5T_NATIVE_DOUBLE, {T, 3, 3}, K.data());
      ok = ok && write(obs, k + "_extrinsic", H5T_NATIVE_DOUBLE, {T, 4, 4}, E.data());
    };
    cam("agentview", [](const StepRecord& s) -> const CameraFrame& { return s.agentview; });
    cam("robot0_eye_in_hand",
        [](const StepRecord& s) -> const CameraFrame& { return s.eye_in_hand; });
    std::vector<double> eef, grip, actions, rewards, states;
    std::vector<float> hand, hand_inv;
    std::vector<std::uint8_t> dones;
    for (std::size_t t = 0; t < steps.size(); ++t) {
      const StepRecord& s = steps[t];
      eef.insert(eef.end(), s.eef_pos.begin(), s.eef_pos.end());
      grip.insert(grip.end(), s.gripper_qpos.begin(), s.gripper_qpos.end());
      actions.insert(actions.end(), s.action.begin(), s.action.end());
      const auto inv = rigid_inverse(s.T_world_hand);
      for (std::size_t i = 0; i < 16; ++i) {
        hand.push_back(static_cast<float>(s.T_world_hand[i]));
        hand_inv.push_back(static_cast<float>(inv[i]));
      }
      const bool last = t + 1 == steps.size();
      dones.push_back(last ? 1 : 0);
      rewards.push_back(last && success ? 1.0 : 0.0);
      states.insert(states.end(), s.state.begin(), s.state.end());
    }
    const hsize_t S = steps.empty() ? 0 : static_cast<hsize_t>(steps[0].state.size());
    ok = ok && write(obs, "robot0_eef_pos", H5T_NATIVE_DOUBLE, {T, 3}, eef.data());
    ok = ok && write(obs, "robot0_gripper_qpos", H5T_NATIVE_DOUBLE, {T, 2}, grip.data());
    ok = ok && write(obs, "hand_mat", H5T_NATIVE_FLOAT, {T, 4, 4}, hand.data());
    ok = ok && write(obs, "hand_mat_inv", H5T_NATIVE_FLOAT, {T, 4, 4}, hand_inv.data());
    ok = ok && write(g, "actions", H5T_NATIVE_DOUBLE, {T, 4}, actions.data());
    ok = ok && write(g, "dones", H5T_NATIVE_UINT8, {T}, dones.data());
    ok = ok && write(g, "rewards", H5T_NATIVE_DOUBLE, {T}, rewards.data());
    ok = ok && write(g, "states", H5T_NATIVE_DOUBLE, {T, S}, states.data());
    const long long n = static_cast<long long>(T);
    ok = ok && attribute(g, "num_samples", n);
    if (obs >= 0) H5Gclose(obs);
    if (g >= 0) H5Gclose(g);
    if (!ok) return make_error(ErrorCode::io_error, path_ + ": writing " + name + " failed");
    ++demos_;
    total_ += n;
    return Ok{};
  }

  /// Writes /data's attributes and closes the file.
  bool close() {
    if (file_ < 0) return true;
    bool ok = attribute(data_, "total", total_) && string_attribute(data_, "env_args", env_args_);
    H5Gclose(data_);
    H5Pclose(gcpl_);
    H5Pclose(dcpl_);
    ok = H5Fclose(file_) >= 0 && ok;
    file_ = -1;
    return ok;
  }

  [[nodiscard]] int demos() const { return demos_; }

 private:
  // Images and depth maps ([T, H, W, C]) are stored in one-frame chunks, deflate level 4 (as
  // robomimic's datasets; h5py and the authors' loaders read them transparently).
  bool write(hid_t where, const std::string& name, hid_t type, std::vector<hsize_t> dims,
             const void* data) {
    const hid_t space = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
    hid_t dcpl = dcpl_;
    if (dims.size() == 4 && dims[0] > 0) {
      dcpl = H5Pcopy(dcpl_);
      std::vector<hsize_t> chunk = dims;
      chunk[0] = 1;
      H5Pset_chunk(dcpl, 4, chunk.data());
      H5Pset_deflate(dcpl, 4);
    }
    const hid_t set = H5Dcreate2(where, name.c_str(), type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
    if (dcpl != dcpl_) H5Pclose(dcpl);
    const bool ok = set >= 0 && H5Dwrite(set, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) >= 0;
    if (set >= 0) H5Dclose(set);
    H5Sclose(space);
    return ok;
  }
  static bool attribute(hid_t where, const char* name, long long value) {
    const hid_t space = H5Screate(H5S_SCALAR);
    const hid_t a = H5Acreate2(where, name, H5T_NATIVE_LLONG, space, H5P_DEFAULT, H5P_DEFAULT);
    const bool ok = a >= 0 && H5Awrite(a, H5T_NATIVE_LLONG, &value) >= 0;
    if (a >= 0) H5Aclose(a);
    H5Sclose(space);
    return ok;
  }
  static bool string_attribute(hid_t where, const char* name, const std::string& value) {
    const hid_t type = H5Tcopy(H5T_C_S1);
    H5Tset_size(type, value.empty() ? 1 : value.size());
    const hid_t space = H5Screate(H5S_SCALAR);
    const hid_t a = H5Acreate2(where, name, type, space, H5P_DEFAULT, H5P_DEFAULT);
    const bool ok = a >= 0 && H5Awrite(a, type, value.c_str()) >= 0;
    if (a >= 0) H5Aclose(a);
    H5Sclose(space);
    H5Tclose(type);
    return ok;
  }

  std::string path_, env_args_;
  hid_t file_ = -1, data_ = -1, gcpl_ = -1, dcpl_ = -1;
  int demos_ = 0;
  long long total_ = 0;
};

/// Reads dataset /data/demo_<demo>/obs/<key> (uint8, [T, H, W, 3]) of `path` into `out` and its
/// dimensions into `dims`. Errors name the file and the dataset when it is missing or has another
/// type or shape.
inline VoidResult read_demo_images(const std::string& path, int demo, const std::string& key,
                                   std::vector<std::uint8_t>& out, std::array<hsize_t, 4>& dims) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const std::string name = "/data/demo_" + std::to_string(demo) + "/obs/" + key;
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0)
    return make_error(ErrorCode::io_error, path + ": not an HDF5 file (or cannot be opened)");
  const hid_t set = H5Lexists(f, ("/data/demo_" + std::to_string(demo)).c_str(), H5P_DEFAULT) > 0 &&
                            H5Lexists(f, name.c_str(), H5P_DEFAULT) > 0
                        ? H5Dopen2(f, name.c_str(), H5P_DEFAULT)
                        : -1;
  if (set < 0) {
    H5Fclose(f);
    return make_error(ErrorCode::tensor_not_found, path + ": no dataset " + name);
  }
  const hid_t space = H5Dget_space(set);
  const hid_t type = H5Dget_type(set);
  const int rank = H5Sget_simple_extent_ndims(space);
  hsize_t d[4] = {0, 0, 0, 0};
  VoidResult r = Ok{};
  if (rank != 4 || H5Tget_class(type) != H5T_INTEGER || H5Tget_size(type) != 1) {
    r = make_error(ErrorCode::dtype_mismatch,
                   path + ": " + name + ": expected uint8 [T, H, W, 3], got rank " +
                       std::to_string(rank) + " with " + std::to_string(H5Tget_size(type)) +
                       "-byte elements");
  } else {
    H5Sget_simple_extent_dims(space, d, nullptr);
    if (d[3] != 3 || d[0] * d[1] * d[2] > (hsize_t{1} << 32)) {
      r = make_error(ErrorCode::shape_mismatch, path + ": " + name +
                                                    ": expected [T, H, W, 3], got last dimension " +
                                                    std::to_string(d[3]));
    } else {
      out.resize(static_cast<std::size_t>(d[0] * d[1] * d[2] * d[3]));
      if (H5Dread(set, H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0)
        r = make_error(ErrorCode::io_error, path + ": " + name + ": read failed");
      dims = {d[0], d[1], d[2], d[3]};
    }
  }
  H5Tclose(type);
  H5Sclose(space);
  H5Dclose(set);
  H5Fclose(f);
  return r;
}

}  // namespace adapt3r::sim
