// SPDX-License-Identifier: MIT
// interop/nanoflann.hpp: nanoflann's distance adaptors as FPS metrics, and PointsView as a
// nanoflann dataset. Every claim is against brute force written here from the metric's
// definition (not nanoflann's code), on inputs where both evaluate exactly.
#include <doctest/doctest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <random>
#include <utility>
#include <vector>

#include "adapt3r/interop/nanoflann.hpp"
#include "adapt3r/sampling/farthest_point_sampler.hpp"

using adapt3r::Span;
using adapt3r::interop::NanoflannCloud;
using adapt3r::sampling::FarthestPointSampler;
using adapt3r::sampling::PointsView;

// Every member compiles, for both scalars (the core's class templates: tests/instantiation).
template class adapt3r::interop::NanoflannCloud<float>;
template class adapt3r::interop::NanoflannCloud<double>;

namespace {

using Distance = std::function<double(const double*, const double*)>;

// Farthest point sampling by its definition: start at 0, then repeatedly the point farthest
// from the selected set (min over samples), the lowest index among equals.
std::vector<std::int64_t> brute_fps(const std::vector<double>& rows, std::ptrdiff_t dims,
                                    std::ptrdiff_t count, const Distance& d) {
  const auto n = static_cast<std::ptrdiff_t>(rows.size()) / dims;
  std::vector<double> dist(static_cast<std::size_t>(n), std::numeric_limits<double>::infinity());
  std::vector<std::int64_t> out{0};
  while (static_cast<std::ptrdiff_t>(out.size()) < count) {
    const double* s = rows.data() + out.back() * dims;
    std::ptrdiff_t best = 0;
    for (std::ptrdiff_t j = 0; j < n; ++j) {
      const auto u = static_cast<std::size_t>(j);
      dist[u] = std::min(dist[u], d(rows.data() + j * dims, s));
      if (dist[u] > dist[static_cast<std::size_t>(best)]) best = j;
    }
    out.push_back(best);
  }
  return out;
}

// Integer coordinates (exact sums in any order, with or without FMA) or multiples of 1/8.
std::vector<double> lattice(std::ptrdiff_t n, std::ptrdiff_t dims, int lo, int hi, double scale,
                            unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> u(lo, hi);
  std::vector<double> v(static_cast<std::size_t>(n * dims));
  for (auto& x : v) x = u(rng) * scale;
  return v;
}

template <class Metric>
std::vector<std::int64_t> library_fps(const std::vector<double>& rows, std::ptrdiff_t dims,
                                      std::ptrdiff_t count, std::ptrdiff_t col_stride = 1) {
  const auto n = static_cast<std::ptrdiff_t>(rows.size()) / dims;
  // col_stride 2: the same values interleaved with padding, the strided-row path.
  std::vector<double> buf(rows.size() * static_cast<std::size_t>(col_stride), -99.0);
  for (std::size_t i = 0; i < rows.size(); ++i)
    buf[i * static_cast<std::size_t>(col_stride)] = rows[i];
  const PointsView<double> view(buf.data(), n, dims, dims * col_stride, col_stride);
  REQUIRE(Metric::accepts(view));
  FarthestPointSampler<double, Metric> fps(n, dims);
  std::vector<std::int64_t> idx(static_cast<std::size_t>(count), -7);
  const auto r = fps.sample(view, count, Span<std::int64_t>(idx.data(), idx.size()));
  REQUIRE(r.ok());
  CHECK(r.path == adapt3r::sampling::FpsPath::generic);
  return idx;
}

double l1(const double* a, const double* b, std::ptrdiff_t dims) {
  double s = 0;
  for (std::ptrdiff_t k = 0; k < dims; ++k) s += std::abs(a[k] - b[k]);
  return s;
}
double sq_l2(const double* a, const double* b, std::ptrdiff_t dims) {
  double s = 0;
  for (std::ptrdiff_t k = 0; k < dims; ++k) s += (a[k] - b[k]) * (a[k] - b[k]);
  return s;
}

}  // namespace

TEST_CASE("FPS with nanoflann's L1, L2 and SO3 adaptors selects what brute force selects") {
  for (std::ptrdiff_t dims : {1, 3, 4, 7}) {
    CAPTURE(dims);
    const auto rows = lattice(300, dims, -40, 40, 1.0, 11u + static_cast<unsigned>(dims));
    const auto l1_ref =
        brute_fps(rows, dims, 40, [dims](auto a, auto b) { return l1(a, b, dims); });
    const auto l2_ref =
        brute_fps(rows, dims, 40, [dims](auto a, auto b) { return sq_l2(a, b, dims); });
    for (std::ptrdiff_t stride : {1, 2}) {
      CAPTURE(stride);
      CHECK(library_fps<adapt3r::interop::NanoflannL1>(rows, dims, 40, stride) == l1_ref);
      CHECK(library_fps<adapt3r::interop::NanoflannL2>(rows, dims, 40, stride) == l2_ref);
      CHECK(library_fps<adapt3r::interop::NanoflannL2Simple>(rows, dims, 40, stride) == l2_ref);
    }
  }
  // SO3: nanoflann's metric on quaternion components (w, x, y, z) is squared L2 on the four.
  const auto quats = lattice(200, 4, -16, 16, 1.0 / 16, 5u);
  CHECK(library_fps<adapt3r::interop::NanoflannSO3>(quats, 4, 30) ==
        brute_fps(quats, 4, 30, [](auto a, auto b) { return sq_l2(a, b, 4); }));
}

TEST_CASE("FPS with nanoflann's SO2 adaptor spreads angles by their geodesic distance") {
  // The last column is an angle in [-pi, pi]; the other columns are ignored by SO2. nanoflann
  // returns the signed wrapped difference: the metric uses its magnitude.
  const double pi = 3.14159265358979323846;
  std::vector<double> rows = lattice(240, 2, -24, 24, 1.0 / 8, 9u);  // angles within +-3
  for (std::size_t i = 0; i < rows.size(); i += 2) rows[i] = 1e6;    // not an angle: ignored
  const auto geodesic = [pi](const double* a, const double* b) {
    const double d = std::abs(b[1] - a[1]);
    return std::min(d, 2 * pi - d);
  };
  const auto got = library_fps<adapt3r::interop::NanoflannSO2>(rows, 2, 24);
  CHECK(got == brute_fps(rows, 2, 24, geodesic));
  // The second sample is the angle farthest around the circle from the first (row 0), not the
  // one farthest along the line (which the wrap brings close again).
  double farthest = 0;
  for (std::size_t i = 0; i < rows.size(); i += 2)
    farthest = std::max(farthest, geodesic(&rows[0], &rows[i]));
  CHECK(geodesic(&rows[0], &rows[static_cast<std::size_t>(got[1]) * 2]) == farthest);
}

TEST_CASE("a strided row wider than the stack copy is reported by accepts and never picked") {
  using M = adapt3r::interop::NanoflannL1;
  std::vector<double> buf(2 * 2 * 70, 1.0);
  const PointsView<double> wide(buf.data(), 2, 70, 140, 2);
  CHECK_FALSE(M::accepts(wide));
  CHECK(std::isnan(M{}(wide.row(0), wide.row(1))));
  CHECK(M::accepts(PointsView<double>(buf.data(), 2, 70, 70, 1)));
}

TEST_CASE("a kd-tree over a PointsView finds the brute-force neighbours, whatever the strides") {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  const Eigen::Index n = 500;
  // The first three columns of a row-major [N, 6] matrix, and a column-major [N, 3] copy.
  Eigen::Matrix<float, Eigen::Dynamic, 6, Eigen::RowMajor> wide(n, 6);
  for (Eigen::Index i = 0; i < n; ++i)
    for (int k = 0; k < 6; ++k) wide(i, k) = u(rng);
  const Eigen::MatrixXf col_major = wide.leftCols(3);
  for (const PointsView<float> view : {PointsView<float>(wide.data(), n, 3, 6, 1),
                                       PointsView<float>(col_major.data(), n, 3, 1, n)}) {
    const NanoflannCloud<float> cloud(view);
    const adapt3r::interop::NanoflannKdTree<float, 3> tree(3, cloud);
    for (int q = 0; q < 25; ++q) {
      const float query[3] = {u(rng), u(rng), u(rng)};
      std::vector<std::pair<double, std::uint32_t>> brute;
      for (std::uint32_t i = 0; i < n; ++i) {
        double s = 0;
        for (int k = 0; k < 3; ++k)
          s += double(query[k] - view(i, k)) * double(query[k] - view(i, k));
        brute.emplace_back(s, i);
      }
      std::sort(brute.begin(), brute.end());
      std::uint32_t idx[8];
      float sq_dist[8];
      REQUIRE(tree.knnSearch(query, 8, idx, sq_dist) == 8);
      for (int k = 0; k < 8; ++k) {
        CHECK(idx[k] == brute[static_cast<std::size_t>(k)].second);
        CHECK(sq_dist[k] ==
              doctest::Approx(brute[static_cast<std::size_t>(k)].first).epsilon(1e-5));
      }
      // Radius search (squared radius, as nanoflann's L2): the same set, away from the boundary.
      const float r2 = 0.09f;
      std::vector<std::pair<std::uint32_t, float>> found;
      tree.radiusSearch(query, r2, found, nanoflann::SearchParams());
      std::vector<double> sq_dist_of(static_cast<std::size_t>(n));
      for (const auto& [s, i] : brute) sq_dist_of[i] = s;
      std::vector<bool> is_found(static_cast<std::size_t>(n), false);
      for (const auto& f : found) {
        is_found[f.first] = true;
        CHECK(sq_dist_of[f.first] < r2 + 1e-4);
        CHECK(f.second == doctest::Approx(sq_dist_of[f.first]).epsilon(1e-5));
      }
      for (std::size_t i = 0; i < is_found.size(); ++i)
        if (sq_dist_of[i] < r2 - 1e-4) CHECK(is_found[i]);
    }
  }
}
