// internal::RowMatMul, TileGemm and ThreadScratchMatrix (kernels/internal/matmul.h) and
// FastPairDistances / FastAttentionSoftmax (kernels/internal/attention_rows.h): the reference
// twin of RowMatMul, and the calls into the per-ISA units (tile_gemm.cc, vector_rows.cc) that
// kernel_path.h's GetIsa() names. Compiled once, without ISA flags.
#include "kernels/internal/attention_rows.h"
#include "kernels/internal/isa_units.h"
#include "kernels/kernel_path.h"

namespace packtree::kernels::internal {
namespace {

template <typename T>
void RowMatMulReference(int rows, int in, int out, const T* x, int ldx, const T* w, int ldw,
                        const T* bias, Activation act, T slope, T* y, int ldy) {
  for (int i = 0; i < rows; ++i) {
    T* yi = y + static_cast<size_t>(i) * ldy;
    for (int j = 0; j < out; ++j) {
      T acc = bias ? bias[j] : T(0);
      for (int k = 0; k < in; ++k)
        acc += x[static_cast<size_t>(i) * ldx + k] * w[static_cast<size_t>(k) * ldw + j];
      yi[j] = acc;
    }
    ActivationForward(out, act, slope, yi, yi);
  }
}

}  // namespace

// Each entry point calls the copy of its unit that GetIsa() names (one switch per call).
#if defined(PACKTREE_KERNELS_NATIVE)
#define PACKTREE_ISA_CALL(call) return isa_native::call
#elif defined(PACKTREE_KERNELS_BASELINE_ONLY)
#define PACKTREE_ISA_CALL(call) return isa_baseline::call
#else
#define PACKTREE_ISA_CALL(call)  \
  switch (GetIsa()) {            \
    case Isa::kAvx512:           \
      return isa_avx512::call;   \
    case Isa::kAvx2:             \
      return isa_avx2::call;     \
    default:                     \
      return isa_baseline::call; \
  }
#endif

template <typename T>
void RowMatMul(int rows, int in, int out, const T* x, int ldx, const T* w, int ldw, const T* bias,
               Activation act, T slope, T* y, int ldy) {
  if (rows <= 0 || out <= 0) return;
  if (UseReference()) {
    RowMatMulReference(rows, in, out, x, ldx, w, ldw, bias, act, slope, y, ldy);
    return;
  }
  PACKTREE_ISA_CALL(RowMatMul(rows, in, out, x, ldx, w, ldw, bias, act, slope, y, ldy));
}

template <typename T>
bool TileGemm(bool trans_a, bool trans_b, int m, int n, int k, const T* a, int lda, const T* b,
              int ldb, T* c, int ldc, bool accumulate) {
  PACKTREE_ISA_CALL(TileGemm(trans_a, trans_b, m, n, k, a, lda, b, ldb, c, ldc, accumulate));
}

template <typename T>
T* ThreadScratchMatrix() {
  PACKTREE_ISA_CALL(ThreadScratchMatrix<T>());
}

template <typename T>
void FastPairDistances(int n, int ld, const T* p, T* dist, T* scratch) {
  PACKTREE_ISA_CALL(PairDistances(n, ld, p, dist, scratch));
}

template <typename T>
void FastAttentionSoftmax(int n, int ld, const T* s, const T* t, int stride, const T* dist,
                          T penalty, T slope, T* alpha, T* scratch) {
  PACKTREE_ISA_CALL(AttentionSoftmax(n, ld, s, t, stride, dist, penalty, slope, alpha, scratch));
}

#undef PACKTREE_ISA_CALL

#define PACKTREE_INSTANTIATE(T)                                                                    \
  template bool TileGemm<T>(bool, bool, int, int, int, const T*, int, const T*, int, T*, int,      \
                            bool);                                                                 \
  template void RowMatMul<T>(int, int, int, const T*, int, const T*, int, const T*, Activation, T, \
                             T*, int);                                                             \
  template T* ThreadScratchMatrix<T>();                                                            \
  template void FastPairDistances<T>(int, int, const T*, T*, T*);                                  \
  template void FastAttentionSoftmax<T>(int, int, const T*, const T*, int, const T*, T, T, T*, T*);
PACKTREE_INSTANTIATE(float)
PACKTREE_INSTANTIATE(double)
#undef PACKTREE_INSTANTIATE

}  // namespace packtree::kernels::internal
