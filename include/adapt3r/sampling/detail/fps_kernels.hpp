// SPDX-License-Identifier: MIT
// FPS inner loops: the fused min-update + argmax over a structure-of-arrays range, and helpers.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>
#if defined(__GNUC__) && defined(__AVX512F__)
#  include <immintrin.h>
#endif

#include "adapt3r/config.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/sampling/metrics.hpp"

namespace adapt3r::sampling::detail {

/// Largest distance of a range and where it is; pos == -1 when no distance beat -1 (DGL's
/// initial best), i.e. every distance in the range is NaN, excluded or negative.
template <class Scalar>
struct RangeMax {
  Scalar value;
  std::ptrdiff_t pos;
};

/// Bytes of one "vector" of the kernel; the compiler maps it onto 1, 2 or 4 machine registers.
/// Measured on this project's x86 machine (docs/sampling.md): 64 with AVX/AVX2/AVX-512, where
/// wider blocks hide more latency; 32 for SSE2-only and other targets (NEON), where 64-byte
/// vectors over-subscribe the 16-byte register file. Only speed depends on it, never results.
#if defined(__AVX__)
inline constexpr std::size_t kVectorBytes = 64;
#else
inline constexpr std::size_t kVectorBytes = 32;
#endif

/// Lane count of one kernel vector.
template <class Scalar>
inline constexpr std::ptrdiff_t kLanes = static_cast<std::ptrdiff_t>(kVectorBytes / sizeof(Scalar));

/// Elements of padding that buffers passed to update_range need past their last position: the
/// final partial block is processed as a whole block, masked.
template <class Scalar>
inline constexpr std::ptrdiff_t kRangePadding = 8 * kLanes<Scalar>;

/// For every position j in [begin, end) of a structure-of-arrays block (coordinate k of
/// position j at soa[k * ld + j]):
///   d = Metric::accumulate over k = 0..dims-1 of (soa[k][j] - sample[k]), k ascending;
///   First:  dist[j] = d, except where dist[j] is NaN (the mark of an excluded row);
///   !First: if (dist[j] > d) dist[j] = d      (DGL's running minimum; NaN d never replaces);
/// and returns the argmax of the updated dist over the range with strict `>` (lowest position
/// wins ties) or, if HighestWins, `>=` (highest position wins).
///
/// Vectorisation is across j: each lane sums its own point's coordinates in ascending k, so the
/// per-point rounding is exactly the scalar loop's. Lane b keeps the best value of positions
/// begin + b (mod B) and the block where it was first (or last) reached; a pairwise merge of
/// the lanes by (value, position) then gives the same answer as one sequential scan. The last,
/// partial block is computed whole and masked: positions past `end` are read (soa and dist
/// need kRangePadding elements of slack after position end - 1) and rewritten with their own
/// value, never selected. `Dims` > 0 fixes the coordinate count at compile time.
template <class Metric, int Dims, bool First, bool HighestWins, int BlockVectors = 4, class Scalar>
ADAPT3R_NO_FP_CONTRACT RangeMax<Scalar> update_range(const Scalar* ADAPT3R_RESTRICT soa,
                                                     std::ptrdiff_t ld, std::ptrdiff_t dims,
                                                     const Scalar* ADAPT3R_RESTRICT sample,
                                                     Scalar* ADAPT3R_RESTRICT dist,
                                                     std::ptrdiff_t begin,
                                                     std::ptrdiff_t end) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  // Same-width integers keep the float compare masks and the blends in matching vector shapes.
  using Int = std::conditional_t<sizeof(Scalar) == 4, std::int32_t, std::int64_t>;
  // Several vectors per block: independent accumulator chains hide the add latency.
  constexpr std::ptrdiff_t B = BlockVectors * kLanes<Scalar>;
  constexpr auto kB = to_size(B);  // array bounds are unsigned
  static_assert(B <= kRangePadding<Scalar>, "update_range: block larger than the padding");
  const std::ptrdiff_t n_dims = Dims > 0 ? Dims : dims;

  Scalar lane_best[kB];
  Int lane_blk[kB];
  for (std::ptrdiff_t b = 0; b < B; ++b) {
    lane_best[b] = Scalar(-1);
    lane_blk[b] = Int(-1);
  }

  Int blk = 0;
  for (std::ptrdiff_t j0 = begin; j0 < end; j0 += B, ++blk) {
    const std::ptrdiff_t len = end - j0;  // >= B except in the last block
    Scalar acc[kB];
    for (std::ptrdiff_t b = 0; b < B; ++b) acc[b] = Scalar(0);
    for (std::ptrdiff_t k = 0; k < n_dims; ++k) {
      const Scalar* x = soa + k * ld + j0;
      const Scalar s = sample[k];
      for (std::ptrdiff_t b = 0; b < B; ++b) acc[b] = Metric::accumulate(acc[b], x[b] - s);
    }
    Scalar* dj = dist + j0;
    // The selects go to fresh arrays and are copied back: written as `x = c ? v : x`, GCC turns
    // them into conditional stores, which only targets with masked stores (AVX2, AVX-512) can
    // vectorise; this way SSE2 and NEON get branch-free code too.
    Scalar new_best[kB];
    Int new_blk[kB];
    if (ADAPT3R_LIKELY(len >= B)) {
      for (std::ptrdiff_t b = 0; b < B; ++b) {
        const Scalar old = dj[b];
        const Scalar v = First ? ((old == old) ? acc[b] : old) : ((old > acc[b]) ? acc[b] : old);
        dj[b] = v;
        const bool take = HighestWins ? (v >= lane_best[b]) : (v > lane_best[b]);
        new_best[b] = take ? v : lane_best[b];
        new_blk[b] = take ? blk : lane_blk[b];
      }
    } else {
      for (std::ptrdiff_t b = 0; b < B; ++b) {
        const Scalar old = dj[b];
        const bool inside = b < len;
        Scalar v = First ? ((old == old) ? acc[b] : old) : ((old > acc[b]) ? acc[b] : old);
        v = inside ? v : old;
        dj[b] = v;
        const bool take = inside & (HighestWins ? (v >= lane_best[b]) : (v > lane_best[b]));
        new_best[b] = take ? v : lane_best[b];
        new_blk[b] = take ? blk : lane_blk[b];
      }
    }
    for (std::ptrdiff_t b = 0; b < B; ++b) {
      lane_best[b] = new_best[b];
      lane_blk[b] = new_blk[b];
    }
  }

  // Pairwise merge; a lane that never took anything has no position and loses every pair.
  constexpr Int kNone = HighestWins ? Int(-1) : std::numeric_limits<Int>::max();
  Int lane_pos[kB];
  for (std::ptrdiff_t b = 0; b < B; ++b) {
    lane_pos[b] = lane_blk[b] < 0 ? kNone : static_cast<Int>(lane_blk[b] * Int(B) + Int(b));
  }
  for (std::ptrdiff_t w = B / 2; w >= 1; w /= 2) {
    for (std::ptrdiff_t b = 0; b < w; ++b) {
      const Scalar vl = lane_best[b], vr = lane_best[b + w];
      const Int pl = lane_pos[b], pr = lane_pos[b + w];
      const bool right = vr > vl || (vr == vl && (HighestWins ? pr > pl : pr < pl));
      lane_best[b] = right ? vr : vl;
      lane_pos[b] = right ? pr : pl;
    }
  }
  if (lane_pos[0] == kNone) return {Scalar(-1), -1};
  return {lane_best[0], begin + static_cast<std::ptrdiff_t>(lane_pos[0])};
}

/// Kernel vectors per block of the brute-force path's blocked layout for `dims` columns: wide
/// blocks keep more accumulator chains busy per loaded sample coordinate; measured on AVX-512
/// (docs/sampling.md): 8 vectors per block at D = 30, 4 at D = 3. Only speed depends on it.
constexpr int brute_block_vectors(std::ptrdiff_t dims) noexcept { return dims >= 8 ? 8 : 4; }

// The vector-type pass needs the kernel vector to be a machine register: on AVX2 and SSE2 GCC
// lowered the 64- and 32-byte selects element by element (2048 x 30: 10.2 and 9.2 ms, against
// 2.3 and 2.9 ms for the plain loop), so those targets, NEON and other compilers run the plain
// loop. ADAPT3R_FPS_PLAIN_KERNEL forces it everywhere (same results).
#if defined(__GNUC__) && defined(__AVX512F__) && !defined(ADAPT3R_FPS_PLAIN_KERNEL)
/// One kernel vector as a GCC/clang vector type (lane-wise arithmetic in the Scalar's own IEEE
/// operations: exactly the scalar loop's rounding, lane by lane).
template <class Scalar>
struct KernelVector;
template <>
struct KernelVector<float> {
  typedef float type __attribute__((vector_size(kVectorBytes)));
};
template <>
struct KernelVector<double> {
  typedef double type __attribute__((vector_size(kVectorBytes)));
};

#  define ADAPT3R_FPS_VECTOR_TYPES 1

/// x - s lane by lane, computed as fma(x, 1, -s): the same value and rounding (x * 1 is exact),
/// but issued to the FMA units instead of the adders. The asm keeps the compiler from folding
/// the multiplication by 1 back into a subtraction.
template <class V, class Scalar>
inline V subtract_on_fma_units(V x, Scalar s) noexcept {
  V one = V{} + Scalar(1);
  const V minus_s = V{} - s;
  __asm__("" : "+v"(one));
  if constexpr (sizeof(Scalar) == 4) {
    return reinterpret_cast<V>(_mm512_fmadd_ps(reinterpret_cast<__m512>(x),
                                               reinterpret_cast<__m512>(one),
                                               reinterpret_cast<__m512>(minus_s)));
  } else {
    return reinterpret_cast<V>(_mm512_fmadd_pd(reinterpret_cast<__m512d>(x),
                                               reinterpret_cast<__m512d>(one),
                                               reinterpret_cast<__m512d>(minus_s)));
  }
}
#else
#  define ADAPT3R_FPS_VECTOR_TYPES 0
#endif

/// The largest distances of each sample's update in a pass of update_blocks.
template <class Scalar, int Samples>
struct BlocksMax {
  Scalar after[Samples];   ///< after[i]: the largest distance once samples 0..i are applied
  Scalar second[Samples];  ///< the next largest (the largest again if it occurs twice); -1
                           ///< when there is none or the pass did not track it
};

/// Running top two of a stream, lane by lane for vector types: `x > m ? x : m` never takes a
/// NaN, so neither keeps one, and neither depends on the order of the stream.
template <class T>
inline void push_top2(T& top, T& next, T v) noexcept {
  const T lower = v > top ? top : v;
  next = lower > next ? lower : next;
  top = v > top ? v : top;
}
template <class T>
inline void merge_top2(T& top, T& next, T other_top, T other_next) noexcept {
  const T lower = other_top > top ? top : other_top;
  next = other_next > next ? other_next : next;
  next = lower > next ? lower : next;
  top = other_top > top ? other_top : top;
}

/// The brute-force path's pass over whole blocks [blk_begin, blk_end) of a blocked layout: B =
/// BlockVectors * kLanes positions per block, coordinate k of position blk * B + b at
/// blocks[(blk * dims + k) * B + b], so one sample's pass reads memory front to back (a
/// column-per-row layout streams `dims` rows at once, which halved the speed out of L2).
/// Per position j, as update_range: d = Metric::accumulate over k ascending of (x_k - sample_k);
///   First:  dist[j] = d, except where dist[j] is NaN (excluded rows and the padding of the
///           last block, which are never assigned and so never win);
///   !First: if (dist[j] > d) dist[j] = d.
/// With Samples == 2 (never First) the pass applies samples[0] and then samples[1] while each
/// block is loaded once: the distances after samples[0] alone go to dist_after_first, those after
/// both to dist, each exactly what a pass of its own would write. Each block's lane-wise
/// maxima (lane l: the largest of its positions b with b mod kLanes == l; -1 if none) go to
/// block_max (and block_max_after_first) at blk * kLanes, for find_in_blocks.
/// Returns the largest updated dist over the blocks per sample (scanning with `>` from -1, so
/// NaN never counts; -1 when nothing beat it) and, if Second, the next largest; find_in_blocks()
/// then gives their positions, which is cheaper than tracking positions lane by lane.
///
/// With AVX-512, metrics that sum squared differences (sums_squared_differences_v) run on
/// GCC/clang vector types: GCC vectorises the plain loop too, but pairs two coordinates' rows
/// per iteration, which measured 35 % slower out of L2 at D = 30 (docs/sampling.md). Other
/// metrics, targets and compilers run the plain loop, with the same results.
template <class Metric, int Dims, bool First, int BlockVectors, int Samples = 1,
          bool Second = false, class Scalar>
ADAPT3R_NO_FP_CONTRACT BlocksMax<Scalar, Samples> update_blocks(
    const Scalar* ADAPT3R_RESTRICT blocks, std::ptrdiff_t dims,
    const Scalar* const (&samples)[Samples], Scalar* ADAPT3R_RESTRICT dist,
    Scalar* ADAPT3R_RESTRICT dist_after_first, Scalar* ADAPT3R_RESTRICT block_max,
    Scalar* ADAPT3R_RESTRICT block_max_after_first, std::ptrdiff_t blk_begin,
    std::ptrdiff_t blk_end) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  static_assert(Samples == 1 || (Samples == 2 && !First), "update_blocks: one sample, or two");
  constexpr std::ptrdiff_t L = kLanes<Scalar>, B = BlockVectors * L;
  constexpr auto kS = to_size(Samples);
  const std::ptrdiff_t n_dims = Dims > 0 ? Dims : dims;
  // Where the distances after sample i go: the last sample's to dist.
  Scalar* out[kS];
  Scalar* out_max[kS];
  for (std::size_t i = 0; i < kS; ++i) {
    out[i] = i + 1 == kS ? dist : dist_after_first;
    out_max[i] = i + 1 == kS ? block_max : block_max_after_first;
  }
  BlocksMax<Scalar, Samples> result;
#if ADAPT3R_FPS_VECTOR_TYPES
  if constexpr (sums_squared_differences_v<Metric>) {
    using V = typename KernelVector<Scalar>::type;
    constexpr auto kV = to_size(BlockVectors);
    constexpr std::size_t kBytes = sizeof(V);
    V lane_max[kS][kV], lane_next[kS][kV];
    for (std::size_t i = 0; i < kS; ++i) {
      for (std::size_t v = 0; v < kV; ++v) lane_max[i][v] = lane_next[i][v] = V{} - Scalar(1);
    }
    for (std::ptrdiff_t blk = blk_begin; blk < blk_end; ++blk) {
      const Scalar* x = blocks + blk * n_dims * B;
      V acc[kS][kV];
      for (std::size_t i = 0; i < kS; ++i) {
        for (std::size_t v = 0; v < kV; ++v) acc[i][v] = V{};
      }
      for (std::ptrdiff_t k = 0; k < n_dims; ++k, x += B) {
        Scalar s[kS];
        for (std::size_t i = 0; i < kS; ++i) s[i] = samples[i][k];
        for (std::size_t v = 0; v < kV; ++v) {
          V xv;
          std::memcpy(&xv, x + v * to_size(L), kBytes);
          for (std::size_t i = 0; i < kS; ++i) {
            // The second sample's difference goes to the FMA units (x * 1 - s rounds once, to
            // x - s): two samples' subtractions and additions would otherwise queue on the adders.
            const V d = i == 1 ? subtract_on_fma_units(xv, s[i]) : xv - s[i];
            acc[i][v] = acc[i][v] + d * d;  // SquaredL2's accumulate, lane by lane
          }
        }
      }
      V blk_max[kS];
      for (std::size_t i = 0; i < kS; ++i) blk_max[i] = V{} - Scalar(1);
      for (std::size_t v = 0; v < kV; ++v) {
        V old;
        std::memcpy(&old, dist + blk * B + v * to_size(L), kBytes);
        for (std::size_t i = 0; i < kS; ++i) {
          const V a = acc[i][v];
          const V nv = First ? (old == old ? a : old) : (old > a ? a : old);
          std::memcpy(out[i] + blk * B + v * to_size(L), &nv, kBytes);
          if constexpr (Second) {
            push_top2(lane_max[i][v], lane_next[i][v], nv);
          } else {
            lane_max[i][v] = nv > lane_max[i][v] ? nv : lane_max[i][v];
          }
          blk_max[i] = nv > blk_max[i] ? nv : blk_max[i];
          old = nv;
        }
      }
      for (std::size_t i = 0; i < kS; ++i) {
        std::memcpy(out_max[i] + blk * L, &blk_max[i], kBytes);
      }
    }
    // Vectors first, then lanes.
    for (std::size_t i = 0; i < kS; ++i) {
      for (std::size_t w = kV / 2; w >= 1; w /= 2) {
        for (std::size_t v = 0; v < w; ++v) {
          merge_top2(lane_max[i][v], lane_next[i][v], lane_max[i][v + w], lane_next[i][v + w]);
        }
      }
      Scalar top = Scalar(-1), next = Scalar(-1);
      for (std::ptrdiff_t l = 0; l < L; ++l) {
        merge_top2(top, next, lane_max[i][0][l], lane_next[i][0][l]);
      }
      result.after[i] = top;
      result.second[i] = Second ? next : Scalar(-1);
    }
    return result;
  } else
#endif
  {
    constexpr auto kB = to_size(B);  // array bounds are unsigned
    Scalar lane_max[kS][kB], lane_next[kS][kB];
    for (std::size_t i = 0; i < kS; ++i) {
      for (std::ptrdiff_t b = 0; b < B; ++b) lane_max[i][b] = lane_next[i][b] = Scalar(-1);
    }
    for (std::ptrdiff_t blk = blk_begin; blk < blk_end; ++blk) {
      Scalar acc[kS][kB];
      for (std::size_t i = 0; i < kS; ++i) {
        const Scalar* x = blocks + blk * n_dims * B;
        for (std::ptrdiff_t b = 0; b < B; ++b) acc[i][b] = Scalar(0);
        for (std::ptrdiff_t k = 0; k < n_dims; ++k, x += B) {
          const Scalar s = samples[i][k];
          for (std::ptrdiff_t b = 0; b < B; ++b)
            acc[i][b] = Metric::accumulate(acc[i][b], x[b] - s);
        }
      }
      Scalar blk_max[kS][to_size(L)];
      for (std::size_t i = 0; i < kS; ++i) {
        for (std::ptrdiff_t l = 0; l < L; ++l) blk_max[i][l] = Scalar(-1);
      }
      for (std::ptrdiff_t b = 0; b < B; ++b) {
        Scalar old = dist[blk * B + b];
        for (std::size_t i = 0; i < kS; ++i) {
          const Scalar a = acc[i][b];
          const Scalar nv = First ? ((old == old) ? a : old) : ((old > a) ? a : old);
          out[i][blk * B + b] = nv;
          if constexpr (Second) {
            push_top2(lane_max[i][b], lane_next[i][b], nv);
          } else {
            lane_max[i][b] = nv > lane_max[i][b] ? nv : lane_max[i][b];
          }
          Scalar& m = blk_max[i][b % L];
          m = nv > m ? nv : m;
          old = nv;
        }
      }
      for (std::size_t i = 0; i < kS; ++i) {
        for (std::ptrdiff_t l = 0; l < L; ++l) out_max[i][blk * L + l] = blk_max[i][l];
      }
    }
    for (std::size_t i = 0; i < kS; ++i) {
      Scalar top = Scalar(-1), next = Scalar(-1);
      for (std::ptrdiff_t b = 0; b < B; ++b) merge_top2(top, next, lane_max[i][b], lane_next[i][b]);
      result.after[i] = top;
      result.second[i] = Second ? next : Scalar(-1);
    }
    return result;
  }
}

/// The lowest (or, if Last, the highest) position j != skip of blocks [blk_begin, blk_end)
/// (positions below n only) with v[j] == value, or -1; block_max holds each block's lane-wise
/// maxima as update_blocks stores them, so only blocks with a lane maximum >= value are read.
template <bool Last, class Scalar>
std::ptrdiff_t find_in_blocks(const Scalar* ADAPT3R_RESTRICT v,
                              const Scalar* ADAPT3R_RESTRICT block_max, std::ptrdiff_t block_points,
                              std::ptrdiff_t blk_begin, std::ptrdiff_t blk_end, std::ptrdiff_t n,
                              Scalar value, std::ptrdiff_t skip) noexcept;

/// The lowest (or, if Last, the highest) position j in [begin, end) with v[j] == value, or -1.
/// With the largest value of a scan this is the scan's argmax under strict `>` (or `>=`).
template <bool Last, class Scalar>
std::ptrdiff_t find_value(const Scalar* ADAPT3R_RESTRICT v, std::ptrdiff_t begin,
                          std::ptrdiff_t end, Scalar value) noexcept {
  // Chunks tested branch-free first: the common case skips most of the range in vector compares.
  constexpr std::ptrdiff_t C = 4 * kLanes<Scalar>;
  const std::ptrdiff_t n = end - begin;
  for (std::ptrdiff_t c = 0; c < n; c += C) {
    const std::ptrdiff_t len = n - c < C ? n - c : C;
    const std::ptrdiff_t c0 = Last ? end - c - len : begin + c;
    if (len == C) {
      // Same-width integers, so that the compiler vectorises the count (a bool `|=` it does not).
      using Int = std::conditional_t<sizeof(Scalar) == 4, std::int32_t, std::int64_t>;
      Int hits = 0;
      for (std::ptrdiff_t b = 0; b < C; ++b) hits += v[c0 + b] == value ? Int(1) : Int(0);
      if (hits == 0) continue;
    }
    for (std::ptrdiff_t b = 0; b < len; ++b) {
      const std::ptrdiff_t j = Last ? c0 + len - 1 - b : c0 + b;
      if (v[j] == value) return j;
    }
  }
  return -1;
}

/// Lower bound, in the metric's own Scalar arithmetic, of the distance from `sample` to any
/// point of the axis-aligned box [lo, hi]. Exact, not approximate: per coordinate the gap
/// g = fl(lo - s) (or fl(s - hi)) is <= |fl(p - s)| because rounding is monotone, and
/// Metric::accumulate is non-decreasing in both arguments, so summing the gaps in the same
/// order gives a value <= the distance the kernel computes for every p in the box.
template <class Metric, int Dims, class Scalar>
ADAPT3R_NO_FP_CONTRACT Scalar box_lower_bound(const Scalar* ADAPT3R_RESTRICT lo,
                                              const Scalar* ADAPT3R_RESTRICT hi,
                                              const Scalar* ADAPT3R_RESTRICT sample,
                                              std::ptrdiff_t dims) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  const std::ptrdiff_t n_dims = Dims > 0 ? Dims : dims;
  Scalar d = Scalar(0);
  for (std::ptrdiff_t k = 0; k < n_dims; ++k) {
    const Scalar s = sample[k];
    Scalar g = Scalar(0);
    if (s < lo[k]) {
      g = lo[k] - s;
    } else if (s > hi[k]) {
      g = s - hi[k];
    }
    d = Metric::accumulate(d, g);
  }
  return d;
}

template <bool Last, class Scalar>
std::ptrdiff_t find_in_blocks(const Scalar* ADAPT3R_RESTRICT v,
                              const Scalar* ADAPT3R_RESTRICT block_max, std::ptrdiff_t block_points,
                              std::ptrdiff_t blk_begin, std::ptrdiff_t blk_end, std::ptrdiff_t n,
                              Scalar value, std::ptrdiff_t skip) noexcept {
  using Int = std::conditional_t<sizeof(Scalar) == 4, std::int32_t, std::int64_t>;
  constexpr std::ptrdiff_t L = kLanes<Scalar>;
  for (std::ptrdiff_t c = 0; c < blk_end - blk_begin; ++c) {
    const std::ptrdiff_t blk = Last ? blk_end - 1 - c : blk_begin + c;
    Int may = 0;  // same-width integers, so that the compiler vectorises the test
    for (std::ptrdiff_t l = 0; l < L; ++l) may += block_max[blk * L + l] >= value ? Int(1) : Int(0);
    if (may == 0) continue;
    const std::ptrdiff_t j0 = blk * block_points, j1 = std::min(j0 + block_points, n);
    std::ptrdiff_t j = find_value<Last>(v, j0, j1, value);
    if (j == skip)
      j = Last ? find_value<true>(v, j0, skip, value) : find_value<false>(v, skip + 1, j1, value);
    if (j >= 0) return j;
  }
  return -1;
}

}  // namespace adapt3r::sampling::detail
