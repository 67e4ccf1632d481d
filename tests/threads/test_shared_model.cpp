// SPDX-License-Identifier: MIT
// threads/: one immutable loaded model shared by several std::threads, each thread with its own
// workspace (and its own ThreadPool, none, or one pool shared by all), gives every thread the
// single-threaded result bit for bit. Built with -fsanitize=thread by tools/run_tests.sh, where
// any data race in a forward pass or in the pool fails the run.
//
// Adding a model (the encoder, the Policy): write a `SharedCase make_<model>_case()` below that
// loads the model ONCE into a shared_ptr<const ...> and returns a `run` lambda that creates its
// workspace and outputs per call and returns output bytes (bytes_of), then add it to
// shared_cases(). Every TEST_CASE at the bottom then covers it in each threading mode.
#include <doctest/doctest.h>

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "adapt3r/backbone/feature_pyramid.hpp"
#include "adapt3r/backbone/input_normalization.hpp"
#include "adapt3r/backbone/resnet_layer1.hpp"
#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/encoder/attention_extractor.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/model/demo_model.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/observation/observation.hpp"
#include "adapt3r/policy/policy.hpp"
#include "adapt3r/sampling/farthest_point_sampler.hpp"
#include "adapt3r/sampling/fps_batch.hpp"
#include "support/vectors.hpp"

using namespace adapt3r;
using Index = std::ptrdiff_t;
using Bytes = std::vector<unsigned char>;

namespace {

/// A model loaded once and shared read-only, and how to run one forward pass of it.
struct SharedCase {
  std::string name;
  /// One forward pass on the calling thread's `pool` (nullptr = no pool). Must create every
  /// buffer it writes (workspace, outputs) itself: only the model and the inputs are shared.
  std::function<Bytes(ThreadPool* pool)> run;
};

/// Appends the object representation of `values` (bitwise: -0, NaN payloads all count).
template <class T>
Bytes bytes_of(Status status, const std::vector<T>& values) {
  Bytes out(1 + values.size() * sizeof(T));
  out[0] = static_cast<unsigned char>(status);
  if (!values.empty()) std::memcpy(out.data() + 1, values.data(), values.size() * sizeof(T));
  return out;
}

model::WeightStore open_tensors(const std::string& relative) {
  auto st = io::Safetensors::open(std::string(ADAPT3R_TEST_DATA_DIR) + "/" + relative);
  REQUIRE_MESSAGE(st.ok(), (st.ok() ? std::string() : st.error().what()));
  return model::WeightStore::tensors_only(std::move(st).value());
}
model::WeightStore open_model(const std::string& relative) {
  auto ws = model::WeightStore::open(std::string(ADAPT3R_TEST_DATA_DIR) + "/" + relative);
  REQUIRE_MESSAGE(ws.ok(), (ws.ok() ? std::string() : ws.error().what()));
  return std::move(ws).value();
}
template <class T>
std::vector<T> tensor(const model::WeightStore& ws, const std::string& name) {
  const io::TensorInfo* t = ws.file().find(name);
  REQUIRE_MESSAGE(t != nullptr, name);
  auto v = io::read_vector<T>(*t);
  REQUIRE(v.ok());
  return std::move(v).value();
}

// CLIP stem + layer1 and the FPN on the fixture's two 32x32 cameras.
SharedCase make_backbone_case() {
  struct Model {
    backbone::ResNetLayer1<float> resnet;
    backbone::FeaturePyramid<float> fpn;
    std::vector<std::uint8_t> rgb;
  };
  auto ws = open_tensors("backbone/clip_rn50_layer1_fpn.safetensors");
  auto resnet = backbone::ResNetLayer1<float>::load(ws, "encoder.backbone.");
  REQUIRE(resnet.ok());
  auto fpn = backbone::FeaturePyramid<float>::load(ws, "encoder.feature_pyramid.", 256, 60);
  REQUIRE(fpn.ok());
  auto m = std::make_shared<const Model>(Model{std::move(resnet).value(), std::move(fpn).value(),
                                               tensor<std::uint8_t>(ws, "small.rgb")});
  return {
      "backbone (CLIP stem + layer1 + FPN, 2 x 32x32)", [m](ThreadPool* pool) {
        const Index H = 32, W = 32, h = H / 4, w = W / 4, cameras = 2;
        const int threads = pool ? pool->threads() : 1;
        auto workspace = Workspace::create(adapt3r::WorkspaceSize()
                                               .max(m->resnet.workspace_size(H, W, threads))
                                               .max(m->fpn.workspace_size(h, w, threads))
                                               .bytes());
        if (!workspace.ok()) return Bytes{};  // no REQUIRE off the main thread: a mismatch instead
        const adapt3r::Span<std::byte> memory = workspace.value().memory();
        const auto n_in = static_cast<std::size_t>(3 * H * W);
        std::vector<float> x(n_in), layer1(static_cast<std::size_t>(256 * h * w));
        std::vector<float> out(static_cast<std::size_t>(cameras * 60 * h * w));
        Status status = Status::ok;
        for (Index c = 0; c < cameras; ++c) {
          const Status s = backbone::clip_normalize<float>(
              Span<const std::uint8_t>(m->rgb.data() + static_cast<std::size_t>(c) * n_in, n_in), H,
              W, test::span(x));
          if (s != Status::ok) status = s;
          m->resnet.forward(x.data(), H, W, layer1.data(), memory, pool);
          m->fpn.forward(layer1.data(), h, w, out.data() + c * 60 * h * w, memory, pool);
        }
        return bytes_of(status, out);
      }};
}

// Attention pooling at a fixture configuration (x, mask from the file); outputs and attention.
template <class Scalar>
SharedCase make_extractor_case(const std::string& fixture) {
  struct Model {
    encoder::AttentionExtractor<Scalar> ex;
    std::vector<Scalar> x;
    std::unique_ptr<bool[]> mask;
    Index points = 0;
  };
  auto ws = open_model("encoder/" + fixture);
  auto enc = ws.config().object("encoder");
  REQUIRE(enc.ok());
  auto cfg = encoder::AttentionExtractorConfig::read(enc.value());
  REQUIRE(cfg.ok());
  auto ex = encoder::AttentionExtractor<Scalar>::load(ws, cfg.value());
  REQUIRE(ex.ok());
  const io::TensorInfo* mask = ws.file().find("mask");
  REQUIRE(mask != nullptr);
  auto model = std::make_shared<Model>();
  model->points = static_cast<Index>(mask->shape[0]);
  model->mask = std::make_unique<bool[]>(mask->bytes.size());
  for (std::size_t i = 0; i < mask->bytes.size(); ++i)
    model->mask[i] = static_cast<unsigned char>(mask->bytes[i]) != 0;
  model->x = tensor<Scalar>(ws, "x");
  model->ex = std::move(ex).value();
  std::shared_ptr<const Model> m = std::move(model);
  return {"AttentionExtractor<" + std::string(sizeof(Scalar) == 4 ? "float" : "double") + "> " +
              fixture,
          [m](ThreadPool* pool) {
            const auto& c = m->ex.config();
            auto workspace = Workspace::create(
                m->ex.workspace_size(m->points, pool ? pool->threads() : 1).bytes());
            if (!workspace.ok()) return Bytes{};
            std::vector<Scalar> out(static_cast<std::size_t>(c.out_channels));
            std::vector<Scalar> attention(static_cast<std::size_t>(c.num_heads * m->points));
            const Status s = m->ex.forward(m->x.data(), m->points, m->mask.get(), out.data(),
                                           workspace.value().memory(), pool, attention.data());
            out.insert(out.end(), attention.begin(), attention.end());
            return bytes_of(s, out);
          }};
}

// Farthest point sampling of four shared 2048-point clouds (two samplers per call, each call
// its own: samplers are per-thread state), through sample_batch on the pool when there is one.
constexpr Index kFpsPoints = 2048, kFpsClouds = 4;

SharedCase make_fps_case() {
  struct Clouds {
    std::vector<float> xyz;
    std::vector<sampling::PointsView<float>> views;
  };
  auto clouds = std::make_shared<Clouds>();
  std::mt19937 rng(20261213u);
  clouds->xyz =
      test::random_vector<float>(static_cast<std::size_t>(kFpsClouds * kFpsPoints * 3), rng);
  for (Index c = 0; c < kFpsClouds; ++c)
    clouds->views.emplace_back(clouds->xyz.data() + c * kFpsPoints * 3, kFpsPoints, 3, 3);
  std::shared_ptr<const Clouds> m = std::move(clouds);
  return {"FPS (4 clouds x 2048 points -> 512)", [m](ThreadPool* pool) {
            const Index count = 512;
            std::vector<sampling::FarthestPointSampler<float>> samplers;
            for (int t = 0; t < 2; ++t) samplers.emplace_back(kFpsPoints, 3);
            std::vector<std::int64_t> idx(static_cast<std::size_t>(kFpsClouds * count));
            std::vector<sampling::FpsResult> res(static_cast<std::size_t>(kFpsClouds));
            const Span<sampling::FarthestPointSampler<float>> s(samplers.data(), samplers.size());
            const Span<const sampling::PointsView<float>> c(m->views.data(), m->views.size());
            const Status status =
                pool ? sampling::sample_batch(s, c, count, test::span(idx), test::span(res),
                                              sampling::FpsOptions{}, *pool)
                     : sampling::sample_batch(s, c, count, test::span(idx), test::span(res));
            return bytes_of(status, idx);
          }};
}

// One shared 2048 x 30 cloud (the reference's feat-mode size), split over the pool's threads
// inside one sampler call when there is a pool: the round-by-round exchange of
// FarthestPointSampler::sample(..., pool), and its fall-back to one thread when a participant
// stalls (four threads with their own pools oversubscribe this 2-core machine).
SharedCase make_fps_split_case() {
  constexpr Index n = 2048, dims = 30;
  std::mt19937 rng(20261223u);
  auto xyz = std::make_shared<const std::vector<float>>(
      test::random_vector<float>(static_cast<std::size_t>(n * dims), rng));
  return {"FPS of one 2048 x 30 cloud split over the pool", [xyz](ThreadPool* pool) {
            const Index count = 512;
            sampling::FarthestPointSampler<float> fps(n, dims);
            std::vector<std::int64_t> idx(static_cast<std::size_t>(count));
            const sampling::FpsResult r =
                fps.sample(sampling::PointsView<float>(xyz->data(), n, dims, dims), count,
                           test::span(idx), sampling::FpsOptions{}, {}, pool);
            return bytes_of(r.status, idx);
          }};
}

/// A whole Policy (encoder + `head`, demo weights, 64×64 cameras, 128 points) shared by every
/// thread; each call makes its own PolicyWorkspace, which owns a 2-thread pool when the harness
/// gives the thread one (the Policy's pools are per workspace, never shared).
SharedCase make_policy_case(const std::string& head) {
  std::string cfg = model::demo_config(head);
  for (const auto& [from, to] : {std::pair<std::string, std::string>{"\"image_size\": [128, 128]",
                                                                     "\"image_size\": [64, 64]"},
                                 {"\"num_points\": 512", "\"num_points\": 128"}}) {
    const auto at = cfg.find(from);
    REQUIRE(at != std::string::npos);
    cfg.replace(at, from.size(), to);
  }
  auto rec = model::WeightStore::recorder(
      cfg, [](std::string_view name, const std::vector<std::uint64_t>& shape, Span<float> out) {
        model::demo_values(name, shape, 1, out);
      });
  REQUIRE(rec.ok());
  auto p = policy::Policy<float>::load(rec.value());
  REQUIRE(p.ok());
  auto policy = std::make_shared<const policy::Policy<float>>(std::move(p).value());
  auto obs = load_observation(std::string(ADAPT3R_TEST_DATA_DIR) +
                              "/encoder/e2e_h120_pos_ln.obs.safetensors");
  REQUIRE(obs.ok());
  auto shared_obs = std::make_shared<const LoadedObservation>(std::move(obs).value());
  return {"policy " + head, [policy, shared_obs](ThreadPool* pool) {
            auto w = policy->make_workspace(pool ? 2 : 1);
            REQUIRE(w.ok());
            std::vector<float> chunk(
                static_cast<std::size_t>(policy->chunk_size() * policy->action_dim()));
            const Status s = policy->predict_chunk(shared_obs->view, w.value(),
                                                   Span<float>(chunk.data(), chunk.size()));
            return bytes_of(s, chunk);
          }};
}

std::vector<SharedCase> shared_cases() {
  std::vector<SharedCase> cases;
  cases.push_back(make_backbone_case());
  cases.push_back(make_extractor_case<float>("pooling_layernorm.safetensors"));
  cases.push_back(make_extractor_case<float>("pooling_heads8_final_ln.safetensors"));
  cases.push_back(make_extractor_case<double>("pooling_heads8_final_ln.safetensors"));
  cases.push_back(make_fps_case());
  cases.push_back(make_fps_split_case());
  cases.push_back(make_policy_case("act"));
  cases.push_back(make_policy_case("baku"));
  return cases;
}

/// How the concurrent threads get their pool.
enum class Pools { own_pool_of_two, none, one_shared_pool };

/// Runs `rounds` forward passes on each of `n_threads` threads started together (thread t runs
/// case (t + r) % n in round r: different models side by side, every model on several threads,
/// overlapping as the threads drift apart) and returns per case the number of results that
/// differ from the single-threaded one.
std::vector<int> mismatches_when_shared(const std::vector<SharedCase>& cases, int n_threads,
                                        int rounds, Pools pools) {
  std::vector<Bytes> reference;
  for (const SharedCase& c : cases) reference.push_back(c.run(nullptr));
  std::vector<std::vector<int>> wrong(static_cast<std::size_t>(n_threads),
                                      std::vector<int>(cases.size(), 0));
  std::vector<std::vector<int>> runs(static_cast<std::size_t>(n_threads),
                                     std::vector<int>(cases.size(), 0));
  ThreadPool shared_pool(2);
  std::atomic<int> ready{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < n_threads; ++t) {
    threads.emplace_back([&, t] {
      std::unique_ptr<ThreadPool> own;
      if (pools == Pools::own_pool_of_two) own = std::make_unique<ThreadPool>(2);
      ThreadPool* pool = pools == Pools::own_pool_of_two   ? own.get()
                         : pools == Pools::one_shared_pool ? &shared_pool
                                                           : nullptr;
      // Start together, so the forward passes overlap.
      ready.fetch_add(1);
      while (ready.load() < n_threads) std::this_thread::yield();
      const auto ti = static_cast<std::size_t>(t);
      for (int r = 0; r < rounds; ++r) {
        const auto i = static_cast<std::size_t>(t + r) % cases.size();
        wrong[ti][i] += cases[i].run(pool) != reference[i] ? 1 : 0;
        ++runs[ti][i];
      }
    });
  }
  for (std::thread& th : threads) th.join();
  std::vector<int> per_case(cases.size(), 0), total_runs(cases.size(), 0);
  for (int t = 0; t < n_threads; ++t)
    for (std::size_t i = 0; i < cases.size(); ++i) {
      per_case[i] += wrong[static_cast<std::size_t>(t)][i];
      total_runs[i] += runs[static_cast<std::size_t>(t)][i];
    }
  for (std::size_t i = 0; i < cases.size(); ++i) REQUIRE_MESSAGE(total_runs[i] >= 2, cases[i].name);
  return per_case;
}

constexpr int kThreads = 4;
constexpr int kRounds = 8;  // with 8 cases: each thread runs every model once, 4 runs per model

void check_all(Pools pools) {
  const std::vector<SharedCase> cases = shared_cases();
  const std::vector<int> wrong = mismatches_when_shared(cases, kThreads, kRounds, pools);
  for (std::size_t i = 0; i < cases.size(); ++i) {
    CAPTURE(cases[i].name);
    CHECK(wrong[i] == 0);
  }
}

}  // namespace

TEST_CASE(
    "shared models: four threads, each with its own 2-thread pool, get the single-threaded bits") {
  check_all(Pools::own_pool_of_two);
}

TEST_CASE("shared models: four threads without a pool get the single-threaded bits") {
  check_all(Pools::none);
}

TEST_CASE(
    "shared models: four threads sharing one 2-thread pool are serialised and get the "
    "single-threaded bits") {
  check_all(Pools::one_shared_pool);
}

TEST_CASE(
    "shared models: a forward pass is deterministic (the harness's reference is reproducible)") {
  for (const SharedCase& c : shared_cases()) {
    CAPTURE(c.name);
    const Bytes a = c.run(nullptr);
    CHECK(a.size() > 1);
    CHECK(c.run(nullptr) == a);
  }
}
