// SPDX-License-Identifier: MIT
// The committed trained model (data/models/lift_cube_act) does its task in the loop: seeded
// episodes it was not trained on, run through Policy::act as adapt3r-sim eval runs them.
#include <doctest/doctest.h>

#include <string>

#include "adapt3r/policy/policy.hpp"
#include "src/closed_loop.hpp"
#include "src/lift_cube_env.hpp"

using namespace adapt3r;
using namespace adapt3r::sim;

namespace {

const std::string kModel =
    std::string(ADAPT3R_SOURCE_DIR) + "/data/models/lift_cube_act/model.safetensors";

EvalResult run(const policy::PolicyOptions& options, int episodes, std::uint64_t seed) {
  auto p = policy::Policy<float>::load(kModel, options);
  REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().what()));
  auto env = LiftCubeEnv::load(ADAPT3R_SIM_SCENE);
  REQUIRE_MESSAGE(env.ok(), (env.ok() ? std::string() : env.error().message));
  auto w = p.value().make_workspace(2);
  REQUIRE(w.ok());
  return evaluate(
      env.value(), p.value(), w.value(), episodes, seed,
      [](const LiftCubeEnv&, const Observation&, const policy::PolicyWorkspace<float>&) {});
}

}  // namespace

TEST_CASE("closed loop: the committed model lifts the cube in at least 8 of 10 held-out episodes") {
  // The demonstrations used seeds 0..399 (docs/training.md); 5000.. are the main job's seeds.
  // Measured: 9 of 10 here, in this -O1 build and in Release -march=native alike (seed 5001
  // times out); 18 and 19 of seeds 5000..5019.
  const EvalResult r = run({}, 10, 5000);
  INFO(r.successes << " of " << r.episodes << " succeeded, " << r.unstable << " unstable");
  CHECK(r.episodes == 10);
  CHECK(r.successes >= 8);
  CHECK(r.unusable_steps == 0);
}
