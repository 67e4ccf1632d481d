// SPDX-License-Identifier: MIT
// Weight-streaming GEMM for few columns: C[M, N] = epilogue(W[M, K] · B[K, N]) with N small
// (Diffusion Policy's convolutions at T = 2…16, its FiLM rows for 10 timesteps).
//
// Why not the blocked gemm (gemm.hpp): with N ≤ 16 every weight is used N times at most, so the
// product is bound by reading W from memory, not by arithmetic. The blocked gemm's MR×NR tile
// broadcasts one A value per FMA and leaves too little slack for the loads; here W is the vector
// operand instead: each panel of P = 2 vectors of rows is stored [K][P] (one contiguous stream per
// panel, read exactly once), B is the broadcast operand (K×N, in L1/L2), and a P×NB register tile
// accumulates. Reduced-precision W (bfloat16, binary16) is widened in registers as it is loaded,
// so it moves half the bytes and never touches a buffer.
//
// Determinism: every C[m, n] is one running sum over k = 0, 1, …, K−1 in Scalar (float32
// accumulation for float), whatever N, the column grouping or the thread count: threads split
// whole panels of rows. Results are bitwise identical for any thread count.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>

#include "adapt3r/compute/gemm.hpp"
#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/float16.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"

namespace adapt3r {

/// How a StreamedMatrix stores its elements; arithmetic is always in Scalar.
enum class StreamedFormat : std::uint8_t {
  full,      ///< Scalar
  bfloat16,  ///< round-to-nearest-even bfloat16 bits (widening is a shift)
  float16,   ///< IEEE binary16 bits (widened exactly, subnormals included, branch-free)
};

namespace detail {
using sidx = std::ptrdiff_t;

/// Returns half_bits_to_float(h) without branches, so widening vectorises: the exponent and
/// mantissa bits shifted into a float and scaled by 2^112 give every finite value exactly
/// (binary16 subnormals become float subnormals first; exact unless the FPU flushes
/// subnormals); inf/NaN are selected separately.
[[nodiscard]] inline float half_to_float_branchless(std::uint16_t h) noexcept {
  const std::uint32_t sign = (static_cast<std::uint32_t>(h) & 0x8000u) << 16;
  const std::uint32_t em = static_cast<std::uint32_t>(h) & 0x7fffu;
  const std::uint32_t finite = float_bits(bits_float(em << 13) * 0x1p112f);
  const std::uint32_t special = 0x7f800000u | ((em & 0x3ffu) << 13);
  return bits_float((em >= 0x7c00u ? special : finite) | sign);
}

template <class Scalar, StreamedFormat F>
using streamed_storage_t = std::conditional_t<F == StreamedFormat::full, Scalar, std::uint16_t>;

template <class Scalar>
struct StreamedBlocking;

/// Where row r of a panel's k-th P elements is stored: in place, except in bfloat16, where
/// 32-bit word i holds rows i (low half) and i + P/2 (high half), so that one shift and one AND
/// widen the two vectors of rows (rather than two zero-extensions and two shifts). The low half
/// is the word's first element on little-endian targets and its second on big-endian ones (s390x).
template <class Scalar>
constexpr int streamed_position(StreamedFormat f, int r) noexcept {
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
  constexpr int low = 1;
#else
  constexpr int low = 0;
#endif
  constexpr int half = StreamedBlocking<Scalar>::P / 2;
  if (f != StreamedFormat::bfloat16) return r;
  return r < half ? 2 * r + low : 2 * (r - half) + 1 - low;
}

/// Compile-time shape of the streaming kernel for Scalar on this target.
template <class Scalar>
struct StreamedBlocking {
  static constexpr int lanes = gemm_vector_bytes / static_cast<int>(sizeof(Scalar));
  static constexpr int P = 2 * lanes;     ///< rows per panel (two vectors)
  static constexpr int max_group = 8;     ///< columns per register tile (2·8 accumulators)
  static constexpr int max_columns = 32;  ///< columns per pass over W (more re-stream W)
  static constexpr sidx KS = 128;         ///< reduction slice between tile spills (W slice in L1)
  /// Vector registers of the target: 32 with AVX-512 and on AArch64, 16 on the others.
#if defined(__AVX512F__) || defined(__aarch64__)
  static constexpr int registers = 32;
#else
  static constexpr int registers = 16;
#endif
  /// The widest column group run on two panels side by side: their 2 × 2 × NB sums, 4 loads and a
  /// broadcast stay in registers. Few columns leave one panel's sums a chain of one FMA per k
  /// (latency-bound, ~38 GB/s of bfloat16 at N = 2 on one core here); two panels are two streams
  /// and twice the independent sums (~44 GB/s), each sum still in its own k order.
  static constexpr int paired_group = registers >= 32 ? 4 : 2;
  /// The widest column group run on four panels side by side (26 registers at N = 2). At N = 2
  /// (most of Diffusion Policy's per-step weight bytes) the loads, widening and broadcasts of
  /// a pair still bound bfloat16 on one core; four panels share each broadcast: the 10-step
  /// loop 25.0 -> 22.3 ms on one thread, float32 (bound by DRAM there) unchanged. The four stay
  /// four streams: packed as one (each k's 4 × P rows adjacent) they read 9–27 % slower (bf16,
  /// one core, 22 and 73 MB of weights, four runs); a plain sum also reads 4 streams faster than 1.
  static constexpr int quad_group = registers >= 32 ? 2 : 0;
  /// Software prefetch distance along a panel's stream, in bytes, for tiles of 4 or more columns.
  /// There each k's FMAs take long enough that the hardware prefetcher alone left DRAM idle
  /// between them: bf16, one core, 10 × 1024 × 5120 weights from DRAM, N = 4 23–26 → 32–35 GB/s at
  /// 4–8 KiB ahead, N = 8 11–17 → 16–21 GB/s at 8–16 KiB; in the DP loop at 4 KiB perf put its
  /// N = 8 and FiLM tiles at 3.8 → 2.5 ms. With 1–2 columns the loads alone keep DRAM busy (no
  /// clear gain, standalone at 2–16 KiB ahead or in the DP loop).
  static constexpr sidx prefetch_bytes = 4096;
};

#if defined(__GNUC__) || defined(__clang__)
/// A generic vector of Bytes/sizeof(T) lanes; a class template so that GCC treats the vector
/// type as dependent (a vector_size typedef of a non-template type inside a function template
/// silently decays to the scalar type in GCC 12).
template <class T, int Bytes>
struct simd {
  typedef T type __attribute__((vector_size(Bytes)));
};

/// Returns a vector of floats as the same lanes of Scalar (float: itself).
template <class V, class Fv>
inline V widen_floats(Fv f) noexcept {
  if constexpr (sizeof(V) == sizeof(Fv)) {
    return reinterpret_cast<V>(f);
  } else {
    return __builtin_convertvector(f, V);
  }
}

/// Loads the P = 2·lanes stored elements of one k of a panel as Scalar vectors of rows [0, P/2)
/// (lo) and [P/2, P) (hi), widening 16-bit formats. bfloat16 words pair rows i and i + P/2
/// (streamed_position): one shift and one AND widen both.
template <class Scalar, StreamedFormat F, class V>
inline void streamed_load_rows(const streamed_storage_t<Scalar, F>* p, V& lo, V& hi) noexcept {
  constexpr int L = static_cast<int>(sizeof(V) / sizeof(Scalar));
  using U = typename simd<std::uint32_t, L * 4>::type;
  using Fv = typename simd<float, L * 4>::type;
  if constexpr (F == StreamedFormat::full) {
    lo = load_vector<V>(p);
    hi = load_vector<V>(p + L);
  } else if constexpr (F == StreamedFormat::bfloat16) {
    const U u = load_vector<U>(p);
    lo = widen_floats<V>(reinterpret_cast<Fv>(u << 16));
    hi = widen_floats<V>(reinterpret_cast<Fv>(u & 0xffff0000u));
  } else {
    using H = typename simd<std::uint16_t, L * 2>::type;
    const auto widen = [](const std::uint16_t* q) {
      const U u = __builtin_convertvector(load_vector<H>(q), U);
      const U em = u & 0x7fffu;
      const U sign = (u & 0x8000u) << 16;
      const U shifted = em << 13;
      // Vector bit casts (same size) instead of memcpy: no sanitizer interceptor call per load.
      const Fv fin = reinterpret_cast<Fv>(shifted) * 0x1p112f;
      const U fin_bits = reinterpret_cast<U>(fin);
      const U special = 0x7f800000u | ((em & 0x3ffu) << 13);
      const U is_special = reinterpret_cast<U>(em >= (U{} + 0x7c00u));  // all-ones lanes
      return widen_floats<V>(
          reinterpret_cast<Fv>((special & is_special) | (fin_bits & ~is_special) | sign));
    };
    lo = widen(p);
    hi = widen(p + L);
  }
}
#endif

/// Scalar widening of one stored element (the portable path and the tests' oracle).
template <class Scalar, StreamedFormat F>
inline Scalar streamed_widen(streamed_storage_t<Scalar, F> e) noexcept {
  if constexpr (F == StreamedFormat::full) {
    return e;
  } else if constexpr (F == StreamedFormat::bfloat16) {
    return static_cast<Scalar>(bfloat16_bits_to_float(e));
  } else {
    return static_cast<Scalar>(half_to_float_branchless(e));
  }
}

/// tile[r·ts + j·P + 0:P] += Σ_{k<kn} a[r·ps + k·P + 0:P] · b[k·ldb + j] for j < NB and each of R
/// panels r side by side (panel stride ps, tile stride ts): one slice of each panel.
template <class Scalar, StreamedFormat F, int NB, int R>
inline void streamed_slice(const streamed_storage_t<Scalar, F>* ADAPT3R_RESTRICT a, sidx ps,
                           sidx kn, const Scalar* ADAPT3R_RESTRICT b, sidx ldb,
                           Scalar* ADAPT3R_RESTRICT tile, sidx ts) noexcept {
  constexpr int P = StreamedBlocking<Scalar>::P;
#if defined(__GNUC__) || defined(__clang__)
  constexpr int L = P / 2;
  typedef Scalar V __attribute__((vector_size(L * sizeof(Scalar))));
  // B's splat is `x * ones`, one broadcast load (as in gemm.hpp's tile): `V{} + x` kept a scalar
  // add of 0 per column and k. Same sums: a sum that starts at +0 (the tile) is never -0, so a
  // -0 product adds the same as +0.
  const V ones = V{} + Scalar(1);
  V acc[NB][2 * R];
#  pragma GCC unroll 8
  for (int j = 0; j < NB; ++j) {
#  pragma GCC unroll 4
    for (int r = 0; r < R; ++r) {
      acc[j][2 * r] = load_vector<V>(tile + r * ts + j * P);
      acc[j][2 * r + 1] = load_vector<V>(tile + r * ts + j * P + L);
    }
  }
  // Four k per iteration, as gemm.hpp's tile (same operations per accumulator, same order):
  // the DP UNet pass 5.09 → 4.71 ms in float32, 2.78 → 2.63 with bfloat16 weights, one thread.
  constexpr auto elem = static_cast<std::uintptr_t>(sizeof(streamed_storage_t<Scalar, F>));
  constexpr std::uintptr_t row_bytes = P * elem;
  constexpr auto ahead = static_cast<std::uintptr_t>(StreamedBlocking<Scalar>::prefetch_bytes);
#  pragma GCC unroll 4
  for (sidx k = 0; k < kn; ++k) {
    V av[2 * R];
    if constexpr (NB >= 4) {
      // An address, not a pointer: past the panel's end it is the next panel's start or nothing
      // of ours, and a prefetch never faults.
#  pragma GCC unroll 4
      for (int r = 0; r < R; ++r) {
        const auto at = reinterpret_cast<std::uintptr_t>(a + r * ps + k * P) + ahead;
        for (std::uintptr_t l = 0; l < row_bytes; l += 64)
          __builtin_prefetch(reinterpret_cast<const void*>(at + l), 0, 0);
      }
    }
#  pragma GCC unroll 4
    for (int r = 0; r < R; ++r)
      streamed_load_rows<Scalar, F>(a + r * ps + k * P, av[2 * r], av[2 * r + 1]);
    const Scalar* bk = b + k * ldb;
#  pragma GCC unroll 8
    for (int j = 0; j < NB; ++j) {
      const V bj = bk[j] * ones;
#  pragma GCC unroll 8
      for (int v = 0; v < 2 * R; ++v) acc[j][v] += av[v] * bj;
    }
  }
#  pragma GCC unroll 8
  for (int j = 0; j < NB; ++j) {
#  pragma GCC unroll 4
    for (int r = 0; r < R; ++r) {
      store_vector(tile + r * ts + j * P, acc[j][2 * r]);
      store_vector(tile + r * ts + j * P + L, acc[j][2 * r + 1]);
    }
  }
#else
  for (int q = 0; q < R; ++q) {
    for (sidx k = 0; k < kn; ++k) {
      for (int j = 0; j < NB; ++j) {
        const Scalar bj = b[k * ldb + j];
        for (int r = 0; r < P; ++r)
          tile[q * ts + j * P + r] +=
              streamed_widen<Scalar, F>(a[q * ps + k * P + streamed_position<Scalar>(F, r)]) * bj;
      }
    }
  }
#endif
}
}  // namespace detail

/// A left GEMM operand W [M, K] packed once for streaming (see the file comment), in full or
/// 16-bit storage. Immutable after create(); run() may be called concurrently.
template <class Scalar>
class StreamedMatrix {
 public:
  using Index = std::ptrdiff_t;
  using Blocking = detail::StreamedBlocking<Scalar>;

  StreamedMatrix() = default;

  /// Packs op(W): W[m,k] = src[m*ld + k] (Transpose::no) or src[k*ld + m] (yes), stored in `format`
  /// (16-bit formats round to nearest even).
  [[nodiscard]] static Result<StreamedMatrix> create(const Scalar* src, Index M, Index K, Index ld,
                                                     Transpose t, StreamedFormat format) {
    if (M < 0 || K < 0 || ld < (t == Transpose::no ? K : M) || (M > 0 && K > 0 && src == nullptr))
      return make_error(ErrorCode::invalid_argument,
                        "StreamedMatrix: bad shape or leading dimension (M " + std::to_string(M) +
                            ", K " + std::to_string(K) + ", ld " + std::to_string(ld) + ")");
    constexpr int P = Blocking::P;
    StreamedMatrix w;
    w.M_ = M;
    w.K_ = K;
    w.format_ = format;
    const Index panels = (M + P - 1) / P;
    const auto n = to_size(panels * P * K);
    w.elem_bytes_ = format == StreamedFormat::full ? sizeof(Scalar) : sizeof(std::uint16_t);
    w.count_ = n;
    // Aligned: panel rows start on cache lines.
    ADAPT3R_TRY(w.storage_, Workspace::create(n * w.elem_bytes_));
    // Workspace::create zero-fills, which is the padding rows' value in both formats.
    Scalar* full = reinterpret_cast<Scalar*>(w.storage_.data());
    auto* half = reinterpret_cast<std::uint16_t*>(w.storage_.data());
    for (Index p = 0; p < panels; ++p) {
      for (Index k = 0; k < K; ++k) {
        for (int r = 0; r < P; ++r) {
          const Index m = p * P + r;
          if (m >= M) continue;
          const Scalar v = t == Transpose::no ? src[m * ld + k] : src[k * ld + m];
          const auto i = to_size((p * K + k) * P + detail::streamed_position<Scalar>(format, r));
          if (format == StreamedFormat::full) {
            full[i] = v;
          } else {
            const auto f = static_cast<float>(v);
            half[i] = format == StreamedFormat::bfloat16 ? float_to_bfloat16_bits(f)
                                                         : float_to_half_bits(f);
          }
        }
      }
    }
    return w;
  }

  [[nodiscard]] Index rows() const noexcept { return M_; }
  [[nodiscard]] Index depth() const noexcept { return K_; }
  [[nodiscard]] StreamedFormat format() const noexcept { return format_; }
  /// Bytes of the packed elements: what one run() reads from memory (per pass over W).
  [[nodiscard]] std::size_t bytes() const noexcept { return count_ * elem_bytes_; }

  /// The row stride run() needs in B for N columns: N rounded up to 1, 2, 4, 8, then to a multiple of 8.
  [[nodiscard]] static constexpr Index padded_columns(Index N) noexcept {
    constexpr Index g = Blocking::max_group;
    if (N > g) return (N + g - 1) / g * g;
    Index p = 1;
    while (p < N) p *= 2;
    return p;
  }

  /// C[M, N] (row stride ldc) = epilogue(W · B) for B [K, N] stored k-major with row stride
  /// ldb >= padded_columns(N); B's padding columns are read (they must be readable, any value)
  /// but never reach C. @pre C does not alias B. No allocation; never throws.
  void run(Index N, const Scalar* B, Index ldb, Scalar* C, Index ldc,
           const GemmEpilogue<Scalar>& epi, ThreadPool* pool) const noexcept {
    ADAPT3R_ASSERT(N >= 0 && ldb >= padded_columns(N) && ldc >= N,
                   "StreamedMatrix::run: bad shape");
    if (M_ == 0 || N == 0) return;
    switch (format_) {
      case StreamedFormat::full:
        dispatch<StreamedFormat::full>(reinterpret_cast<const Scalar*>(storage_.data()), N, B, ldb,
                                       C, ldc, epi, pool);
        break;
      case StreamedFormat::bfloat16:
        dispatch<StreamedFormat::bfloat16>(half_data(), N, B, ldb, C, ldc, epi, pool);
        break;
      case StreamedFormat::float16:
        dispatch<StreamedFormat::float16>(half_data(), N, B, ldb, C, ldc, epi, pool);
        break;
    }
  }

 private:
  [[nodiscard]] const std::uint16_t* half_data() const noexcept {
    return reinterpret_cast<const std::uint16_t*>(storage_.data());
  }

  template <StreamedFormat F>
  void dispatch(const detail::streamed_storage_t<Scalar, F>* a, Index N, const Scalar* B, Index ldb,
                Scalar* C, Index ldc, const GemmEpilogue<Scalar>& epi,
                ThreadPool* pool) const noexcept {
    constexpr int P = Blocking::P;
    const Index panels = (M_ + P - 1) / P;
    const Index threads = pool ? pool->threads() : 1;
    const Index parts = std::min<Index>(threads, panels);
    auto region = [&](std::size_t begin, std::size_t end) {
      for (std::size_t q = begin; q < end; ++q) {
        const auto [p0, p1] = ThreadPool::partition(to_size(panels), to_size(parts), q);
        const auto last = static_cast<Index>(p1);
        auto p = static_cast<Index>(p0);
        if constexpr (Blocking::quad_group > 0) {
          if (N <= Blocking::quad_group) {
            for (; p + 3 < last; p += 4) panel<F, 4>(a, p, N, B, ldb, C, ldc, epi);
          }
        }
        if (N <= Blocking::paired_group) {
          for (; p + 1 < last; p += 2) panel<F, 2>(a, p, N, B, ldb, C, ldc, epi);
        }
        for (; p < last; ++p) panel<F, 1>(a, p, N, B, ldb, C, ldc, epi);
      }
    };
    if (parts <= 1 || pool == nullptr)
      region(0, 1);
    else
      pool->parallel_for(to_size(parts), region);
  }

  // `groups` register tiles of NB columns, then (NR > 0) one of NR columns after them, each slice
  // of W read from memory once and from L1 by the other tiles.
  template <StreamedFormat F, int NB, int R, int NR = 0>
  static void slices(const detail::streamed_storage_t<Scalar, F>* a, Index K, const Scalar* b,
                     Index ldb, Index groups, Scalar* tile, Index tile_stride) noexcept {
    constexpr int P = Blocking::P;
    for (Index k0 = 0; k0 < K; k0 += Blocking::KS) {
      const Index kn = std::min<Index>(Blocking::KS, K - k0);
      for (Index g = 0; g < groups; ++g)
        detail::streamed_slice<Scalar, F, NB, R>(a + k0 * P, K * P, kn, b + k0 * ldb + g * NB, ldb,
                                                 tile + g * NB * P, tile_stride);
      if constexpr (NR > 0)
        detail::streamed_slice<Scalar, F, NR, R>(a + k0 * P, K * P, kn, b + k0 * ldb + groups * NB,
                                                 ldb, tile + groups * NB * P, tile_stride);
    }
  }

  // Rows [p·P, (p + R)·P) of C (R panels side by side), column block by column block.
  template <StreamedFormat F, int R>
  void panel(const detail::streamed_storage_t<Scalar, F>* a_all, Index p, Index N, const Scalar* B,
             Index ldb, Scalar* C, Index ldc, const GemmEpilogue<Scalar>& epi) const noexcept {
    constexpr int P = Blocking::P;
    constexpr Index max_cols = R == 1   ? Blocking::max_columns
                               : R == 2 ? Blocking::paired_group
                                        : Blocking::quad_group;
    constexpr Index ts = max_cols * P;
    const auto* a = a_all + p * K_ * P;
    alignas(64) Scalar tile[R * ts];
    for (Index c0 = 0; c0 < N; c0 += max_cols) {
      const Index nc = std::min<Index>(max_cols, N - c0);
      const Index width = padded_columns(nc);
      for (int q = 0; q < R; ++q) {
        for (Index i = 0; i < width * P; ++i) tile[q * ts + i] = Scalar(0);
      }
      const Scalar* b = K_ > 0 ? B + c0 : B;  // K = 0: B may be empty (null)
      switch (std::min<Index>(width, Blocking::max_group)) {
        case 1:
          slices<F, 1, R>(a, K_, b, ldb, 1, tile, ts);
          break;
        case 2:
          slices<F, 2, R>(a, K_, b, ldb, 1, tile, ts);
          break;
        case 4:
          if constexpr (R == 1 || (R == 2 && Blocking::paired_group >= 4))
            slices<F, 4, R>(a, K_, b, ldb, 1, tile, ts);
          break;
        default:
          // More than 8 columns: tiles of 8, and the last 1, 2 or 4 in a tile of that width rather
          // than of 8 (Diffusion Policy's FiLM rows for 10 timesteps: 10 columns of products,
          // not 16). Every C[m, n] is the same sum either way.
          if constexpr (R == 1) {
            const Index full = nc / 8, rest = nc % 8;
            if (rest == 1)
              slices<F, 8, 1, 1>(a, K_, b, ldb, full, tile, ts);
            else if (rest == 2)
              slices<F, 8, 1, 2>(a, K_, b, ldb, full, tile, ts);
            else if (rest == 3 || rest == 4)
              slices<F, 8, 1, 4>(a, K_, b, ldb, full, tile, ts);
            else
              slices<F, 8, 1>(a, K_, b, ldb, width / 8, tile, ts);
          }
          break;
      }
      const bool add_c = epi.accumulate;
      for (int q = 0; q < R; ++q) {
        const Index m0 = (p + q) * P;
        const int rows = static_cast<int>(std::min<Index>(P, M_ - m0));
        for (int r = 0; r < rows; ++r) {
          Scalar* cr = C + (m0 + r) * ldc + c0;
          for (Index j = 0; j < nc; ++j) {
            Scalar v = tile[q * ts + j * P + r];
            if (add_c) v = cr[j] + v;
            if (epi.row_bias) v = v + epi.row_bias[m0 + r];
            if (epi.col_bias) v = v + epi.col_bias[c0 + j];
            if (epi.activation == GemmActivation::relu) v = v > Scalar(0) ? v : Scalar(0);
            cr[j] = v;
          }
        }
      }
    }
  }

  Workspace storage_;
  std::size_t count_ = 0, elem_bytes_ = sizeof(Scalar);
  Index M_ = 0, K_ = 0;
  StreamedFormat format_ = StreamedFormat::full;
};

}  // namespace adapt3r
