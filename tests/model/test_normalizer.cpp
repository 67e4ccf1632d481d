// SPDX-License-Identifier: MIT
// normalizer.hpp (and its two users, encoder::ProprioNormalizer and policy::ActionNormalizer): the
// authors' limits normalisation, and the limits a model file may not hold (a finite, accepted
// file never turns finite input into inf or NaN).
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include "adapt3r/encoder/proprio_normalizer.hpp"
#include "adapt3r/io/safetensors_writer.hpp"
#include "adapt3r/model/normalizer.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/policy/action_normalizer.hpp"

using adapt3r::ErrorCode;
using adapt3r::Span;
using adapt3r::Status;
using adapt3r::model::ConfigReader;
using adapt3r::model::WeightStore;

namespace {

using Lowdim = std::vector<std::pair<std::string, std::ptrdiff_t>>;

// A limits-mode file: actions [chunk, 2] with limits amin/amax, one lowdim key "q" of width 2.
struct LimitsFile {
  std::vector<float> amin = {0, -1, 0, -1}, amax = {4, 1, 4, 1};
  std::vector<std::uint64_t> ashape = {2, 2}, amax_shape = {2, 2};
  std::vector<float> qmin = {-2, 5}, qmax = {2, 5};

  [[nodiscard]] adapt3r::Result<WeightStore> store() const {
    adapt3r::io::SafetensorsWriter w;
    REQUIRE(w.add<float>("normalizer.actions.min", ashape, Span<const float>(amin)).ok());
    REQUIRE(w.add<float>("normalizer.actions.max", amax_shape, Span<const float>(amax)).ok());
    REQUIRE(w.add<float>("normalizer.q.min", {1, 2}, Span<const float>(qmin)).ok());
    REQUIRE(w.add<float>("normalizer.q.max", {1, 2}, Span<const float>(qmax)).ok());
    REQUIRE(w.set_metadata("adapt3r.format_version", "1").ok());
    REQUIRE(w.set_metadata("adapt3r.config",
                           R"({"normalizer": {"mode": "limits", "keys": ["actions", "q"]}})")
                .ok());
    const std::vector<std::byte> bytes = w.serialize();
    auto st =
        adapt3r::io::Safetensors::parse_copy(Span<const std::byte>(bytes.data(), bytes.size()));
    REQUIRE(st.ok());
    return WeightStore::from(std::move(st).value());
  }

  // Both sides of the normalizer, as the encoder and the policy load them.
  template <class Scalar>
  struct Loaded {
    adapt3r::encoder::ProprioNormalizer<Scalar> proprio;
    adapt3r::policy::ActionNormalizer<Scalar> actions;
    Status normalize_lowdim(std::size_t k, Span<const Scalar> raw, Scalar* out) const {
      return proprio.normalize(k, raw, out);
    }
    Status unnormalize_actions(const Scalar* y, Scalar* x) const {
      return actions.unnormalize(y, x);
    }
  };

  template <class Scalar>
  [[nodiscard]] adapt3r::Result<Loaded<Scalar>> load() const {
    auto ws = store();
    REQUIRE(ws.ok());
    Loaded<Scalar> l;
    if (auto e =
            adapt3r::move_into(l.proprio, adapt3r::encoder::ProprioNormalizer<Scalar>::load(
                                              ws.value(), ws.value().config(), Lowdim{{"q", 2}}));
        !e)
      return e.error();
    if (auto e = adapt3r::move_into(l.actions, adapt3r::policy::ActionNormalizer<Scalar>::load(
                                                   ws.value(), ws.value().config(), 2, 2));
        !e)
      return e.error();
    return l;
  }
};

template <class Scalar>
std::string load_error(const LimitsFile& f) {
  auto n = f.load<Scalar>();
  REQUIRE_FALSE(n.ok());
  return n.error().message;
}

}  // namespace

TEST_CASE_TEMPLATE("the limits maps are the authors' formulas, with their equal-limits guard",
                   Scalar, float, double) {
  auto n = LimitsFile{}.load<Scalar>();
  REQUIRE_MESSAGE(n.ok(), (n.ok() ? "" : n.error().what()));
  // q: min -2, max 2 → (x + 2)·2/4 − 1 = x/2; the equal pair (5, 5) normalises to 0.
  const std::vector<Scalar> raw = {1, 123};
  std::vector<Scalar> out(2);
  CHECK(n.value().normalize_lowdim(0, Span<const Scalar>(raw), out.data()) == Status::ok);
  CHECK(out[0] == Scalar(0.5));
  CHECK(out[1] == Scalar(0));
  // actions: (y + 1)·(max − min)/2 + min per chunk row.
  const std::vector<Scalar> y = {-1, 1, 0, 0.5};
  std::vector<Scalar> x(4);
  CHECK(n.value().unnormalize_actions(y.data(), x.data()) == Status::ok);
  CHECK(x == std::vector<Scalar>{0, 1, 2, 0.5});
}

TEST_CASE_TEMPLATE(
    "finite input that overflows against the limits gives non_finite_output and zeros", Scalar,
    float, double) {
  auto n = LimitsFile{}.load<Scalar>();
  REQUIRE(n.ok());
  const Scalar big = std::numeric_limits<Scalar>::max();
  const std::vector<Scalar> raw = {-big, 0};
  std::vector<Scalar> out(2, Scalar(7));
  CHECK(n.value().normalize_lowdim(0, Span<const Scalar>(raw), out.data()) ==
        Status::non_finite_output);
  CHECK(out == std::vector<Scalar>{0, 0});
  const std::vector<Scalar> y = {big, 0, 0, 0};
  std::vector<Scalar> x(4, Scalar(7));
  CHECK(n.value().unnormalize_actions(y.data(), x.data()) == Status::non_finite_output);
  CHECK(x == std::vector<Scalar>(4, Scalar(0)));
}

TEST_CASE_TEMPLATE("non-finite input gives non_finite_input and zeros", Scalar, float, double) {
  auto n = LimitsFile{}.load<Scalar>();
  REQUIRE(n.ok());
  const std::vector<Scalar> raw = {std::numeric_limits<Scalar>::quiet_NaN(), 0};
  std::vector<Scalar> out(2, Scalar(7));
  CHECK(n.value().normalize_lowdim(0, Span<const Scalar>(raw), out.data()) ==
        Status::non_finite_input);
  CHECK(out == std::vector<Scalar>{0, 0});
  const std::vector<Scalar> y = {0, std::numeric_limits<Scalar>::infinity(), 0, 0};
  std::vector<Scalar> x(4, Scalar(7));
  CHECK(n.value().unnormalize_actions(y.data(), x.data()) == Status::non_finite_input);
  CHECK(x == std::vector<Scalar>(4, Scalar(0)));
}

TEST_CASE_TEMPLATE(
    "limits that make a map meaningless are refused at load, naming the tensors and values", Scalar,
    float, double) {
  LimitsFile f;
  f.qmin = {3, 5};  // min > max
  CHECK(load_error<Scalar>(f) ==
        "tensors 'normalizer.q.min/max' [0]: min = 3, max = 2: min exceeds max");

  f = LimitsFile{};
  f.amin[1] = -3e38f;
  f.amax[1] = 3e38f;  // a float span of 6e38 overflows; a double span does not
  if (std::is_same_v<Scalar, float>)
    CHECK(load_error<Scalar>(f) ==
          "tensors 'normalizer.actions.min/max' [1]: min = -3.00000001e+38, max = 3.00000001e+38: "
          "the span max - min "
          "overflows");
  else
    CHECK(f.load<Scalar>().ok());

  f = LimitsFile{};
  f.qmin = {2e-38f, 5};
  f.qmax = {2.5e-38f,
            5};  // normal limits whose span, 5e-39, is subnormal in float (normal in double)
  if (std::is_same_v<Scalar, float>) {
    const std::string e = load_error<Scalar>(f);
    CHECK(e.find("tensors 'normalizer.q.min/max' [0]: min = 2.00000001e-38, max = 2.49999998e-38: "
                 "the span") == 0);
    CHECK(e.find("subnormal") != std::string::npos);
  } else {
    CHECK(f.load<Scalar>().ok());
  }

  f = LimitsFile{};
  f.amin = {0, -1};
  f.ashape = {1, 2};  // min shared by every chunk row, max per row: the maps need one layout
  CHECK(load_error<Scalar>(f) ==
        "tensors 'normalizer.actions.min' and '.max' hold 2 and 4 values (they must match)");

  f = LimitsFile{};
  f.qmax[1] = std::numeric_limits<float>::infinity();
  CHECK(load_error<Scalar>(f) == "tensor 'normalizer.q.max': limit [1] = inf is not finite");
}

TEST_CASE("the shared finding (subnormal lowdim spans, min > max) is refused at load") {
  const std::string path =
      std::string(ADAPT3R_SOURCE_DIR) +
      "/tests/fuzz/regressions/model_file/normalizer_subnormal_span_and_min_above_max.safetensors";
  auto ws = WeightStore::open(path);
  REQUIRE_MESSAGE(ws.ok(), (ws.ok() ? "" : ws.error().what()));
  auto low = adapt3r::encoder::ProprioNormalizer<float>::load(
      ws.value(), ws.value().config(), Lowdim{{"robot0_eef_pos", 3}, {"robot0_gripper_qpos", 2}});
  REQUIRE_FALSE(low.ok());
  CHECK(low.error().code == ErrorCode::invalid_config);
  CHECK(low.error().message.find("tensors 'normalizer.robot0_eef_pos.min/max' [0]: min = ") == 0);
  CHECK(low.error().message.find("min exceeds max") != std::string::npos);
  auto act = adapt3r::policy::ActionNormalizer<float>::load(ws.value(), ws.value().config(), 4, 7);
  REQUIRE_FALSE(act.ok());
  CHECK(act.error().message.find("tensors 'normalizer.actions.min/max' [0]: min = ") == 0);
}

TEST_CASE_TEMPLATE("identity mode copies both ways and loads no statistics", Scalar, float,
                   double) {
  adapt3r::io::SafetensorsWriter w;
  REQUIRE(w.set_metadata("adapt3r.format_version", "1").ok());
  REQUIRE(
      w.set_metadata("adapt3r.config", R"({"normalizer": {"mode": "identity", "keys": []}})").ok());
  const std::vector<std::byte> bytes = w.serialize();
  auto st = adapt3r::io::Safetensors::parse_copy(Span<const std::byte>(bytes.data(), bytes.size()));
  REQUIRE(st.ok());
  auto ws = WeightStore::from(std::move(st).value());
  REQUIRE(ws.ok());
  auto low = adapt3r::encoder::ProprioNormalizer<Scalar>::load(ws.value(), ws.value().config(),
                                                               Lowdim{{"q", 2}});
  auto act = adapt3r::policy::ActionNormalizer<Scalar>::load(ws.value(), ws.value().config(), 2, 2);
  REQUIRE(low.ok());
  REQUIRE(act.ok());
  const std::vector<Scalar> raw = {3, -4}, y = {1, 2, 3, 4};
  std::vector<Scalar> out(2), x(4);
  CHECK(low.value().normalize(0, Span<const Scalar>(raw), out.data()) == Status::ok);
  CHECK(out == raw);
  CHECK(act.value().unnormalize(y.data(), x.data()) == Status::ok);
  CHECK(x == y);
}
