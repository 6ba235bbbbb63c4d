// The per-state attention rows of the SW-GAN layer (internal; kernels/sw_gan.cc): pair
// distances and the row-wise softmax of the LeakyReLU scores. The reference path calls them from
// sw_gan.cc; the fast path through internal::FastPairDistances / FastAttentionSoftmax
// (kernels/internal/tile_dispatch.cc), whose copies are compiled per ISA in vector_rows.cc.
#pragma once

#include "kernels/internal/isa_local.h"
#include "kernels/internal/softmax.h"

namespace packtree::kernels::internal {
PACKTREE_ISA_LOCAL_BEGIN

// std::sqrt without the <cmath> overload wrappers (a per-ISA unit instantiates no shared inline
// function: kernels/internal/isa_local.h).
inline float SqrtOf(float v) { return __builtin_sqrtf(v); }
inline double SqrtOf(double v) { return __builtin_sqrt(v); }

// dist (n x ld) = ||p_i - p_j||_2 for j < n (columns [n, ld) hold finite filler), positions
// (n x 3). The coordinates are first split into three contiguous columns (scratch: 3 ld) so
// the inner loop vectorizes, sqrt included.
template <typename T>
void PairDistances(int n, int ld, const T* p, T* dist, T* scratch) {
  T* px = scratch;
  T* py = scratch + ld;
  T* pz = scratch + 2 * ld;
  for (int i = 0; i < ld; ++i) {
    px[i] = i < n ? p[i * 3] : T(0);
    py[i] = i < n ? p[i * 3 + 1] : T(0);
    pz[i] = i < n ? p[i * 3 + 2] : T(0);
  }
  for (int i = 0; i < n; ++i) {
    T* di = dist + static_cast<size_t>(i) * ld;
    for (int j = 0; j < ld; ++j) {
      const T dx = px[i] - px[j], dy = py[i] - py[j], dz = pz[i] - pz[j];
      di[j] = SqrtOf(dx * dx + dy * dy + dz * dz);
    }
  }
}

// alpha (n x ld): row-wise softmax of LeakyReLU(u_ij) over j < n; s_i = s[i * stride],
// t_j = t[j * stride]; dist has the row stride ld too. scratch: ld values. The fast path
// (ld a multiple of 16) scores whole rows and leaves alpha = 0 in the padding columns.
// kReference: the reference softmax over the n values (a template argument, so a per-ISA unit
// instantiates only the fast one and no std::exp).
template <bool kReference, typename T>
void AttentionSoftmax(int n, int ld, const T* s, const T* t, int stride, const T* dist, T penalty,
                      T slope, T* alpha, T* scratch) {
  // t gathered once into a contiguous row so the score loops vectorize.
  T* trow = scratch;
  for (int j = 0; j < ld; ++j) trow[j] = j < n ? t[j * stride] : T(0);
  for (int i = 0; i < n; ++i) {
    T* a = alpha + static_cast<size_t>(i) * ld;
    const T si = s[i * stride];
    if (dist) {
      const T* di = dist + static_cast<size_t>(i) * ld;
      for (int j = 0; j < ld; ++j) {
        const T u = si + trow[j] - penalty * di[j];  // = Score() in sw_gan.cc: Backward agrees
        a[j] = u > T(0) ? u : slope * u;
      }
    } else {
      for (int j = 0; j < ld; ++j) {
        const T u = si + trow[j];
        a[j] = u > T(0) ? u : slope * u;
      }
    }
    if constexpr (kReference) {
      internal::SoftmaxInPlace(n, a, true);
    } else {
      internal::SoftmaxPaddedRow(n, ld, a);
    }
  }
}

PACKTREE_ISA_LOCAL_END

// The fast paths (ld a multiple of 16) on the ISA in use (kernels/kernel_path.h); the same values
// as PairDistances and AttentionSoftmax<false> above, bit for bit.
template <typename T>
void FastPairDistances(int n, int ld, const T* p, T* dist, T* scratch);
template <typename T>
void FastAttentionSoftmax(int n, int ld, const T* s, const T* t, int stride, const T* dist,
                          T penalty, T slope, T* alpha, T* scratch);

}  // namespace packtree::kernels::internal
