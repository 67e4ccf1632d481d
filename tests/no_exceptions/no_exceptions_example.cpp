// SPDX-License-Identifier: MIT
// Built with -fno-exceptions -fno-rtti: a controller-style program that loads a whole policy and
// runs it on the bundled sample through the Result path only. It writes an untrained demo model
// file (ACT head, paper sizes), loads it back as any exported checkpoint, runs Policy::act for a
// few steps, and checks a malformed file is reported as an Error. Returns non-zero on any failure.
//
//   no_exceptions_example DEMO.safetensors SAMPLE_OBSERVATION.safetensors
#include <cmath>
#include <cstdio>
#include <vector>

#include "adapt3r/adapt3r.hpp"

using namespace adapt3r;

namespace {
int fail(const char* what, const Error& e) {
  std::fprintf(stderr, "%s: %s\n", what, e.what().c_str());
  return 1;
}
}  // namespace

int main(int argc, char** argv) {
  static_assert(!ADAPT3R_HAS_EXCEPTIONS, "this example must be compiled with -fno-exceptions");
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s DEMO.safetensors OBSERVATION.safetensors\n", argv[0]);
    return 2;
  }
  const auto written = model::write_demo_model(
      argv[1], model::demo_config("act"), 3, [](model::WeightStore& ws) -> VoidResult {
        ADAPT3R_RETURN_IF_ERROR(policy::Policy<float>::load(ws));
        return Ok{};
      });
  if (!written) return fail("writing the demo model", written.error());
  auto loaded = policy::Policy<float>::load(argv[1]);
  if (!loaded) return fail("loading the policy", loaded.error());
  const policy::Policy<float>& p = loaded.value();
  auto obs = load_observation(argv[2], encoder::observation_spec(p.encoder().config()));
  if (!obs) return fail("loading the observation", obs.error());
  auto ws = p.make_workspace(1);
  if (!ws) return fail("making the workspace", ws.error());
  std::vector<float> action(static_cast<std::size_t>(p.action_dim()));
  for (int step = 0; step < 3; ++step) {
    const Status s = p.act(obs.value().view, ws.value(), Span<float>(action.data(), action.size()));
    if (s != Status::ok) {
      std::fprintf(stderr, "act: %s\n", to_string(s));
      return 1;
    }
    for (float a : action)
      if (!std::isfinite(a)) return 1;
  }
  // A file that is not a model file: an Error naming what is wrong, no exception anywhere.
  auto bad = policy::Policy<float>::load(argv[2]);
  if (bad.ok() || bad.error().code != ErrorCode::invalid_config) return 1;
  std::printf("no-exceptions example ok: action [%.4f ...], malformed model reported as: %s\n",
              action[0], bad.error().what().c_str());
  return 0;
}
