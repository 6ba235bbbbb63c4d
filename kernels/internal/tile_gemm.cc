// The register-tile products behind MatMulBias and the fast Gemm (kernels/internal/matmul.h):
// row tiles whose outputs stay in vector registers, the padded column tail, and the per-thread
// scratch for the padded tail and a transposed operand.
//
// The per-ISA unit: kernels/CMakeLists.txt compiles this file once per kernel ISA (baseline,
// AVX2 + FMA, AVX-512) with that ISA's -m flags and PACKTREE_ISA_NS set to its namespace
// (isa_baseline, isa_avx2, isa_avx512; isa_native in a -march=native build), and
// tile_dispatch.cc calls the one kernel_path.h's GetIsa() names. So that no instance compiled
// with wider instructions can replace a narrower one at link time (docs/kernels.md, "Kernel
// ISA chosen at run time"), everything here is in PACKTREE_ISA_NS, all but the entry points in
// an anonymous namespace inside it, and the unit calls no inline function or template of a
// shared header that is not inlined (kernels_isa_symbols_test checks the objects with nm).
#include <cstring>

#include "kernels/internal/isa_units.h"

#if !defined(PACKTREE_ISA_NS)
#error \
    "kernels/internal/tile_gemm.cc is compiled per ISA with PACKTREE_ISA_NS set (kernels/CMakeLists.txt)"
#endif

namespace packtree::kernels::internal::PACKTREE_ISA_NS {
namespace {

// Vector width of the build (the default build is portable SSE2; PACKTREE_NATIVE widens it).
#if defined(__AVX512F__)
constexpr int kVectorBytes = 64;
#elif defined(__AVX__)
constexpr int kVectorBytes = 32;
#else
constexpr int kVectorBytes = 16;
#endif

template <typename T>
struct Vector;
template <>
struct Vector<float> {
  typedef float Type __attribute__((vector_size(kVectorBytes)));
};
template <>
struct Vector<double> {
  typedef double Type __attribute__((vector_size(kVectorBytes)));
};

template <typename T>
inline typename Vector<T>::Type Load(const T* p) {
  typename Vector<T>::Type v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}

template <typename T>
inline void Store(T* p, typename Vector<T>::Type v) {
  std::memcpy(p, &v, sizeof(v));
}

template <typename T>
inline typename Vector<T>::Type Activate(typename Vector<T>::Type v, Activation act, T slope) {
  using V = typename Vector<T>::Type;
  const V zero{};
  if (act == Activation::kRelu) return v > zero ? v : zero;
  if (act == Activation::kLeakyRelu) return v > zero ? v : slope * v;
  return v;  // identity (tanh is applied after the product)
}

// The activations the tile epilogue applies in registers (the same expressions as
// ActivationForward, so the values agree bit for bit).
inline bool Fusable(Activation act) { return act != Activation::kTanh; }

// y rows [0, kRows) x columns [j0, j0 + kVecs * lanes): accumulators in registers; every
// element is bias + x[., 0] w[0, .] + x[., 1] w[1, .] + ... in this order, then the
// activation. `partial` > 0 stores only the first `partial` columns of a one-vector tile (the
// column tail, whose w and bias were padded with zeros to a full vector).
// kTransX: x element (r, k) is x[k * ldx + r] (x^T, for the weight gradients); accumulate:
// start from y instead of the bias (y += ...).
template <typename T, int kRows, int kVecs, bool kTransX = false>
inline void MatMulTile(int in, const T* x, int ldx, const T* w, int ldw, const T* bias, int j0,
                       T* y, int ldy, Activation act, T slope, int partial = 0,
                       bool accumulate = false) {
  using V = typename Vector<T>::Type;
  constexpr int kLanes = kVectorBytes / sizeof(T);
  V acc[kRows][kVecs];
  if (accumulate) {
    for (int r = 0; r < kRows; ++r) {
      const T* yr = y + static_cast<size_t>(r) * ldy + j0;
      for (int v = 0; v < kVecs; ++v) {
        if (partial > 0) {
          T lanes[kLanes] = {};
          for (int j = 0; j < partial; ++j) lanes[j] = yr[j];
          acc[r][v] = Load(lanes);
        } else {
          acc[r][v] = Load(yr + v * kLanes);
        }
      }
    }
  } else {
    for (int v = 0; v < kVecs; ++v) {
      const V b = bias ? Load(bias + j0 + v * kLanes) : V{};
      for (int r = 0; r < kRows; ++r) acc[r][v] = b;
    }
  }
  for (int k = 0; k < in; ++k) {
    const T* wk = w + static_cast<size_t>(k) * ldw + j0;
    V wv[kVecs];
    for (int v = 0; v < kVecs; ++v) wv[v] = Load(wk + v * kLanes);
    for (int r = 0; r < kRows; ++r) {
      const T xv =
          kTransX ? x[static_cast<size_t>(k) * ldx + r] : x[static_cast<size_t>(r) * ldx + k];
      for (int v = 0; v < kVecs; ++v) acc[r][v] += xv * wv[v];
    }
  }
  for (int r = 0; r < kRows; ++r) {
    T* yr = y + static_cast<size_t>(r) * ldy + j0;
    for (int v = 0; v < kVecs; ++v) {
      const V out = Activate<T>(acc[r][v], act, slope);
      if (partial > 0) {
        T lanes[kLanes];
        Store(lanes, out);
        for (int j = 0; j < partial; ++j) yr[j] = lanes[j];
      } else {
        Store(yr + v * kLanes, out);
      }
    }
  }
}

// The column tail (fewer than one vector) with w and bias padded to one vector per row of w.
template <typename T>
struct PaddedTail {
  static constexpr int kLanes = kVectorBytes / sizeof(T);
  static constexpr int kMaxIn = 512;  // beyond this the tail takes the scalar loop
  alignas(kVectorBytes) T w[kMaxIn * kLanes];
  alignas(kVectorBytes) T bias[kLanes];
};

// The scratch of the fast paths: the padded column tail and a transposed copy of an operand
// (W^T in LinearBackward, b^T in TileGemm). These used to be stack arrays (up to 96 KiB per
// call), too much for the small thread stacks a C API or Python caller may run us on; now each
// thread allocates one block on the heap, sized for the largest case, on its first use and keeps
// it for its lifetime, so no call allocates after the first. It holds nothing between calls.
// The tail and the matrix are separate members: TileGemm pads tails of b^T, LinearBackward pads
// tails of W^T.
template <typename T>
struct Scratch {
  PaddedTail<T> tail;
  alignas(kVectorBytes) T matrix[kMaxCopiedMatrix<T>];
};

// Owns a thread's block (new and delete rather than std::unique_ptr: this unit instantiates no
// std template, kernels/internal/isa_local.h).
template <typename T>
struct ScratchOwner {
  Scratch<T>* block = new Scratch<T>();
  ~ScratchOwner() { delete block; }
};

template <typename T>
Scratch<T>& ThreadScratch() {
  thread_local const ScratchOwner<T> owner;
  return *owner.block;
}

// Fills the padded column tail of w (in x out, ldw) in the thread's scratch, or returns null
// when out is a whole number of vectors or in exceeds kMaxIn (scalar tail).
template <typename T>
PaddedTail<T>* PadTail(int in, int out, const T* w, int ldw) {
  using Tail = PaddedTail<T>;
  const int tail_cols = out % Tail::kLanes;
  if (tail_cols == 0 || in > Tail::kMaxIn) return nullptr;
  PaddedTail<T>* padded = &ThreadScratch<T>().tail;
  const int j0 = out - tail_cols;
  for (int k = 0; k < in; ++k) {
    for (int l = 0; l < Tail::kLanes; ++l) {
      padded->w[k * Tail::kLanes + l] =
          l < tail_cols ? w[static_cast<size_t>(k) * ldw + j0 + l] : T(0);
    }
  }
  return padded;
}

// Rows [0, kRows) of y, all columns. tail: the padded column tail, or null (scalar tail).
template <typename T, int kRows, bool kTransX = false>
inline void MatMulRows(int in, int out, const T* x, int ldx, const T* w, int ldw, const T* bias,
                       T* y, int ldy, Activation act, T slope, const PaddedTail<T>* tail,
                       bool accumulate = false) {
  constexpr int kLanes = kVectorBytes / sizeof(T);
  // Wider tiles where there are 32 vector registers (AVX-512): fewer loads per multiply-add.
  constexpr int kWide = kVectorBytes == 64 ? 4 : 2;
  int j0 = 0;
  for (; j0 + kWide * kLanes <= out; j0 += kWide * kLanes) {
    MatMulTile<T, kRows, kWide, kTransX>(in, x, ldx, w, ldw, bias, j0, y, ldy, act, slope, 0,
                                         accumulate);
  }
  if (kWide > 2) {
    for (; j0 + 2 * kLanes <= out; j0 += 2 * kLanes) {
      MatMulTile<T, kRows, 2, kTransX>(in, x, ldx, w, ldw, bias, j0, y, ldy, act, slope, 0,
                                       accumulate);
    }
  }
  for (; j0 + kLanes <= out; j0 += kLanes) {
    MatMulTile<T, kRows, 1, kTransX>(in, x, ldx, w, ldw, bias, j0, y, ldy, act, slope, 0,
                                     accumulate);
  }
  if (j0 == out) return;
  if (tail) {
    MatMulTile<T, kRows, 1, kTransX>(in, x, ldx, tail->w, kLanes, bias ? tail->bias : nullptr, 0,
                                     y + j0, ldy, act, slope, out - j0, accumulate);
    return;
  }
  for (int r = 0; r < kRows; ++r) {
    for (int j = j0; j < out; ++j) {
      T acc = accumulate ? y[static_cast<size_t>(r) * ldy + j] : bias ? bias[j] : T(0);
      for (int k = 0; k < in; ++k) {
        const T xv =
            kTransX ? x[static_cast<size_t>(k) * ldx + r] : x[static_cast<size_t>(r) * ldx + k];
        acc += xv * w[static_cast<size_t>(k) * ldw + j];
      }
      if (!(acc > T(0)) && act != Activation::kIdentity)
        acc = act == Activation::kRelu ? T(0) : slope * acc;
      y[static_cast<size_t>(r) * ldy + j] = acc;
    }
  }
}

}  // namespace

template <typename T>
void RowMatMul(int rows, int in, int out, const T* x, int ldx, const T* w, int ldw, const T* bias,
               Activation act, T slope, T* y, int ldy) {
  if (rows <= 0 || out <= 0) return;
  if (!Fusable(act)) {
    RowMatMul(rows, in, out, x, ldx, w, ldw, bias, Activation::kIdentity, slope, y, ldy);
    for (int i = 0; i < rows; ++i) {
      T* yi = y + static_cast<size_t>(i) * ldy;
      ActivationForward(out, act, slope, yi, yi);
    }
    return;
  }
  // The tail's w and bias padded to full vectors (thread scratch; no allocation).
  PaddedTail<T>* tail = PadTail(in, out, w, ldw);
  if (tail) {
    const int tail_cols = out % PaddedTail<T>::kLanes;
    for (int l = 0; l < PaddedTail<T>::kLanes; ++l)
      tail->bias[l] = bias && l < tail_cols ? bias[out - tail_cols + l] : T(0);
  }
  // Row tiles: 6 rows x 4 vectors where there are 32 vector registers (24 accumulators), else
  // 4 rows; then 2-row and 1-row tiles for the rest.
  constexpr int kRows = kVectorBytes == 64 ? 6 : 4;
  int i = 0;
  for (; i + kRows <= rows; i += kRows) {
    MatMulRows<T, kRows>(in, out, x + static_cast<size_t>(i) * ldx, ldx, w, ldw, bias,
                         y + static_cast<size_t>(i) * ldy, ldy, act, slope, tail);
  }
  for (; i + 2 <= rows; i += 2) {
    MatMulRows<T, 2>(in, out, x + static_cast<size_t>(i) * ldx, ldx, w, ldw, bias,
                     y + static_cast<size_t>(i) * ldy, ldy, act, slope, tail);
  }
  for (; i < rows; ++i) {
    MatMulRows<T, 1>(in, out, x + static_cast<size_t>(i) * ldx, ldx, w, ldw, bias,
                     y + static_cast<size_t>(i) * ldy, ldy, act, slope, tail);
  }
}

namespace {

// y (m x n, ldy) (+)= op(x) w: op(x) (m x k) is x (m x k, ldx) or, with kTransX, x^T for x
// (k x m, ldx); w (k x n, ldw). Output tiles stay in registers while k runs over blocks of
// kBlock (x and w of a block stay in cache); every element sums its k terms in order.
template <typename T, bool kTransX>
void TileProduct(int m, int n, int k, const T* x, int ldx, const T* w, int ldw, T* y, int ldy,
                 bool accumulate) {
  constexpr int kBlock = 256;
  constexpr int kRows = kVectorBytes == 64 ? 6 : 4;
  for (int k0 = 0; k0 < k; k0 += kBlock) {
    const int kb = k - k0 < kBlock ? k - k0 : kBlock;  // no std::min instance here
    const T* xb = kTransX ? x + static_cast<size_t>(k0) * ldx : x + k0;
    const T* wb = w + static_cast<size_t>(k0) * ldw;
    const PaddedTail<T>* tail = PadTail(kb, n, wb, ldw);
    const bool acc = accumulate || k0 > 0;
    auto row = [&](int i) { return kTransX ? xb + i : xb + static_cast<size_t>(i) * ldx; };
    int i = 0;
    for (; i + kRows <= m; i += kRows) {
      MatMulRows<T, kRows, kTransX>(kb, n, row(i), ldx, wb, ldw, nullptr,
                                    y + static_cast<size_t>(i) * ldy, ldy, Activation::kIdentity,
                                    T(0), tail, acc);
    }
    for (; i + 2 <= m; i += 2) {
      MatMulRows<T, 2, kTransX>(kb, n, row(i), ldx, wb, ldw, nullptr,
                                y + static_cast<size_t>(i) * ldy, ldy, Activation::kIdentity, T(0),
                                tail, acc);
    }
    for (; i < m; ++i) {
      MatMulRows<T, 1, kTransX>(kb, n, row(i), ldx, wb, ldw, nullptr,
                                y + static_cast<size_t>(i) * ldy, ldy, Activation::kIdentity, T(0),
                                tail, acc);
    }
  }
}

}  // namespace

template <typename T>
bool TileGemm(bool trans_a, bool trans_b, int m, int n, int k, const T* a, int lda, const T* b,
              int ldb, T* c, int ldc, bool accumulate) {
  if (trans_a && trans_b) return false;
  if (!trans_b) {
    if (trans_a) {
      TileProduct<T, true>(m, n, k, a, lda, b, ldb, c, ldc, accumulate);
    } else {
      TileProduct<T, false>(m, n, k, a, lda, b, ldb, c, ldc, accumulate);
    }
    return true;
  }
  // op(b) = b^T with b (n x k): copied to the thread scratch as (k x n) when small.
  if (static_cast<int64_t>(k) * n > kMaxCopiedMatrix<T>) return false;
  T* bt = ThreadScratch<T>().matrix;
  for (int j = 0; j < n; ++j) {
    for (int p = 0; p < k; ++p) bt[p * n + j] = b[static_cast<size_t>(j) * ldb + p];
  }
  TileProduct<T, false>(m, n, k, a, lda, bt, n, c, ldc, accumulate);
  return true;
}

template <typename T>
T* ThreadScratchMatrix() {
  return ThreadScratch<T>().matrix;
}

#define PACKTREE_INSTANTIATE(T)                                                                    \
  template bool TileGemm<T>(bool, bool, int, int, int, const T*, int, const T*, int, T*, int,      \
                            bool);                                                                 \
  template void RowMatMul<T>(int, int, int, const T*, int, const T*, int, const T*, Activation, T, \
                             T*, int);                                                             \
  template T* ThreadScratchMatrix<T>();
PACKTREE_INSTANTIATE(float)
PACKTREE_INSTANTIATE(double)
#undef PACKTREE_INSTANTIATE

}  // namespace packtree::kernels::internal::PACKTREE_ISA_NS
