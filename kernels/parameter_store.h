// Flat parameter and gradient buffers.
//
// Every layer registers its tensors here at construction and keeps only the returned
// ParamSlice (an offset and a shape). All parameters live in one contiguous array and all
// gradients in a second array of the same layout, so a checkpoint, a gradient-norm, an
// all-reduce or an optimizer step is one pass over one buffer.
//
// Life cycle: Add() every tensor, Finalize() once (allocates zeroed buffers), then use
// data()/grad(). Layers take `const T* params` / `T* grads` base pointers in Forward/Backward,
// so the same layer objects run on any buffer of the same layout (e.g. per-thread gradients).
#pragma once

#include <string>
#include <vector>

#include "core/random.h"

namespace packtree::kernels {

struct ParamSlice {
  int offset = 0;
  int rows = 0;
  int cols = 0;
  int size() const { return rows * cols; }
};

template <typename T>
class ParameterStore {
 public:
  // Registers a (rows x cols) row-major tensor. Names must be unique. Only before Finalize().
  ParamSlice Add(const std::string& name, int rows, int cols);
  // Allocates zeroed parameter and gradient buffers.
  void Finalize();

  bool finalized() const { return finalized_; }
  int size() const { return size_; }
  T* data() { return params_.data(); }
  const T* data() const { return params_.data(); }
  T* grad() { return grads_.data(); }
  const T* grad() const { return grads_.data(); }
  void ZeroGrad();

  int num_tensors() const { return static_cast<int>(names_.size()); }
  const std::string& name(int i) const { return names_[i]; }
  const ParamSlice& slice(int i) const { return slices_[i]; }
  // Index of the tensor called `name`, or -1.
  int Find(const std::string& name) const;

 private:
  bool finalized_ = false;
  int size_ = 0;
  std::vector<std::string> names_;
  std::vector<ParamSlice> slices_;
  std::vector<T> params_;
  std::vector<T> grads_;
};

// Initialisers over one slice of a flat buffer; draws come from `rng` in row-major order.
template <typename T>
void InitUniform(const ParamSlice& s, T low, T high, Rng& rng, T* params);
template <typename T>
void InitNormal(const ParamSlice& s, T mean, T stddev, Rng& rng, T* params);
template <typename T>
void InitConstant(const ParamSlice& s, T value, T* params);
// Glorot/Xavier uniform with fan_in = rows, fan_out = cols (weights are stored (in x out)).
template <typename T>
void InitGlorotUniform(const ParamSlice& s, Rng& rng, T* params);

}  // namespace packtree::kernels
