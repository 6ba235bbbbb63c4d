// Softmax of one row in place, shared by the attention layers (internal).
#pragma once

#include <algorithm>
#include <cmath>

#include "kernels/internal/fast_math.h"
#include "kernels/internal/isa_local.h"

namespace packtree::kernels::internal {
PACKTREE_ISA_LOCAL_BEGIN

// a (n) = exp(a - max a) / sum exp(a - max a). The reference path uses std::exp and serial
// max/sum; the fast path the polynomial exp and 16-way partial max/sum (vectorizable).
template <typename T>
inline void SoftmaxInPlace(int n, T* a, bool reference) {
  if (reference) {
    T max_v = a[0];
    for (int j = 1; j < n; ++j) max_v = max_v < a[j] ? a[j] : max_v;  // std::max
    T sum = 0;
    for (int j = 0; j < n; ++j) {
      a[j] = std::exp(a[j] - max_v);
      sum += a[j];
    }
    for (int j = 0; j < n; ++j) a[j] /= sum;
    return;
  }
  const T max_v = MaxOf(n, a);
  for (int j = 0; j < n; ++j) a[j] -= max_v;
  ExpInPlace(n, a);
  const T inv = T(1) / SumOf(n, a);
  for (int j = 0; j < n; ++j) a[j] *= inv;
}

// The fast softmax over the first n of ld values (ld a multiple of 16): every pass runs over
// whole 16-value chunks; the padding [n, ld) is ignored on input and set to 0.
template <typename T>
inline void SoftmaxPaddedRow(int n, int ld, T* a) {
  for (int j = n; j < ld; ++j) a[j] = -INFINITY;
  const T max_v = MaxOf(ld, a);
  for (int j = 0; j < ld; ++j) a[j] -= max_v;
  ExpInPlace(ld, a);
  for (int j = n; j < ld; ++j) a[j] = 0;
  const T inv = T(1) / SumOf(ld, a);
  for (int j = 0; j < ld; ++j) a[j] *= inv;
}

PACKTREE_ISA_LOCAL_END
}  // namespace packtree::kernels::internal
