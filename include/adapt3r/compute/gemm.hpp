// SPDX-License-Identifier: MIT
// Allocation-free, cache-blocked GEMM (C = op(A)·op(B) + epilogue), deterministic for any thread count.
//
// Layout: every matrix is row-major with a leading dimension (elements between rows). op(X) is X
// or Xᵀ (Transpose::yes), so y = x·Wᵀ + b for a PyTorch Linear weight W [out, in] is
// gemm(x, Transpose::no, W, Transpose::yes) with a column bias.
//
// Algorithm: the classic Goto/BLIS blocking. B is packed in KC×NR micro-panels, A in KC×MR
// micro-panels, and a MR×NR register tile accumulates each product in plain C++ loops that
// GCC and clang vectorise for the target's widest vectors (SSE/AVX2/AVX-512, NEON): no
// intrinsics. Operands that do not change (weights) can be packed once at load (PackedMatrix).
//
// Determinism: every element of C is accumulated over k in the same order, in KC-sized blocks
// whose boundaries depend only on K, whatever the thread count or tile position (edge tiles run
// the same kernel on zero-padded panels). Threads split the rows or columns of C, never K, so
// the result is bitwise identical for 1, 2, 3, ... threads.
//
// ODR note: MR, NR and the packed layout depend on the target's vector width, so all translation
// units that share a PackedMatrix must be compiled for the same instruction set.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"

namespace adapt3r {

/// Whether an operand is used as stored (no) or transposed (yes).
enum class Transpose : std::uint8_t { no, yes };

/// Activation applied by the GEMM epilogue, after the biases.
enum class GemmActivation : std::uint8_t { none, relu };

/// What the GEMM does with each finished element v = Σ_k op(A)[m,k]·op(B)[k,n]:
/// C[m,n] = act((accumulate ? C[m,n] + v : v) + row_bias[m] + col_bias[n]), biases optional.
template <class Scalar>
struct GemmEpilogue {
  bool accumulate = false;           ///< add to C instead of overwriting it (residuals, beta = 1)
  const Scalar* row_bias = nullptr;  ///< M values, one per row of C (a convolution's bias)
  const Scalar* col_bias = nullptr;  ///< N values, one per column of C (a Linear layer's bias)
  GemmActivation activation = GemmActivation::none;
};

namespace detail {
using gidx = std::ptrdiff_t;

#if defined(__AVX512F__)
inline constexpr int gemm_vector_bytes = 64;
#elif defined(__AVX__)
inline constexpr int gemm_vector_bytes = 32;
#else
inline constexpr int gemm_vector_bytes = 16;  // SSE2, NEON, and the scalar fallback
#endif
}  // namespace detail

/// Compile-time blocking of the GEMM for Scalar on the current target.
/// MR×NR is the register tile (NR two vectors wide); KC the reduction block (a KC×NR panel of B
/// stays in L1); MC×KC of A and KC×NC of B stay in L2 (NC was tuned on the backbone convolutions).
template <class Scalar>
struct GemmBlocking {
  static constexpr int lanes = detail::gemm_vector_bytes / static_cast<int>(sizeof(Scalar));
  static constexpr int NR = 2 * lanes;
  static constexpr int MR = detail::gemm_vector_bytes >= 64 ? 8 : 6;
  static constexpr int KC = 256;
  static constexpr int MC = MR * 16;
  static constexpr int NC = NR * 8 < 256 ? 256 : NR * 8;  // a KC×NC block of B stays in L2
};

/// An operand of a GEMM packed once (at load) into the micro-kernel's layout: A panels (MR rows)
/// or B panels (NR columns), per KC block of the reduction, zero-padded at the edges.
template <class Scalar>
class PackedMatrix {
 public:
  enum class Role : std::uint8_t { a, b };
  using Index = std::ptrdiff_t;

  PackedMatrix() = default;

  /// Packs the left operand op(A) [M, K]: A[m,k] = src[m*ld + k] (no) or src[k*ld + m] (yes).
  [[nodiscard]] static Result<PackedMatrix> pack_a(const Scalar* src, Index M, Index K, Index ld,
                                                   Transpose t) {
    return make(Role::a, src, M, K, ld, t == Transpose::no);
  }
  /// Packs the right operand op(B) [K, N]: B[k,n] = src[k*ld + n] (no) or src[n*ld + k] (yes);
  /// a PyTorch Linear weight [out, in] is pack_b(W, in, out, in, Transpose::yes).
  [[nodiscard]] static Result<PackedMatrix> pack_b(const Scalar* src, Index K, Index N, Index ld,
                                                   Transpose t) {
    return make(Role::b, src, N, K, ld, t == Transpose::yes);
  }

  [[nodiscard]] Role role() const noexcept { return role_; }
  /// Returns M (role a) or N (role b): the non-reduction extent.
  [[nodiscard]] Index extent() const noexcept { return extent_; }
  /// Returns K, the reduction extent.
  [[nodiscard]] Index depth() const noexcept { return depth_; }
  [[nodiscard]] const Scalar* data() const noexcept {
    return reinterpret_cast<const Scalar*>(storage_.data());
  }
  [[nodiscard]] bool empty() const noexcept { return extent_ == 0 || depth_ == 0; }

 private:
  // `x_major`: element (x, k) is at src[x*ld + k] (else at src[k*ld + x]).
  static Result<PackedMatrix> make(Role role, const Scalar* src, Index X, Index K, Index ld,
                                   bool x_major) {
    using B = GemmBlocking<Scalar>;
    const int R = role == Role::a ? B::MR : B::NR;
    if (X < 0 || K < 0 || ld < (x_major ? K : X) || (X > 0 && K > 0 && src == nullptr)) {
      return make_error(ErrorCode::invalid_argument,
                        "PackedMatrix: bad shape or leading dimension (extent " +
                            std::to_string(X) + ", depth " + std::to_string(K) + ", ld " +
                            std::to_string(ld) + ")");
    }
    PackedMatrix p;
    p.role_ = role;
    p.extent_ = X;
    p.depth_ = K;
    const Index x_pad = (X + R - 1) / R * R;
    ADAPT3R_TRY(p.storage_, Workspace::create(to_size(x_pad * K) * sizeof(Scalar)));
    Scalar* dst = reinterpret_cast<Scalar*>(p.storage_.data());
    for (Index k0 = 0; k0 < K; k0 += B::KC) {
      const Index kc = std::min<Index>(B::KC, K - k0);
      Scalar* block = dst + k0 * x_pad;
      for (Index x0 = 0; x0 < X; x0 += R) {
        pack_panel(block + (x0 / R) * kc * R, src, R, x0, X, k0, kc, x_major ? ld : 1,
                   x_major ? 1 : ld);
      }
    }
    return p;
  }

  static void pack_panel(Scalar* dst, const Scalar* src, int R, Index x0, Index X, Index k0,
                         Index kc, Index sx, Index sk) noexcept {
    for (Index k = 0; k < kc; ++k) {
      for (int r = 0; r < R; ++r) {
        const Index x = x0 + r;
        dst[k * R + r] = x < X ? src[x * sx + (k0 + k) * sk] : Scalar(0);
      }
    }
  }

  Workspace storage_;
  Index extent_ = 0;
  Index depth_ = 0;
  Role role_ = Role::a;
};

namespace detail {

/// Packs rows/columns [x0, x0 + xn) × reduction [k0, k0 + kc) of a strided operand into
/// consecutive R-wide panels ([kc][R] each, zero-padded past `X`).
template <class Scalar, int R>
void pack_strided(Scalar* ADAPT3R_RESTRICT dst, const Scalar* ADAPT3R_RESTRICT src, gidx sx,
                  gidx sk, gidx X, gidx k0, gidx kc, gidx x0, gidx xn) noexcept {
  for (gidx p0 = x0; p0 < x0 + xn; p0 += R) {
    const int valid = static_cast<int>(std::min<gidx>(R, X - p0));
    if (sx == 1) {  // the R values of one k are contiguous: copy rows of the panel
      for (gidx k = 0; k < kc; ++k) {
        const Scalar* s = src + p0 + (k0 + k) * sk;
        Scalar* d = dst + k * R;
        if (valid == R) {
          for (int r = 0; r < R; ++r) d[r] = s[r];
        } else {
          for (int r = 0; r < R; ++r) d[r] = r < valid ? s[r] : Scalar(0);
        }
      }
    } else {  // each x is a contiguous run over k (sk == 1 in practice): the R runs side by side,
      // k by k, so that both reads and writes are sequential (run by run, the writes were R apart:
      // 2.6x slower for the pooling MLP's 512 x 180 activations)
      const Scalar* s = src + p0 * sx + k0 * sk;
      if (valid == R) {
        for (gidx k = 0; k < kc; ++k) {
          for (int r = 0; r < R; ++r) dst[k * R + r] = s[r * sx + k * sk];
        }
      } else {
        for (gidx k = 0; k < kc; ++k) {
          for (int r = 0; r < R; ++r) dst[k * R + r] = r < valid ? s[r * sx + k * sk] : Scalar(0);
        }
      }
    }
    dst += kc * R;
  }
}

/// A strided operand packed on the fly into the scratch buffer.
template <class Scalar, int R>
struct StridedOperand {
  static constexpr bool needs_scratch = true;
  static constexpr bool row_addressed = false;
  static constexpr int width = R;
  const Scalar* src;
  gidx sx, sk, X;
  const Scalar* block(Scalar* scratch, gidx k0, gidx kc, gidx x0, gidx xn) const noexcept {
    pack_strided<Scalar, R>(scratch, src, sx, sk, X, k0, kc, x0, xn);
    return scratch;
  }
};

/// A PackedMatrix: blocks are read in place.
template <class Scalar, int R>
struct PrepackedOperand {
  static constexpr bool needs_scratch = false;
  static constexpr bool row_addressed = false;
  static constexpr int width = R;
  const Scalar* data;
  gidx x_pad;
  const Scalar* block(Scalar*, gidx k0, gidx kc, gidx x0, gidx) const noexcept {
    return data + k0 * x_pad + (x0 / R) * kc * R;
  }
};

template <class Scalar, int R>
PrepackedOperand<Scalar, R> prepacked(const PackedMatrix<Scalar>& p) noexcept {
  return {p.data(), (p.extent() + R - 1) / R * R};
}

#if defined(__GNUC__) || defined(__clang__)
/// Unaligned vector load and store of consecutive elements: the instruction a memcpy into a
/// vector compiles to, but sanitizers check it inline rather than through their memcpy
/// interceptor (one call per k of a micro-kernel: about a quarter of an ASan run's time).
template <class V, class T>
inline V load_vector(const T* p) noexcept {
  typedef V Unaligned __attribute__((aligned(alignof(T)), may_alias));
  return *reinterpret_cast<const Unaligned*>(p);
}
template <class V, class T>
inline void store_vector(T* p, V v) noexcept {
  typedef V Unaligned __attribute__((aligned(alignof(T)), may_alias));
  *reinterpret_cast<Unaligned*>(p) = v;
}
#endif

/// Row k of a packed kc×NR panel.
template <class Scalar, int NR>
struct PanelRows {
  const Scalar* b;
  const Scalar* operator()(gidx k) const noexcept { return b + k * NR; }
};

/// Row k of a B block read in place: base + offset[k].
template <class Scalar>
struct OffsetRows {
  const Scalar* base;
  const gidx* offset;
  const Scalar* operator()(gidx k) const noexcept { return base + offset[k]; }
};

/// Where micro_kernel puts a finished tile: into acc (c == nullptr), for store_tile to write, or
/// for a full MR×NR tile straight into C through store_tile's epilogue, operation for operation.
template <class Scalar>
struct TileOut {
  Scalar* c = nullptr;
  gidx ldc = 0;
  bool add_c = false;                ///< C + tile (a later K block, or an accumulating epilogue)
  bool last = false;                 ///< the last K block: biases and activation follow
  const Scalar* row_bias = nullptr;  ///< at the tile's first row
  const Scalar* col_bias = nullptr;  ///< at the tile's first column
  bool relu = false;
};

/// Returns the TileOut that stores the full tile at c, rows from m0 and columns from n0, the way
/// store_tile would.
template <class Scalar>
TileOut<Scalar> tile_out(Scalar* c, gidx ldc, bool first, bool last,
                         const GemmEpilogue<Scalar>& epi, gidx m0, gidx n0) noexcept {
  TileOut<Scalar> out;
  out.c = c;
  out.ldc = ldc;
  out.add_c = !first || epi.accumulate;
  out.last = last;
  out.row_bias = epi.row_bias ? epi.row_bias + m0 : nullptr;
  out.col_bias = epi.col_bias ? epi.col_bias + n0 : nullptr;
  out.relu = epi.activation == GemmActivation::relu;
  return out;
}

/// acc = Σ_k a[k][:] ⊗ row(k)[:] over one MR×kc micro-panel of A and kc rows of NR values of B,
/// row(k) pointing at row k's NR consecutive values: a packed panel's row (PanelRows) or a row
/// read in place (OffsetRows, the convolutions' patches).
///
/// GCC and clang get the tile as generic vectors (vector_size: portable to every target they
/// support, no intrinsics), so each a[k][i] is a broadcast feeding NR/lanes FMAs; left to
/// itself GCC 12 loads the MR values of a[k] as one vector and shuffles each lane out, which
/// costs a shuffle per broadcast. Other compilers run the plain loops.
/// `AS` is the A panel's stride per k: MR, or a taller panel's height when only its first MR
/// rows are computed (gemm_region_tile_order's short last panel).
template <class Scalar, int MR, int NR, class Rows, int AS = MR>
inline void micro_kernel(gidx kc, const Scalar* ADAPT3R_RESTRICT a, const Rows& row,
                         Scalar (&acc)[MR][NR], const TileOut<Scalar>& out = {}) noexcept {
#if defined(__GNUC__) || defined(__clang__)
  // Narrow tiles (short outputs, see gemm_narrow_width) use one narrower vector.
  constexpr int bytes = NR * static_cast<int>(sizeof(Scalar)) < gemm_vector_bytes
                            ? NR * static_cast<int>(sizeof(Scalar))
                            : gemm_vector_bytes;
  constexpr int L = bytes / static_cast<int>(sizeof(Scalar));
  constexpr int NV = NR / L;
  static_assert(NR % L == 0 && (bytes & (bytes - 1)) == 0,
                "gemm: NR must be a power-of-two multiple of the vector width");
  typedef Scalar V __attribute__((vector_size(bytes)));
  // The splat of A's element is `x * ones`, which compilers fold to one broadcast load. The
  // former `V{} + x` kept a scalar add of 0 per row and k (x + 0 is not x for x = -0), a fifth of
  // the tile's instructions; the sums are the same bits (c starts at +0, so a -0 product never
  // shows).
  const V ones = V{} + Scalar(1);
  V c[MR][NV];
#  pragma GCC unroll 16
  for (int i = 0; i < MR; ++i) {
#  pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) c[i][v] = V{};
  }
  // Four k per iteration (the same operations per accumulator, in the same order): the ACT and
  // BAKU heads 12 % faster, the backbone's convolutions about 1 %.
#  pragma GCC unroll 4
  for (gidx k = 0; k < kc; ++k) {
    V bv[NV];
    const Scalar* bk = row(k);
#  pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) bv[v] = load_vector<V>(bk + v * L);
#  pragma GCC unroll 16
    for (int i = 0; i < MR; ++i) {
      const V ai = a[k * AS + i] * ones;
#  pragma GCC unroll 8
      for (int v = 0; v < NV; ++v) c[i][v] += ai * bv[v];
    }
  }
  if (out.c != nullptr) {  // a full tile: store_tile's operations, in its order, on registers
#  pragma GCC unroll 16
    for (int i = 0; i < MR; ++i) {
      Scalar* ci = out.c + i * out.ldc;
#  pragma GCC unroll 8
      for (int v = 0; v < NV; ++v) {
        V x = c[i][v];
        if (out.add_c) x = load_vector<V>(ci + v * L) + x;
        if (out.last) {
          if (out.row_bias) x = x + out.row_bias[i] * ones;
          if (out.col_bias) x = x + load_vector<V>(out.col_bias + v * L);
          if (out.relu) x = x > V{} ? x : V{};
        }
        store_vector(ci + v * L, x);
      }
    }
    return;
  }
#  pragma GCC unroll 16
  for (int i = 0; i < MR; ++i) {
#  pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) store_vector(&acc[i][v * L], c[i][v]);
  }
#else
  for (int i = 0; i < MR; ++i) {
    for (int j = 0; j < NR; ++j) acc[i][j] = Scalar(0);
  }
  for (gidx k = 0; k < kc; ++k) {
    const Scalar* ak = a + k * AS;
    const Scalar* bk = row(k);
    for (int i = 0; i < MR; ++i) {
      const Scalar ai = ak[i];
      for (int j = 0; j < NR; ++j) acc[i][j] += ai * bk[j];
    }
  }
#endif
}

/// Writes the valid rows × cols of a tile through the epilogue; the same arithmetic for every
/// tile, full or partial.
template <class Scalar, int MR, int NR>
inline void store_tile(Scalar* c, gidx ldc, int rows, int cols, const Scalar (&acc)[MR][NR],
                       bool first, bool last, const GemmEpilogue<Scalar>& epi, gidx m0,
                       gidx n0) noexcept {
  const bool add_c = !first || epi.accumulate;
  for (int i = 0; i < rows; ++i) {
    Scalar* ci = c + i * ldc;
    const Scalar* ai = acc[i];
    if (add_c) {
      for (int j = 0; j < cols; ++j) ci[j] = ci[j] + ai[j];
    } else {
      for (int j = 0; j < cols; ++j) ci[j] = ai[j];
    }
    if (last) {
      if (epi.row_bias) {
        const Scalar rb = epi.row_bias[m0 + i];
        for (int j = 0; j < cols; ++j) ci[j] = ci[j] + rb;
      }
      if (epi.col_bias) {
        const Scalar* cb = epi.col_bias + n0;
        for (int j = 0; j < cols; ++j) ci[j] = ci[j] + cb[j];
      }
      if (epi.activation == GemmActivation::relu) {
        for (int j = 0; j < cols; ++j) ci[j] = ci[j] > Scalar(0) ? ci[j] : Scalar(0);
      }
    }
  }
}

/// Elements of scratch one participant needs for an M×N×K product (0 for prepacked operands).
template <class Scalar>
constexpr std::size_t gemm_scratch_per_thread(gidx M, gidx N, gidx K, bool a_needs,
                                              bool b_needs) noexcept {
  using B = GemmBlocking<Scalar>;
  const gidx kc = std::min<gidx>(B::KC, K);
  const gidx mc = std::min<gidx>(B::MC, (M + B::MR - 1) / B::MR * B::MR);
  const gidx nc = std::min<gidx>(B::NC, (N + B::NR - 1) / B::NR * B::NR);
  const gidx elems = (a_needs ? mc * kc : 0) + (b_needs ? kc * nc : 0);
  const gidx align = static_cast<gidx>(workspace_alignment / sizeof(Scalar));
  return to_size((elems + align - 1) / align * align);
}

/// Returns what gemm_region reads B through: a row-addressed operand's view of columns
/// [n0, n1), prepared in the participant's scratch; any other operand itself.
template <class BOp, class Scalar>
decltype(auto) bind_region(const BOp& b, Scalar* scratch, gidx n0, gidx n1) noexcept {
  if constexpr (BOp::row_addressed) {
    return b.bind(scratch, n0, n1);
  } else {
    return (b);
  }
}

/// Elements of scratch one participant of gemm_run needs: what gemm_scratch_count() counts, or
/// for a row-addressed B, A's packing block plus what the operand asks for.
template <class Scalar, class AOp, class BOp>
std::size_t gemm_participant_scratch(const BOp& b, gidx M, gidx N, gidx K) noexcept {
  if constexpr (BOp::row_addressed) {
    return gemm_scratch_per_thread<Scalar>(M, N, K, AOp::needs_scratch, false) + b.scratch_count();
  } else {
    return gemm_scratch_per_thread<Scalar>(M, N, K, AOp::needs_scratch, BOp::needs_scratch);
  }
}

/// The longest reduction gemm_region runs tile by tile (gemm_region_tile_order): the offsets of
/// all its patch rows stay on the stack (8 KiB).
inline constexpr gidx kTileOrderMaxK = 1024;

/// Where C's columns are: column n of row m at C[m·ldc + (n / row)·pitch + n % row], `row` a
/// multiple of the B operand's panel width so that no tile straddles two runs. Row-major C is
/// row = pitch = any such multiple (gemm_run's default); C in column panels
/// (nn::FeatureLayout::panels) is row = the panel width, pitch = M·row, ldc = row; a zero-padded
/// image (nn::FeatureLayout::padded) is row = W, pitch = W + 2, ldc = its plane.
struct CColumns {
  gidx row = 0, pitch = 0;  ///< 0: row-major
  /// Returns column n's offset; NR is the panel width (divisions by it are shifts).
  template <int NR>
  [[nodiscard]] gidx offset(gidx n) const noexcept {
    if (row == pitch) return n;
    if (row == NR) return n / NR * pitch + n % NR;
    return n / row * pitch + n % row;
  }
};

/// gemm_region for a prepacked A and a row-addressed B (convolution patches read in place) with
/// K <= kTileOrderMaxK: each column panel runs its K blocks back to back over its MC rows of
/// tiles, so their C (≤ 16 KB) stays in L1 between blocks, where the block-outer order writes
/// and re-reads all of C once per K block; and the panel's block of B (≤ 32 KB) stays in L1
/// across the row tiles (tile after tile, each running all of K, read all of B from L2 per
/// tile: layer1 3×3 360 -> 356 µs, fpn 3×3 327 -> 318 on one thread). Every element sees the
/// same block sums, combined in the same order, so the bits are the same. Full tiles are stored
/// from registers: in this order that measured faster on one and on two threads (stem.conv3 one
/// thread 770 -> 740 µs from the order, -> 710 with the register store).
template <class Scalar, int NR, class AOp, class View>
void gemm_region_tile_order(gidx m0, gidx m1, gidx n0, gidx n1, gidx K, const AOp& a,
                            const View& view, gidx* row_offset, Scalar* C, gidx ldc, CColumns cc,
                            const GemmEpilogue<Scalar>& epi, Scalar* sa) noexcept {
  using B = GemmBlocking<Scalar>;
  constexpr int MR = AOp::width;
  // A last panel of at most MR/2 rows (60 channels: 7 panels and 4 rows) runs an MR/2-row tile
  // on the same packed panel (A stride MR) instead of computing rows of zeros.
  constexpr int H = MR % 2 == 0 ? MR / 2 : MR;
  alignas(64) Scalar acc[MR][NR];
  alignas(64) Scalar acc_half[H][NR];
  view.row_offsets(row_offset, 0, K);
  for (gidx jc = n0; jc < n1; jc += B::NC) {
    const gidx nc = std::min<gidx>(B::NC, n1 - jc);
    for (gidx ic = m0; ic < m1; ic += B::MC) {
      const gidx mc = std::min<gidx>(B::MC, m1 - ic);
      for (gidx jr = 0; jr < nc; jr += NR) {
        const int cols = static_cast<int>(std::min<gidx>(NR, nc - jr));
        const Scalar* panel = view.panel(jc + jr);
        for (gidx pc = 0; pc < K; pc += B::KC) {
          const gidx kc = std::min<gidx>(B::KC, K - pc);
          const bool first = pc == 0, last = pc + kc == K;
          for (gidx ir = 0; ir < mc; ir += MR) {
            const int rows = static_cast<int>(std::min<gidx>(MR, mc - ir));
            Scalar* ctile = C + (ic + ir) * ldc + cc.template offset<NR>(jc + jr);
            const Scalar* apanel = a.block(sa, pc, kc, ic, mc) + (ir / MR) * kc * MR;
            // One tile of `height` rows through `buf`: full tiles from registers, others via buf.
            const auto tile = [&](auto height, auto& buf) {
              constexpr int T = decltype(height)::value;
              const TileOut<Scalar> out =
                  rows == T && cols == NR ? tile_out(ctile, ldc, first, last, epi, ic + ir, jc + jr)
                                          : TileOut<Scalar>{};
              micro_kernel<Scalar, T, NR, OffsetRows<Scalar>, MR>(
                  kc, apanel, OffsetRows<Scalar>{panel, row_offset + pc}, buf, out);
#if defined(__GNUC__) || defined(__clang__)
              if (out.c != nullptr) return;
#endif
              // rows <= T here; min() says so to GCC 12, whose -Warray-bounds otherwise flags
              // the MR/2-row buffer with the MR-row tile's bound.
              store_tile<Scalar, T, NR>(ctile, ldc, std::min(rows, T), cols, buf, first, last, epi,
                                        ic + ir, jc + jr);
            };
            if (H < MR && rows <= H) {
              tile(std::integral_constant<int, H>{}, acc_half);
            } else {
              tile(std::integral_constant<int, MR>{}, acc);
            }
          }
        }
      }
    }
  }
}

/// Computes the C block [m0, m1) × [n0, n1). m0 and n0 must be multiples of MR and the B
/// operand's panel width NR; C's columns are where `cc` says.
template <class Scalar, class AOp, class BOp>
void gemm_region(gidx m0, gidx m1, gidx n0, gidx n1, gidx K, const AOp& a, const BOp& b, Scalar* C,
                 gidx ldc, CColumns cc, const GemmEpilogue<Scalar>& epi, Scalar* scratch) noexcept {
  using B = GemmBlocking<Scalar>;
  // The A operand's panel height: B::MR, or B::MR / 2 for products of at most that many rows
  // (with_short_rows); the per-element sums do not depend on it.
  constexpr int MR = AOp::width, NR = BOp::width;
  static_assert(B::MC % MR == 0 && MR <= B::MR, "gemm: MC must be a multiple of the A panel");
  static_assert(B::NC % NR == 0, "gemm: NC must be a multiple of the B panel width");
  const gidx kc_max = std::min<gidx>(B::KC, K);
  Scalar* sa = scratch;
  Scalar* sb =
      scratch +
      (AOp::needs_scratch ? std::min<gidx>(B::MC, (m1 - m0 + MR - 1) / MR * MR) * kc_max : 0);
  alignas(64) Scalar acc[MR][NR];
  // A row-addressed B operand (a convolution's patches, nn/detail/im2col.hpp) is not packed: it
  // prepares this region's columns in sb once (bind), then row k of the panel at column n is read
  // at view.panel(n) + row_offset[k - pc], whole panels only.
  gidx row_offset[BOp::row_addressed ? kTileOrderMaxK : 1];
  const auto& view = bind_region(b, sb, n0, n1);
  if constexpr (BOp::row_addressed && !AOp::needs_scratch) {
    if (K <= kTileOrderMaxK) {
      gemm_region_tile_order<Scalar, NR>(m0, m1, n0, n1, K, a, view, row_offset, C, ldc, cc, epi,
                                         sa);
      return;
    }
  }
  for (gidx jc = n0; jc < n1; jc += B::NC) {
    const gidx nc = std::min<gidx>(B::NC, n1 - jc);
    for (gidx pc = 0; pc < K; pc += B::KC) {
      const gidx kc = std::min<gidx>(B::KC, K - pc);
      const bool first = pc == 0, last = pc + kc == K;
      const Scalar* bp = nullptr;
      if constexpr (BOp::row_addressed) {
        view.row_offsets(row_offset, pc, kc);
      } else {
        bp = b.block(sb, pc, kc, jc, nc);
      }
      for (gidx ic = m0; ic < m1; ic += B::MC) {
        const gidx mc = std::min<gidx>(B::MC, m1 - ic);
        const Scalar* ap = a.block(sa, pc, kc, ic, mc);
        for (gidx jr = 0; jr < nc; jr += NR) {
          const int cols = static_cast<int>(std::min<gidx>(NR, nc - jr));
          for (gidx ir = 0; ir < mc; ir += MR) {
            const int rows = static_cast<int>(std::min<gidx>(MR, mc - ir));
            const Scalar* apanel = ap + (ir / MR) * kc * MR;
            Scalar* ctile = C + (ic + ir) * ldc + cc.template offset<NR>(jc + jr);
            // Full tiles are stored from registers, through store_tile's arithmetic, when B is
            // prepacked (activations times weights: the round trip through acc cost the pooling
            // MLP 5 % on one thread and 15 % on two) or K is short (one thread: stem.conv1's
            // K = 27 70 -> 55 µs). Where B is packed or built per participant in this order (1×1
            // and packed convolution patches, products of two activations) it gained 3-6 % on one
            // core alone and lost 3-25 % whenever both cores ran (a 1×1 256 -> 64 conv 115 -> 144
            // µs; 1024³ 5.6 -> 5.9 ms), cause not found. In-place patches run tile by tile above.
            const TileOut<Scalar> out =
                rows == MR && cols == NR && (!BOp::needs_scratch || K <= B::KC / 2)
                    ? tile_out(ctile, ldc, first, last, epi, ic + ir, jc + jr)
                    : TileOut<Scalar>{};
            if constexpr (BOp::row_addressed) {
              micro_kernel<Scalar, MR, NR>(
                  kc, apanel, OffsetRows<Scalar>{view.panel(jc + jr), row_offset}, acc, out);
            } else {
              micro_kernel<Scalar, MR, NR>(
                  kc, apanel, PanelRows<Scalar, NR>{bp + (jr / NR) * kc * NR}, acc, out);
            }
#if defined(__GNUC__) || defined(__clang__)
            if (out.c != nullptr) continue;  // micro_kernel stored the full tile
#endif
            store_tile<Scalar, MR, NR>(ctile, ldc, rows, cols, acc, first, last, epi, ic + ir,
                                       jc + jr);
          }
        }
      }
    }
  }
}

/// C = epilogue(0) for an empty reduction (K == 0), C addressed as in gemm_region.
template <class Scalar>
void gemm_empty_reduction(gidx M, gidx N, Scalar* C, gidx ldc, CColumns cc,
                          const GemmEpilogue<Scalar>& epi) noexcept {
  for (gidx m = 0; m < M; ++m) {
    for (gidx n = 0; n < N; ++n) {
      Scalar& c = C[m * ldc + cc.offset<1>(n)];
      Scalar v = epi.accumulate ? c : Scalar(0);
      if (epi.row_bias) v = v + epi.row_bias[m];
      if (epi.col_bias) v = v + epi.col_bias[n];
      if (epi.activation == GemmActivation::relu) v = v > Scalar(0) ? v : Scalar(0);
      c = v;
    }
  }
}

/// Multiply-adds below which gemm_run keeps a product on the calling thread: ~6 µs of work on one
/// core here, several dispatches' worth. Only speed depends on it (a product's result does not
/// depend on its partition).
inline constexpr gidx kGemmParallelMinMacs = gidx(1) << 19;

/// Splits C into at most pool->threads() blocks of whole tiles along its longer tile dimension
/// and runs gemm_region on each. Any operand type with `block()`, `needs_scratch` and
/// `row_addressed` works (the convolutions pass an implicit im2col operand); a row-addressed B
/// has `bind()` and `scratch_count()` instead of `block()`.
/// `columns`: where C's columns are (CColumns); the default is row-major C with leading dimension
/// ldc.
template <class Scalar, class AOp, class BOp>
void gemm_run(gidx M, gidx N, gidx K, const AOp& a, const BOp& b, Scalar* C, gidx ldc,
              const GemmEpilogue<Scalar>& epi, Span<Scalar> scratch, ThreadPool* pool,
              CColumns columns = {}) noexcept {
  constexpr gidx NR = BOp::width;
  constexpr gidx MR = AOp::width;
  ADAPT3R_ASSERT(columns.row % NR == 0, "gemm: C's column runs must hold whole panels");
  const CColumns cc = columns.row == 0 ? CColumns{NR, NR} : columns;
  if (M <= 0 || N <= 0) return;
  if (K <= 0) {
    gemm_empty_reduction(M, N, C, ldc, cc, epi);
    return;
  }
  const gidx pm = (M + MR - 1) / MR, pn = (N + NR - 1) / NR;
  const bool split_n = pn >= pm;
  const gidx tiles = split_n ? pn : pm;
  // Products too small to pay a dispatch (about 1 µs, docs/compute.md) run on the caller.
  // In double: M·N·K can exceed a 32-bit gidx (armhf) where M, N and K do not.
  const bool large = static_cast<double>(M) * static_cast<double>(N) * static_cast<double>(K) >=
                     static_cast<double>(kGemmParallelMinMacs);
  const gidx threads = pool && large ? pool->threads() : 1;
  const gidx parts = std::min<gidx>(threads, tiles);
  const std::size_t per = gemm_participant_scratch<Scalar, AOp>(b, M, N, K);
  ADAPT3R_ASSERT(scratch.size() >= per * to_size(parts),
                 "gemm: scratch smaller than gemm_scratch_count()");
  auto region = [&](std::size_t begin, std::size_t end) {
    for (std::size_t p = begin; p < end; ++p) {
      const auto [t0, t1] = ThreadPool::partition(to_size(tiles), to_size(parts), p);
      Scalar* s = scratch.data() + per * p;
      const gidx a0 = static_cast<gidx>(t0), a1 = static_cast<gidx>(t1);
      if (split_n) {
        gemm_region(0, M, a0 * NR, std::min<gidx>(N, a1 * NR), K, a, b, C, ldc, cc, epi, s);
      } else {
        gemm_region(a0 * MR, std::min<gidx>(M, a1 * MR), 0, N, K, a, b, C, ldc, cc, epi, s);
      }
    }
  };
  if (parts == 1) {
    region(0, 1);
  } else {
    pool->parallel_for(to_size(parts), region);
  }
}

/// Calls f(std::integral_constant<int, R>{}) with the A panel height for an M-row product whose
/// A is packed on the fly: MR, or MR / 2 when M fits in that (BAKU's 4 tokens, single-row
/// heads), so the register tile does not compute half padding. Every height runs the same
/// per-element arithmetic, so the choice never changes a result.
template <class Scalar, class F>
void with_short_rows(gidx M, F&& f) {
  constexpr int MR = GemmBlocking<Scalar>::MR;
  if constexpr (MR % 2 == 0) {
    if (M <= MR / 2) {
      f(std::integral_constant<int, MR / 2>{});
      return;
    }
  }
  f(std::integral_constant<int, MR>{});
}

/// Calls f(std::integral_constant<int, R>{}) with the B panel width for an N-column product:
/// NR, or NR/2 or NR/4 when N is that short (DP's Conv1d at T = 4…16), so a register tile does
/// not compute mostly padding. Every width runs the same per-element arithmetic, so the choice
/// never changes a result.
template <class Scalar, class F>
void with_panel_width(gidx N, F&& f) noexcept {
  constexpr int NR = GemmBlocking<Scalar>::NR;
  constexpr int min_width = 16 / static_cast<int>(sizeof(Scalar));  // one 16-byte vector
  if constexpr (NR / 4 >= min_width) {
    if (N <= NR / 4) return f(std::integral_constant<int, NR / 4>{});
  }
  if constexpr (NR / 2 >= min_width) {
    if (N <= NR / 2) return f(std::integral_constant<int, NR / 2>{});
  }
  f(std::integral_constant<int, NR>{});
}

template <class Scalar, int R>
StridedOperand<Scalar, R> strided_a(const Scalar* A, gidx M, gidx lda, Transpose t) noexcept {
  return t == Transpose::no ? StridedOperand<Scalar, R>{A, lda, 1, M}
                            : StridedOperand<Scalar, R>{A, 1, lda, M};
}
template <class Scalar, int R>
StridedOperand<Scalar, R> strided_b(const Scalar* B, gidx N, gidx ldb, Transpose t) noexcept {
  return t == Transpose::no ? StridedOperand<Scalar, R>{B, 1, ldb, N}
                            : StridedOperand<Scalar, R>{B, ldb, 1, N};
}

}  // namespace detail

/// Returns the scratch elements gemm() needs for an M×N×K product on `threads` participants.
/// Pass a_packed / b_packed when that operand is a PackedMatrix (it needs no packing buffer).
template <class Scalar>
[[nodiscard]] constexpr std::size_t gemm_scratch_count(std::ptrdiff_t M, std::ptrdiff_t N,
                                                       std::ptrdiff_t K, int threads,
                                                       bool a_packed = false,
                                                       bool b_packed = false) noexcept {
  return detail::gemm_scratch_per_thread<Scalar>(M, N, K, !a_packed, !b_packed) *
         to_size(threads < 1 ? 1 : threads);
}

/// C[M,N] = epilogue(op(A)[M,K] · op(B)[K,N]); all row-major with leading dimensions.
/// @param scratch at least gemm_scratch_count<Scalar>(M, N, K, pool ? pool->threads() : 1)
/// @param pool    nullptr or a pool; results do not depend on its thread count.
/// @pre C does not alias A or B. Never allocates, never throws.
template <class Scalar>
void gemm(std::ptrdiff_t M, std::ptrdiff_t N, std::ptrdiff_t K, const Scalar* A, std::ptrdiff_t lda,
          Transpose ta, const Scalar* B, std::ptrdiff_t ldb, Transpose tb, Scalar* C,
          std::ptrdiff_t ldc, const GemmEpilogue<Scalar>& epi, Span<Scalar> scratch,
          ThreadPool* pool = nullptr) noexcept {
  using Bk = GemmBlocking<Scalar>;
  ADAPT3R_ASSERT(M >= 0 && N >= 0 && K >= 0 && ldc >= N, "gemm: bad shape");
  ADAPT3R_ASSERT(lda >= (ta == Transpose::no ? K : M) && ldb >= (tb == Transpose::no ? N : K),
                 "gemm: leading dimension too small");
  detail::with_short_rows<Scalar>(M, [&](auto mr) {
    detail::gemm_run(M, N, K, detail::strided_a<Scalar, decltype(mr)::value>(A, M, lda, ta),
                     detail::strided_b<Scalar, Bk::NR>(B, N, ldb, tb), C, ldc, epi, scratch, pool);
  });
}

/// C[M,N] = epilogue(op(A)[M,K] · B) with B a PackedMatrix of role b (K = B.depth(), N = B.extent()).
template <class Scalar>
void gemm(std::ptrdiff_t M, const Scalar* A, std::ptrdiff_t lda, Transpose ta,
          const PackedMatrix<Scalar>& B, Scalar* C, std::ptrdiff_t ldc,
          const GemmEpilogue<Scalar>& epi, Span<Scalar> scratch,
          ThreadPool* pool = nullptr) noexcept {
  using Bk = GemmBlocking<Scalar>;
  const std::ptrdiff_t K = B.depth(), N = B.extent();
  ADAPT3R_ASSERT(B.role() == PackedMatrix<Scalar>::Role::b, "gemm: B must be packed with pack_b");
  ADAPT3R_ASSERT(M >= 0 && ldc >= N && lda >= (ta == Transpose::no ? K : M), "gemm: bad shape");
  detail::with_short_rows<Scalar>(M, [&](auto mr) {
    detail::gemm_run(M, N, K, detail::strided_a<Scalar, decltype(mr)::value>(A, M, lda, ta),
                     detail::prepacked<Scalar, Bk::NR>(B), C, ldc, epi, scratch, pool);
  });
}

/// C[M,N] = epilogue(A · op(B)[K,N]) with A a PackedMatrix of role a (M = A.extent(), K = A.depth()).
template <class Scalar>
void gemm(const PackedMatrix<Scalar>& A, std::ptrdiff_t N, const Scalar* B, std::ptrdiff_t ldb,
          Transpose tb, Scalar* C, std::ptrdiff_t ldc, const GemmEpilogue<Scalar>& epi,
          Span<Scalar> scratch, ThreadPool* pool = nullptr) noexcept {
  using Bk = GemmBlocking<Scalar>;
  const std::ptrdiff_t M = A.extent(), K = A.depth();
  ADAPT3R_ASSERT(A.role() == PackedMatrix<Scalar>::Role::a, "gemm: A must be packed with pack_a");
  ADAPT3R_ASSERT(N >= 0 && ldc >= N && ldb >= (tb == Transpose::no ? N : K), "gemm: bad shape");
  detail::with_panel_width<Scalar>(N, [&](auto width) {
    detail::gemm_run(M, N, K, detail::prepacked<Scalar, Bk::MR>(A),
                     detail::strided_b<Scalar, decltype(width)::value>(B, N, ldb, tb), C, ldc, epi,
                     scratch, pool);
  });
}

}  // namespace adapt3r
