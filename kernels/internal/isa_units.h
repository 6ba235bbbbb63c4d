// The entry points of the per-ISA units (internal; kernels/internal/tile_gemm.cc and
// vector_rows.cc, compiled once per kernel ISA) as tile_dispatch.cc calls them. Each ISA's copy
// lives in its own namespace, so their symbols never share a name. Semantics: the fast paths of
// internal::RowMatMul, TileGemm and ThreadScratchMatrix (kernels/internal/matmul.h), and of
// PairDistances and AttentionSoftmax (kernels/internal/attention_rows.h).
#pragma once

#include "kernels/internal/matmul.h"

#define PACKTREE_DECLARE_ISA_UNITS(ns)                                                            \
  namespace ns {                                                                                  \
  template <typename T>                                                                           \
  void RowMatMul(int rows, int in, int out, const T* x, int ldx, const T* w, int ldw,             \
                 const T* bias, Activation act, T slope, T* y, int ldy);                          \
  template <typename T>                                                                           \
  bool TileGemm(bool trans_a, bool trans_b, int m, int n, int k, const T* a, int lda, const T* b, \
                int ldb, T* c, int ldc, bool accumulate);                                         \
  template <typename T>                                                                           \
  T* ThreadScratchMatrix();                                                                       \
  template <typename T>                                                                           \
  void PairDistances(int n, int ld, const T* p, T* dist, T* scratch);                             \
  template <typename T>                                                                           \
  void AttentionSoftmax(int n, int ld, const T* s, const T* t, int stride, const T* dist,         \
                        T penalty, T slope, T* alpha, T* scratch);                                \
  }

namespace packtree::kernels::internal {
PACKTREE_DECLARE_ISA_UNITS(isa_baseline)
PACKTREE_DECLARE_ISA_UNITS(isa_avx2)
PACKTREE_DECLARE_ISA_UNITS(isa_avx512)
PACKTREE_DECLARE_ISA_UNITS(isa_native)
}  // namespace packtree::kernels::internal

#undef PACKTREE_DECLARE_ISA_UNITS
