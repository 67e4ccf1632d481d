// SPDX-License-Identifier: MIT
// Independent FPS oracle and adversarial cloud generators for the sampling tests.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <random>
#include <vector>

#include "adapt3r/core/float16.hpp"

namespace fps_test {

/// A row-major [n, stride] cloud; the sampled coordinates are the first `dims` columns.
template <class Scalar>
struct Cloud {
  std::ptrdiff_t n = 0, dims = 0, stride = 0;
  std::vector<Scalar> data;
  Scalar& at(std::ptrdiff_t i, std::ptrdiff_t k) {
    return data[static_cast<std::size_t>(i * stride + k)];
  }
  Scalar at(std::ptrdiff_t i, std::ptrdiff_t k) const {
    return data[static_cast<std::size_t>(i * stride + k)];
  }
};

template <class Scalar>
Cloud<Scalar> make_cloud(std::ptrdiff_t n, std::ptrdiff_t dims, std::ptrdiff_t stride = -1) {
  Cloud<Scalar> c;
  c.n = n;
  c.dims = dims;
  c.stride = stride < 0 ? dims : stride;
  c.data.assign(static_cast<std::size_t>(n * c.stride), Scalar(0));
  return c;
}

/// Which oracle distance to use.
enum class Dist { sq_l2, sq_l2_fma, l1, cosine };

/// The distance between rows a and b, written from the DGL source description, not from the
/// library. The volatile store keeps the compiler from fusing t*t into the add (-ffp-contract).
template <class Scalar>
Scalar distance(const Cloud<Scalar>& c, std::ptrdiff_t a, std::ptrdiff_t b, Dist kind) {
  if (kind == Dist::cosine) {
    double dot = 0, aa = 0, bb = 0;  // double is fine: the cosine tests avoid near-ties
    for (std::ptrdiff_t k = 0; k < c.dims; ++k) {
      dot += double(c.at(a, k)) * double(c.at(b, k));
      aa += double(c.at(a, k)) * double(c.at(a, k));
      bb += double(c.at(b, k)) * double(c.at(b, k));
    }
    if (aa == 0 || bb == 0) return (aa == 0 && bb == 0) ? Scalar(0) : Scalar(1);
    double d = 1 - dot / std::sqrt(aa * bb);
    return Scalar(d < 0 ? 0 : d);
  }
  Scalar d = Scalar(0);
  for (std::ptrdiff_t k = 0; k < c.dims; ++k) {
    const Scalar t = c.at(a, k) - c.at(b, k);
    if (kind == Dist::sq_l2_fma) {
      d = std::fma(t, t, d);
    } else if (kind == Dist::l1) {
      volatile Scalar m = std::abs(t);
      d = d + m;
    } else {
      volatile Scalar sq = t * t;
      d = d + sq;
    }
  }
  return d;
}

/// DGL's CPU kernel, literally: start index, dist assigned on the first pass, strict `>` from
/// (0, -1). With `cuda_threads` > 0 the argmax follows DGL's CUDA kernel instead: one strided
/// scan per thread with strict `>`, then an in-order strict `>` reduction over threads.
template <class Scalar>
std::vector<std::int64_t> dgl_fps(const Cloud<Scalar>& c, std::ptrdiff_t count,
                                  std::ptrdiff_t start = 0, Dist kind = Dist::sq_l2,
                                  std::ptrdiff_t cuda_threads = 0) {
  std::vector<std::int64_t> idx(static_cast<std::size_t>(count));
  std::vector<Scalar> dist(static_cast<std::size_t>(c.n), Scalar(0));
  if (count == 0) return idx;
  idx[0] = start;
  for (std::ptrdiff_t i = 0; i + 1 < count; ++i) {
    const auto s = static_cast<std::ptrdiff_t>(idx[static_cast<std::size_t>(i)]);
    for (std::ptrdiff_t j = 0; j < c.n; ++j) {
      const Scalar d = distance(c, j, s, kind);
      if (i == 0 || dist[static_cast<std::size_t>(j)] > d) dist[static_cast<std::size_t>(j)] = d;
    }
    std::ptrdiff_t best_j = 0;
    Scalar best_d = Scalar(-1);
    if (cuda_threads <= 0) {
      for (std::ptrdiff_t j = 0; j < c.n; ++j) {
        if (dist[static_cast<std::size_t>(j)] > best_d) {
          best_d = dist[static_cast<std::size_t>(j)];
          best_j = j;
        }
      }
    } else {
      for (std::ptrdiff_t t = 0; t < cuda_threads; ++t) {
        std::ptrdiff_t tj = 0;
        Scalar td = Scalar(-1);
        for (std::ptrdiff_t j = t; j < c.n; j += cuda_threads) {
          if (dist[static_cast<std::size_t>(j)] > td) {
            td = dist[static_cast<std::size_t>(j)];
            tj = j;
          }
        }
        if (td > best_d) {
          best_d = td;
          best_j = tj;
        }
      }
    }
    idx[static_cast<std::size_t>(i + 1)] = best_j;
  }
  return idx;
}

// ---- generators (fixed seeds) -----------------------------------------------------------------

template <class Scalar>
Cloud<Scalar> uniform(std::ptrdiff_t n, std::ptrdiff_t dims, std::uint32_t seed,
                      std::ptrdiff_t stride = -1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Cloud<Scalar> c = make_cloud<Scalar>(n, dims, stride);
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    for (std::ptrdiff_t k = 0; k < c.stride; ++k) c.at(i, k) = static_cast<Scalar>(u(rng));
  }
  return c;
}

/// Coordinates rounded to binary16, as the reference's positions are: exact ties are routine.
template <class Scalar>
Cloud<Scalar> fp16_lattice(std::ptrdiff_t n, std::ptrdiff_t dims, std::uint32_t seed) {
  Cloud<Scalar> c = uniform<Scalar>(n, dims, seed);
  for (auto& v : c.data) v = static_cast<Scalar>(adapt3r::round_to_half(static_cast<float>(v)));
  return c;
}

/// Small-integer lattice points: many exactly equal distances.
template <class Scalar>
Cloud<Scalar> int_lattice(std::ptrdiff_t n, std::ptrdiff_t dims, std::uint32_t seed, int range) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> u(-range, range);
  Cloud<Scalar> c = make_cloud<Scalar>(n, dims);
  for (auto& v : c.data) v = static_cast<Scalar>(u(rng));
  return c;
}

/// Gaussian blobs of very different sizes and populations.
template <class Scalar>
Cloud<Scalar> clustered(std::ptrdiff_t n, std::ptrdiff_t dims, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(-10.0, 10.0);
  Cloud<Scalar> c = make_cloud<Scalar>(n, dims);
  const int n_clusters = 7;
  std::vector<double> centre(static_cast<std::size_t>(n_clusters * dims));
  for (auto& v : centre) v = u(rng);
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    // Cluster q gets a share ~ 2^-q of the points and a radius 10^-q.
    std::ptrdiff_t q = 0;
    while (q + 1 < n_clusters && (rng() & 1u)) ++q;
    const double radius = std::pow(10.0, -static_cast<double>(q));
    for (std::ptrdiff_t k = 0; k < dims; ++k) {
      c.at(i, k) =
          static_cast<Scalar>(centre[static_cast<std::size_t>(q * dims + k)] + radius * g(rng));
    }
  }
  return c;
}

/// Points on the plane z = 0.25 x - 0.5 y + 1 (the third coordinate is exactly determined).
template <class Scalar>
Cloud<Scalar> planar(std::ptrdiff_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  Cloud<Scalar> c = make_cloud<Scalar>(n, 3);
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    const double x = u(rng), y = u(rng);
    c.at(i, 0) = static_cast<Scalar>(x);
    c.at(i, 1) = static_cast<Scalar>(y);
    c.at(i, 2) = static_cast<Scalar>(0.25 * x - 0.5 * y + 1.0);
  }
  return c;
}

/// Row 0 at the origin, the others on the unit sphere: every distance to row 0 is 1 up to
/// rounding, so the argmax is decided by the last bits and a fused multiply-add changes it.
template <class Scalar>
Cloud<Scalar> unit_sphere(std::ptrdiff_t n, std::ptrdiff_t dims, std::uint32_t seed,
                          std::ptrdiff_t stride = -1) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  Cloud<Scalar> c = make_cloud<Scalar>(n, dims, stride);
  std::vector<double> v(static_cast<std::size_t>(dims));
  for (std::ptrdiff_t i = 1; i < n; ++i) {
    double sq = 0;
    for (double& x : v) {
      x = g(rng);
      sq += x * x;
    }
    for (std::ptrdiff_t k = 0; k < dims; ++k) {
      c.at(i, k) = static_cast<Scalar>(v[static_cast<std::size_t>(k)] / std::sqrt(sq));
    }
    for (std::ptrdiff_t k = dims; k < c.stride; ++k) c.at(i, k) = static_cast<Scalar>(g(rng));
  }
  return c;
}

/// The reference's cropped cloud: a fraction of the rows (index 0 among them) is all zeros.
template <class Scalar>
Cloud<Scalar> zero_masked(std::ptrdiff_t n, std::ptrdiff_t dims, std::uint32_t seed,
                          double masked_fraction, std::ptrdiff_t stride = -1) {
  Cloud<Scalar> c = uniform<Scalar>(n, dims, seed, stride);
  std::mt19937 rng(seed + 1);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    if (i == 0 || u(rng) < masked_fraction) {
      for (std::ptrdiff_t k = 0; k < c.stride; ++k) c.at(i, k) = Scalar(0);
    }
  }
  return c;
}

}  // namespace fps_test
