// Dense products shared by the layers (internal). Row-major with leading dimensions.
// Dispatches to the register-tile product or Eigen (fast) or a plain triple loop (reference)
// via UseReference().
// Products whose rows reduce over the batch (weight gradients) or that run inside one state
// use these; forward layer outputs use MatMulBias (kernels/linear.h) for row independence.
#pragma once

#include "kernels/linear.h"

namespace packtree::kernels::internal {

// y (rows x out, leading dim ldy) = act(x (rows x in, ldx) * w (in x out, ldw) + bias (out, or
// null)): the row-independent register-tile product behind MatMulBias (same accumulation
// order, column tails padded to a full vector), with leading dimensions so it also serves the
// per-state attention products. Reference path: a plain loop, then ActivationForward.
template <typename T>
void RowMatMul(int rows, int in, int out, const T* x, int ldx, const T* w, int ldw, const T* bias,
               Activation act, T slope, T* y, int ldy);

// c (m x n, leading dim ldc) = op(a) * op(b)   (+= when accumulate)
// op(a) is (m x k): a is (m x k, lda) or, if trans_a, (k x m, lda); likewise op(b) is (k x n).
template <typename T>
void Gemm(bool trans_a, bool trans_b, int m, int n, int k, const T* a, int lda, const T* b, int ldb,
          T* c, int ldc, bool accumulate);

// The fast path of Gemm on the register tiles of RowMatMul (no packing): op(a) = a or a^T,
// op(b) = b, or b^T copied to the thread scratch (linear.cc) when k x n is at most 64 KiB. Returns
// false (nothing done) for a^T b^T and larger b^T, which Gemm leaves to Eigen.
template <typename T>
bool TileGemm(bool trans_a, bool trans_b, int m, int n, int k, const T* a, int lda, const T* b,
              int ldb, T* c, int ldc, bool accumulate);

// Largest matrix the fast paths copy for a transposed operand (64 KiB), and the calling thread's
// scratch block of that size (tile_gemm.cc; allocated on the thread's first use, its content is
// undefined between calls).
template <typename T>
constexpr int kMaxCopiedMatrix = 64 * 1024 / sizeof(T);
template <typename T>
T* ThreadScratchMatrix();

// Contiguous shorthands.
// c (m x n) = a (m x k) * b (k x n)
template <typename T>
void MatMulNN(int m, int n, int k, const T* a, const T* b, T* c, bool accumulate) {
  Gemm(false, false, m, n, k, a, k, b, n, c, n, accumulate);
}
// c (m x n) = a (m x k) * b^T, b is (n x k)
template <typename T>
void MatMulNT(int m, int n, int k, const T* a, const T* b, T* c, bool accumulate) {
  Gemm(false, true, m, n, k, a, k, b, k, c, n, accumulate);
}
// c (m x n) = a^T * b, a is (k x m), b is (k x n)
template <typename T>
void MatMulTN(int m, int n, int k, const T* a, const T* b, T* c, bool accumulate) {
  Gemm(true, false, m, n, k, a, m, b, n, c, n, accumulate);
}

}  // namespace packtree::kernels::internal
