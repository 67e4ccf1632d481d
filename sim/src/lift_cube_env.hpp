// SPDX-License-Identifier: MIT
// "Lift the cube" (sim/assets/lift_cube.xml, docs/sim.md): MuJoCo physics through its C API, a
// LIBERO-like action and observation interface, a success predicate and the two RGB-D cameras.
//
// Action (4 values, each clipped to [-1, 1]): the hand's position target moves by 0.05 m per unit
// per control step along world x, y, z (the authors' LIBERO delta end-effector position, OSC
// output_max 0.05), and the gripper command (-1 open, +1 closed). Control rate 20 Hz: 25 physics
// steps of 2 ms. Proprioception: robot0_eef_pos [3] (the hand frame's origin, world, metres),
// robot0_gripper_qpos [2] (the finger joints: +q left, -q right, metres; 0 open, ±0.04 closed).
// Success: the cube's bottom at least 5 cm above the table top.
#pragma once

#include <mujoco/mujoco.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <string>

#include "adapt3r/core/result.hpp"
#include "ray_camera.hpp"

namespace adapt3r::sim {

enum class EpisodeStatus { running, success, timeout, unstable };

[[nodiscard]] inline const char* to_string(EpisodeStatus s) {
  switch (s) {
    case EpisodeStatus::running:
      return "running";
    case EpisodeStatus::success:
      return "success";
    case EpisodeStatus::timeout:
      return "timeout";
    case EpisodeStatus::unstable:
      return "unstable";
  }
  return "unknown";
}

/// Where reset() places things (world frame, metres, radians), uniformly.
struct ResetRegion {
  double cube_xy = 0.10;             ///< cube centre in [-a, a]^2
  double cube_yaw = 0.5;             ///< cube yaw in [-a, a]
  double distractor_min_gap = 0.09;  ///< distractor at least this far from the cube (centres)
  double distractor_xy = 0.16;       ///< distractor centre in [-a, a]^2
  double hand_xy = 0.06;             ///< hand start in [-a, a]^2
  double hand_z_lo = 0.16, hand_z_hi = 0.22;
};

struct EnvConfig {
  int image_size = 128;                ///< both cameras, square (the model's 128x128)
  int physics_steps_per_control = 25;  ///< 25 x 2 ms = 20 Hz
  int max_steps = 100;                 ///< control steps per episode (5 s)
  double action_scale_m = 0.05;
  double lift_height_m = 0.05;
  ResetRegion region;
};

struct Deleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
  void operator()(mjData* d) const { mj_deleteData(d); }
};

class LiftCubeEnv {
 public:
  /// Loads the MJCF. Errors name the file and what is missing or malformed (MuJoCo's own message
  /// for XML and model errors, then the named element this task needs).
  static Result<LiftCubeEnv> load(const std::string& mjcf_path, const EnvConfig& cfg = {}) {
    char msg[1024] = {0};
    std::unique_ptr<mjModel, Deleter> m(mj_loadXML(mjcf_path.c_str(), nullptr, msg, sizeof msg));
    if (!m)
      return make_error(ErrorCode::io_error,
                        mjcf_path + ": " + (msg[0] ? msg : "MuJoCo could not load the model"));
    LiftCubeEnv e;
    e.cfg_ = cfg;
    const auto find = [&](int type, const char* name, const char* what, int& id) -> VoidResult {
      id = mj_name2id(m.get(), type, name);
      if (id >= 0) return Ok{};
      return make_error(ErrorCode::invalid_config,
                        mjcf_path + ": no " + what + " named '" + name + "' (the task needs it)");
    };
    ADAPT3R_RETURN_IF_ERROR(find(mjOBJ_BODY, "cube", "body", e.cube_body_));
    ADAPT3R_RETURN_IF_ERROR(find(mjOBJ_JOINT, "cube_joint", "joint", e.cube_joint_));
    ADAPT3R_RETURN_IF_ERROR(find(mjOBJ_JOINT, "distractor_joint", "joint", e.distractor_joint_));
    ADAPT3R_RETURN_IF_ERROR(find(mjOBJ_SITE, "eef", "site", e.eef_site_));
    ADAPT3R_RETURN_IF_ERROR(find(mjOBJ_CAMERA, "agentview", "camera", e.agentview_));
    ADAPT3R_RETURN_IF_ERROR(find(mjOBJ_CAMERA, "robot0_eye_in_hand", "camera", e.eye_in_hand_));
    ADAPT3R_RETURN_IF_ERROR(find(mjOBJ_JOINT, "hand_x", "joint", e.hand_joint_[0]));
    ADAPT3R_RETURN_IF_ERROR(find(mjOBJ_JOINT, "hand_y", "joint", e.hand_joint_[1]));
    ADAPT3R_RETURN_IF_ERROR(find(mjOBJ_JOINT, "hand_z", "joint", e.hand_joint_[2]));
    ADAPT3R_RETURN_IF_ERROR(find(mjOBJ_JOINT, "finger_left", "joint", e.finger_joint_[0]));
    ADAPT3R_RETURN_IF_ERROR(find(mjOBJ_JOINT, "finger_right", "joint", e.finger_joint_[1]));
    if (m->nu != 4)
      return make_error(ErrorCode::invalid_config,
                        mjcf_path +
                            ": expected 4 actuators (hand_x, hand_y, hand_z, gripper), got " +
                            std::to_string(m->nu));
    if (m->jnt_type[e.cube_joint_] != mjJNT_FREE || m->jnt_type[e.distractor_joint_] != mjJNT_FREE)
      return make_error(ErrorCode::invalid_config,
                        mjcf_path + ": cube_joint and distractor_joint must be free joints");
    e.d_.reset(mj_makeData(m.get()));
    e.m_ = std::move(m);
    return e;
  }

  /// A new episode from `seed`: cube, distractor and hand placed in cfg.region, gripper open,
  /// the scene settled for 0.2 s with the hand holding still.
  void reset(std::uint64_t seed) {
    mjModel* m = m_.get();
    mjData* d = d_.get();
    mj_resetData(m, d);
    std::mt19937_64 rng(seed);
    const auto uni = [&](double lo, double hi) {
      return std::uniform_real_distribution<double>(lo, hi)(rng);
    };
    const ResetRegion& r = cfg_.region;
    const double cx = uni(-r.cube_xy, r.cube_xy), cy = uni(-r.cube_xy, r.cube_xy);
    const double yaw = uni(-r.cube_yaw, r.cube_yaw);
    double dx = 0, dy = 0;
    do {
      dx = uni(-r.distractor_xy, r.distractor_xy);
      dy = uni(-r.distractor_xy, r.distractor_xy);
    } while (std::hypot(dx - cx, dy - cy) < r.distractor_min_gap);
    set_free(cube_joint_, cx, cy, 0.021, yaw);  // 1 mm above the table: settles in reset
    set_free(distractor_joint_, dx, dy, 0.031, 0.0);
    const double hx = uni(-r.hand_xy, r.hand_xy), hy = uni(-r.hand_xy, r.hand_xy);
    const double hz = uni(r.hand_z_lo, r.hand_z_hi);
    const double hand[3] = {hx, hy, hz};
    for (std::size_t i = 0; i < 3; ++i) {
      d->qpos[m->jnt_qposadr[hand_joint_[i]]] = hand[i];
      target_[i] = hand[i];
      d->ctrl[i] = hand[i];
    }
    d->ctrl[3] = 0;  // open
    gripper_ = -1;
    mj_forward(m, d);
    for (int i = 0; i < 100 && !unstable(); ++i) mj_step(m, d);
    steps_ = 0;
    status_ = unstable() ? EpisodeStatus::unstable : EpisodeStatus::running;
  }

  /// One control step. Returns the episode's status after it (success ends it; unstable physics,
  /// a NaN state or an exploding velocity, ends it without a crash).
  EpisodeStatus step(const std::array<double, 4>& action) {
    if (status_ != EpisodeStatus::running) return status_;
    mjModel* m = m_.get();
    mjData* d = d_.get();
    const auto clip = [](double v) {
      return std::isfinite(v) ? std::fmax(-1.0, std::fmin(1.0, v)) : 0.0;
    };
    for (std::size_t i = 0; i < 3; ++i) {
      const double lo = m->actuator_ctrlrange[2 * i], hi = m->actuator_ctrlrange[2 * i + 1];
      target_[i] = std::fmax(lo, std::fmin(hi, target_[i] + cfg_.action_scale_m * clip(action[i])));
      d->ctrl[i] = target_[i];
    }
    gripper_ = clip(action[3]);
    d->ctrl[3] = gripper_ > 0 ? 0.04 : 0.0;
    for (int k = 0; k < cfg_.physics_steps_per_control; ++k) {
      mj_step(m, d);
      if (unstable()) return status_ = EpisodeStatus::unstable;
    }
    ++steps_;
    if (success()) return status_ = EpisodeStatus::success;
    if (steps_ >= cfg_.max_steps) return status_ = EpisodeStatus::timeout;
    return status_;
  }

  [[nodiscard]] bool success() const {
    return cube_pos()[2] - 0.02 >= cfg_.lift_height_m;  // bottom face above the table top
  }
  [[nodiscard]] EpisodeStatus status() const { return status_; }
  [[nodiscard]] int steps() const { return steps_; }

  [[nodiscard]] std::array<double, 3> eef_pos() const {
    const mjtNum* p = d_->site_xpos + 3 * eef_site_;
    return {p[0], p[1], p[2]};
  }
  [[nodiscard]] std::array<double, 2> gripper_qpos() const {
    return {d_->qpos[m_->jnt_qposadr[finger_joint_[0]]],
            -d_->qpos[m_->jnt_qposadr[finger_joint_[1]]]};
  }
  [[nodiscard]] std::array<double, 3> cube_pos() const {
    const mjtNum* p = d_->xpos + 3 * cube_body_;
    return {p[0], p[1], p[2]};
  }
  /// T_world_hand: the eef site's pose (the hand frame: robosuite's convention, x along world x,
  /// z out along the fingers, i.e. world −z; the hand does not turn).
  [[nodiscard]] std::array<double, 16> T_world_hand() const {
    const mjtNum* R = d_->site_xmat + 9 * eef_site_;
    const mjtNum* p = d_->site_xpos + 3 * eef_site_;
    return {R[0], R[1], R[2], p[0], R[3], R[4], R[5], p[1], R[6], R[7], R[8], p[2], 0, 0, 0, 1};
  }

  void render(CameraFrame& agentview, CameraFrame& eye_in_hand) const {
    sim::render(m_.get(), d_.get(), agentview_, cfg_.image_size, cfg_.image_size, agentview);
    sim::render(m_.get(), d_.get(), eye_in_hand_, cfg_.image_size, cfg_.image_size, eye_in_hand);
  }

  [[nodiscard]] const mjModel* model() const { return m_.get(); }
  /// For changes of the scene between episodes (e.g. a camera moved: closed_loop.hpp).
  [[nodiscard]] mjModel* mutable_model() { return m_.get(); }
  [[nodiscard]] const mjData* data() const { return d_.get(); }
  [[nodiscard]] mjData* mutable_data() { return d_.get(); }
  [[nodiscard]] const EnvConfig& config() const { return cfg_; }
  [[nodiscard]] double control_period_s() const {
    return m_->opt.timestep * cfg_.physics_steps_per_control;
  }

 private:
  void set_free(int joint, double x, double y, double z, double yaw) {
    mjtNum* q = d_->qpos + m_->jnt_qposadr[joint];
    q[0] = x, q[1] = y, q[2] = z;
    q[3] = std::cos(yaw / 2), q[4] = 0, q[5] = 0, q[6] = std::sin(yaw / 2);
  }

  [[nodiscard]] bool unstable() const {
    for (int i = 0; i < m_->nq; ++i)
      if (!std::isfinite(d_->qpos[i])) return true;
    for (int i = 0; i < m_->nv; ++i)
      if (!std::isfinite(d_->qvel[i]) || std::fabs(d_->qvel[i]) > 100.0) return true;
    // mj_step resets the state itself when it meets a NaN or huge value; its warning counters
    // are what is left to see.
    return d_->warning[mjWARN_BADQPOS].number > 0 || d_->warning[mjWARN_BADQVEL].number > 0 ||
           d_->warning[mjWARN_BADQACC].number > 0;
  }

  std::unique_ptr<mjModel, Deleter> m_;
  std::unique_ptr<mjData, Deleter> d_;
  EnvConfig cfg_;
  int cube_body_ = -1, cube_joint_ = -1, distractor_joint_ = -1, eef_site_ = -1;
  int agentview_ = -1, eye_in_hand_ = -1;
  std::array<int, 3> hand_joint_{};
  std::array<int, 2> finger_joint_{};
  std::array<double, 3> target_{};
  double gripper_ = -1;
  int steps_ = 0;
  EpisodeStatus status_ = EpisodeStatus::running;
};

}  // namespace adapt3r::sim
