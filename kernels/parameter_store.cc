#include "kernels/parameter_store.h"

#include <algorithm>
#include <cmath>

#include "core/status.h"

namespace packtree::kernels {

template <typename T>
ParamSlice ParameterStore<T>::Add(const std::string& name, int rows, int cols) {
  PACKTREE_CHECK_MSG(!finalized_, "ParameterStore::Add after Finalize: " + name);
  PACKTREE_CHECK_MSG(rows > 0 && cols > 0, "empty tensor: " + name);
  PACKTREE_CHECK_MSG(Find(name) < 0, "duplicate tensor name: " + name);
  ParamSlice s{size_, rows, cols};
  names_.push_back(name);
  slices_.push_back(s);
  size_ += rows * cols;
  return s;
}

template <typename T>
void ParameterStore<T>::Finalize() {
  PACKTREE_CHECK(!finalized_);
  params_.assign(size_, T(0));
  grads_.assign(size_, T(0));
  finalized_ = true;
}

template <typename T>
void ParameterStore<T>::ZeroGrad() {
  std::fill(grads_.begin(), grads_.end(), T(0));
}

template <typename T>
int ParameterStore<T>::Find(const std::string& name) const {
  for (int i = 0; i < static_cast<int>(names_.size()); ++i) {
    if (names_[i] == name) return i;
  }
  return -1;
}

template <typename T>
void InitUniform(const ParamSlice& s, T low, T high, Rng& rng, T* params) {
  T* p = params + s.offset;
  for (int i = 0; i < s.size(); ++i) p[i] = low + (high - low) * static_cast<T>(rng.NextDouble());
}

template <typename T>
void InitNormal(const ParamSlice& s, T mean, T stddev, Rng& rng, T* params) {
  T* p = params + s.offset;
  for (int i = 0; i < s.size(); ++i) p[i] = mean + stddev * static_cast<T>(rng.Normal());
}

template <typename T>
void InitConstant(const ParamSlice& s, T value, T* params) {
  std::fill(params + s.offset, params + s.offset + s.size(), value);
}

template <typename T>
void InitGlorotUniform(const ParamSlice& s, Rng& rng, T* params) {
  const T bound = static_cast<T>(std::sqrt(6.0 / (s.rows + s.cols)));
  InitUniform(s, -bound, bound, rng, params);
}

#define PACKTREE_INSTANTIATE(T)                                    \
  template class ParameterStore<T>;                                \
  template void InitUniform<T>(const ParamSlice&, T, T, Rng&, T*); \
  template void InitNormal<T>(const ParamSlice&, T, T, Rng&, T*);  \
  template void InitConstant<T>(const ParamSlice&, T, T*);         \
  template void InitGlorotUniform<T>(const ParamSlice&, Rng&, T*);
PACKTREE_INSTANTIATE(float)
PACKTREE_INSTANTIATE(double)
#undef PACKTREE_INSTANTIATE

}  // namespace packtree::kernels
