// GCC 12 with AVX-512 (-march=native here) reports about 270 -Wmaybe-uninitialized for `__Y`
// inside avx512fintrin.h wherever Eigen's products below are inlined: the intrinsics'
// `__m512 __Y = __Y;` (an intentionally undefined register) is a known false positive of
// GCC 12 (GCC bug 105593, fixed in GCC 13). The diagnostic is issued at the intrinsic's line
// in the system header, not at ours, so it is switched off for this translation unit, before
// the includes; this file holds only the Eigen wrapper and a plain reference loop.
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ < 13
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include "kernels/internal/matmul.h"

#include <Eigen/Core>

#include "kernels/kernel_path.h"

namespace packtree::kernels::internal {
namespace {

template <typename T>
using MatR = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <typename T>
using CMap = Eigen::Map<const MatR<T>, 0, Eigen::OuterStride<>>;
template <typename T>
using Map = Eigen::Map<MatR<T>, 0, Eigen::OuterStride<>>;

template <typename T>
void GemmReference(bool trans_a, bool trans_b, int m, int n, int k, const T* a, int lda, const T* b,
                   int ldb, T* c, int ldc, bool accumulate) {
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < n; ++j) {
      T acc = 0;
      for (int p = 0; p < k; ++p) {
        const T av =
            trans_a ? a[static_cast<size_t>(p) * lda + i] : a[static_cast<size_t>(i) * lda + p];
        const T bv =
            trans_b ? b[static_cast<size_t>(j) * ldb + p] : b[static_cast<size_t>(p) * ldb + j];
        acc += av * bv;
      }
      T& out = c[static_cast<size_t>(i) * ldc + j];
      out = accumulate ? out + acc : acc;
    }
  }
}

template <typename T, typename A, typename B>
void Assign(Map<T>& C, const A& a, const B& b, bool accumulate) {
  if (accumulate) {
    C.noalias() += a * b;
  } else {
    C.noalias() = a * b;
  }
}

}  // namespace

template <typename T>
void Gemm(bool trans_a, bool trans_b, int m, int n, int k, const T* a, int lda, const T* b, int ldb,
          T* c, int ldc, bool accumulate) {
  if (m == 0 || n == 0) return;
  if (UseReference()) {
    GemmReference(trans_a, trans_b, m, n, k, a, lda, b, ldb, c, ldc, accumulate);
    return;
  }
  Map<T> C(c, m, n, Eigen::OuterStride<>(ldc));
  if (k == 0) {
    if (!accumulate) C.setZero();
    return;
  }
  if (TileGemm(trans_a, trans_b, m, n, k, a, lda, b, ldb, c, ldc, accumulate)) return;
  const Eigen::OuterStride<> sa(lda), sb(ldb);
  if (!trans_a && !trans_b) {
    Assign<T>(C, CMap<T>(a, m, k, sa), CMap<T>(b, k, n, sb), accumulate);
  } else if (!trans_a && trans_b) {
    Assign<T>(C, CMap<T>(a, m, k, sa), CMap<T>(b, n, k, sb).transpose(), accumulate);
  } else if (trans_a && !trans_b) {
    Assign<T>(C, CMap<T>(a, k, m, sa).transpose(), CMap<T>(b, k, n, sb), accumulate);
  } else {
    Assign<T>(C, CMap<T>(a, k, m, sa).transpose(), CMap<T>(b, n, k, sb).transpose(), accumulate);
  }
}

#define PACKTREE_INSTANTIATE(T) \
  template void Gemm<T>(bool, bool, int, int, int, const T*, int, const T*, int, T*, int, bool);
PACKTREE_INSTANTIATE(float)
PACKTREE_INSTANTIATE(double)
#undef PACKTREE_INSTANTIATE

}  // namespace packtree::kernels::internal
