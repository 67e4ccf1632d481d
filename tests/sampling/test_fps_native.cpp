// SPDX-License-Identifier: MIT
// FPS stays bit-exact with contraction on and -march=native, and sample() never allocates.
//
// Built with -march=native and contraction on (GCC: -ffp-contract=fast; clang: its default, see
// CMakeLists.txt), so a leaked FMA in the distance would change the indices.
#include <doctest/doctest.h>

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/sampling/farthest_point_sampler.hpp"
#include "fps_oracle.hpp"

#include "support/allocation_counter.hpp"

using adapt3r::Span;
using namespace adapt3r::sampling;
using fps_test::Cloud;
using fps_test::dgl_fps;
using fps_test::Dist;

namespace {
using Indices = std::vector<std::int64_t>;

// a * b + c with c = -fl(a * b): 0 when evaluated as written, the rounding error of a * b
// when the compiler fuses it. Inputs through volatile so nothing is folded at compile time.
float contracted_residual() {
  volatile float va = 1.0f + 0x1p-12f, vb = 1.0f - 0x1p-13f;
  volatile float prod = va * vb;  // separate loads: the product below has a single use
  const float c = -prod;
  const float a = va, b = vb;
  return a * b + c;
}

template <class Scalar>
Indices run(const Cloud<Scalar>& c, std::ptrdiff_t count, FpsPath path,
            LookAhead look_ahead = LookAhead::automatic, adapt3r::ThreadPool* pool = nullptr) {
  FarthestPointSampler<Scalar> fps(c.n, c.dims);
  Indices idx(static_cast<std::size_t>(count));
  FpsOptions o;
  o.path = path;
  o.look_ahead = look_ahead;
  const FpsResult r = fps.sample(PointsView<Scalar>(c.data.data(), c.n, c.dims, c.stride), count,
                                 Span<std::int64_t>(idx), o, {}, pool);
  REQUIRE(r.ok());
  return idx;
}
}  // namespace

TEST_CASE("fps native: this test really compiles with floating-point contraction") {
  if (contracted_residual() == 0.0f) {
    MESSAGE(
        "the compiler did not contract a*b+c here (no FMA on this target?): the exactness "
        "checks below still run but cannot catch a leaked FMA");
  } else {
    CHECK(contracted_residual() != 0.0f);
  }
}

TEST_CASE_TEMPLATE(
    "fps native: FMA would change these clouds' indices, the sampler does not use it", Scalar,
    float, double) {
  for (std::ptrdiff_t dims : {3, 30}) {
    CAPTURE(dims);
    const Cloud<Scalar> c = fps_test::unit_sphere<Scalar>(2048, dims, 7u);
    const Indices plain = dgl_fps(c, 512);
    const Indices fused = dgl_fps(c, 512, 0, Dist::sq_l2_fma);
    CHECK(plain != fused);  // the cloud is sensitive: a leaked FMA would be caught
    CHECK(run(c, 512, FpsPath::automatic) == plain);
    CHECK(run(c, 512, FpsPath::brute_force) == plain);
    // Both look-ahead settings on one and two threads: the guess's differences go through FMA
    // units as x * 1 - s, which must round like x - s.
    adapt3r::ThreadPool two(2);
    for (LookAhead la : {LookAhead::always, LookAhead::never}) {
      CAPTURE(static_cast<int>(la));
      CHECK(run(c, 512, FpsPath::brute_force, la) == plain);
      CHECK(run(c, 512, FpsPath::brute_force, la, &two) == plain);
    }
    CHECK(run(c, 512, FpsPath::generic) == plain);
    if (dims == 3) CHECK(run(c, 512, FpsPath::pruned) == plain);
    if (dims == 30) {  // the cloud split over two threads (sample(..., pool))
      adapt3r::ThreadPool pool(2);
      FarthestPointSampler<Scalar> split(2048, dims);
      Indices pooled(512);
      const FpsResult r = split.sample(PointsView<Scalar>(c.data.data(), 2048, dims, dims), 512,
                                       Span<std::int64_t>(pooled), {}, {}, &pool);
      REQUIRE(r.ok());
      CHECK(r.threads == 2);
      CHECK(pooled == plain);
    }

    FarthestPointSampler<Scalar, SquaredL2Fused> fma_sampler(2048, dims);
    Indices idx(512);
    REQUIRE(fma_sampler
                .sample(PointsView<Scalar>(c.data.data(), 2048, dims, dims), 512,
                        Span<std::int64_t>(idx))
                .ok());
    CHECK(idx == fused);
  }
  // The feat layout: [2048, 60], first 30 columns on the sphere.
  const Cloud<Scalar> wide = fps_test::unit_sphere<Scalar>(2048, 30, 8u, 60);
  FarthestPointSampler<Scalar, SquaredL2Prefix> prefix(2048, 30, SquaredL2Prefix{30});
  Indices idx(512);
  REQUIRE(
      prefix
          .sample(PointsView<Scalar>(wide.data.data(), 2048, 60, 60), 512, Span<std::int64_t>(idx))
          .ok());
  CHECK(idx == dgl_fps(wide, 512));
}

TEST_CASE_TEMPLATE("fps native: sample() allocates nothing on any path", Scalar, float, double) {
  const Cloud<Scalar> c3 = fps_test::clustered<Scalar>(20000, 3, 3u);
  const Cloud<Scalar> c30 = fps_test::zero_masked<Scalar>(2048, 30, 4u, 0.3, 60);
  FarthestPointSampler<Scalar> fps(20000, 30);
  FarthestPointSampler<Scalar, CosineDistance> cosine(2048, 30);
  Indices idx(600);
  std::vector<Scalar> radii(600), dist(20000);
  std::vector<std::uint8_t> mask(20000, 0);
  mask[3] = 1;
  const std::vector<std::int64_t> seeds = {1, 2};
  FpsOutputs<Scalar> out;
  out.radii = Span<Scalar>(radii.data(), radii.size());
  out.distances = Span<Scalar>(dist.data(), dist.size());
  adapt3r::ThreadPool pool(2);

  {  // the counter sees allocations, so a silent pass below means none happened
    const long start = adapt3r::test::allocation_count();
    std::vector<int> probe(10);
    CHECK(adapt3r::test::allocation_count() > start);
    (void)probe;
  }
  const long before = adapt3r::test::allocation_count();
  Eigen::internal::set_is_malloc_allowed(false);
  bool all_ok = true;
  for (FpsPath path : {FpsPath::brute_force, FpsPath::pruned, FpsPath::generic}) {
    FpsOptions o;
    o.path = path;
    o.exclude = Span<const std::uint8_t>(mask.data(), mask.size());
    o.seeds = Span<const std::int64_t>(seeds.data(), seeds.size());
    o.non_finite = NonFinite::exclude;
    all_ok &= fps.sample(PointsView<Scalar>(c3.data.data(), c3.n, 3, 3), 600,
                         Span<std::int64_t>(idx), o, out)
                  .ok();
  }
  all_ok &=
      fps.sample(PointsView<Scalar>(c30.data.data(), 2048, 30, 60), 512, Span<std::int64_t>(idx))
          .ok();
  all_ok &= fps.sample(PointsView<Scalar>(c30.data.data(), 2048, 30, 60), 512,
                       Span<std::int64_t>(idx), {}, {}, &pool)
                .ok();
  all_ok &=
      cosine.sample(PointsView<Scalar>(c30.data.data(), 2048, 30, 60), 64, Span<std::int64_t>(idx))
          .ok();
  Eigen::internal::set_is_malloc_allowed(true);
  const long after = adapt3r::test::allocation_count();
  CHECK(all_ok);
  CHECK(after == before);
}
