// SPDX-License-Identifier: MIT
// weight_store.hpp / config_reader.hpp: model files are checked by name, shape, dtype and config.
#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "adapt3r/io/safetensors_writer.hpp"
#include "adapt3r/model/weight_store.hpp"

using adapt3r::ErrorCode;
using adapt3r::Span;
using adapt3r::model::WeightStore;

namespace {

std::vector<std::byte> model_bytes(const std::string& config, const std::string& version = "1") {
  adapt3r::io::SafetensorsWriter w;
  const std::vector<float> q(8, 0.5f), b(4, 1.0f);
  const std::vector<std::int64_t> step{3};
  REQUIRE(w.add<float>("encoder.pointcloud_extractor.queries", {2, 4},
                       Span<const float>(q.data(), q.size()))
              .ok());
  REQUIRE(w.add<float>("encoder.lang_proj.bias", {4}, Span<const float>(b.data(), b.size())).ok());
  REQUIRE(w.add<float>("encoder.backbone.layer2.0.conv1.weight", {4},
                       Span<const float>(b.data(), b.size()))
              .ok());
  REQUIRE(w.add<std::int64_t>("encoder.backbone.bn1.num_batches_tracked", {},
                              Span<const std::int64_t>(step.data(), 1))
              .ok());
  if (!version.empty()) REQUIRE(w.set_metadata("adapt3r.format_version", version).ok());
  if (!config.empty()) REQUIRE(w.set_metadata("adapt3r.config", config).ok());
  return w.serialize();
}

adapt3r::Result<WeightStore> store(const std::vector<std::byte>& bytes) {
  auto st = adapt3r::io::Safetensors::parse_copy(Span<const std::byte>(bytes.data(), bytes.size()));
  REQUIRE(st.ok());
  return WeightStore::from(std::move(st).value());
}

const char* kConfig =
    R"({"head": "act", "chunk_size": 10, "encoder": {"hidden_dim": 60, "downsample_mode": "feat",
                          "boxes": [1, 2], "fp16": true, "cameras": ["agentview", "robot0_eye_in_hand"]}})";

}  // namespace

TEST_CASE("weight store: tensors load by name with their expected shape") {
  auto ws = store(model_bytes(kConfig));
  REQUIRE_MESSAGE(ws.ok(), (ws.ok() ? "" : ws.error().what()));
  auto q = ws.value().load_vector<double>("encoder.pointcloud_extractor.queries", {2, 4});
  REQUIRE(q.ok());
  CHECK(q.value()[7] == 0.5);
}

TEST_CASE("weight store: a missing, misshaped or non-float tensor is an error naming it") {
  auto ws = store(model_bytes(kConfig));
  REQUIRE(ws.ok());
  auto missing = ws.value().load_vector<float>("encoder.lang_proj.weight", {4, 256});
  REQUIRE_FALSE(missing.ok());
  CHECK(missing.error().code == ErrorCode::tensor_not_found);
  CHECK(missing.error().message ==
        "tensor 'encoder.lang_proj.weight' (expected shape [4, 256]) is missing");
  auto shape = ws.value().load_vector<float>("encoder.pointcloud_extractor.queries", {4, 256});
  REQUIRE_FALSE(shape.ok());
  CHECK(shape.error().code == ErrorCode::shape_mismatch);
  CHECK(shape.error().message ==
        "tensor 'encoder.pointcloud_extractor.queries': expected shape [4, 256], got [2, 4]");
  auto dtype = ws.value().load_vector<float>("encoder.backbone.bn1.num_batches_tracked", {});
  REQUIRE_FALSE(dtype.ok());
  CHECK(dtype.error().code == ErrorCode::dtype_mismatch);
  CHECK(dtype.error().message.find("I64") != std::string::npos);
}

TEST_CASE("weight store: tensors nobody asked for are reported, unless ignored by prefix") {
  auto ws = store(model_bytes(kConfig));
  REQUIRE(ws.ok());
  WeightStore& w = ws.value();
  REQUIRE(w.load_vector<float>("encoder.pointcloud_extractor.queries", {2, 4}).ok());
  auto r = w.check_all_used();
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::unexpected_tensor);
  CHECK(r.error().message ==
        "tensor 'encoder.backbone.bn1.num_batches_tracked' (shape []) is not used by the "
        "configured model (and 2 more)");
  CHECK(w.ignore_prefix("encoder.backbone.") == 2);
  REQUIRE(w.load_vector<float>("encoder.lang_proj.bias", {4}).ok());
  CHECK(w.check_all_used().ok());
}

TEST_CASE("weight store: ignore_indexed marks numbered layers in [first, last) only") {
  adapt3r::io::SafetensorsWriter w;
  const std::vector<float> v(1, 1.0f);
  for (const char* name :
       {"dec.layers.0.w", "dec.layers.1.w", "dec.layers.1.b", "dec.layers.6.w", "dec.layers.7.w",
        "dec.layers.12.w", "dec.layers.x.w", "dec.layers.3", "dec.norm.w"})
    REQUIRE(w.add<float>(name, {1}, Span<const float>(v.data(), v.size())).ok());
  REQUIRE(w.set_metadata("adapt3r.format_version", "1").ok());
  REQUIRE(w.set_metadata("adapt3r.config", "{}").ok());
  auto ws = store(w.serialize());
  REQUIRE(ws.ok());
  // Layers 1..6 of a 7-layer decoder: not layer 0, 7, 12, a non-number or a name without the dot.
  CHECK(ws.value().ignore_indexed("dec.layers.", 1, 7) == 3);
  REQUIRE(ws.value().load_vector<float>("dec.layers.0.w", {1}).ok());
  REQUIRE(ws.value().load_vector<float>("dec.norm.w", {1}).ok());
  auto r = ws.value().check_all_used();
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().message.find("(and 3 more)") != std::string::npos);
  // A huge configured count is one pass and still respects the numbers.
  CHECK(ws.value().ignore_indexed("dec.layers.", 1, std::int64_t(1) << 40) == 5);
}

TEST_CASE(
    "weight store: files without adapt3r metadata, of another version or with bad JSON are "
    "rejected") {
  auto none = store(model_bytes(kConfig, ""));
  REQUIRE_FALSE(none.ok());
  CHECK(none.error().message.find("adapt3r.format_version") != std::string::npos);
  auto future = store(model_bytes(kConfig, "2"));
  REQUIRE_FALSE(future.ok());
  CHECK(future.error().code == ErrorCode::unsupported);
  auto no_config = store(model_bytes(""));
  REQUIRE_FALSE(no_config.ok());
  CHECK(no_config.error().code == ErrorCode::invalid_config);
  auto bad_json = store(model_bytes("{\"head\": "));
  REQUIRE_FALSE(bad_json.ok());
  CHECK(bad_json.error().code == ErrorCode::invalid_config);
  CHECK(bad_json.error().message.find("adapt3r.config: JSON") == 0);
}

TEST_CASE("config reader: typed getters name the field path in their errors") {
  auto ws = store(model_bytes(kConfig));
  REQUIRE(ws.ok());
  const auto cfg = ws.value().config();
  CHECK(cfg.string("head").value() == "act");
  CHECK(cfg.integer("chunk_size", 1, 1000).value() == 10);
  auto enc = cfg.object("encoder");
  REQUIRE(enc.ok());
  CHECK(enc.value().integer("hidden_dim").value() == 60);
  CHECK(enc.value().boolean("fp16").value());
  CHECK(enc.value().boolean_or("absent", true).value());
  CHECK(enc.value().strings("cameras").value().size() == 2);
  CHECK(enc.value().integers("boxes").value() == std::vector<std::int64_t>{1, 2});
  CHECK(enc.value().integer_or("num_points", 512).value() == 512);

  auto range = enc.value().integer("hidden_dim", 100, 200);
  REQUIRE_FALSE(range.ok());
  CHECK(range.error().message ==
        "adapt3r.config: 'encoder.hidden_dim' must be an integer in [100, 200], got 60");
  auto missing = enc.value().integer("num_points");
  REQUIRE_FALSE(missing.ok());
  CHECK(missing.error().message == "adapt3r.config: missing field 'encoder.num_points'");
  auto choice = enc.value().choice("downsample_mode", {"pos", "none"});
  REQUIRE_FALSE(choice.ok());
  CHECK(choice.error().message ==
        "adapt3r.config: 'encoder.downsample_mode' must be one of 'pos', 'none', got 'feat'");
  auto type = cfg.boolean("head");
  REQUIRE_FALSE(type.ok());
  CHECK(type.error().message == "adapt3r.config: 'head' must be true or false");
}
