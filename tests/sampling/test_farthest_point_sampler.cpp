// SPDX-License-Identifier: MIT
// Farthest point sampling: exact index equality with an independent DGL oracle, every option.
#include <doctest/doctest.h>

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/sampling/farthest_point_sampler.hpp"
#include "adapt3r/sampling/fps_batch.hpp"
#include "fps_oracle.hpp"
#include "support/reduced.hpp"

using adapt3r::Span;
using adapt3r::Status;
using namespace adapt3r::sampling;
using fps_test::Cloud;
using fps_test::dgl_fps;
using fps_test::Dist;

namespace {

using Indices = std::vector<std::int64_t>;

template <class Scalar>
PointsView<Scalar> view(const Cloud<Scalar>& c) {
  return PointsView<Scalar>(c.data.data(), c.n, c.dims, c.stride);
}

// Runs FPS on a fresh sampler. By default the pruned path gets 16-32-point buckets, so that the
// small clouds of these tests still span many buckets; small_buckets = false keeps the options'.
// With LookAhead::automatic it also runs `always` and `never` and checks that the brute-force
// look-ahead changes nothing: these clouds are mostly too small for automatic to use it.
template <class Scalar, class Metric = SquaredL2>
Indices run(const Cloud<Scalar>& c, std::ptrdiff_t count, FpsOptions o = {},
            FpsResult* result = nullptr, Metric metric = {}, bool small_buckets = true) {
  if (small_buckets) {
    o.bucket_target = 16;
    o.bucket_max = 32;
  }
  FarthestPointSampler<Scalar, Metric> fps(c.n, c.dims, metric);
  const auto once = [&](const FpsOptions& opts, FpsResult& r) {
    Indices idx(static_cast<std::size_t>(count), -7);
    r = fps.sample(view(c), count, Span<std::int64_t>(idx), opts);
    REQUIRE(r.ok());
    return idx;
  };
  FpsResult r;
  const Indices idx = once(o, r);
  if (o.look_ahead == LookAhead::automatic) {
    for (LookAhead la : {LookAhead::always, LookAhead::never}) {
      CAPTURE(static_cast<int>(la));
      FpsOptions other = o;
      other.look_ahead = la;
      FpsResult r2;
      CHECK(once(other, r2) == idx);
      CHECK(r2.distinct_found == r.distinct_found);
      CHECK(r2.written == r.written);
      CHECK(r2.path == r.path);
    }
  }
  if (result != nullptr) *result = r;
  return idx;
}

constexpr FpsPath kSeparablePaths[] = {FpsPath::brute_force, FpsPath::generic};

}  // namespace

TEST_CASE("fps: a hand-checked 1-D cloud follows DGL's CPU rules step by step") {
  // x = 0, 4, 10, 4, 7. From 0: dist = 0,16,100,16,49 -> 2. With 10: dist = 0,16,0,16,9 ->
  // tie between 1 and 3, lowest wins -> 1. With 4: dist = 0,0,0,0,9 -> 4. Then all zero ->
  // index 0, repeated.
  Cloud<float> c = fps_test::make_cloud<float>(5, 1);
  c.data = {0.f, 4.f, 10.f, 4.f, 7.f};
  for (FpsPath path : kSeparablePaths) {
    CAPTURE(static_cast<int>(path));
    FpsOptions o;
    o.path = path;
    FpsResult r;
    CHECK(run(c, 7, o, &r) == Indices{0, 2, 1, 4, 0, 0, 0});
    CHECK(r.distinct_found == 4);
    CHECK(r.written == 7);
    o.tie_rule = TieRule::highest_index;
    CHECK(run(c, 6, o) == Indices{0, 2, 3, 4, 4, 4});
    FpsOptions pruned = o;
    pruned.path = FpsPath::pruned;
    CHECK(run(c, 6, pruned) == Indices{0, 2, 3, 4, 4, 4});
    pruned.tie_rule = TieRule::lowest_index;
    CHECK(run(c, 7, pruned) == Indices{0, 2, 1, 4, 0, 0, 0});
    o.tie_rule = TieRule::cuda_blocks;
    o.cuda_threads = 2;  // residues of 1 and 3 are both 1: the smaller index wins
    CHECK(run(c, 4, o) == Indices{0, 2, 1, 4});
    o.cuda_threads = 3;  // residue 3 % 3 = 0 beats 1 % 3 = 1
    CHECK(run(c, 4, o) == Indices{0, 2, 3, 4});
  }
}

TEST_CASE_TEMPLATE("fps: brute force and generic paths equal the DGL oracle on random clouds",
                   Scalar, float, double) {
  for (std::ptrdiff_t dims : {1, 2, 3, 7, 30}) {
    for (std::uint32_t seed : {1u, 2u}) {
      CAPTURE(dims);
      CAPTURE(seed);
      const Cloud<Scalar> c = fps_test::uniform<Scalar>(517, dims, seed);
      const Indices expected = dgl_fps(c, 130);
      for (FpsPath path : kSeparablePaths) {
        FpsOptions o;
        o.path = path;
        CHECK(run(c, 130, o) == expected);
      }
      CHECK(run(c, 130) == expected);
    }
  }
}

TEST_CASE_TEMPLATE(
    "fps: a sampler carved from a caller's block uses workspace_size bytes and "
    "equals the owning one, on every path",
    Scalar, float, double) {
  for (std::ptrdiff_t dims : {3, 30}) {
    CAPTURE(dims);
    const Cloud<Scalar> c = fps_test::clustered<Scalar>(2600, dims, 5);
    const std::size_t need = FarthestPointSampler<Scalar>::workspace_size(2600, dims).bytes();
    auto block = adapt3r::Workspace::create(need + 4096);
    REQUIRE(block.ok());
    std::fill(block.value().memory().begin(), block.value().memory().end(), std::byte{0x5A});
    adapt3r::BufferLayout layout(block.value().memory());
    FarthestPointSampler<Scalar> carved(2600, dims, layout);
    CHECK(layout.size_bytes() == need);
    FarthestPointSampler<Scalar> owned(2600, dims);
    CHECK(owned.max_points() == 2600);
    for (FpsPath path : {FpsPath::brute_force, FpsPath::pruned, FpsPath::generic}) {
      if (path == FpsPath::pruned && dims > FarthestPointSampler<Scalar>::kPrunedMaxDims) continue;
      FpsOptions o;
      o.path = path;
      Indices a(300), b(300);
      REQUIRE(carved.sample(view(c), 300, Span<std::int64_t>(a.data(), a.size()), o).ok());
      REQUIRE(owned.sample(view(c), 300, Span<std::int64_t>(b.data(), b.size()), o).ok());
      CHECK(a == b);
      CHECK(a == dgl_fps(c, 300));
    }
  }
}

TEST_CASE_TEMPLATE("fps: exact ties on lattices are broken like DGL's CPU and CUDA kernels", Scalar,
                   float, double) {
  const Cloud<Scalar> lattice = fps_test::int_lattice<Scalar>(700, 3, 5u, 3);
  const Cloud<Scalar> half = fps_test::fp16_lattice<Scalar>(1500, 3, 6u);
  for (const Cloud<Scalar>* c : {&lattice, &half}) {
    const Indices lowest = dgl_fps(*c, 300);
    const Indices cuda = dgl_fps(*c, 300, 0, Dist::sq_l2, 1024);
    const Indices cuda_small = dgl_fps(*c, 300, 0, Dist::sq_l2, 64);
    for (FpsPath path :
         {FpsPath::automatic, FpsPath::brute_force, FpsPath::pruned, FpsPath::generic}) {
      CAPTURE(static_cast<int>(path));
      FpsOptions o;
      o.path = path;
      CHECK(run(*c, 300, o) == lowest);
      if (path == FpsPath::pruned) continue;  // the CUDA rule is not served by the pruned path
      o.tie_rule = TieRule::cuda_blocks;
      CHECK(run(*c, 300, o) == cuda);
      o.cuda_threads = 64;
      CHECK(run(*c, 300, o) == cuda_small);
    }
  }
  // The lattice has 343 distinct points: the sampler must run out and then repeat index 0.
  FpsResult r;
  const Indices got = run(lattice, 400, {}, &r);
  CHECK(r.distinct_found <= 343);
  CHECK(got == dgl_fps(lattice, 400));
  CHECK(got.back() == 0);
}

TEST_CASE_TEMPLATE("fps: the first 30 of 60 feature columns, as the reference's feat mode", Scalar,
                   float, double) {
  // [N, 60] row-major with zeroed (cropped) rows: the oracle sees only the first 30 columns.
  Cloud<Scalar> feat = fps_test::zero_masked<Scalar>(2048, 30, 11u, 0.4, 60);
  const Indices expected = dgl_fps(feat, 512);
  Cloud<Scalar> copy = feat;
  copy.dims = 60;
  FarthestPointSampler<Scalar, SquaredL2Prefix> prefix(2048, 30, SquaredL2Prefix{30});
  Indices idx(512);
  FpsResult r = prefix.sample(PointsView<Scalar>(copy.data.data(), 2048, 60, 60), 512,
                              Span<std::int64_t>(idx));
  REQUIRE(r.ok());
  CHECK(r.path == FpsPath::brute_force);
  CHECK(idx == expected);

  // The same through a strided view of 30 columns, and through an Eigen block.
  CHECK(run(feat, 512) == expected);
  using RowMajor = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const Eigen::Map<const RowMajor> m(copy.data.data(), 2048, 60);
  FarthestPointSampler<Scalar> fps(2048, 30);
  Indices idx2(512);
  REQUIRE(fps.sample(m.leftCols(30), 512, Span<std::int64_t>(idx2)).ok());
  CHECK(idx2 == expected);

  // Masked rows are all one point: at most one of them is picked after the start (index 0).
  std::ptrdiff_t zeros = 0;
  for (std::int64_t i : expected) {
    bool zero = true;
    for (std::ptrdiff_t k = 0; k < 30; ++k) zero = zero && feat.at(i, k) == Scalar(0);
    zeros += zero ? 1 : 0;
  }
  CHECK(zeros == 1);
}

TEST_CASE_TEMPLATE("fps: column-major and strided storage give the same indices", Scalar, float,
                   double) {
  const Cloud<Scalar> c = fps_test::uniform<Scalar>(300, 3, 21u);
  const Indices expected = dgl_fps(c, 64);
  Eigen::Matrix<Scalar, Eigen::Dynamic, 3> col_major(300, 3);
  for (std::ptrdiff_t i = 0; i < 300; ++i) {
    for (std::ptrdiff_t k = 0; k < 3; ++k) col_major(i, k) = c.at(i, k);
  }
  FarthestPointSampler<Scalar> fps(300, 3);
  Indices idx(64);
  REQUIRE(fps.sample(col_major, 64, Span<std::int64_t>(idx)).ok());
  CHECK(idx == expected);
  // Every other row of a [600, 3] buffer.
  std::vector<Scalar> sparse(600 * 3, Scalar(99));
  for (std::ptrdiff_t i = 0; i < 300; ++i) {
    for (std::ptrdiff_t k = 0; k < 3; ++k)
      sparse[static_cast<std::size_t>(2 * i * 3 + k)] = c.at(i, k);
  }
  REQUIRE(
      fps.sample(PointsView<Scalar>(sparse.data(), 300, 3, 6), 64, Span<std::int64_t>(idx)).ok());
  CHECK(idx == expected);
}

TEST_CASE_TEMPLATE("fps: degenerate clouds (duplicates, all equal, collinear, tiny) match DGL",
                   Scalar, float, double) {
  std::vector<Cloud<Scalar>> clouds;
  {
    Cloud<Scalar> all_equal = fps_test::make_cloud<Scalar>(50, 3);
    for (auto& v : all_equal.data) v = Scalar(0.5);
    clouds.push_back(all_equal);
  }
  {
    Cloud<Scalar> dup = fps_test::uniform<Scalar>(40, 3, 3u);
    Cloud<Scalar> twice = fps_test::make_cloud<Scalar>(120, 3);
    for (std::ptrdiff_t i = 0; i < 120; ++i) {
      for (std::ptrdiff_t k = 0; k < 3; ++k) twice.at(i, k) = dup.at((i * 7) % 40, k);
    }
    clouds.push_back(twice);
  }
  {
    Cloud<Scalar> line = fps_test::make_cloud<Scalar>(90, 3);
    for (std::ptrdiff_t i = 0; i < 90; ++i) {
      const Scalar t = Scalar((i * 37) % 90) / Scalar(8);
      line.at(i, 0) = t;
      line.at(i, 1) = Scalar(2) * t;
      line.at(i, 2) = Scalar(-1) * t;
    }
    clouds.push_back(line);
  }
  clouds.push_back(fps_test::uniform<Scalar>(1, 3, 4u));
  clouds.push_back(fps_test::uniform<Scalar>(2, 3, 4u));
  for (std::size_t ci = 0; ci < clouds.size(); ++ci) {
    const Cloud<Scalar>& c = clouds[ci];
    for (std::ptrdiff_t count : {std::ptrdiff_t(1), c.n, c.n + 5, 3 * c.n}) {
      CAPTURE(ci);
      CAPTURE(count);
      const Indices expected = dgl_fps(c, count);
      for (FpsPath path : {FpsPath::brute_force, FpsPath::pruned, FpsPath::generic}) {
        FpsOptions o;
        o.path = path;
        CHECK(run(c, count, o) == expected);
      }
    }
  }
  // All equal: only the start is distinct; count == N on distinct points: all of them, once.
  FpsResult r;
  (void)run(clouds[0], 10, {}, &r);
  CHECK(r.distinct_found == 1);
  const Cloud<Scalar> distinct = fps_test::uniform<Scalar>(33, 3, 8u);
  Indices all = run(distinct, 33, {}, &r);
  CHECK(r.distinct_found == 33);
  std::sort(all.begin(), all.end());
  for (std::int64_t i = 0; i < 33; ++i) CHECK(all[static_cast<std::size_t>(i)] == i);
}

TEST_CASE_TEMPLATE("fps: N = 0 and count = 0 are reported, not crashed on", Scalar, float, double) {
  FarthestPointSampler<Scalar> fps(10, 3);
  Indices idx(4, 5);
  FpsResult r = fps.sample(PointsView<Scalar>(nullptr, 0, 3, 3), 4, Span<std::int64_t>(idx));
  CHECK(r.status == Status::too_few_points);
  CHECK(idx == Indices{-1, -1, -1, -1});
  const std::vector<Scalar> one = {Scalar(1), Scalar(2), Scalar(3)};
  r = fps.sample(PointsView<Scalar>(one.data(), 1, 3, 3), 0, Span<std::int64_t>(idx));
  CHECK(r.ok());
  CHECK(r.written == 0);
}

TEST_CASE_TEMPLATE("fps: bad arguments return invalid_argument and pad the output", Scalar, float,
                   double) {
  const Cloud<Scalar> c = fps_test::uniform<Scalar>(20, 3, 1u);
  FarthestPointSampler<Scalar> fps(20, 3);
  Indices idx(8, 5);
  const auto check_invalid = [&](const PointsView<Scalar>& v, std::ptrdiff_t count,
                                 const FpsOptions& o) {
    std::fill(idx.begin(), idx.end(), 5);
    const FpsResult r = fps.sample(v, count, Span<std::int64_t>(idx), o);
    CHECK(r.status == Status::invalid_argument);
    for (std::ptrdiff_t i = 0; i < std::min<std::ptrdiff_t>(count, 8); ++i)
      CHECK(idx[static_cast<std::size_t>(i)] == o.pad_value);
  };
  FpsOptions o;
  check_invalid(view(c), 9, o);  // output too small
  o.start_index = 20;
  check_invalid(view(c), 4, o);  // start out of range
  o = {};
  const Cloud<Scalar> big = fps_test::uniform<Scalar>(21, 3, 1u);
  check_invalid(view(big), 4, o);  // beyond the workspace
  const Cloud<Scalar> wide = fps_test::uniform<Scalar>(20, 4, 1u);
  o.path = FpsPath::brute_force;
  check_invalid(view(wide), 4, o);  // more columns than max_dims
  o = {};
  std::vector<std::uint8_t> mask(19, 0);
  o.exclude = Span<const std::uint8_t>(mask.data(), mask.size());
  check_invalid(view(c), 4, o);  // mask of the wrong size
  std::vector<std::uint8_t> mask0(20, 0);
  mask0[0] = 1;
  o.exclude = Span<const std::uint8_t>(mask0.data(), mask0.size());
  check_invalid(view(c), 4, o);  // the start is excluded
  o = {};
  const std::vector<std::int64_t> seeds = {1, 2, 3};
  o.seeds = Span<const std::int64_t>(seeds.data(), seeds.size());
  o.pad_value = -3;
  check_invalid(view(c), 2, o);  // more seeds than samples
  o.path = FpsPath::pruned;
  o.tie_rule = TieRule::cuda_blocks;
  check_invalid(view(c), 4, o);  // the pruned path cannot serve the CUDA tie rule
}

TEST_CASE_TEMPLATE("fps: NaN rows are never picked, excluded or rejected on request", Scalar, float,
                   double) {
  Cloud<Scalar> c = fps_test::uniform<Scalar>(200, 3, 9u);
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  for (std::ptrdiff_t i : {5, 17, 150}) c.at(i, 1) = nan;
  const Indices expected = dgl_fps(c, 199);  // DGL: NaN distances never win
  for (FpsPath path :
       {FpsPath::automatic, FpsPath::brute_force, FpsPath::pruned, FpsPath::generic}) {
    FpsOptions o;
    o.path = path;
    FpsResult r;
    const Indices got = run(c, 199, o, &r);
    CHECK(got == expected);
    CHECK(r.distinct_found == 197);
    for (std::int64_t i : got) CHECK((i != 5 && i != 17 && i != 150));
    o.non_finite = NonFinite::exclude;
    CHECK(run(c, 199, o) == expected);
  }
  // A NaN start makes every distance NaN: DGL's argmax then falls back to index 0.
  for (FpsPath path : {FpsPath::brute_force, FpsPath::pruned, FpsPath::generic}) {
    FpsOptions o;
    o.path = path;
    o.start_index = 17;
    FpsResult r;
    CHECK(run(c, 6, o, &r) == dgl_fps(c, 6, 17));
    CHECK(run(c, 6, o, &r) == Indices{17, 0, 0, 0, 0, 0});
    CHECK(r.distinct_found == 1);
  }
  FarthestPointSampler<Scalar> fps(200, 3);
  Indices idx(10);
  FpsOptions o;
  o.non_finite = NonFinite::reject;
  const FpsResult r = fps.sample(view(c), 10, Span<std::int64_t>(idx), o);
  CHECK(r.status == Status::non_finite_input);
  CHECK(idx == Indices(10, -1));
  // An infinite coordinate: DGL arithmetic picks it first; exclude drops it.
  Cloud<Scalar> inf_cloud = fps_test::uniform<Scalar>(50, 3, 10u);
  inf_cloud.at(7, 0) = std::numeric_limits<Scalar>::infinity();
  CHECK(run(inf_cloud, 20) == dgl_fps(inf_cloud, 20));
  CHECK(run(inf_cloud, 20)[1] == 7);
  o.non_finite = NonFinite::exclude;
  const Indices no_inf = run(inf_cloud, 20, o);
  for (std::int64_t i : no_inf) CHECK(i != 7);
}

TEST_CASE_TEMPLATE(
    "fps: the pruned path equals brute force on uniform, clustered and planar clouds", Scalar,
    float, double) {
  // Reduced (cross builds under qemu): a quarter of the points, still hundreds of buckets.
  const std::ptrdiff_t n = adapt3r::test::kReduced ? 5000 : 20000;
  const std::ptrdiff_t n_low = adapt3r::test::kReduced ? 3000 : 9000;
  const Cloud<Scalar> clouds[] = {
      fps_test::uniform<Scalar>(n, 3, 31u),     fps_test::clustered<Scalar>(n, 3, 32u),
      fps_test::planar<Scalar>(n, 33u),         fps_test::fp16_lattice<Scalar>(n, 3, 34u),
      fps_test::uniform<Scalar>(n_low, 2, 35u), fps_test::clustered<Scalar>(n_low, 4, 36u)};
  for (const Cloud<Scalar>& c : clouds) {
    CAPTURE(c.dims);
    FpsOptions brute, pruned;
    brute.path = FpsPath::brute_force;
    pruned.path = FpsPath::pruned;
    FpsResult rb, rp;
    const Indices b = run(c, 700, brute, &rb);
    const Indices p = run(c, 700, pruned, &rp);  // 16-32-point buckets
    CHECK(rp.path == FpsPath::pruned);
    CHECK(b == p);
    CHECK(run(c, 700, pruned, nullptr, SquaredL2{}, /*small_buckets=*/false) == b);  // defaults
    brute.tie_rule = pruned.tie_rule = TieRule::highest_index;
    CHECK(run(c, 300, brute) == run(c, 300, pruned));
  }
  // And against the oracle itself on one cloud.
  FpsOptions pruned_only;
  pruned_only.path = FpsPath::pruned;
  CHECK(run(clouds[1], 200, pruned_only) == dgl_fps(clouds[1], 200));
}

TEST_CASE_TEMPLATE("fps: L1 and cosine metrics equal their oracles", Scalar, float, double) {
  const Cloud<Scalar> c = fps_test::uniform<Scalar>(400, 5, 41u);
  for (FpsPath path : {FpsPath::automatic, FpsPath::brute_force, FpsPath::generic}) {
    FpsOptions o;
    o.path = path;
    CHECK(run<Scalar, L1>(c, 100, o) == dgl_fps(c, 100, 0, Dist::l1));
  }
  FpsOptions o3;
  o3.path = FpsPath::pruned;
  const Cloud<Scalar> c3 = fps_test::clustered<Scalar>(10000, 3, 42u);
  CHECK(run<Scalar, L1>(c3, 200, o3) == dgl_fps(c3, 200, 0, Dist::l1));
  FpsResult r;
  CHECK(run<Scalar, CosineDistance>(c, 60, {}, &r) == dgl_fps(c, 60, 0, Dist::cosine));
  CHECK(r.path == FpsPath::generic);
  // Cosine on parallel rows: distance 0, so the sampler runs out after one direction per ray.
  Cloud<Scalar> rays = fps_test::make_cloud<Scalar>(6, 2);
  rays.data = {Scalar(1), Scalar(0), Scalar(2),  Scalar(0), Scalar(0), Scalar(3),
               Scalar(0), Scalar(1), Scalar(-1), Scalar(0), Scalar(5), Scalar(0)};
  CHECK(run<Scalar, CosineDistance>(rays, 5, {}, &r) == Indices{0, 4, 2, 0, 0});
  CHECK(r.distinct_found == 3);
}

TEST_CASE_TEMPLATE("fps: the fused multiply-add metric follows its fma oracle", Scalar, float,
                   double) {
  const Cloud<Scalar> c = fps_test::fp16_lattice<Scalar>(1024, 3, 51u);
  CHECK(run<Scalar, SquaredL2Fused>(c, 200) == dgl_fps(c, 200, 0, Dist::sq_l2_fma));
}

namespace {
// A user functor: squared L2 over the last two of three columns, generic (not separable).
struct YZOnly {
  template <class Scalar>
  Scalar operator()(RowView<Scalar> a, RowView<Scalar> b) const noexcept {
    const Scalar dy = a[1] - b[1], dz = a[2] - b[2];
    volatile Scalar y2 = dy * dy;
    volatile Scalar z2 = dz * dz;
    return Scalar(0) + y2 + z2;
  }
};
}  // namespace

TEST_CASE_TEMPLATE("fps: a user metric functor runs on the generic path", Scalar, float, double) {
  const Cloud<Scalar> c = fps_test::uniform<Scalar>(300, 3, 61u);
  Cloud<Scalar> yz = fps_test::make_cloud<Scalar>(300, 2);
  for (std::ptrdiff_t i = 0; i < 300; ++i) {
    yz.at(i, 0) = c.at(i, 1);
    yz.at(i, 1) = c.at(i, 2);
  }
  FpsResult r;
  CHECK(run<Scalar, YZOnly>(c, 80, {}, &r) == dgl_fps(yz, 80));
  CHECK(r.path == FpsPath::generic);
}

TEST_CASE_TEMPLATE("fps: start index, seed sets and exclusion masks", Scalar, float, double) {
  const Cloud<Scalar> c = fps_test::uniform<Scalar>(500, 3, 71u);
  FpsOptions o;
  o.start_index = 123;
  CHECK(run(c, 50, o) == dgl_fps(c, 50, 123));

  // Seeds {7, 300, 42}: output starts with them; then FPS from their joint distance field. The
  // oracle: DGL from 7, forced to take 300 and 42 next, i.e. the distance field of all three.
  const std::vector<std::int64_t> seeds = {7, 300, 42};
  o = {};
  o.seeds = Span<const std::int64_t>(seeds.data(), seeds.size());
  for (FpsPath path : {FpsPath::brute_force, FpsPath::pruned, FpsPath::generic}) {
    o.path = path;
    const Indices got = run(c, 40, o);
    CHECK(Indices(got.begin(), got.begin() + 3) == seeds);
    // Independent check: every later sample is the argmax of the min distance to all before it.
    for (std::size_t i = 3; i < got.size(); ++i) {
      Scalar best = Scalar(-1);
      std::int64_t best_j = -1;
      for (std::ptrdiff_t j = 0; j < c.n; ++j) {
        Scalar d = std::numeric_limits<Scalar>::infinity();
        for (std::size_t q = 0; q < i; ++q)
          d = std::min(d, fps_test::distance(c, j, got[q], Dist::sq_l2));
        if (d > best) {
          best = d;
          best_j = j;
        }
      }
      CHECK(got[i] == best_j);
    }
  }

  // Excluded points are never selected; the rest is FPS on the remaining points.
  std::vector<std::uint8_t> mask(500, 0);
  Cloud<Scalar> kept = fps_test::make_cloud<Scalar>(0, 3);
  std::vector<std::int64_t> kept_index;
  for (std::ptrdiff_t i = 0; i < 500; ++i) {
    mask[static_cast<std::size_t>(i)] = (i % 3 == 1) ? 1 : 0;
    if (mask[static_cast<std::size_t>(i)] == 0) {
      for (std::ptrdiff_t k = 0; k < 3; ++k) kept.data.push_back(c.at(i, k));
      kept_index.push_back(i);
      ++kept.n;
    }
  }
  const Indices on_kept = dgl_fps(kept, 120);
  Indices expected;
  for (std::int64_t i : on_kept) expected.push_back(kept_index[static_cast<std::size_t>(i)]);
  o = {};
  o.exclude = Span<const std::uint8_t>(mask.data(), mask.size());
  for (FpsPath path : {FpsPath::brute_force, FpsPath::pruned, FpsPath::generic}) {
    o.path = path;
    CHECK(run(c, 120, o) == expected);
  }
}

TEST_CASE_TEMPLATE("fps: exhaustion repeats, pads or stops, and reports distinct_found", Scalar,
                   float, double) {
  // 5 distinct points, each 4 times; start at index 2 (a copy of point 2).
  Cloud<Scalar> c = fps_test::make_cloud<Scalar>(20, 2);
  const Cloud<Scalar> base = fps_test::uniform<Scalar>(5, 2, 81u);
  for (std::ptrdiff_t i = 0; i < 20; ++i) {
    for (std::ptrdiff_t k = 0; k < 2; ++k) c.at(i, k) = base.at(i % 5, k);
  }
  for (FpsPath path : {FpsPath::brute_force, FpsPath::pruned, FpsPath::generic}) {
    FpsOptions o;
    o.path = path;
    o.start_index = 2;
    FpsResult r;
    const Indices repeat = run(c, 9, o, &r);
    CHECK(repeat == dgl_fps(c, 9, 2));
    CHECK(r.distinct_found == 5);
    CHECK(repeat[5] == 0);  // DGL: the lowest index at distance 0
    o.on_exhausted = Exhaustion::pad;
    o.pad_value = -1;
    const Indices pad = run(c, 9, o, &r);
    CHECK(Indices(pad.begin(), pad.begin() + 5) == Indices(repeat.begin(), repeat.begin() + 5));
    CHECK(Indices(pad.begin() + 5, pad.end()) == Indices(4, -1));
    o.on_exhausted = Exhaustion::stop;
    const Indices stop = run(c, 9, o, &r);
    CHECK(r.written == 5);
    CHECK(r.distinct_found == 5);
    CHECK(Indices(stop.begin() + 5, stop.end()) == Indices(4, -7));  // untouched
  }
}

TEST_CASE_TEMPLATE("fps: radii and the final distance field", Scalar, float, double) {
  const Cloud<Scalar> c = fps_test::clustered<Scalar>(12000, 3, 91u);
  std::vector<std::uint8_t> mask(12000, 0);
  mask[11] = mask[500] = 1;
  for (int variant = 0; variant < 4; ++variant) {
    const FpsPath path = variant == 2   ? FpsPath::pruned
                         : variant == 3 ? FpsPath::generic
                                        : FpsPath::brute_force;
    CAPTURE(variant);
    FarthestPointSampler<Scalar> fps(12000, 3);
    Indices idx(64);
    std::vector<Scalar> radii(64), dist(12000);
    FpsOptions o;
    o.path = path;
    o.look_ahead = variant == 0 ? LookAhead::never : LookAhead::always;
    o.exclude = Span<const std::uint8_t>(mask.data(), mask.size());
    FpsOutputs<Scalar> out;
    out.radii = Span<Scalar>(radii.data(), radii.size());
    out.distances = Span<Scalar>(dist.data(), dist.size());
    REQUIRE(fps.sample(view(c), 64, Span<std::int64_t>(idx), o, out).ok());
    CHECK(std::isinf(radii[0]));
    for (std::ptrdiff_t j = 0; j < c.n; ++j) {
      if (mask[static_cast<std::size_t>(j)] != 0) {
        CHECK(dist[static_cast<std::size_t>(j)] == Scalar(-1));
        continue;
      }
      Scalar d = std::numeric_limits<Scalar>::infinity();
      for (std::int64_t s : idx) d = std::min(d, fps_test::distance(c, j, s, Dist::sq_l2));
      CHECK(dist[static_cast<std::size_t>(j)] == d);
    }
    for (std::size_t i = 1; i < idx.size(); ++i) {
      Scalar d = std::numeric_limits<Scalar>::infinity();
      for (std::size_t q = 0; q < i; ++q)
        d = std::min(d, fps_test::distance(c, idx[i], idx[q], Dist::sq_l2));
      CHECK(radii[i] == d);
      CHECK(radii[i] <= radii[i - 1]);  // FPS radii never grow
    }
  }
}

TEST_CASE("fps batch: several clouds on a thread pool equal one-by-one sampling") {
  std::vector<Cloud<float>> clouds;
  std::vector<PointsView<float>> views;
  for (std::uint32_t seed = 0; seed < 5; ++seed)
    clouds.push_back(fps_test::uniform<float>(600 + 50 * seed, 3, 100u + seed));
  for (const auto& c : clouds) views.push_back(view(c));
  std::vector<FarthestPointSampler<float>> samplers;
  for (int t = 0; t < 2; ++t) samplers.emplace_back(1000, 3);
  const Span<const PointsView<float>> cloud_span(views.data(), views.size());
  const Span<FarthestPointSampler<float>> sampler_span(samplers.data(), samplers.size());

  std::vector<std::int64_t> inline_idx(5 * 64), pooled_idx(5 * 64);
  std::vector<FpsResult> inline_res(5), pooled_res(5);
  CHECK(sample_batch(sampler_span, cloud_span, 64, Span<std::int64_t>(inline_idx),
                     Span<FpsResult>(inline_res)) == Status::ok);
  adapt3r::ThreadPool pool(2);
  CHECK(sample_batch(sampler_span, cloud_span, 64, Span<std::int64_t>(pooled_idx),
                     Span<FpsResult>(pooled_res), FpsOptions{}, pool) == Status::ok);
  CHECK(inline_idx == pooled_idx);
  for (std::size_t c = 0; c < 5; ++c) {
    const Indices expected = dgl_fps(clouds[c], 64);
    CHECK(Indices(inline_idx.begin() + static_cast<std::ptrdiff_t>(c * 64),
                  inline_idx.begin() + static_cast<std::ptrdiff_t>((c + 1) * 64)) == expected);
    CHECK(pooled_res[c].distinct_found == 64);
  }
  CHECK(sample_batch(Span<FarthestPointSampler<float>>(), cloud_span, 64,
                     Span<std::int64_t>(inline_idx),
                     Span<FpsResult>(inline_res)) == Status::invalid_argument);
}

TEST_CASE_TEMPLATE(
    "fps: one cloud split over a thread pool returns the one-thread indices, radii and "
    "distances",
    Scalar, float, double) {
  using Sampler = FarthestPointSampler<Scalar>;
  adapt3r::ThreadPool pool2(2), pool3(3);
  struct Case {
    const char* name;
    Cloud<Scalar> cloud;
  };
  // Sizes straddle whole blocks, dimensions cover the 4- and 8-vector blocks and D = 3; the
  // lattice has many exactly tied distances and a repeat tail (only 3^4 distinct points).
  std::vector<Case> cases;
  cases.push_back({"uniform 2048 x 30", fps_test::uniform<Scalar>(2048, 30, 7u)});
  cases.push_back({"clustered 3001 x 8", fps_test::clustered<Scalar>(3001, 8, 8u)});
  cases.push_back({"uniform 6000 x 3", fps_test::uniform<Scalar>(6000, 3, 9u)});
  cases.push_back({"lattice 4100 x 4", fps_test::int_lattice<Scalar>(4100, 4, 10u, 1)});
  for (const Case& k : cases) {
    const Cloud<Scalar>& c = k.cloud;
    CAPTURE(k.name);
    REQUIRE(c.n * c.dims >= Sampler::kParallelMinWork);
    std::vector<std::uint8_t> mask(static_cast<std::size_t>(c.n), 0);
    mask[5] = mask[static_cast<std::size_t>(c.n / 2)] = mask[static_cast<std::size_t>(c.n - 1)] = 1;
    const std::int64_t seeds[] = {3, static_cast<std::int64_t>(c.n - 7)};
    for (int variant = 0; variant < 4; ++variant) {
      CAPTURE(variant);
      FpsOptions o;
      o.path = FpsPath::brute_force;
      if (variant == 1) o.tie_rule = TieRule::highest_index;
      if (variant == 2) o.exclude = Span<const std::uint8_t>(mask.data(), mask.size());
      if (variant == 3) o.seeds = Span<const std::int64_t>(seeds, 2);
      const std::ptrdiff_t count = 600;
      Sampler fps(c.n, c.dims);
      // The reference: one thread, one sample per pass. Then the look-ahead on one, two and
      // three threads, and two threads without it.
      const std::size_t N = static_cast<std::size_t>(c.n);
      Indices one(count);
      std::vector<Scalar> radii1(count), dist1(N);
      FpsOptions plain = o;
      plain.look_ahead = LookAhead::never;
      const FpsResult r1 = fps.sample(view(c), count, Span<std::int64_t>(one), plain,
                                      {Span<Scalar>(radii1), Span<Scalar>(dist1)});
      REQUIRE(r1.ok());
      CHECK(r1.threads == 1);
      struct Run {
        adapt3r::ThreadPool* pool;
        LookAhead look_ahead;
        int threads;
      };
      for (const Run& run : {Run{nullptr, LookAhead::always, 1}, Run{&pool2, LookAhead::always, 2},
                             Run{&pool3, LookAhead::always, 3}, Run{&pool2, LookAhead::never, 2}}) {
        CAPTURE(run.threads);
        CAPTURE(static_cast<int>(run.look_ahead));
        FpsOptions oo = o;
        oo.look_ahead = run.look_ahead;
        Indices idx(count);
        std::vector<Scalar> radii(count), dist(N);
        const FpsResult r = fps.sample(view(c), count, Span<std::int64_t>(idx), oo,
                                       {Span<Scalar>(radii), Span<Scalar>(dist)}, run.pool);
        REQUIRE(r.ok());
        CHECK(r.threads == run.threads);
        CHECK(idx == one);
        CHECK(r.distinct_found == r1.distinct_found);
        CHECK(radii == radii1);
        CHECK(dist == dist1);
      }
      if (variant == 0) CHECK(one == dgl_fps(c, count));
    }
  }
}

TEST_CASE_TEMPLATE("fps: the look-ahead's guesses save passes, on one thread and two", Scalar,
                   float, double) {
  // The encoder's feat-mode size. One pass per applied sample without look-ahead: the start and
  // the 510 samples before the last (the last sample is only applied for the distance field).
  const Cloud<Scalar> c = fps_test::uniform<Scalar>(2048, 30, 21u);
  FarthestPointSampler<Scalar> fps(2048, 30);
  adapt3r::ThreadPool pool(2);
  Indices plain_idx(512), idx(512);
  FpsOptions never;
  never.look_ahead = LookAhead::never;
  const FpsResult plain = fps.sample(view(c), 512, Span<std::int64_t>(plain_idx), never);
  REQUIRE(plain.ok());
  CHECK(plain.passes == 511);
  for (adapt3r::ThreadPool* p : {static_cast<adapt3r::ThreadPool*>(nullptr), &pool}) {
    CAPTURE(p != nullptr);
    const FpsResult r = fps.sample(view(c), 512, Span<std::int64_t>(idx), {}, {}, p);  // automatic
    REQUIRE(r.ok());
    CHECK(idx == plain_idx);
    CHECK(r.passes < 511 * 6 / 10);  // about 262 here: most guesses hold
    CHECK(r.passes >= 256);          // at most two samples a pass
  }
  FpsOptions generic;
  generic.path = FpsPath::generic;
  CHECK(fps.sample(view(c), 512, Span<std::int64_t>(idx), generic).passes == 511);
}

TEST_CASE("fps: the thread pool is not used where it cannot help or does not apply") {
  adapt3r::ThreadPool pool(2);
  const Cloud<float> small = fps_test::uniform<float>(500, 30, 11u);   // below kParallelMinWork
  const Cloud<float> pruned = fps_test::uniform<float>(6000, 3, 12u);  // automatic: pruned
  FarthestPointSampler<float> fps(6000, 30);
  Indices idx(64);
  FpsResult r = fps.sample(view(small), 64, Span<std::int64_t>(idx), {}, {}, &pool);
  REQUIRE(r.ok());
  CHECK(r.threads == 1);
  CHECK(idx == dgl_fps(small, 64));
  r = fps.sample(view(pruned), 64, Span<std::int64_t>(idx), {}, {}, &pool);
  REQUIRE(r.ok());
  CHECK(r.path == FpsPath::pruned);
  CHECK(r.threads == 1);
  FpsOptions cuda;
  cuda.tie_rule = TieRule::cuda_blocks;
  cuda.path = FpsPath::brute_force;
  r = fps.sample(view(pruned), 64, Span<std::int64_t>(idx), cuda, {}, &pool);
  REQUIRE(r.ok());
  CHECK(r.threads == 1);
  adapt3r::ThreadPool alone(1);
  FpsOptions brute;
  brute.path = FpsPath::brute_force;
  r = fps.sample(view(pruned), 64, Span<std::int64_t>(idx), brute, {}, &alone);
  REQUIRE(r.ok());
  CHECK(r.threads == 1);
}

TEST_CASE("fps: a prefix metric wider than the view is invalid_argument, not a read past the row") {
  const Cloud<float> c = fps_test::uniform<float>(50, 3, 1u);
  FarthestPointSampler<float, SquaredL2Prefix> fps(50, 8, SquaredL2Prefix{4});
  Indices idx(5);
  CHECK(fps.sample(view(c), 5, Span<std::int64_t>(idx)).status == Status::invalid_argument);
}

TEST_CASE("fps: the usage snippets of the headers compile and run") {
  const Cloud<float> cloud = fps_test::zero_masked<float>(2048, 60, 5u, 0.3);
  const float* features = cloud.data.data();
  {  // farthest_point_sampler.hpp
    FarthestPointSampler<float, SquaredL2> fps(/*max_points=*/2048, /*max_dims=*/30);  // allocates
    std::array<std::int64_t, 512> idx;
    const FpsResult r = fps.sample(PointsView<float>(features, 2048, 30, 60), 512,
                                   adapt3r::Span<std::int64_t>(idx.data(), idx.size()));
    CHECK(r.ok());
  }
  {  // fps_batch.hpp
    const std::vector<PointsView<float>> clouds(3, PointsView<float>(features, 2048, 30, 60));
    std::vector<FarthestPointSampler<float>> samplers;  // one per parallel task
    for (int t = 0; t < 2; ++t) samplers.emplace_back(2048, 30);
    adapt3r::ThreadPool pool(2);
    std::vector<std::int64_t> idx(clouds.size() * 512);
    std::vector<FpsResult> res(clouds.size());
    const adapt3r::Status s = sample_batch(adapt3r::Span<FarthestPointSampler<float>>(samplers),
                                           adapt3r::Span<const PointsView<float>>(clouds), 512,
                                           adapt3r::Span<std::int64_t>(idx),
                                           adapt3r::Span<FpsResult>(res), FpsOptions{}, pool);
    CHECK(s == Status::ok);
  }
}
