// SPDX-License-Identifier: MIT
// Policy: episode semantics (temporal aggregation, the action queue, reset), threads, demo model
// files, and bad observations reported as statuses with finite (zero) outputs.
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "adapt3r/io/safetensors.hpp"
#include "policy_test_support.hpp"

using namespace adapt3r;
using policy_test::demo_policy;
using policy_test::edited_config;

namespace {

bool all_finite(const std::vector<float>& v) {
  for (float x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

// A second observation: the sample with other proprioception (a different chunk, same scene).
struct Shifted {
  std::vector<float> eef;
  Observation view;
};
Shifted shifted(const Observation& obs) {
  Shifted s{{0.1f, -0.2f, 0.3f}, obs};
  for (std::size_t i = 0; i < s.view.n_proprio; ++i)
    if (s.view.proprio[i].name == "robot0_eef_pos")
      s.view.proprio[i].values = Span<const float>(s.eef.data(), 3);
  return s;
}

// `steps` act calls without aggregation (the sample, then another observation): each action is
// row step % H of the last query's chunk, and the model is queried again exactly every H steps.
void check_queue(const policy::Policy<float>& p, std::size_t steps) {
  const auto obs = policy_test::sample_observation();
  const Shifted other = shifted(obs.view);
  auto w = p.make_workspace(1);
  REQUIRE(w.ok());
  const std::size_t A = static_cast<std::size_t>(p.action_dim()),
                    H = static_cast<std::size_t>(p.action_horizon());
  std::vector<float> a(A), first_chunk;
  for (std::size_t step = 0; step < steps; ++step) {
    CAPTURE(step);
    REQUIRE(p.act(step == 0 ? obs.view : other.view, w.value(), Span<float>(a.data(), A)) ==
            Status::ok);
    if (step == 0) first_chunk.assign(w.value().chunk().begin(), w.value().chunk().end());
    const auto row = w.value().chunk().begin() + static_cast<std::ptrdiff_t>((step % H) * A);
    CHECK(std::equal(a.begin(), a.end(), row));
    const std::vector<float> chunk(w.value().chunk().begin(), w.value().chunk().end());
    CHECK((chunk == first_chunk) == (step < H));
  }
}

}  // namespace

TEST_CASE(
    "with temporal aggregation, act returns the plain mean of every still-valid prediction for the "
    "step") {
  const auto p = demo_policy<float>(edited_config("act"));
  const auto obs = policy_test::sample_observation();
  const Shifted other = shifted(obs.view);
  auto w = p.make_workspace(1);
  REQUIRE(w.ok());
  const std::size_t A = static_cast<std::size_t>(p.action_dim());
  std::vector<float> a1(A), a2(A), a3(A);
  REQUIRE(p.act(obs.view, w.value(), Span<float>(a1.data(), A)) == Status::ok);
  const auto c1 = std::vector<float>(w.value().chunk().begin(), w.value().chunk().end());
  REQUIRE(p.act(other.view, w.value(), Span<float>(a2.data(), A)) == Status::ok);
  const auto c2 = std::vector<float>(w.value().chunk().begin(), w.value().chunk().end());
  REQUIRE(p.act(obs.view, w.value(), Span<float>(a3.data(), A)) == Status::ok);
  for (std::size_t a = 0; a < A; ++a) {
    CHECK(a1[a] == c1[a]);  // first step of an episode: the chunk's first row
    CHECK(a2[a] == static_cast<float>((static_cast<double>(c2[a]) + c1[A + a]) / 2.0));
    // Step 3 averages this step's row 0, step 2's row 1 and step 1's row 2 (in double).
    CHECK(a3[a] ==
          static_cast<float>((static_cast<double>(c1[a]) + c2[A + a] + c1[2 * A + a]) / 3.0));
  }
  CHECK(c1 != c2);
  p.reset(w.value());
  std::vector<float> b(A);
  REQUIRE(p.act(other.view, w.value(), Span<float>(b.data(), A)) == Status::ok);
  for (std::size_t a = 0; a < A; ++a) CHECK(b[a] == c2[a]);  // reset forgets the history
}

TEST_CASE(
    "without temporal aggregation, the model is queried once per action_horizon steps and its rows "
    "are executed in order") {
  const auto p =
      demo_policy<float>(edited_config("act", "\"temporal_agg\": true", "\"temporal_agg\": false"));
  REQUIRE_FALSE(p.temporal_agg());
  REQUIRE(p.action_horizon() == 8);
  check_queue(p, 9);
}

TEST_CASE(
    "PolicyOptions override the file's temporal_agg and action_horizon, as the authors' evaluation "
    "overrides do; a horizon outside [1, C] is an error naming the option") {
  policy::PolicyOptions queue;
  queue.temporal_agg = false;
  queue.action_horizon = 3;
  const auto p = demo_policy<float>(edited_config("act"), queue);  // the file says: aggregate
  REQUIRE_FALSE(p.temporal_agg());
  REQUIRE(p.action_horizon() == 3);
  check_queue(p, 4);

  policy::PolicyOptions agg;
  agg.temporal_agg = true;
  CHECK(demo_policy<float>(
            edited_config("act", "\"temporal_agg\": true", "\"temporal_agg\": false"), agg)
            .temporal_agg());

  const std::string config = edited_config("act");
  for (const std::ptrdiff_t h : {std::ptrdiff_t{0}, std::ptrdiff_t{-1}, p.chunk_size() + 1}) {
    CAPTURE(h);
    auto rec = model::WeightStore::recorder(
        config, [](std::string_view name, const std::vector<std::uint64_t>& shape,
                   Span<float> out) { model::demo_values(name, shape, 1, out); });
    REQUIRE(rec.ok());
    policy::PolicyOptions bad;
    bad.action_horizon = h;
    const auto r = policy::Policy<float>::load(rec.value(), bad);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::invalid_argument);
    CHECK(r.error().message == "PolicyOptions.action_horizon: expected in [1, " +
                                   std::to_string(p.chunk_size()) + "] (the chunk size), got " +
                                   std::to_string(h));
  }
}

TEST_CASE(
    "one shared policy gives the same bits on 1 and 2 threads, float and double agree to float "
    "rounding (absolute 6-D actions too)") {
  const auto obs = policy_test::sample_observation();
  for (const char* head : {"act", "baku", "baku abs_rot6d"}) {
    CAPTURE(head);
    const std::string config = std::string(head) == "baku abs_rot6d"
                                   ? policy_test::abs_config("baku")
                                   : edited_config(head);
    const auto p = demo_policy<float>(config);
    const auto pd = demo_policy<double>(config);
    const std::size_t n = static_cast<std::size_t>(p.chunk_size() * p.action_dim());
    std::vector<float> c1(n), c2(n);
    std::vector<double> cd(n);
    auto w1 = p.make_workspace(1);
    auto w2 = p.make_workspace(2);
    auto wd = pd.make_workspace(1);
    REQUIRE((w1.ok() && w2.ok() && wd.ok()));
    CHECK(p.predict_chunk(obs.view, w1.value(), Span<float>(c1.data(), n)) == Status::ok);
    CHECK(p.predict_chunk(obs.view, w2.value(), Span<float>(c2.data(), n)) == Status::ok);
    CHECK(pd.predict_chunk(obs.view, wd.value(), Span<double>(cd.data(), n)) == Status::ok);
    CHECK(c1 == c2);
    double err = 0, scale = 0;
    for (std::size_t i = 0; i < n; ++i) {
      err = std::max(err, std::abs(c1[i] - cd[i]));
      scale = std::max(scale, std::abs(cd[i]));
    }
    CHECK(err <= 1e-4 * scale);
  }
}

TEST_CASE(
    "a demo model file round-trips: written, loaded like an export, marked untrained, same actions "
    "as in memory") {
  const std::string path = std::string(ADAPT3R_TEST_BINARY_DIR) + "/demo_policy_test.safetensors";
  const std::string cfg = edited_config("baku");
  const auto r = model::write_demo_model(path, cfg, 1, [](model::WeightStore& ws) -> VoidResult {
    ADAPT3R_RETURN_IF_ERROR(policy::Policy<float>::load(ws));
    return Ok{};
  });
  REQUIRE_MESSAGE(r.ok(), (r.ok() ? std::string() : r.error().what()));
  auto file = io::Safetensors::open(path);
  REQUIRE(file.ok());
  REQUIRE(file.value().metadata_value(model::kDemoKey) != nullptr);
  CHECK(file.value().metadata_value(model::kDemoKey)->find("UNTRAINED") != std::string::npos);
  auto from_file = policy::Policy<float>::load(path);
  REQUIRE(from_file.ok());
  const auto in_memory = demo_policy<float>(cfg);
  const auto obs = policy_test::sample_observation();
  const std::size_t n = static_cast<std::size_t>(in_memory.chunk_size() * in_memory.action_dim());
  std::vector<float> a(n), b(n);
  auto wa = from_file.value().make_workspace(1);
  auto wb = in_memory.make_workspace(1);
  REQUIRE((wa.ok() && wb.ok()));
  CHECK(from_file.value().predict_chunk(obs.view, wa.value(), Span<float>(a.data(), n)) ==
        Status::ok);
  CHECK(in_memory.predict_chunk(obs.view, wb.value(), Span<float>(b.data(), n)) == Status::ok);
  CHECK(a == b);
}

TEST_CASE(
    "PolicyOptions::for_arithmetic(cuda) is CUDA's divisions and FPS tie rule, the one switch for "
    "them") {
  using encoder::Arithmetic;
  const policy::PolicyOptions cpu = policy::PolicyOptions::for_arithmetic(Arithmetic::cpu);
  const policy::PolicyOptions cuda = policy::PolicyOptions::for_arithmetic(Arithmetic::cuda);
  const policy::PolicyOptions defaults;
  CHECK(cpu.encoder.rgb_division == defaults.encoder.rgb_division);
  CHECK(cpu.encoder.depth_division == defaults.encoder.depth_division);
  CHECK(cpu.encoder.fps_tie_rule == defaults.encoder.fps_tie_rule);
  CHECK(cuda.encoder.rgb_division == DivisionMode::reciprocal_product);
  CHECK(cuda.encoder.depth_division == DivisionMode::reciprocal_product);
  CHECK(cuda.encoder.fps_tie_rule == sampling::TieRule::cuda_blocks);
  CHECK(cuda.encoder.fp16 == defaults.encoder.fp16);
  CHECK(cuda.encoder.fourier == defaults.encoder.fourier);
  CHECK(encoder::parse_arithmetic("cuda") == Arithmetic::cuda);
  CHECK(encoder::parse_arithmetic("cpu") == Arithmetic::cpu);
  CHECK_FALSE(encoder::parse_arithmetic("gpu").has_value());
  CHECK(std::string(encoder::to_string(Arithmetic::cuda)) == "cuda");

  // Through a whole policy: the switch gives the bits of the same options set by hand, and they
  // are not the CPU's (the sample's colours and depths include values whose reciprocal product
  // rounds differently from the division).
  policy::PolicyOptions manual;
  manual.encoder.rgb_division = manual.encoder.depth_division = DivisionMode::reciprocal_product;
  manual.encoder.fps_tie_rule = sampling::TieRule::cuda_blocks;
  const auto obs = policy_test::sample_observation();
  const auto chunk_of = [&](const policy::PolicyOptions& o) {
    const auto p = demo_policy<float>(edited_config("act"), o);
    auto w = p.make_workspace(1);
    REQUIRE(w.ok());
    std::vector<float> chunk(static_cast<std::size_t>(p.chunk_size() * p.action_dim()));
    REQUIRE(p.predict_chunk(obs.view, w.value(), Span<float>(chunk.data(), chunk.size())) ==
            Status::ok);
    std::vector<float> z(w.value().encoder().perception().begin(),
                         w.value().encoder().perception().end());
    return std::make_pair(chunk, z);
  };
  const auto by_switch = chunk_of(cuda), by_hand = chunk_of(manual), on_cpu = chunk_of(cpu);
  CHECK(by_switch.first == by_hand.first);
  CHECK(by_switch.second == by_hand.second);
  CHECK(by_switch.second != on_cpu.second);
}

TEST_CASE(
    "a u16 depth in other units (depth_units_per_metre) gives the millimetre image's bits; a bad "
    "scale is observation_mismatch") {
  const auto p = demo_policy<float>(edited_config("act"));
  const auto obs = policy_test::sample_observation();
  auto w = p.make_workspace(1);
  REQUIRE(w.ok());
  std::vector<float> ref(static_cast<std::size_t>(p.chunk_size() * p.action_dim())),
      got(ref.size());
  REQUIRE(p.predict_chunk(obs.view, w.value(), Span<float>(ref.data(), ref.size())) == Status::ok);
  const std::vector<float> ref_points(w.value().encoder().points_world().begin(),
                                      w.value().encoder().points_world().end());
  // The same scene in 0.1 mm units (a RealSense D405's depth scale): x·10 / 10000 and x / 1000
  // are the same real number, so the correctly rounded quotients are the same floats.
  std::vector<std::uint16_t> tenths(obs.view.depth_mm.size());
  for (std::size_t i = 0; i < tenths.size(); ++i) {
    REQUIRE(obs.view.depth_mm[i] <= 6553);
    tenths[i] = static_cast<std::uint16_t>(10 * obs.view.depth_mm[i]);
  }
  Observation o = obs.view;
  o.depth_mm = Span<const std::uint16_t>(tenths.data(), tenths.size());
  o.depth_units_per_metre = 10000.0f;
  REQUIRE(p.predict_chunk(o, w.value(), Span<float>(got.data(), got.size())) == Status::ok);
  CHECK(got == ref);
  CHECK(std::vector<float>(w.value().encoder().points_world().begin(),
                           w.value().encoder().points_world().end()) == ref_points);
  for (const float bad : {0.0f, -1000.0f, std::numeric_limits<float>::quiet_NaN(),
                          std::numeric_limits<float>::infinity()}) {
    o.depth_units_per_metre = bad;
    CHECK(p.predict_chunk(o, w.value(), Span<float>(got.data(), got.size())) ==
          Status::observation_mismatch);
    for (const float v : got) CHECK(v == 0.0f);
  }
}

TEST_CASE("bad observations give their specific status and zero, finite actions") {
  const auto p = demo_policy<float>(edited_config("act"));
  const auto good = policy_test::sample_observation();
  auto w = p.make_workspace(1);
  REQUIRE(w.ok());
  const std::size_t A = static_cast<std::size_t>(p.action_dim());
  std::vector<float> nan_vec(512, std::nanf("")), bad_k, bad_e, bad_hand,
      nan_proprio = {0.f, std::nanf(""), 0.f};
  const std::vector<float> far_proprio = {3e38f, 0.f, 0.f};
  bad_k.assign(good.view.intrinsics.begin(), good.view.intrinsics.end());
  bad_k[0] = 0.0f;  // fx = 0
  bad_e.assign(good.view.extrinsics.begin(), good.view.extrinsics.end());
  bad_e[0] = 2.0f;  // a scaled, non-rigid rotation
  bad_hand.assign(good.view.hand_mat_inv.begin(), good.view.hand_mat_inv.end());
  bad_hand[3] = std::numeric_limits<float>::infinity();
  std::vector<std::uint16_t> no_depth(good.view.depth_mm.size(), 0);
  std::vector<std::int64_t> bad_idx(static_cast<std::size_t>(p.encoder().config().num_points),
                                    5000);  // beyond every point
  struct Case {
    const char* what;
    Status expected;
    std::function<void(Observation&)> edit;
  };
  const std::vector<Case> cases = {
      {"zero focal length", Status::invalid_intrinsics,
       [&](Observation& o) { o.intrinsics = Span<const float>(bad_k.data(), bad_k.size()); }},
      {"non-rigid extrinsic", Status::invalid_pose,
       [&](Observation& o) { o.extrinsics = Span<const float>(bad_e.data(), bad_e.size()); }},
      {"non-finite hand pose", Status::invalid_pose,
       [&](Observation& o) { o.hand_mat_inv = Span<const float>(bad_hand.data(), 16); }},
      {"one camera instead of two", Status::observation_mismatch,
       [&](Observation& o) { o.n_cam = 1; }},
      {"task id beyond the crop boxes", Status::task_id_out_of_range,
       [&](Observation& o) { o.task_id = 90; }},
      {"missing task embedding", Status::missing_input, [&](Observation& o) { o.task_emb = {}; }},
      {"NaN task embedding", Status::non_finite_input,
       [&](Observation& o) { o.task_emb = Span<const float>(nan_vec.data(), 512); }},
      {"missing proprio key", Status::missing_input, [&](Observation& o) { o.n_proprio = 1; }},
      {"NaN proprioception", Status::non_finite_input,
       [&](Observation& o) {
         for (std::size_t i = 0; i < o.n_proprio; ++i)
           if (o.proprio[i].name == "robot0_eef_pos")
             o.proprio[i].values = Span<const float>(nan_proprio.data(), 3);
       }},
      {"proprio of the wrong length", Status::observation_mismatch,
       [&](Observation& o) {
         for (std::size_t i = 0; i < o.n_proprio; ++i)
           if (o.proprio[i].name == "robot0_eef_pos")
             o.proprio[i].values = Span<const float>(nan_proprio.data(), 2);
       }},
      {"proprioception so far outside the normalizer's limits that normalising overflows",
       Status::non_finite_output,
       [&](Observation& o) {
         for (std::size_t i = 0; i < o.n_proprio; ++i)
           if (o.proprio[i].name == "robot0_eef_pos")
             o.proprio[i].values = Span<const float>(far_proprio.data(), 3);
       }},
      {"injected FPS index out of range", Status::index_out_of_range,
       [&](Observation& o) {
         o.fps_indices = Span<const std::int64_t>(bad_idx.data(), bad_idx.size());
       }},
  };
  for (const Case& c : cases) {
    CAPTURE(c.what);
    Observation o = good.view;
    c.edit(o);
    std::vector<float> action(A, 1.0f);
    const Status s = p.act(o, w.value(), Span<float>(action.data(), A));
    CHECK(s == c.expected);
    CHECK(action == std::vector<float>(A, 0.0f));
  }
  SUBCASE(
      "no valid depth: every point sits at its camera and is cropped; the actions stay finite") {
    Observation o = good.view;
    o.depth_mm = Span<const std::uint16_t>(no_depth.data(), no_depth.size());
    std::vector<float> action(A);
    p.reset(w.value());
    CHECK(p.act(o, w.value(), Span<float>(action.data(), A)) == Status::no_valid_depth);
    CHECK(all_finite(action));
    CHECK(w.value().encoder().kept_points() == 0);
  }
  SUBCASE("every point cropped (an empty box): all_points_masked, finite actions") {
    Observation o = good.view;
    std::vector<float> far_hand(good.view.hand_mat_inv.begin(), good.view.hand_mat_inv.end());
    far_hand[3] += 100.0f;  // the gripper 100 m away: nothing is in front of it
    o.hand_mat_inv = Span<const float>(far_hand.data(), 16);
    std::vector<float> action(A);
    p.reset(w.value());
    CHECK(p.act(o, w.value(), Span<float>(action.data(), A)) == Status::all_points_masked);
    CHECK(all_finite(action));
  }
}

TEST_CASE(
    "a crop box that keeps no point (lo >= hi, or not finite) is refused at load, naming the "
    "tensor") {
  for (const char* tensor : {"encoder.boundaries", "encoder.hand_frame_boundaries"}) {
    CAPTURE(tensor);
    const std::string name = tensor;
    auto rec = model::WeightStore::recorder(
        model::demo_config("act"),
        [&](std::string_view n, const std::vector<std::uint64_t>& shape, Span<float> out) {
          model::demo_values(n, shape, 1, out);
          if (n == name) out[4] = out[1];  // axis 1: hi = lo
        });
    REQUIRE(rec.ok());
    auto p = policy::Policy<float>::load(rec.value());
    REQUIRE_FALSE(p.ok());
    CHECK(p.error().code == ErrorCode::invalid_config);
    CHECK(p.error().message.find("tensor '" + name + "' row 0, axis 1: lo = ") == 0);
    CHECK(p.error().message.find("(a crop box needs finite lo < hi)") != std::string::npos);
  }
}

TEST_CASE(
    "the committed trained model (data/models/lift_cube_act) gives the actions its training "
    "code's torch modules computed on the committed observation, on 1 and 2 threads alike") {
  // parity_expected.safetensors is written by tools/train/train_act.py from the checkpoint it
  // trains, through adapt3r.check's reference pipeline: not by this library.
  const std::string dir = std::string(ADAPT3R_SOURCE_DIR) + "/data/models/lift_cube_act/";
  auto p = policy::Policy<float>::load(dir + "model.safetensors");
  REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().what()));
  auto obs = load_observation(dir + "parity_observation.safetensors");
  REQUIRE_MESSAGE(obs.ok(), (obs.ok() ? std::string() : obs.error().what()));
  auto expected = io::Safetensors::open(dir + "parity_expected.safetensors");
  REQUIRE(expected.ok());
  const auto want = [&](const char* name) {
    auto t = expected.value().get(name);
    REQUIRE_MESSAGE(t.ok(), name);
    return t.value();
  };
  auto actions = io::read_vector<float>(*want("actions"));
  auto fps = io::read_vector<std::int64_t>(*want("fps_indices"));
  REQUIRE(actions.ok());
  REQUIRE(fps.ok());
  std::vector<float> chunk[2];
  for (int threads : {1, 2}) {
    auto w = p.value().make_workspace(threads);
    REQUIRE(w.ok());
    auto& out = chunk[threads - 1];
    out.resize(actions.value().size());
    REQUIRE(p.value().predict_chunk(obs.value().view, w.value(),
                                    Span<float>(out.data(), out.size())) == Status::ok);
    const auto idx = w.value().encoder().fps_indices();
    CHECK(std::vector<std::int64_t>(idx.begin(), idx.end()) == fps.value());  // FPS exact
  }
  double err = 0, scale = 0;
  for (std::size_t i = 0; i < chunk[0].size(); ++i) {
    err = std::max(err, std::abs(static_cast<double>(chunk[0][i]) - actions.value()[i]));
    scale = std::max(scale, std::abs(static_cast<double>(actions.value()[i])));
  }
  INFO("max |C++ - torch| = " << err << ", max |torch| = " << scale);
  CHECK(err <= 1e-5 * scale);
  CHECK(chunk[0] == chunk[1]);
}

TEST_CASE(
    "absolute actions: act converts the float64 mean of the 10-d rows, or each queued row in "
    "float, to [pos, axis-angle, gripper]; a degenerate 6-D row is a status with zeros") {
  // The expected rotation is built another way: Gram–Schmidt of the 6-D in double, compared
  // with Rodrigues' matrix of the returned axis-angle.
  const auto gram_schmidt = [](const double* d) {
    Eigen::Vector3d b1(d[0], d[1], d[2]), a2(d[3], d[4], d[5]);
    b1.normalize();
    const Eigen::Vector3d b2 = (a2 - b1.dot(a2) * b1).normalized();
    Eigen::Matrix3d R;
    R.row(0) = b1, R.row(1) = b2, R.row(2) = b1.cross(b2);
    return R;
  };
  const auto rodrigues = [](const float* r) {
    const Eigen::Vector3d v(r[0], r[1], r[2]);
    return v.norm() == 0 ? Eigen::Matrix3d::Identity()
                         : Eigen::AngleAxisd(v.norm(), v.normalized()).toRotationMatrix();
  };
  const auto obs = policy_test::sample_observation();
  const Shifted other = shifted(obs.view);
  for (bool agg : {true, false}) {
    CAPTURE(agg);
    const auto p = demo_policy<float>(policy_test::abs_config("act", agg));
    REQUIRE(p.action_dim() == 10);
    REQUIRE(p.output_dim() == 7);
    auto w = p.make_workspace(1);
    REQUIRE(w.ok());
    std::vector<float> a1(7), a2(7);
    REQUIRE(p.act(obs.view, w.value(), Span<float>(a1.data(), 7)) == Status::ok);
    const std::vector<float> c1(w.value().chunk().begin(), w.value().chunk().end());
    REQUIRE(p.act(other.view, w.value(), Span<float>(a2.data(), 7)) == Status::ok);
    const std::vector<float> c2(w.value().chunk().begin(), w.value().chunk().end());
    // Step 2's network row: the mean of this step's row 0 and step 1's row 1 (aggregation), or
    // row 1 of the first chunk (the queue: action_horizon 8, no new query).
    double row[10];
    for (std::size_t i = 0; i < 10; ++i)
      row[i] = agg ? (static_cast<double>(c2[i]) + c1[10 + i]) / 2.0 : c1[10 + i];
    for (std::size_t i = 0; i < 3; ++i) CHECK(a2[i] == static_cast<float>(row[i]));
    CHECK(a2[6] == static_cast<float>(row[9]));
    CHECK((rodrigues(a2.data() + 3) - gram_schmidt(row + 3)).norm() <= 2e-6);
  }
  const auto p = demo_policy<float>(policy_test::abs_config("act"));
  const float parallel[10] = {0.1f, 0.2f, 0.3f, 1, 2, 3, 2, 4, 6, 1};
  float out[7] = {1, 1, 1, 1, 1, 1, 1};
  CHECK(p.to_output(parallel, out) == Status::degenerate_rotation);
  for (float v : out) CHECK(v == 0.0f);
}

TEST_CASE(
    "a policy file with rot_rep rotation_6d but fewer than 10 action values, or a rotation_6d "
    "network for delta actions, is refused naming the field") {
  const auto load = [](const std::string& policy_keys) {
    std::string config = policy_test::edited_config("act");
    policy_test::replace_once(config, "\"action_dim\": 7, \"temporal_agg\"",
                              "\"action_dim\": 7, " + policy_keys + ", \"temporal_agg\"");
    auto rec = model::WeightStore::recorder(
        config, [](std::string_view name, const std::vector<std::uint64_t>& shape,
                   Span<float> out) { model::demo_values(name, shape, 1, out); });
    REQUIRE(rec.ok());
    return policy::Policy<float>::load(rec.value());
  };
  const auto narrow =
      load("\"abs_action\": true, \"rot_rep\": \"rotation_6d\", \"rot_rep_out\": \"axis_angle\"");
  REQUIRE_FALSE(narrow.ok());
  CHECK(narrow.error().message.find("policy.action_dim") != std::string::npos);
  CHECK(narrow.error().message.find("got 7") != std::string::npos);
  const auto delta = load("\"rot_rep\": \"rotation_6d\", \"rot_rep_out\": \"axis_angle\"");
  REQUIRE_FALSE(delta.ok());
  CHECK(delta.error().message.find("policy.rot_rep") != std::string::npos);
  CHECK(delta.error().message.find("rotation_6d") != std::string::npos);
}

TEST_CASE(
    "eecf: each row's position turns into the world frame with the observation's hand_mat "
    "(delta rows keep their rotation and gripper); no hand_mat or a non-rigid one is a status") {
  std::string config = edited_config("act");
  policy_test::replace_once(config, "\"temporal_agg\": true",
                            "\"eecf\": true, \"temporal_agg\": true");
  const auto p = demo_policy<float>(config);
  const auto plain = demo_policy<float>(edited_config("act"));
  const auto obs = policy_test::sample_observation();
  // T_world_hand: 90 degrees about z, and a translation delta actions must ignore.
  const float H[16] = {0, -1, 0, 0.3f, 1, 0, 0, -0.2f, 0, 0, 1, 0.5f, 0, 0, 0, 1};
  Observation with = obs.view;
  with.hand_mat = Span<const float>(H, 16);
  const std::size_t n = static_cast<std::size_t>(p.chunk_size() * p.action_dim()),
                    A = static_cast<std::size_t>(p.action_dim());
  std::vector<float> got(n), hand(n);
  auto w = p.make_workspace(1);
  auto wp = plain.make_workspace(1);
  REQUIRE((w.ok() && wp.ok()));
  REQUIRE(p.predict_chunk(with, w.value(), Span<float>(got.data(), n)) == Status::ok);
  REQUIRE(plain.predict_chunk(with, wp.value(), Span<float>(hand.data(), n)) == Status::ok);
  for (std::size_t r = 0; r < n / A; ++r) {
    const float* g = got.data() + r * A;
    const float* h = hand.data() + r * A;
    CHECK(g[0] == -h[1]);
    CHECK(g[1] == h[0]);
    CHECK(g[2] == h[2]);
    for (std::size_t a = 3; a < A; ++a) CHECK(g[a] == h[a]);
  }
  std::vector<float> zeros(n, 0.0f);
  CHECK(p.predict_chunk(obs.view, w.value(), Span<float>(got.data(), n)) == Status::missing_input);
  CHECK(got == zeros);
  const float skew[16] = {2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  with.hand_mat = Span<const float>(skew, 16);
  CHECK(p.predict_chunk(with, w.value(), Span<float>(got.data(), n)) == Status::invalid_pose);
  CHECK(got == zeros);
}
