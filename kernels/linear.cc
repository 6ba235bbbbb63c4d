#include "kernels/linear.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>

#include "core/status.h"
#include "kernels/internal/matmul.h"
#include "kernels/kernel_path.h"

namespace packtree::kernels {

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
  constexpr int kMaxCopiedWeights = internal::kMaxCopiedMatrix<T>;  // 128 x 128 floats
  const bool fast = !UseReference();
  if (fast) {
    internal::TileGemm(true, false, in, out, rows, x, in, dy, out, dw, out, /*accumulate=*/true);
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
    T* wt = internal::ThreadScratchMatrix<T>();  // W^T (out x in)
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
      // dy[i] loaded unconditionally: a load only on one side of the ?: is not if-converted
      // without masked loads, and the baseline ISA then runs a scalar loop with a data-dependent
      // branch (the same values either way).
      for (int i = 0; i < n; ++i) {
        const T g = dy[i];
        dx[i] = x[i] > T(0) ? g : T(0);
      }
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

#define PACKTREE_INSTANTIATE(T)                                                                   \
  template void MatMulBias<T>(int, int, int, const T*, const T*, const T*, T*);                   \
  template void MatMulBiasAct<T>(int, int, int, const T*, const T*, const T*, Activation, T, T*); \
  template void LinearBackward<T>(int, int, int, const T*, const T*, const T*, T*, T*, T*);       \
  template void ActivationForward<T>(int, Activation, T, const T*, T*);                           \
  template void ActivationBackward<T>(int, Activation, T, const T*, const T*, const T*, T*);      \
  template void GatherRows<T>(int, int, const int*, const T*, T*);                                \
  template void ScatterRows<T>(int, int, const int*, const T*, T*);                               \
  template void ScatterAddRows<T>(int, int, const int*, const T*, T*);                            \
  template class Linear<T>;                                                                       \
  template class Mlp<T>;                                                                          \
  template class NodeEmbedding<T>;
PACKTREE_INSTANTIATE(float)
PACKTREE_INSTANTIATE(double)
#undef PACKTREE_INSTANTIATE

}  // namespace packtree::kernels
