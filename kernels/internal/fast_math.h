// Vectorizable elementwise math for the fast path (internal). The reference path uses std::exp.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "kernels/internal/isa_local.h"

namespace packtree::kernels::internal {
PACKTREE_ISA_LOCAL_BEGIN

// x[i] = exp(x[i]) for x[i] <= 88. Cephes-style range reduction and degree-6 polynomial; the
// relative error is below 2e-7 (float). Written as plain arithmetic so the loop vectorizes.
inline void ExpInPlace(int n, float* x) {
  for (int i = 0; i < n; ++i) {
    // = std::min(std::max(x[i], -87.f), 88.f), written out so that a per-ISA unit instantiates
    // no std template (kernels/internal/isa_local.h).
    const float lo = x[i] < -87.0f ? -87.0f : x[i];
    const float v = 88.0f < lo ? 88.0f : lo;
    // Round v / ln 2 to the nearest integer with the 1.5 * 2^23 trick (no floor needed).
    const float fx = (v * 1.44269504088896341f + 12582912.0f) - 12582912.0f;
    const float r = (v - fx * 0.693359375f) - fx * -2.12194440e-4f;
    float y = 1.9875691500e-4f;
    y = y * r + 1.3981999507e-3f;
    y = y * r + 8.3334519073e-3f;
    y = y * r + 4.1665795894e-2f;
    y = y * r + 1.6666665459e-1f;
    y = y * r + 5.0000001201e-1f;
    y = y * r * r + r + 1.0f;
    const int32_t e = (static_cast<int32_t>(fx) + 127) << 23;
    x[i] = y * __builtin_bit_cast(float, e);  // std::bit_cast without its template
  }
}

// Max and sum over n values with 16 independent partial results, so the loops vectorize
// (a single running max/sum is a serial dependency the compiler may not reorder).
template <typename T>
inline T MaxOf(int n, const T* a) {
  constexpr int kParts = 16;
  T part[kParts];
  for (int l = 0; l < kParts; ++l) part[l] = -INFINITY;
  int j = 0;
  for (; j + kParts <= n; j += kParts) {
    for (int l = 0; l < kParts; ++l) part[l] = part[l] > a[j + l] ? part[l] : a[j + l];
  }
  T m = -INFINITY;
  for (int l = 0; l < kParts; ++l) m = m > part[l] ? m : part[l];
  for (; j < n; ++j) m = m > a[j] ? m : a[j];
  return m;
}

template <typename T>
inline T SumOf(int n, const T* a) {
  constexpr int kParts = 16;
  T part[kParts] = {};
  int j = 0;
  for (; j + kParts <= n; j += kParts) {
    for (int l = 0; l < kParts; ++l) part[l] += a[j + l];
  }
  T s = 0;
  for (int l = 0; l < kParts; ++l) s += part[l];
  for (; j < n; ++j) s += a[j];
  return s;
}

// a . b over n values with 16 independent partial sums (vectorizable); the reference path
// keeps the serial sum.
template <typename T>
inline T DotOf(int n, const T* a, const T* b) {
  constexpr int kParts = 16;
  T part[kParts] = {};
  int j = 0;
  for (; j + kParts <= n; j += kParts) {
    for (int l = 0; l < kParts; ++l) part[l] += a[j + l] * b[j + l];
  }
  T s = 0;
  for (int l = 0; l < kParts; ++l) s += part[l];
  for (; j < n; ++j) s += a[j] * b[j];
  return s;
}

template <typename T>
inline T DotSerial(int n, const T* a, const T* b) {
  T s = 0;
  for (int j = 0; j < n; ++j) s += a[j] * b[j];
  return s;
}

inline void ExpInPlace(int n, double* x) {
  for (int i = 0; i < n; ++i) x[i] = std::exp(x[i]);
}

PACKTREE_ISA_LOCAL_END
}  // namespace packtree::kernels::internal
