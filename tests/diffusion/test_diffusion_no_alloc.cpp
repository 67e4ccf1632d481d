// SPDX-License-Identifier: MIT
// DiffusionPolicyHead::forward and unet_forward allocate nothing: a counting global operator new
// (tests/support, replaced for this whole executable) around the hot path at paper size
// (down_dims 256/512/1024, chunk 8, lattice weights), on 1 and 2 threads, float32 and bf16 weights.
#include <doctest/doctest.h>

#include <vector>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/heads/diffusion_policy.hpp"
#include "adapt3r/policy/noise.hpp"
#include "diffusion_test_support.hpp"
#include "support/allocation_counter.hpp"  // replaces operator new/delete for this executable

using namespace adapt3r;

TEST_CASE("no_alloc: the paper-size DP forward and UNet pass allocate nothing on 1 and 2 threads") {
  std::vector<std::byte> storage;
  std::string head;
  auto ws = dptest::paper_store(storage, head);
  const dptest::Json j(head);
  for (auto p : {heads::WeightPrecision::full, heads::WeightPrecision::bfloat16}) {
    const auto h = dptest::load_head<float>(ws, j.reader(), p);
    const auto n = static_cast<std::size_t>(h.chunk_size() * h.action_dim());
    std::vector<float> perc(256, 0.5f), low(128, -0.25f), task(256, 0.125f), noise(n), actions(n),
        eps(n);
    std::vector<float> cond(512, 0.1f);
    policy::NormalNoise gen(7);
    const heads::HeadInputs<float> in{perc.data(), low.data(), task.data(),
                                      Span<const float>(noise.data(), n)};
    for (int threads : {1, 2}) {
      ThreadPool pool(threads);
      auto work = Workspace::create(h.workspace_size(threads).bytes());
      auto uwork = Workspace::create(h.unet_workspace_size(threads).bytes());
      REQUIRE(work.ok());
      REQUIRE(uwork.ok());
      Status s = Status::invalid_argument, u = Status::invalid_argument;
      const long allocs = adapt3r::test::allocations_during([&] {
        gen.fill(Span<float>(noise.data(), noise.size()));
        s = h.forward(in, actions.data(), work.value().bytes(), &pool);
        u = h.unet_forward(noise.data(), 90, cond.data(), eps.data(), uwork.value().bytes(), &pool);
      });
      CHECK(s == Status::ok);
      CHECK(u == Status::ok);
      CHECK_MESSAGE(allocs == 0, threads << " threads: " << allocs << " allocations");
    }
  }
}
