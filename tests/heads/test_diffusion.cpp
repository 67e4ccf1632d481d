// SPDX-License-Identifier: MIT
// Diffusion Policy head against PyTorch (tools/fixtures/diffusion.py): DDIM tables and steps bit
// for bit, UNet passes and ten-step actions within tolerance, load errors, non-finite inputs.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "../nn/fixture.hpp"
#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/heads/ddim.hpp"
#include "adapt3r/heads/diffusion_policy.hpp"
#include "adapt3r/policy/noise.hpp"
#include "diffusion_test_support.hpp"
#include "support/vectors.hpp"

using namespace adapt3r;
using heads::DiffusionPolicyHead;
using heads::HeadInputs;
using heads::WeightPrecision;
using Index = std::ptrdiff_t;

namespace {

const char* kHead = "diffusion/dp_small.safetensors";
const char* kExpected = "diffusion/dp_small_expected.safetensors";

/// The reference tensor `base` of the Scalar run: float32 `base` or float64 `base_f64`.
template <class Scalar>
std::vector<Scalar> reference(const fixture::File& f, const std::string& base) {
  if constexpr (std::is_same_v<Scalar, float>) {
    return f.get<float>(base);
  } else {
    return f.get<double>(base + "_f64");
  }
}

/// The head config for chunk 8 (the file's) or 16 (its "head_c16" metadata).
std::string head_json(int chunk) {
  auto f = io::Safetensors::open(dptest::data_path(kHead));
  REQUIRE(f.ok());
  if (chunk == 16) return *f.value().metadata_value("head_c16");
  const std::string& all = *f.value().metadata_value("adapt3r.config");
  const auto start = all.find("{", 1);
  return all.substr(start, all.size() - start - 1);
}

std::string replace_once(std::string s, const std::string& from, const std::string& to) {
  const auto p = s.find(from);
  REQUIRE_MESSAGE(p != std::string::npos, "not in the config: " << from);
  return s.replace(p, from.size(), to);
}

template <class Scalar>
struct FixtureCase {
  std::vector<Scalar> z_perc, z_low, task, noise, x_pass;
  int t_pass = 0;
  explicit FixtureCase(const fixture::File& f, const std::string& c)
      : z_perc(fixture::as<Scalar>(f.get<float>(c + "z_perc"))),
        z_low(fixture::as<Scalar>(f.get<float>(c + "z_low"))),
        task(fixture::as<Scalar>(f.get<float>(c + "task"))),
        noise(fixture::as<Scalar>(f.get<float>(c + "noise"))),
        x_pass(fixture::as<Scalar>(f.get<float>(c + "x_pass"))),
        t_pass(static_cast<int>(f.get<std::int64_t>(c + "t_pass")[0])) {}
  HeadInputs<Scalar> inputs() const { return {z_perc.data(), z_low.data(), task.data()}; }
};

template <class Scalar>
std::vector<Scalar> run_head(const DiffusionPolicyHead<Scalar>& h, const HeadInputs<Scalar>& in,
                             const std::vector<Scalar>& noise, ThreadPool* pool = nullptr,
                             Status expect = Status::ok) {
  auto ws = Workspace::create(h.workspace_size(pool ? pool->threads() : 1).bytes());
  REQUIRE(ws.ok());
  std::vector<Scalar> actions(static_cast<std::size_t>(h.chunk_size() * h.action_dim()), Scalar(7));
  HeadInputs<Scalar> with_noise = in;
  with_noise.noise = Span<const Scalar>(noise.data(), noise.size());
  const Status s = h.forward(with_noise, actions.data(), ws.value().memory(), pool);
  CHECK_MESSAGE(s == expect, to_string(s));
  return actions;
}

template <class Scalar>
std::vector<Scalar> run_pass(const DiffusionPolicyHead<Scalar>& h, const Scalar* x, int t,
                             const Scalar* cond, ThreadPool* pool = nullptr) {
  auto ws = Workspace::create(h.unet_workspace_size(pool ? pool->threads() : 1).bytes());
  REQUIRE(ws.ok());
  std::vector<Scalar> eps(static_cast<std::size_t>(h.chunk_size() * h.action_dim()));
  CHECK(h.unet_forward(x, t, cond, eps.data(), ws.value().memory(), pool) == Status::ok);
  return eps;
}

}  // namespace

// ------------------------------------------------------------------------------------- DDIM

TEST_CASE_TEMPLATE(
    "ddim: the alpha-bar table and the timesteps equal diffusers' float32 values bit for bit",
    Scalar, float, double) {
  const fixture::File f("diffusion/scheduler.safetensors");
  auto s = heads::DdimScheduler<Scalar>::create(heads::DdimConfig{});
  REQUIRE(s.ok());
  const auto ab = f.get<float>("alphas_cumprod");
  REQUIRE(ab.size() == 100);
  std::vector<float> got(100);
  for (int t = 0; t < 100; ++t) got[static_cast<std::size_t>(t)] = s.value().alpha_cumprod(t);
  fixture::check_exact("alphas_cumprod", got.data(), ab);
  const auto ts = f.get<std::int64_t>("timesteps");
  REQUIRE(s.value().timesteps().size() == ts.size());
  for (std::size_t j = 0; j < ts.size(); ++j) CHECK(s.value().timesteps()[j] == ts[j]);
}

TEST_CASE_TEMPLATE("ddim: ten steps on the reference's epsilons reproduce its samples bit for bit",
                   Scalar, float, double) {
  const fixture::File f("diffusion/scheduler.safetensors");
  auto s = heads::DdimScheduler<Scalar>::create(heads::DdimConfig{});
  REQUIRE(s.ok());
  auto x = fixture::as<Scalar>(f.get<float>("x_init"));
  const auto eps = fixture::as<Scalar>(f.get<float>("eps"));
  std::vector<Scalar> expected;
  if constexpr (std::is_same_v<Scalar, float>) {
    expected = f.get<float>("x_steps");
  } else {
    expected = f.get<double>("x_steps_f64");
  }
  const std::size_t n = x.size();
  for (int j = 0; j < 10; ++j) {
    s.value().step(j, eps.data() + static_cast<std::size_t>(j) * n, x.data(), n);
    const auto first = static_cast<std::size_t>(j) * n;
    const std::vector<Scalar> want(expected.begin() + static_cast<std::ptrdiff_t>(first),
                                   expected.begin() + static_cast<std::ptrdiff_t>(first + n));
    fixture::check_exact("x after step " + std::to_string(j), x.data(), want);
  }
  for (auto v : x) CHECK(std::fabs(v) <= Scalar(1));  // the last step returns the clipped x0
}

TEST_CASE(
    "ddim: clip off, set_alpha_to_one off, steps_offset, 5 and 20 steps and a clip range of 0.5 "
    "follow diffusers bit for bit") {
  const fixture::File f("diffusion/scheduler.safetensors");
  const auto x_init = f.get<float>("x_init");
  const auto eps = f.get<float>("eps");
  const std::size_t n = x_init.size();
  heads::DdimConfig a;
  a.num_inference_steps = 5;
  a.clip_sample = false;
  a.set_alpha_to_one = false;
  a.steps_offset = 1;
  heads::DdimConfig b;
  b.num_inference_steps = 20;
  b.clip_sample_range = 0.5;
  for (const auto& [name, cfg] :
       {std::pair<std::string, heads::DdimConfig>{"variant_a", a}, {"variant_b", b}}) {
    auto s = heads::DdimScheduler<float>::create(cfg);
    REQUIRE(s.ok());
    const auto ts = f.get<std::int64_t>(name + ".timesteps");
    REQUIRE(s.value().timesteps().size() == ts.size());
    for (std::size_t j = 0; j < ts.size(); ++j) CHECK(s.value().timesteps()[j] == ts[j]);
    const auto expected = f.get<float>(name + ".x_steps");
    std::vector<float> x = x_init;
    for (int j = 0; j < s.value().num_steps(); ++j)
      s.value().step(j, eps.data() + static_cast<std::size_t>(j % 10) * n, x.data(), n);
    const std::vector<float> last(expected.end() - static_cast<std::ptrdiff_t>(n), expected.end());
    fixture::check_exact(name + " final x", x.data(), last);
  }
}

TEST_CASE("ddim: scheduler settings the sampler does not implement are rejected naming the field") {
  const std::string base = head_json(8);
  const std::pair<const char*, const char*> bad[] = {
      {"\"beta_schedule\": \"squaredcos_cap_v2\"", "\"beta_schedule\": \"linear\""},
      {"\"prediction_type\": \"epsilon\"", "\"prediction_type\": \"v_prediction\""},
      {"\"timestep_spacing\": \"leading\"", "\"timestep_spacing\": \"trailing\""},
      {"\"eta\": 0.0", "\"eta\": 0.5"}};
  for (const auto& [from, to] : bad) {
    const dptest::Json j(replace_once(base, from, to));
    auto c = heads::DdimConfig::read(j.reader());
    REQUIRE_FALSE(c.ok());
    CHECK(c.error().code == ErrorCode::unsupported);
    const std::string field = std::string(to).substr(1, std::string(to).find('"', 1) - 1);
    CHECK_MESSAGE(c.error().message.find(field) != std::string::npos, c.error().message);
  }
}

TEST_CASE(
    "fp16 weights: the branchless widening equals half_bits_to_float for all 65536 patterns") {
  std::size_t bad = 0;
  for (std::uint32_t h = 0; h < 65536; ++h) {
    const float a = adapt3r::detail::half_to_float_branchless(static_cast<std::uint16_t>(h));
    const float b = half_bits_to_float(static_cast<std::uint16_t>(h));
    if (std::memcmp(&a, &b, sizeof a) != 0) ++bad;
  }
  CHECK(bad == 0);
}

// ------------------------------------------------------------------------------------ noise

TEST_CASE("noise: a seed gives one reproducible stream with standard-normal moments") {
  policy::NormalNoise a(42), b(42), c(43);
  std::vector<float> fa(100001), fb(100001);
  std::vector<double> dc(16);
  a.fill(Span<float>(fa.data(), fa.size()));
  b.fill(Span<float>(fb.data(), fb.size()));
  c.fill(Span<double>(dc.data(), dc.size()));
  CHECK(std::memcmp(fa.data(), fb.data(), fa.size() * sizeof(float)) == 0);
  CHECK(static_cast<double>(fa[0]) != dc[0]);
  double m = 0, v = 0, k4 = 0;
  for (float x : fa) m += x;
  m /= static_cast<double>(fa.size());
  for (float x : fa) {
    v += (x - m) * (x - m);
    k4 += std::pow(x - m, 4);
  }
  v /= static_cast<double>(fa.size());
  k4 /= static_cast<double>(fa.size()) * v * v;
  MESSAGE("mean " << m << ", variance " << v << ", kurtosis " << k4);
  CHECK(std::fabs(m) < 0.02);       // 6 standard errors of the mean (1/sqrt(1e5) = 0.0032)
  CHECK(std::fabs(v - 1) < 0.03);   // ~7 standard errors (sqrt(2/1e5) = 0.0045)
  CHECK(std::fabs(k4 - 3) < 0.15);  // a uniform or a two-point law would be far off (1.8, 1)
  policy::NormalNoise r(42);
  r.reseed(42);
  float first = 0;
  r.fill(Span<float>(&first, 1));
  CHECK(first == fa[0]);
}

// ------------------------------------------------------------------------------ layers

TEST_CASE_TEMPLATE(
    "dp conv1d: im2col + the streamed GEMM is the direct convolution for random kernel, stride, "
    "padding and length, the UNet's \"same\" convolutions at power-of-two lengths included, and "
    "2 threads give 1 thread's bits",
    Scalar, float, double) {
  std::mt19937 rng(5);
  ThreadPool pool(2);
  for (int trial = 0; trial < 60; ++trial) {
    CAPTURE(trial);
    // Every other trial is a "same" convolution (stride 1, 2·pad = k − 1) at T = 1, 2, 4, 8 or 16,
    // the UNet's shapes, which take their own im2col (and k = 1 none); every sixth a 1×1 of
    // several channels at any length (x itself, or x copied to rows ld apart). The last trials are
    // wide enough (cin·k·ld >= 8192) for the im2col to be split over threads.
    const bool same = trial % 2 == 0, pointwise = trial % 6 == 1;
    const Index cin =
        trial < 54 ? 1 + static_cast<Index>(rng() % 7) + (pointwise ? 1 : 0) : 400 + trial;
    const Index cout = 1 + static_cast<Index>(rng() % 40);
    const Index k = same        ? 1 + 2 * static_cast<Index>(rng() % 5)
                    : pointwise ? 1
                                : 1 + static_cast<Index>(rng() % 5);
    const Index stride = same || pointwise ? 1 : 1 + static_cast<Index>(rng() % 2);
    const Index pad = same        ? (k - 1) / 2
                      : pointwise ? 0
                                  : static_cast<Index>(rng() % static_cast<unsigned>(k + 2));
    const Index T = same ? Index(1) << (rng() % 5) : 1 + static_cast<Index>(rng() % 17);
    const Index To = (T + 2 * pad - k) / stride + 1;
    if (T + 2 * pad < k) continue;
    CAPTURE(cin);
    CAPTURE(k);
    CAPTURE(stride);
    CAPTURE(pad);
    CAPTURE(T);
    const auto draw = [&rng](Index n) {
      return test::random_vector<Scalar>(static_cast<std::size_t>(n), rng);
    };
    const auto w = draw(cout * cin * k), b = draw(cout), x = draw(cin * T);
    auto conv = heads::detail::DiffusionConv1d<Scalar>::create(w, b, cin, cout, k, stride, pad,
                                                               WeightPrecision::full);
    REQUIRE(conv.ok());
    REQUIRE(conv.value().out_length(T) == To);
    std::vector<Scalar> scratch(conv.value().scratch_count(T, 2) + 64, Scalar(7));
    std::vector<Scalar> y1(static_cast<std::size_t>(cout * To)), y2(y1.size());
    conv.value().forward(x.data(), T, y1.data(), test::span(scratch), nullptr);
    std::fill(scratch.begin(), scratch.end(), Scalar(-3));  // stale im2col values must not show
    conv.value().forward(x.data(), T, y2.data(), test::span(scratch), &pool);
    CHECK(std::memcmp(y1.data(), y2.data(), y1.size() * sizeof(Scalar)) == 0);
    for (Index o = 0; o < cout; ++o) {
      for (Index t = 0; t < To; ++t) {
        long double r = b[static_cast<std::size_t>(o)];
        for (Index i = 0; i < cin; ++i) {
          for (Index kk = 0; kk < k; ++kk) {
            const Index s = t * stride + kk - pad;
            if (s < 0 || s >= T) continue;
            r += static_cast<long double>(w[static_cast<std::size_t>((o * cin + i) * k + kk)]) *
                 x[static_cast<std::size_t>(i * T + s)];
          }
        }
        const long double tol =
            8.0L * std::numeric_limits<Scalar>::epsilon() * static_cast<long double>(cin * k + 1);
        CHECK(std::fabs(static_cast<long double>(y1[static_cast<std::size_t>(o * To + t)]) - r) <=
              tol);
      }
    }
  }
}

// ------------------------------------------------------------------------------------ parity

TEST_CASE_TEMPLATE("dp: one UNet pass matches PyTorch within 1e-5 relative (chunk 8 and 16)",
                   Scalar, float, double) {
  const fixture::File e(kExpected);
  for (int chunk : {8, 16}) {
    auto ws = dptest::open_store(kHead);
    const dptest::Json j(head_json(chunk));
    const auto h = dptest::load_head<Scalar>(ws, j.reader());
    CHECK(h.chunk_size() == chunk);
    const std::string c = "c" + std::to_string(chunk) + ".";
    const FixtureCase<Scalar> in(e, c);
    const auto cond = reference<Scalar>(e, c + "cond");
    const auto eps = run_pass(h, in.x_pass.data(), in.t_pass, cond.data());
    fixture::check_close(c + "eps_pass", eps.data(), reference<Scalar>(e, c + "eps_pass"),
                         std::is_same_v<Scalar, float> ? 1e-5 : 1e-10);
  }
}

TEST_CASE_TEMPLATE(
    "dp: every step's epsilon from the reference's sample matches PyTorch within 1e-5", Scalar,
    float, double) {
  const fixture::File e(kExpected);
  auto ws = dptest::open_store(kHead);
  const dptest::Json j(head_json(16));
  const auto h = dptest::load_head<Scalar>(ws, j.reader());
  const std::string c = "c16.";
  const FixtureCase<Scalar> in(e, c);
  const auto cond = reference<Scalar>(e, c + "cond");
  std::vector<Scalar> x = in.noise;
  for (int s = 0; s < 10; ++s) {
    const auto eps =
        run_pass(h, x.data(), h.scheduler().timesteps()[static_cast<std::size_t>(s)], cond.data());
    fixture::check_close(c + "eps" + std::to_string(s), eps.data(),
                         reference<Scalar>(e, c + "eps" + std::to_string(s)),
                         std::is_same_v<Scalar, float> ? 1e-5 : 1e-10);
    x = reference<Scalar>(e, c + "x" + std::to_string(s));  // continue from the reference's x
  }
}

TEST_CASE_TEMPLATE(
    "dp: ten-step actions match PyTorch within 1e-4 of max|actions| (chunk 8 and 16)", Scalar,
    float, double) {
  const fixture::File e(kExpected);
  for (int chunk : {8, 16}) {
    auto ws = dptest::open_store(kHead);
    const dptest::Json j(head_json(chunk));
    const auto h = dptest::load_head<Scalar>(ws, j.reader());
    const std::string c = "c" + std::to_string(chunk) + ".";
    const FixtureCase<Scalar> in(e, c);
    const auto actions = run_head(h, in.inputs(), in.noise);
    fixture::check_close(c + "actions", actions.data(), reference<Scalar>(e, c + "actions"),
                         std::is_same_v<Scalar, float> ? 1e-4 : 1e-10);
    for (auto a : actions) CHECK(std::fabs(a) <= Scalar(1));
  }
}

TEST_CASE(
    "dp: a paper-size UNet pass (down_dims 256/512/1024, chunk 8) matches PyTorch within 1e-5 "
    "relative") {
  std::vector<std::byte> storage;
  std::string head;
  auto ws = dptest::paper_store(storage, head);
  const dptest::Json j(head);
  const auto h = dptest::load_head<float>(ws, j.reader());
  const fixture::File e("diffusion/dp_paper_pass.safetensors");
  const auto x = e.get<float>("x");
  const auto cond = e.get<float>("cond");
  const int t = static_cast<int>(e.get<std::int64_t>("t")[0]);
  ThreadPool pool(2);
  const auto eps = run_pass(h, x.data(), t, cond.data(), &pool);
  fixture::check_close("paper eps", eps.data(), e.get<float>("eps"), 1e-5);
  CHECK(ws.check_all_used().ok());
  MESSAGE("paper size: " << static_cast<double>(h.weight_bytes()) / 1e6 << " MB of weights, "
                         << h.flops_per_step() / 1e6 << " MFLOP per step, "
                         << static_cast<double>(h.streamed_bytes_per_forward()) / 1e6
                         << " MB read per forward");
}

TEST_CASE("dp: bf16 and fp16 weights stay close to the float32 actions (deviation reported)") {
  const fixture::File e(kExpected);
  const dptest::Json j(head_json(16));
  const FixtureCase<float> in(e, "c16.");
  auto ws = dptest::open_store(kHead);
  const auto full = run_head(dptest::load_head<float>(ws, j.reader()), in.inputs(), in.noise);
  for (auto p : {WeightPrecision::bfloat16, WeightPrecision::float16}) {
    auto ws2 = dptest::open_store(kHead);
    const auto h = dptest::load_head<float>(ws2, j.reader(), p);
    const auto reduced = run_head(h, in.inputs(), in.noise);
    double err = 0;
    for (std::size_t i = 0; i < full.size(); ++i)
      err = std::max(err, std::fabs(double(full[i]) - reduced[i]));
    MESSAGE((p == WeightPrecision::bfloat16 ? "bf16" : "fp16")
            << " weights: max |actions - float32 actions| = " << err);
    // bf16 keeps 8 mantissa bits (relative rounding 2^-9), fp16 11 (2^-12).
    CHECK(err < (p == WeightPrecision::bfloat16 ? 5e-2 : 1e-2));
    CHECK(err > 0);  // the reduced weights are really used
  }
}

// -------------------------------------------------------------------------------- load errors

TEST_CASE("dp load: a chunk size that is not a multiple of 4 is rejected with the reason") {
  auto ws = dptest::open_store(kHead);
  const dptest::Json j(replace_once(head_json(8), "\"chunk_size\": 8", "\"chunk_size\": 10"));
  auto h = DiffusionPolicyHead<float>::load(ws, j.reader());
  REQUIRE_FALSE(h.ok());
  CHECK(h.error().code == ErrorCode::invalid_config);
  MESSAGE(h.error().message);
  CHECK(h.error().message.find("head.chunk_size") != std::string::npos);
  CHECK(h.error().message.find("10 is not a multiple of 4") != std::string::npos);
}

TEST_CASE("dp load: the head reads every tensor of a DP decoder") {
  const dptest::Json j(head_json(8));
  auto ws = dptest::open_store(kHead);
  const auto h = dptest::load_head<float>(ws, j.reader());
  CHECK(ws.check_all_used().ok());
}

// ----------------------------------------------------------------------------- bad inputs

TEST_CASE_TEMPLATE("dp: a wrong noise size or a non-finite UNet input gives a status and zeros",
                   Scalar, float, double) {
  const fixture::File e(kExpected);
  auto ws = dptest::open_store(kHead);
  const dptest::Json j(head_json(8));
  const auto h = dptest::load_head<Scalar>(ws, j.reader());
  const FixtureCase<Scalar> good(e, "c8.");
  auto all_zero = [](const std::vector<Scalar>& v) {
    return std::all_of(v.begin(), v.end(), [](Scalar x) { return x == Scalar(0); });
  };
  std::vector<Scalar> short_noise(good.noise.begin(), good.noise.end() - 1);
  CHECK(all_zero(run_head(h, good.inputs(), short_noise, nullptr, Status::invalid_argument)));
  auto uws = Workspace::create(h.unet_workspace_size().bytes());
  REQUIRE(uws.ok());
  std::vector<Scalar> x = good.x_pass, eps(x.size(), Scalar(3));
  x[2] = std::numeric_limits<Scalar>::quiet_NaN();
  const auto cond = reference<Scalar>(e, "c8.cond");
  CHECK(h.unet_forward(x.data(), 50, cond.data(), eps.data(), uws.value().memory()) ==
        Status::non_finite_input);
  CHECK(all_zero(eps));
}
