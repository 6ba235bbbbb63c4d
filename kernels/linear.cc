#include "kernels/linear.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>

#include "core/status.h"
#include "kernels/internal/matmul.h"
#include "kernels/kernel_path.h"

namespace packtree::kernels {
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

// Largest matrix copied for a transposed operand (64 KiB).
template <typename T>
constexpr int kMaxCopiedMatrix = 64 * 1024 / sizeof(T);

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

template <typename T>
Scratch<T>& ThreadScratch() {
  thread_local const std::unique_ptr<Scratch<T>> scratch = std::make_unique<Scratch<T>>();
  return *scratch;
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

template <typename T>
void RowMatMulReference(int rows, int in, int out, const T* x, int ldx, const T* w, int ldw,
                        const T* bias, T* y, int ldy) {
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < out; ++j) {
      T acc = bias ? bias[j] : T(0);
      for (int k = 0; k < in; ++k)
        acc += x[static_cast<size_t>(i) * ldx + k] * w[static_cast<size_t>(k) * ldw + j];
      y[static_cast<size_t>(i) * ldy + j] = acc;
    }
  }
}

}  // namespace

namespace internal {

template <typename T>
void RowMatMul(int rows, int in, int out, const T* x, int ldx, const T* w, int ldw, const T* bias,
               Activation act, T slope, T* y, int ldy) {
  if (rows <= 0 || out <= 0) return;
  const bool reference = UseReference();
  if (reference || !Fusable(act)) {
    if (reference) {
      RowMatMulReference(rows, in, out, x, ldx, w, ldw, bias, y, ldy);
    } else {
      RowMatMul(rows, in, out, x, ldx, w, ldw, bias, Activation::kIdentity, slope, y, ldy);
    }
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

}  // namespace internal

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
    const int kb = std::min(kBlock, k - k0);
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

namespace internal {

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

}  // namespace internal

template <typename T>
void MatMulBias(int rows, int in, int out, const T* x, const T* w, const T* bias, T* y) {
  internal::RowMatMul(rows, in, out, x, in, w, out, bias, Activation::kIdentity, T(0), y, out);
}

template <typename T>
void MatMulBiasAct(int rows, int in, int out, const T* x, const T* w, const T* bias, Activation act,
                   T slope, T* y) {
  internal::RowMatMul(rows, in, out, x, in, w, out, bias, act, slope, y, out);
}

template <typename T>
void LinearBackward(int rows, int in, int out, const T* x, const T* w, const T* dy, T* dx, T* dw,
                    T* db) {
  if (rows == 0) return;
  // Fast path: the register-tile kernels (dw over blocks of rows; dx = dy W^T with W^T copied
  // to the thread scratch when it is small); reference path and large W: internal::Gemm.
  constexpr int kMaxCopiedWeights = kMaxCopiedMatrix<T>;  // 128 x 128 floats
  const bool fast = !UseReference();
  if (fast) {
    TileProduct<T, true>(in, out, rows, x, in, dy, out, dw, out, /*accumulate=*/true);
  } else {
    internal::MatMulTN(in, out, rows, x, dy, dw, /*accumulate=*/true);
  }
  if (db) {
    for (int i = 0; i < rows; ++i) {
      const T* dyi = dy + static_cast<size_t>(i) * out;
      for (int j = 0; j < out; ++j) db[j] += dyi[j];
    }
  }
  if (!dx) return;
  if (fast && in * out <= kMaxCopiedWeights) {
    T* wt = ThreadScratch<T>().matrix;  // W^T (out x in)
    for (int k = 0; k < in; ++k) {
      for (int j = 0; j < out; ++j) wt[j * in + k] = w[static_cast<size_t>(k) * out + j];
    }
    internal::RowMatMul(rows, out, in, dy, out, wt, in, static_cast<const T*>(nullptr),
                        Activation::kIdentity, T(0), dx, in);
  } else {
    internal::MatMulNT(rows, in, out, dy, w, dx, /*accumulate=*/false);
  }
}

template <typename T>
void ActivationForward(int n, Activation act, T slope, const T* x, T* y) {
  switch (act) {
    case Activation::kIdentity:
      if (y != x) std::memmove(y, x, sizeof(T) * n);
      break;
    case Activation::kRelu:
      for (int i = 0; i < n; ++i) y[i] = x[i] > T(0) ? x[i] : T(0);
      break;
    case Activation::kLeakyRelu:
      for (int i = 0; i < n; ++i) y[i] = x[i] > T(0) ? x[i] : slope * x[i];
      break;
    case Activation::kTanh:
      for (int i = 0; i < n; ++i) y[i] = std::tanh(x[i]);
      break;
  }
}

template <typename T>
void ActivationBackward(int n, Activation act, T slope, const T* x, const T* y, const T* dy,
                        T* dx) {
  switch (act) {
    case Activation::kIdentity:
      if (dx != dy) std::memmove(dx, dy, sizeof(T) * n);
      break;
    case Activation::kRelu:
      for (int i = 0; i < n; ++i) dx[i] = x[i] > T(0) ? dy[i] : T(0);
      break;
    case Activation::kLeakyRelu:
      for (int i = 0; i < n; ++i) dx[i] = x[i] > T(0) ? dy[i] : slope * dy[i];
      break;
    case Activation::kTanh:
      for (int i = 0; i < n; ++i) dx[i] = dy[i] * (T(1) - y[i] * y[i]);
      break;
  }
}

template <typename T>
void GatherRows(int rows, int cols, const int* index, const T* src, T* dst) {
  for (int i = 0; i < rows; ++i) {
    std::memcpy(dst + static_cast<size_t>(i) * cols, src + static_cast<size_t>(index[i]) * cols,
                sizeof(T) * cols);
  }
}

template <typename T>
void ScatterRows(int rows, int cols, const int* index, const T* src, T* dst) {
  for (int i = 0; i < rows; ++i) {
    std::memcpy(dst + static_cast<size_t>(index[i]) * cols, src + static_cast<size_t>(i) * cols,
                sizeof(T) * cols);
  }
}

template <typename T>
void ScatterAddRows(int rows, int cols, const int* index, const T* src, T* dst) {
  for (int i = 0; i < rows; ++i) {
    T* d = dst + static_cast<size_t>(index[i]) * cols;
    const T* s = src + static_cast<size_t>(i) * cols;
    for (int j = 0; j < cols; ++j) d[j] += s[j];
  }
}

// ---------------------------------------------------------------------------------------------
// Linear

template <typename T>
Linear<T>::Linear(ParameterStore<T>* store, const std::string& name, int in, int out)
    : in_(in),
      out_(out),
      w_(store->Add(name + ".w", in, out)),
      b_(store->Add(name + ".b", 1, out)) {}

template <typename T>
void Linear<T>::Init(Rng& rng, T* params) const {
  InitGlorotUniform(w_, rng, params);
  InitConstant(b_, T(0), params);
}

template <typename T>
void Linear<T>::Forward(const T* params, int rows, const T* x, T* y) const {
  MatMulBias(rows, in_, out_, x, params + w_.offset, params + b_.offset, y);
}

template <typename T>
void Linear<T>::Backward(const T* params, T* grads, int rows, const T* x, const T* dy,
                         T* dx) const {
  LinearBackward(rows, in_, out_, x, params + w_.offset, dy, dx, grads + w_.offset,
                 grads + b_.offset);
}

// ---------------------------------------------------------------------------------------------
// Mlp

template <typename T>
Mlp<T>::Mlp(ParameterStore<T>* store, const std::string& name, std::vector<int> dims, int max_rows,
            Activation hidden, Activation output, T leaky_slope)
    : dims_(std::move(dims)),
      max_rows_(max_rows),
      hidden_(hidden),
      output_(output),
      slope_(leaky_slope) {
  PACKTREE_CHECK_MSG(dims_.size() >= 2, "an MLP needs at least an input and an output width");
  PACKTREE_CHECK_MSG(hidden != Activation::kLeakyRelu || leaky_slope >= T(0),
                     "Mlp: the LeakyReLU slope must be >= 0 (Backward reads the activation)");
  const int num = static_cast<int>(dims_.size()) - 1;
  int widest = 0;
  for (int l = 0; l < num; ++l) {
    layers_.emplace_back(store, name + "." + std::to_string(l), dims_[l], dims_[l + 1]);
    post_.emplace_back(l + 1 < num ? static_cast<size_t>(max_rows) * dims_[l + 1] : 0);
  }
  if (output_ != Activation::kIdentity)
    pre_last_.resize(static_cast<size_t>(max_rows) * dims_.back());
  for (int d : dims_) widest = std::max(widest, d);
  grad_a_.resize(static_cast<size_t>(max_rows) * widest);
  grad_b_.resize(static_cast<size_t>(max_rows) * widest);
}

template <typename T>
void Mlp<T>::Init(Rng& rng, T* params) const {
  for (const auto& l : layers_) l.Init(rng, params);
}

template <typename T>
int64_t Mlp<T>::Flops(int rows) const {
  int64_t f = 0;
  for (const auto& l : layers_) f += 2LL * rows * l.in() * l.out();
  return f;
}

template <typename T>
void Mlp<T>::Forward(const T* params, int rows, const T* x, T* y) {
  PACKTREE_CHECK_MSG(rows <= max_rows_,
                     "Mlp::Forward: rows exceed the capacity set at construction");
  x_ = x;
  rows_ = rows;
  const int num = num_layers();
  for (int r0 = 0; r0 < rows; r0 += kBlockRows) {
    const int n = std::min(kBlockRows, rows - r0);
    const T* input = x + static_cast<size_t>(r0) * dims_[0];
    for (int l = 0; l < num; ++l) {
      const Linear<T>& layer = layers_[l];
      const T* w = params + layer.w().offset;
      const T* b = params + layer.b().offset;
      const size_t at = static_cast<size_t>(r0) * dims_[l + 1];
      if (l + 1 < num) {
        MatMulBiasAct(n, dims_[l], dims_[l + 1], input, w, b, hidden_, slope_,
                      post_[l].data() + at);
        input = post_[l].data() + at;
      } else if (output_ == Activation::kIdentity) {
        MatMulBias(n, dims_[l], dims_[l + 1], input, w, b, y + at);
      } else {
        MatMulBias(n, dims_[l], dims_[l + 1], input, w, b, pre_last_.data() + at);
        ActivationForward(n * dims_[l + 1], output_, slope_, pre_last_.data() + at, y + at);
      }
    }
  }
}

template <typename T>
void Mlp<T>::Backward(const T* params, T* grads, const T* dy, T* dx) {
  const int num = num_layers();
  const int rows = rows_;
  T* g = grad_a_.data();  // gradient w.r.t. the current layer's pre-activation
  T* other = grad_b_.data();
  {
    const int n = rows * dims_.back();
    if (output_ == Activation::kIdentity) {
      std::memcpy(g, dy, sizeof(T) * n);
    } else if (output_ == Activation::kTanh) {  // needs y = tanh(pre): recompute
      ActivationForward(n, output_, slope_, pre_last_.data(), other);
      ActivationBackward(n, output_, slope_, pre_last_.data(), other, dy, g);
    } else {
      ActivationBackward(n, output_, slope_, pre_last_.data(), pre_last_.data(), dy, g);
    }
  }
  for (int l = num - 1; l >= 0; --l) {
    const T* input = l == 0 ? x_ : post_[l - 1].data();
    T* dinput = l == 0 ? dx : other;
    layers_[l].Backward(params, grads, rows, input, g, dinput);
    if (l > 0) {
      // act'(pre) read from post = act(pre): the same sign for ReLU and LeakyReLU (slope >= 0).
      const int n = rows * dims_[l];
      ActivationBackward(n, hidden_, slope_, post_[l - 1].data(), post_[l - 1].data(), other,
                         other);
      std::swap(g, other);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// NodeEmbedding

template <typename T>
NodeEmbedding<T>::NodeEmbedding(ParameterStore<T>* store, const std::string& name,
                                const std::vector<std::vector<int>>& type_dims,
                                int max_rows_per_type, Activation hidden) {
  PACKTREE_CHECK(!type_dims.empty());
  for (size_t k = 0; k < type_dims.size(); ++k) {
    PACKTREE_CHECK_MSG(type_dims[k].back() == type_dims[0].back(),
                       "all node types must embed to the same width");
    mlps_.emplace_back(store, name + ".type" + std::to_string(k), type_dims[k], max_rows_per_type,
                       hidden, Activation::kIdentity);
    out_.emplace_back(static_cast<size_t>(max_rows_per_type) * type_dims[k].back());
  }
  rows_.assign(type_dims.size(), 0);
  dst_.assign(type_dims.size(), nullptr);
}

template <typename T>
void NodeEmbedding<T>::Init(Rng& rng, T* params) const {
  for (const auto& m : mlps_) m.Init(rng, params);
}

template <typename T>
int64_t NodeEmbedding<T>::Flops(const int* rows) const {
  int64_t f = 0;
  for (int k = 0; k < num_types(); ++k) f += mlps_[k].Flops(rows[k]);
  return f;
}

template <typename T>
void NodeEmbedding<T>::Forward(const T* params, const int* rows, const T* const* x,
                               const int* const* dst, T* h) {
  for (int k = 0; k < num_types(); ++k) {
    rows_[k] = rows[k];
    dst_[k] = dst[k];
    if (rows[k] == 0) continue;
    mlps_[k].Forward(params, rows[k], x[k], out_[k].data());
    ScatterRows(rows[k], out(), dst[k], out_[k].data(), h);
  }
}

template <typename T>
void NodeEmbedding<T>::Backward(const T* params, T* grads, const T* dh, T* const* dx) {
  for (int k = 0; k < num_types(); ++k) {
    if (rows_[k] == 0) continue;
    GatherRows(rows_[k], out(), dst_[k], dh, out_[k].data());
    mlps_[k].Backward(params, grads, out_[k].data(), dx ? dx[k] : nullptr);
  }
}

#define PACKTREE_INSTANTIATE(T)                                                                    \
  template void MatMulBias<T>(int, int, int, const T*, const T*, const T*, T*);                    \
  template void MatMulBiasAct<T>(int, int, int, const T*, const T*, const T*, Activation, T, T*);  \
  template bool internal::TileGemm<T>(bool, bool, int, int, int, const T*, int, const T*, int, T*, \
                                      int, bool);                                                  \
  template void internal::RowMatMul<T>(int, int, int, const T*, int, const T*, int, const T*,      \
                                       Activation, T, T*, int);                                    \
  template void LinearBackward<T>(int, int, int, const T*, const T*, const T*, T*, T*, T*);        \
  template void ActivationForward<T>(int, Activation, T, const T*, T*);                            \
  template void ActivationBackward<T>(int, Activation, T, const T*, const T*, const T*, T*);       \
  template void GatherRows<T>(int, int, const int*, const T*, T*);                                 \
  template void ScatterRows<T>(int, int, const int*, const T*, T*);                                \
  template void ScatterAddRows<T>(int, int, const int*, const T*, T*);                             \
  template class Linear<T>;                                                                        \
  template class Mlp<T>;                                                                           \
  template class NodeEmbedding<T>;
PACKTREE_INSTANTIATE(float)
PACKTREE_INSTANTIATE(double)
#undef PACKTREE_INSTANTIATE

}  // namespace packtree::kernels
