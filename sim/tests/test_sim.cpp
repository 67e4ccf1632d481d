// SPDX-License-Identifier: MIT
// The simulated task: the renderer and our deprojection agree on every convention, episodes are
// deterministic, the expert succeeds, bad files and unstable physics end with a message or a
// status, never a crash.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "adapt3r/geometry/deproject.hpp"
#include "adapt3r/model/demo_model.hpp"
#include "adapt3r/observation/observation.hpp"
#include "adapt3r/policy/policy.hpp"
#include "src/closed_loop.hpp"
#include "src/demo_recorder.hpp"
#include "src/episode.hpp"
#include "src/lift_cube_env.hpp"

using namespace adapt3r;
using namespace adapt3r::sim;

namespace {

LiftCubeEnv make_env(const EnvConfig& cfg = {}) {
  auto env = LiftCubeEnv::load(ADAPT3R_SIM_SCENE, cfg);
  REQUIRE_MESSAGE(env.ok(), (env.ok() ? std::string() : env.error().message));
  return std::move(env).value();
}

std::vector<char> bytes_of(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

// World points of camera frame f, deprojected by the library from the u16 mm depth the
// observation carries (as the encoder does), and which geom each pixel's ray hit.
std::vector<float> deproject(const CameraFrame& f) {
  CameraSetup<float> cam;
  cam.intrinsics = Pinhole<float>::from_matrix(f.K.data());
  cam.T_world_camera = RigidTransform<float>::from_matrix(f.T_world_camera.data());
  std::vector<float> depth(f.depth_m.size());
  for (std::size_t i = 0; i < depth.size(); ++i) depth[i] = depth_to_mm(f.depth_m[i]) / 1000.0f;
  std::vector<float> points(3 * depth.size());
  const CameraSetup<float> cams[] = {cam};
  REQUIRE(deproject_to_world(Span<const CameraSetup<float>>(cams, 1),
                             static_cast<std::size_t>(f.height), static_cast<std::size_t>(f.width),
                             Span<const float>(depth.data(), depth.size()),
                             Span<float>(points.data(), points.size())) == Status::ok);
  return points;
}

}  // namespace

TEST_CASE("sim: deprojecting the rendered depth lands on the table plane and the cube's faces") {
  LiftCubeEnv env = make_env();
  env.reset(3);
  CameraFrame agent, hand;
  env.render(agent, hand);
  const mjModel* m = env.model();
  const mjData* d = env.data();
  const int table_id = mj_name2id(m, mjOBJ_GEOM, "table");
  const int cube_id = mj_name2id(m, mjOBJ_GEOM, "cube");
  const mjtNum* c = d->geom_xpos + 3 * cube_id;
  const mjtNum* R = d->geom_xmat + 9 * cube_id;
  const mjtNum* half = m->geom_size + 3 * cube_id;
  for (const CameraFrame* f : {&agent, &hand}) {
    const std::vector<float> p = deproject(*f);
    int table = 0, cube = 0;
    double worst_table = 0, worst_cube = 0;
    for (std::size_t i = 0; i < f->depth_m.size(); ++i) {
      const double x = p[3 * i], y = p[3 * i + 1], z = p[3 * i + 2];
      // The table's top face (its sides face away from the plane z = 0).
      if (f->geom[i] == table_id && std::fabs(x) < 0.34 && std::fabs(y) < 0.44 && z > -0.01) {
        ++table;
        worst_table = std::fmax(worst_table, std::fabs(z));
      }
      // Every cube pixel on the cube's surface: its signed distance to the box, in the box frame.
      if (f->geom[i] == cube_id) {
        double sd = -1;
        for (int k = 0; k < 3; ++k) {
          const double l = R[k] * (x - c[0]) + R[3 + k] * (y - c[1]) + R[6 + k] * (z - c[2]);
          sd = std::fmax(sd, std::fabs(l) - half[k]);
        }
        ++cube;
        worst_cube = std::fmax(worst_cube, std::fabs(sd));
      }
    }
    CAPTURE(table);
    CAPTURE(cube);
    CHECK(table > 2000);
    CHECK(cube > 20);
    // Depth is truncated to whole millimetres: a point falls up to 1 mm short along the optical
    // axis, up to 1 mm / cos(ray, axis) along its ray (1.3 mm at agentview's corners).
    CHECK(worst_table < 1.5e-3);
    CHECK(worst_cube < 1.5e-3);
  }
}

TEST_CASE("sim: the intrinsics and the pose follow the authors' LIBERO conventions") {
  LiftCubeEnv env = make_env();
  env.reset(1);
  CameraFrame agent, hand;
  env.render(agent, hand);
  for (const CameraFrame* f : {&agent, &hand}) {
    CHECK(f->K[2] == 64.0f);  // cx = W/2
    CHECK(f->K[5] == 64.0f);  // cy = H/2
    CHECK(f->K[0] == f->K[4]);
    // A rotation (orthonormal, det +1) and OpenCV axes: the optical axis (third column) looks
    // down at the table from above.
    const auto& T = f->T_world_camera;
    for (std::size_t a = 0; a < 3; ++a)
      for (std::size_t b = 0; b < 3; ++b) {
        double dot = 0;
        for (std::size_t r = 0; r < 3; ++r) dot += T[4 * r + a] * T[4 * r + b];
        CHECK(dot == doctest::Approx(a == b ? 1.0 : 0.0).epsilon(1e-6));
      }
    CHECK(T[10] < 0);  // z_camera points down in the world
  }
  // The pixel under the cube's centre, seen by agentview, is the cube's colour (red).
  const auto c = env.cube_pos();
  const auto& T = agent.T_world_camera;
  double pc[3];
  for (std::size_t k = 0; k < 3; ++k)
    pc[k] = T[k] * (c[0] - T[3]) + T[4 + k] * (c[1] - T[7]) + T[8 + k] * (c[2] + 0.02 - T[11]);
  const auto u = static_cast<int>(std::lround(agent.K[0] * pc[0] / pc[2] + agent.K[2]));
  const auto v = static_cast<int>(std::lround(agent.K[4] * pc[1] / pc[2] + agent.K[5]));
  REQUIRE(u >= 0);
  REQUIRE(v >= 0);
  const std::uint8_t* px =
      agent.rgb.data() + 3 * (static_cast<std::size_t>(v) * 128 + static_cast<std::size_t>(u));
  CHECK(px[0] > 2 * px[1]);
  CHECK(px[0] > 2 * px[2]);
}

TEST_CASE("sim: the same seed gives the same episode and the same HDF5 bytes") {
  LiftCubeEnv env = make_env();
  std::vector<StepRecord> a, b;
  CHECK(record_expert_episode(env, 11, a) == EpisodeStatus::success);
  CHECK(record_expert_episode(env, 11, b) == EpisodeStatus::success);
  REQUIRE(a.size() == b.size());
  for (std::size_t t = 0; t < a.size(); ++t) {
    CHECK(a[t].state == b[t].state);
    CHECK(a[t].agentview.rgb == b[t].agentview.rgb);
    CHECK(a[t].eye_in_hand.depth_m == b[t].eye_in_hand.depth_m);
  }
  const std::string p1 = "test_sim_a.hdf5", p2 = "test_sim_b.hdf5";
  for (const std::string& p : {p1, p2}) {
    DemoWriter w;
    REQUIRE(w.open(p, "{}").ok());
    REQUIRE(w.add_demo(a, true).ok());
    REQUIRE(w.close());
  }
  const auto x = bytes_of(p1), y = bytes_of(p2);
  CHECK(x.size() > 100000);
  CHECK(x == y);
  std::remove(p1.c_str());
  std::remove(p2.c_str());
}

TEST_CASE("sim: the scripted expert lifts the cube in at least 95 % of seeded episodes") {
  LiftCubeEnv env = make_env();
  std::vector<StepRecord> steps;
  int ok = 0;
  const int n = 40;
  for (int k = 0; k < n; ++k)
    ok += record_expert_episode(env, 100 + static_cast<std::uint64_t>(k), steps) ==
          EpisodeStatus::success;
  CAPTURE(ok);
  CHECK(ok >= 38);
}

TEST_CASE("sim: a missing or malformed scene is an error naming the file and the element") {
  auto missing = LiftCubeEnv::load("/nonexistent/scene.xml");
  REQUIRE_FALSE(missing.ok());
  CHECK(missing.error().message.find("/nonexistent/scene.xml") != std::string::npos);
  const std::string bad = "test_sim_bad.xml";
  {
    std::ofstream f(bad);
    f << "<mujoco><worldbody><body name='cube'><geom type='box' size='1 1 "
         "1'/></body></worldbody></mujoco>";
  }
  auto no_joint = LiftCubeEnv::load(bad);
  REQUIRE_FALSE(no_joint.ok());
  CHECK(no_joint.error().code == ErrorCode::invalid_config);
  CHECK(no_joint.error().message == bad + ": no joint named 'cube_joint' (the task needs it)");
  {
    std::ofstream f(bad);
    f << "<mujoco><worldbody><body name='cube'>";
  }
  auto malformed = LiftCubeEnv::load(bad);
  REQUIRE_FALSE(malformed.ok());
  CHECK(malformed.error().message.rfind(bad + ": ", 0) == 0);
  std::remove(bad.c_str());
}

TEST_CASE("sim: a physics blow-up ends the episode as unstable, and NaN actions are held still") {
  LiftCubeEnv env = make_env();
  env.reset(5);
  const auto before = env.eef_pos();
  CHECK(env.step({NAN, NAN, NAN, NAN}) == EpisodeStatus::running);
  CHECK(std::fabs(env.eef_pos()[2] - before[2]) < 0.01);
  env.mutable_data()->qvel[0] = NAN;  // the cube's velocity
  CHECK(env.step({0, 0, 0, -1}) == EpisodeStatus::unstable);
  CHECK(env.step({0, 0, 0, -1}) == EpisodeStatus::unstable);  // stays ended
}

TEST_CASE("sim: an observation of the simulator reads back through the library's reader") {
  LiftCubeEnv env = make_env();
  env.reset(2);
  const std::string path = "test_sim_obs.safetensors";
  REQUIRE(write_observation(path, snapshot(env)).ok());
  auto obs = load_observation(path, ObservationSpec::libero());
  REQUIRE_MESSAGE(obs.ok(), obs.error().what());
  CHECK(obs.value().view.n_cam == 2);
  CHECK(obs.value().view.find_proprio("robot0_eef_pos")[2] ==
        doctest::Approx(env.eef_pos()[2]).epsilon(1e-6));
  std::remove(path.c_str());
}

TEST_CASE("sim: move_camera turns agentview around the table and keeps it aimed at the centre") {
  LiftCubeEnv env = make_env();
  env.reset(0);
  CameraFrame before, after, hand;
  env.render(before, hand);
  REQUIRE(move_camera(env.mutable_model(), "agentview", 30.0, 0.1));
  CHECK_FALSE(
      move_camera(env.mutable_model(), "robot0_eye_in_hand", 30.0, 0.0));  // not a world camera
  mj_forward(env.model(), env.mutable_data());
  env.render(after, hand);
  const double a = 30.0 * M_PI / 180.0;
  const auto& T0 = before.T_world_camera;
  const auto& T1 = after.T_world_camera;
  CHECK(T1[3] == doctest::Approx(T0[3] * std::cos(a) - T0[7] * std::sin(a)).epsilon(1e-5));
  CHECK(T1[7] == doctest::Approx(T0[3] * std::sin(a) + T0[7] * std::cos(a)).epsilon(1e-5));
  CHECK(T1[11] == doctest::Approx(T0[11] + 0.1).epsilon(1e-5));
  // The optical axis (third column) passes through the table centre: the camera position plus
  // t times the axis reaches the origin.
  const double t = -T1[11] / T1[10];
  CHECK(std::fabs(T1[3] + t * T1[2]) < 1e-5);
  CHECK(std::fabs(T1[7] + t * T1[6]) < 1e-5);
}

TEST_CASE(
    "sim: evaluate runs Policy::act once per step, resets each episode, and is deterministic") {
  // A small untrained ACT at the environment's 32x32 (its actions mean nothing; the loop does).
  std::string config = model::demo_config("act");
  for (const auto& [from, to] : {std::pair<std::string, std::string>{"\"image_size\": [128, 128]",
                                                                     "\"image_size\": [32, 32]"},
                                 {"\"num_points\": 512", "\"num_points\": 64"},
                                 {"\"enc_layers\": 4", "\"enc_layers\": 1"},
                                 {"\"dec_layers\": 7", "\"dec_layers\": 1"}}) {
    const auto at = config.find(from);
    REQUIRE(at != std::string::npos);
    config.replace(at, from.size(), to);
  }
  auto bytes = model::demo_model_bytes(config, 1, [](model::WeightStore& ws) -> VoidResult {
    ADAPT3R_RETURN_IF_ERROR(policy::Policy<float>::load(ws));
    return Ok{};
  });
  REQUIRE(bytes.ok());
  auto p = policy::Policy<float>::load_from_memory(
      Span<const std::byte>(bytes.value().data(), bytes.value().size()));
  REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().what()));
  EnvConfig cfg;
  cfg.image_size = 32;
  cfg.max_steps = 12;
  LiftCubeEnv env = make_env(cfg);
  auto w = p.value().make_workspace(1);
  REQUIRE(w.ok());
  int calls = 0, first_steps = 0;
  std::vector<std::array<double, 3>> ends;
  const auto on_step = [&](const LiftCubeEnv& e, const Observation&,
                           const policy::PolicyWorkspace<float>&) {
    ++calls;
    first_steps += e.steps() == 0;
  };
  const EvalResult r1 = evaluate(env, p.value(), w.value(), 3, 7, on_step);
  ends.push_back(env.eef_pos());
  const EvalResult r2 = evaluate(env, p.value(), w.value(), 3, 7, on_step);
  ends.push_back(env.eef_pos());
  CHECK(r1.episodes == 3);
  CHECK(first_steps == 6);  // every episode starts at step 0
  CHECK(r1.latency_ms.size() + r2.latency_ms.size() == static_cast<std::size_t>(calls));
  CHECK(r1.latency_ms.size() <= 3u * 12u);
  CHECK(r1.unusable_steps == 0);
  CHECK(r1.successes == r2.successes);
  CHECK(ends[0] == ends[1]);  // the same seeds and a reset workspace: same end
  CHECK(r1.percentile(0.99) >= r1.percentile(0.5));
}
