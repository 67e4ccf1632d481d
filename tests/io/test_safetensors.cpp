// SPDX-License-Identifier: MIT
// safetensors.hpp / safetensors_writer.hpp: round trips, conversions, zero-copy views, interop.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <fstream>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "adapt3r/core/float16.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/io/safetensors_writer.hpp"

using adapt3r::ErrorCode;
using adapt3r::Span;
using adapt3r::io::DType;
using adapt3r::io::Safetensors;
using adapt3r::io::SafetensorsWriter;

namespace {

// parse_copy: the tests pass temporaries, which parse() (borrowing) must not see.
Safetensors reparse(const std::vector<std::byte>& bytes) {
  auto r = Safetensors::parse_copy(Span<const std::byte>(bytes.data(), bytes.size()));
  REQUIRE_MESSAGE(r.ok(), (r.ok() ? "" : r.error().what()));
  return std::move(r).value();
}

template <class T>
void round_trip_native(std::initializer_list<T> list) {
  const std::vector<T> values(list);
  // std::vector<bool> has no data(): stage the values in a plain array.
  std::unique_ptr<T[]> raw(new T[values.size()]);
  std::copy(values.begin(), values.end(), raw.get());
  SafetensorsWriter w;
  REQUIRE(w.add<T>("t", {values.size()}, Span<const T>(raw.get(), values.size())).ok());
  const auto bytes = w.serialize();
  const Safetensors st = reparse(bytes);
  const auto* t = st.find("t");
  REQUIRE(t);
  CHECK(t->dtype == adapt3r::io::dtype_of_v<T>);
  using Read = std::conditional_t<std::is_same_v<T, bool>, std::uint8_t, T>;
  auto back = adapt3r::io::read_vector<Read>(*t);
  REQUIRE(back.ok());
  CHECK(back.value() == std::vector<Read>(values.begin(), values.end()));
  const T* view = adapt3r::io::zero_copy<T>(*t);
  if (sizeof(T) > 1 && !adapt3r::io::detail::host_is_little_endian()) {
    CHECK(view == nullptr);  // big-endian hosts must byte-swap: a copy, never a view
    return;
  }
  REQUIRE(view != nullptr);  // the writer aligns every tensor naturally
  for (std::size_t i = 0; i < values.size(); ++i) CHECK(view[i] == values[i]);
}

}  // namespace

TEST_CASE("safetensors: write→read round trip is exact for every convertible dtype") {
  round_trip_native<float>(
      {0.0f, -0.0f, 1.5f, -3.25e-38f, std::numeric_limits<float>::infinity(), 1e30f});
  round_trip_native<double>({0.1, -2.0, 1e-310, 1e300});
  round_trip_native<std::int64_t>({INT64_MIN, -1, 0, INT64_MAX});
  round_trip_native<std::uint64_t>({0, UINT64_MAX});
  round_trip_native<std::int32_t>({INT32_MIN, 7, INT32_MAX});
  round_trip_native<std::uint32_t>({0, UINT32_MAX});
  round_trip_native<std::int16_t>({INT16_MIN, 0, INT16_MAX});
  round_trip_native<std::uint16_t>({0, 1000, 65535});
  round_trip_native<std::int8_t>({-128, 0, 127});
  round_trip_native<std::uint8_t>({0, 128, 255});
  round_trip_native<bool>({true, false, true, true});
}

TEST_CASE(
    "safetensors: F16 and BF16 round-trip exactly for representable values and convert to float "
    "and double") {
  const std::vector<float> values{0.0f, 1.0f, -2.5f, 0.099975586f, 65504.0f, 5.9604645e-08f};
  for (DType dt : {DType::F16, DType::BF16}) {
    CAPTURE(adapt3r::io::dtype_name(dt));
    SafetensorsWriter w;
    REQUIRE(w.add_as<float>("h", dt, {2, 3}, Span<const float>(values.data(), values.size())).ok());
    const Safetensors st = reparse(w.serialize());
    const auto* t = st.find("h");
    REQUIRE(t);
    CHECK(t->dtype == dt);
    CHECK(t->shape == std::vector<std::uint64_t>{2, 3});
    auto f = adapt3r::io::read_vector<float>(*t);
    auto d = adapt3r::io::read_vector<double>(*t);
    REQUIRE((f.ok() && d.ok()));
    for (std::size_t i = 0; i < values.size(); ++i) {
      const float expected =
          dt == DType::F16
              ? adapt3r::round_to_half(values[i])
              : adapt3r::bfloat16_bits_to_float(adapt3r::float_to_bfloat16_bits(values[i]));
      CHECK(f.value()[i] == expected);
      CHECK(d.value()[i] == static_cast<double>(expected));
    }
    CHECK(adapt3r::io::zero_copy<float>(*t) == nullptr);  // not F32: a copy is needed
  }
}

TEST_CASE("safetensors: F32 reads into double and F64 into float (rounded to nearest)") {
  const std::vector<double> v{0.1, 1.0 / 3.0, -7.0};
  SafetensorsWriter w;
  REQUIRE(w.add<double>("d", {3}, Span<const double>(v.data(), v.size())).ok());
  REQUIRE(w.add_as<double>("f", DType::F32, {3}, Span<const double>(v.data(), v.size())).ok());
  const Safetensors st = reparse(w.serialize());
  auto as_float = adapt3r::io::read_vector<float>(*st.find("d"));
  auto as_double = adapt3r::io::read_vector<double>(*st.find("f"));
  REQUIRE((as_float.ok() && as_double.ok()));
  for (std::size_t i = 0; i < v.size(); ++i) {
    CHECK(as_float.value()[i] == static_cast<float>(v[i]));
    CHECK(as_double.value()[i] == static_cast<double>(static_cast<float>(v[i])));
  }
}

TEST_CASE("safetensors: integers convert between widths only when every value fits") {
  const std::vector<std::int64_t> small{-3, 0, 100};
  const std::vector<std::int64_t> big{1, 1ll << 40};
  SafetensorsWriter w;
  REQUIRE(w.add<std::int64_t>("small", {3}, Span<const std::int64_t>(small.data(), 3)).ok());
  REQUIRE(w.add<std::int64_t>("big", {2}, Span<const std::int64_t>(big.data(), 2)).ok());
  const Safetensors st = reparse(w.serialize());
  auto s8 = adapt3r::io::read_vector<std::int8_t>(*st.find("small"));
  REQUIRE(s8.ok());
  CHECK(s8.value() == std::vector<std::int8_t>{-3, 0, 100});
  auto su = adapt3r::io::read_vector<std::uint32_t>(*st.find("small"));
  REQUIRE_FALSE(su.ok());
  CHECK(su.error().code == ErrorCode::dtype_mismatch);
  CHECK_FALSE(adapt3r::io::read_vector<std::int32_t>(*st.find("big")).ok());
  CHECK(adapt3r::io::read_vector<std::uint64_t>(*st.find("big")).ok());
  auto as_float = adapt3r::io::read_vector<float>(*st.find("small"));
  REQUIRE_FALSE(as_float.ok());
  CHECK(as_float.error().message.find("'small'") != std::string::npos);
}

TEST_CASE("safetensors: reading into a buffer of the wrong size names the tensor and both sizes") {
  const std::vector<float> v(6, 1.0f);
  SafetensorsWriter w;
  REQUIRE(w.add<float>("encoder.queries", {2, 3}, Span<const float>(v.data(), v.size())).ok());
  const Safetensors st = reparse(w.serialize());
  std::vector<float> out(5);
  auto r = adapt3r::io::read_into<float>(*st.find("encoder.queries"),
                                         Span<float>(out.data(), out.size()));
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::shape_mismatch);
  CHECK(r.error().message ==
        "tensor 'encoder.queries': has 6 elements (shape [2, 3]), the destination 5");
  auto shape = adapt3r::io::check_shape(*st.find("encoder.queries"), {4, 256});
  REQUIRE_FALSE(shape.ok());
  CHECK(shape.error().message == "tensor 'encoder.queries': expected shape [4, 256], got [2, 3]");
  auto missing = st.get("encoder.keys");
  REQUIRE_FALSE(missing.ok());
  CHECK(missing.error().code == ErrorCode::tensor_not_found);
  CHECK(missing.error().message == "tensor 'encoder.keys' not found");
}

TEST_CASE(
    "safetensors: the writer orders tensors like the Rust writer and pads the header to 8 bytes") {
  const std::vector<std::uint8_t> b{1, 2, 3};
  const std::vector<double> d{1.0};
  const std::vector<float> f{1.0f, 2.0f};
  SafetensorsWriter w;
  REQUIRE(w.add<std::uint8_t>("a_bytes", {3}, Span<const std::uint8_t>(b.data(), 3)).ok());
  REQUIRE(w.add<float>("z_float", {2}, Span<const float>(f.data(), 2)).ok());
  REQUIRE(w.add<float>("b_float", {2}, Span<const float>(f.data(), 2)).ok());
  REQUIRE(w.add<double>("y_double", {1}, Span<const double>(d.data(), 1)).ok());
  REQUIRE(w.set_metadata("format", "pt").ok());
  const auto bytes = w.serialize();
  const Safetensors st = reparse(bytes);
  CHECK(st.header_size() % 8 == 0);
  std::vector<std::string> order;
  for (const auto& t : st.tensors()) order.push_back(t.name);
  CHECK(order == std::vector<std::string>{"y_double", "b_float", "z_float", "a_bytes"});
  REQUIRE(st.metadata_value("format"));
  CHECK(*st.metadata_value("format") == "pt");
  CHECK(st.metadata_value("absent") == nullptr);
}

TEST_CASE("safetensors: the writer rejects duplicates, reserved names and inconsistent sizes") {
  const std::vector<float> f{1.0f, 2.0f};
  SafetensorsWriter w;
  REQUIRE(w.add<float>("x", {2}, Span<const float>(f.data(), 2)).ok());
  auto dup = w.add<float>("x", {2}, Span<const float>(f.data(), 2));
  REQUIRE_FALSE(dup.ok());
  CHECK(dup.error().code == ErrorCode::duplicate_key);
  CHECK_FALSE(w.add<float>("__metadata__", {2}, Span<const float>(f.data(), 2)).ok());
  auto bad = w.add<float>("y", {3}, Span<const float>(f.data(), 2));
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.error().code == ErrorCode::tensor_invalid_info);
}

TEST_CASE(
    "safetensors: files are memory-mapped, and metadata with any UTF-8 survives a file round "
    "trip") {
  const std::string path = std::string(ADAPT3R_TEST_BINARY_DIR) + "/round_trip.safetensors";
  const std::vector<float> f{1.0f, 2.0f, 3.0f};
  SafetensorsWriter w;
  REQUIRE(w.add<float>("x", {3}, Span<const float>(f.data(), 3)).ok());
  const std::string config = "{\"hidden_dim\": 60, \"name\": \"caf\xc3\xa9 \\\"quoted\\\"\\n\"}";
  REQUIRE(w.set_metadata("adapt3r.config", config).ok());
  REQUIRE(w.write_file(path).ok());
  auto r = Safetensors::open(path);
  REQUIRE_MESSAGE(r.ok(), (r.ok() ? "" : r.error().what()));
  CHECK(r.value().memory_mapped());
  REQUIRE(r.value().metadata_value("adapt3r.config"));
  CHECK(*r.value().metadata_value("adapt3r.config") == config);
  const float* x = adapt3r::io::zero_copy<float>(*r.value().find("x"));
  if (adapt3r::io::detail::host_is_little_endian()) {
    REQUIRE(x);
    CHECK(x[2] == 3.0f);
  } else {
    CHECK(x == nullptr);
  }
  auto copy = adapt3r::io::read_vector<float>(*r.value().find("x"));
  REQUIRE(copy.ok());
  CHECK(copy.value() == f);
}

TEST_CASE("safetensors: a file written by an independent writer (numpy) reads back every value") {
  auto r = Safetensors::open(ADAPT3R_TEST_DATA_DIR "/io/numpy_written.safetensors");
  REQUIRE_MESSAGE(r.ok(), (r.ok() ? "" : r.error().what()));
  const Safetensors& st = r.value();
  REQUIRE(st.metadata_value("written_by"));
  std::ifstream expected(ADAPT3R_TEST_DATA_DIR "/io/numpy_written.expected.txt");
  REQUIRE(expected.good());
  std::string line;
  int tensors = 0;
  while (std::getline(expected, line)) {
    std::istringstream is(line);
    std::string name;
    is >> name;
    CAPTURE(name);
    const auto* t = st.find(name);
    REQUIRE(t);
    if (adapt3r::io::is_float_dtype(t->dtype)) {
      auto v = adapt3r::io::read_vector<double>(*t);
      REQUIRE(v.ok());
      for (double x : v.value()) {
        double e;
        REQUIRE(static_cast<bool>(is >> e));
        CHECK(x == e);
      }
    } else {
      auto v = adapt3r::io::read_vector<std::int64_t>(*t);
      REQUIRE(v.ok());
      for (std::int64_t x : v.value()) {
        long long e;
        REQUIRE(static_cast<bool>(is >> e));
        CHECK(x == e);
      }
    }
    double extra;
    CHECK_FALSE(static_cast<bool>(is >> extra));
    ++tensors;
  }
  CHECK(tensors == static_cast<int>(st.tensors().size()));
  CHECK(st.find("scalar")->shape.empty());
  CHECK(st.find("scalar")->numel == 1);
  CHECK(st.find("empty")->numel == 0);
}
