// The per-ISA copy of the SW-GAN layer's attention rows (kernels/internal/attention_rows.h: pair
// distances, LeakyReLU scores, the padded softmax), compiled once per kernel ISA like
// tile_gemm.cc (PACKTREE_ISA_NS, kernels/CMakeLists.txt) and without FMA contraction
// (-ffp-contract=off), so every ISA gives the same bits as the baseline: the same operations in
// the same order, only wider (the 16-way partial max and sum do not depend on the width).
#include "kernels/internal/attention_rows.h"
#include "kernels/internal/isa_units.h"

#if !defined(PACKTREE_ISA_NS)
#error \
    "kernels/internal/vector_rows.cc is compiled per ISA with PACKTREE_ISA_NS set (kernels/CMakeLists.txt)"
#endif

namespace packtree::kernels::internal::PACKTREE_ISA_NS {

template <typename T>
void PairDistances(int n, int ld, const T* p, T* dist, T* scratch) {
  internal::PairDistances(n, ld, p, dist, scratch);  // this unit's copy (anonymous namespace)
}

template <typename T>
void AttentionSoftmax(int n, int ld, const T* s, const T* t, int stride, const T* dist, T penalty,
                      T slope, T* alpha, T* scratch) {
  internal::AttentionSoftmax<false>(n, ld, s, t, stride, dist, penalty, slope, alpha, scratch);
}

#define PACKTREE_INSTANTIATE(T)                               \
  template void PairDistances<T>(int, int, const T*, T*, T*); \
  template void AttentionSoftmax<T>(int, int, const T*, const T*, int, const T*, T, T, T*, T*);
PACKTREE_INSTANTIATE(float)
PACKTREE_INSTANTIATE(double)
#undef PACKTREE_INSTANTIATE

}  // namespace packtree::kernels::internal::PACKTREE_ISA_NS
