// Linear layers, activations and MLPs, batched over rows.
//
// Conventions for every kernel in kernels/:
//  - row-major arrays, shapes in the comments: x (rows x in) means x[i * in + j];
//  - Forward writes its outputs; Backward *accumulates* parameter gradients (+=) and *writes*
//    input gradients (=), so several backward passes can add into one flat gradient buffer;
//  - float and double are both instantiated (double for finite-difference checks);
//  - the fast path is chosen unless UseReference() (kernels/kernel_path.h).
#pragma once

#include <string>
#include <vector>

#include "core/random.h"
#include "kernels/parameter_store.h"

namespace packtree::kernels {

enum class Activation { kIdentity, kRelu, kLeakyRelu, kTanh };

// y (rows x out) = x (rows x in) * w (in x out) + bias (out; may be null).
// Every output element accumulates bias[j] + x[i,0] w[0,j] + x[i,1] w[1,j] + ... in this
// order on both paths, so row i's result is bit-identical whatever the other rows are: a batch
// split into pieces gives the same outputs as the whole batch.
template <typename T>
void MatMulBias(int rows, int in, int out, const T* x, const T* w, const T* bias, T* y);

// y = act(x w + bias): MatMulBias with the activation applied in registers before the store
// (identity, ReLU, LeakyReLU; tanh is applied after the product). The values equal
// MatMulBias followed by ActivationForward bit for bit.
template <typename T>
void MatMulBiasAct(int rows, int in, int out, const T* x, const T* w, const T* bias, Activation act,
                   T slope, T* y);

// Backward of MatMulBias. dw (in x out) += x^T dy; db (out) += column sums of dy (may be null);
// dx (rows x in) = dy w^T (may be null).
template <typename T>
void LinearBackward(int rows, int in, int out, const T* x, const T* w, const T* dy, T* dx, T* dw,
                    T* db);

// y (n) = act(x (n)); `slope` is the negative slope of kLeakyRelu. y may alias x.
template <typename T>
void ActivationForward(int n, Activation act, T slope, const T* x, T* y);
// dx (n) = dy * act'(x); `y` = act(x) is used by kTanh. dx may alias dy.
template <typename T>
void ActivationBackward(int n, Activation act, T slope, const T* x, const T* y, const T* dy, T* dx);

// dst (rows x cols): dst[i] = src[index[i]] row by row.
template <typename T>
void GatherRows(int rows, int cols, const int* index, const T* src, T* dst);
// dst[index[i]] = src[i] row by row (index must not repeat).
template <typename T>
void ScatterRows(int rows, int cols, const int* index, const T* src, T* dst);
// dst[index[i]] += src[i] row by row (the backward of GatherRows).
template <typename T>
void ScatterAddRows(int rows, int cols, const int* index, const T* src, T* dst);

// One fully connected layer: parameters "<name>.w" (in x out) and "<name>.b" (out).
template <typename T>
class Linear {
 public:
  Linear(ParameterStore<T>* store, const std::string& name, int in, int out);
  void Init(Rng& rng, T* params) const;  // Glorot-uniform weights, zero bias
  int in() const { return in_; }
  int out() const { return out_; }
  const ParamSlice& w() const { return w_; }
  const ParamSlice& b() const { return b_; }

  // y (rows x out) = x (rows x in) W + b
  void Forward(const T* params, int rows, const T* x, T* y) const;
  // dx (rows x in, may be null) = dy W^T; grads of W, b accumulate.
  void Backward(const T* params, T* grads, int rows, const T* x, const T* dy, T* dx) const;

 private:
  int in_, out_;
  ParamSlice w_, b_;
};

// MLP: dims = {d0, d1, ..., dL}; `hidden` after every layer but the last, `output` after the
// last (a LeakyReLU slope must be >= 0). Keeps the activations of the last Forward for Backward
// in a workspace sized for `max_rows` at construction (Forward checks rows <= max_rows).
// Forward runs all layers on blocks of kBlockRows rows (the hidden activations of a block stay
// in cache) with the activation fused into the product; rows are independent, so the result
// does not depend on the blocking. One object per thread; the
// parameters are shared through the flat buffer. Forward keeps a pointer to x: x must stay
// alive and unchanged until Backward.
template <typename T>
class Mlp {
 public:
  Mlp(ParameterStore<T>* store, const std::string& name, std::vector<int> dims, int max_rows,
      Activation hidden = Activation::kRelu, Activation output = Activation::kIdentity,
      T leaky_slope = T(0.01));
  void Init(Rng& rng, T* params) const;
  int in() const { return dims_.front(); }
  int out() const { return dims_.back(); }
  int num_layers() const { return static_cast<int>(layers_.size()); }
  const Linear<T>& layer(int i) const { return layers_[i]; }
  int64_t Flops(int rows) const;  // multiply-adds x 2 of one Forward
  static constexpr int kBlockRows = 64;

  // y (rows x dL) = MLP(x (rows x d0))
  void Forward(const T* params, int rows, const T* x, T* y);
  // dy (rows x dL) of the last Forward -> dx (rows x d0, may be null); grads accumulate.
  void Backward(const T* params, T* grads, const T* dy, T* dx);

 private:
  std::vector<int> dims_;
  int max_rows_;
  Activation hidden_, output_;
  T slope_;
  std::vector<Linear<T>> layers_;
  // Per hidden layer (max_rows x d_{l+1}), after the activation (its derivative is read from
  // the activation's output: ReLU, LeakyReLU with slope >= 0 and tanh allow that).
  std::vector<std::vector<T>> post_;
  std::vector<T> pre_last_;         // (max_rows x dL) before a non-identity output activation
  std::vector<T> grad_a_, grad_b_;  // (max_rows x max dim) scratch for backward
  const T* x_ = nullptr;
  int rows_ = 0;
};

// Per-node-type embedding: one MLP per node type (e.g. packed item, candidate placement,
// incoming item), all with the same output width, whose rows are scattered into one node array.
template <typename T>
class NodeEmbedding {
 public:
  // type_dims[k] = {F_k, hidden..., D} for node type k.
  NodeEmbedding(ParameterStore<T>* store, const std::string& name,
                const std::vector<std::vector<int>>& type_dims, int max_rows_per_type,
                Activation hidden = Activation::kRelu);
  void Init(Rng& rng, T* params) const;
  int num_types() const { return static_cast<int>(mlps_.size()); }
  int out() const { return mlps_.front().out(); }
  Mlp<T>& mlp(int k) { return mlps_[k]; }
  int64_t Flops(const int* rows) const;

  // For every type k: rows[k] nodes with features x[k] (rows[k] x F_k) are embedded and
  // written to h[dst[k][i]] (h is (total nodes x D)).
  void Forward(const T* params, const int* rows, const T* const* x, const int* const* dst, T* h);
  // dh (total nodes x D) -> parameter grads (accumulate); dx[k] (rows[k] x F_k) if non-null.
  void Backward(const T* params, T* grads, const T* dh, T* const* dx);

 private:
  std::vector<Mlp<T>> mlps_;
  std::vector<std::vector<T>> out_;  // per type (max_rows x D)
  std::vector<int> rows_;
  std::vector<const int*> dst_;
};

}  // namespace packtree::kernels
