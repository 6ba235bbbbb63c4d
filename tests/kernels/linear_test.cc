// Tests for kernels/parameter_store.h and kernels/linear.h.
//
// Tolerance policy:
//  - MatMulBias accumulates in the same order on both paths and rows never interact, so
//    whole-batch vs split-batch is compared bit for bit, and fast vs reference too, unless the
//    ISA in use has FMA (AVX2, AVX-512, PACKTREE_NATIVE): GCC then contracts a*b+c differently in
//    the vector and scalar loops, and fast vs reference is compared to rtol 1e-6, atol 1e-5 (sums
//    of up to 64 products of O(1) values). The kernel ISA is chosen at run time (kernel_path.h), so
//    "has FMA" means IsaMayContract(): ctest runs this program once per ISA (PACKTREE_ISA).
//  - Backward products (Eigen on the fast path) change the summation order: float results agree
//    with the reference within rtol 1e-5, atol 1e-5 (inputs are O(1), sums of <= 131 terms).
//  - Finite differences run in double with central differences, h = 1e-6:
//    |fd - analytic| <= 1e-8 + 1e-5 * max(|fd|, |analytic|).
#include "kernels/linear.h"

#include <gtest/gtest.h>

#include "kernels/internal/matmul.h"
#include "kernels/kernel_path.h"
#include "kernels/parameter_store.h"
#include "tests/kernels/test_util.h"

namespace packtree::kernels {
namespace {

using testing::CheckGradient;
using testing::ExpectAllClose;
using testing::ExpectBitwiseEqual;
using testing::RandomVector;
using testing::TailSizes;

// Bitwise, or within rounding when the kernel ISA in use may fuse multiply-adds.
void ExpectSameForward(const std::vector<float>& a, const std::vector<float>& b,
                       const std::string& what) {
  if (IsaMayContract()) {
    ExpectAllClose(a, b, 1e-6, 1e-5, what);
  } else {
    ExpectBitwiseEqual(a.data(), b.data(), a.size(), what);
  }
}

TEST(ParameterStoreTest, SlicesAreContiguousAndNamed) {
  ParameterStore<float> store;
  ParamSlice a = store.Add("a", 3, 4);
  ParamSlice b = store.Add("b", 1, 5);
  store.Finalize();
  EXPECT_EQ(a.offset, 0);
  EXPECT_EQ(b.offset, 12);
  EXPECT_EQ(store.size(), 17);
  EXPECT_EQ(store.Find("b"), 1);
  EXPECT_EQ(store.Find("c"), -1);
  EXPECT_EQ(store.slice(1).cols, 5);
  for (int i = 0; i < store.size(); ++i) {
    EXPECT_EQ(store.data()[i], 0.f);
    EXPECT_EQ(store.grad()[i], 0.f);
  }
  store.grad()[3] = 2.f;
  store.ZeroGrad();
  EXPECT_EQ(store.grad()[3], 0.f);
}

TEST(ParameterStoreDeathTest, DuplicateNameAborts) {
  ParameterStore<float> store;
  store.Add("w", 2, 2);
  EXPECT_DEATH(store.Add("w", 2, 2), "duplicate");
}

TEST(ParameterStoreTest, InitIsDeterministicPerSeed) {
  ParameterStore<float> s1, s2;
  ParamSlice a1 = s1.Add("w", 8, 8), a2 = s2.Add("w", 8, 8);
  s1.Finalize();
  s2.Finalize();
  Rng r1(7), r2(7);
  InitGlorotUniform(a1, r1, s1.data());
  InitGlorotUniform(a2, r2, s2.data());
  ExpectBitwiseEqual(s1.data(), s2.data(), 64, "same seed");
  const float bound = std::sqrt(6.f / 16.f);
  for (int i = 0; i < 64; ++i) EXPECT_LE(std::fabs(s1.data()[i]), bound);
}

TEST(MatMulBiasTest, FastMatchesReferenceAcrossTails) {
  Rng rng(1);
  for (int rows : TailSizes()) {
    for (int in : {1, 7, 17, 64}) {
      for (int out : {1, 3, 8, 9, 16, 33, 64}) {
        auto x = RandomVector<float>(rows * in, rng);
        auto w = RandomVector<float>(in * out, rng);
        auto b = RandomVector<float>(out, rng);
        std::vector<float> fast(rows * out), ref(rows * out);
        MatMulBias(rows, in, out, x.data(), w.data(), b.data(), fast.data());
        {
          ScopedKernelPath path(KernelPath::kReference);
          MatMulBias(rows, in, out, x.data(), w.data(), b.data(), ref.data());
        }
        ExpectSameForward(fast, ref,
                          "rows " + std::to_string(rows) + " in " + std::to_string(in) + " out " +
                              std::to_string(out));
        // Independent check of the value itself.
        double expect = b[0];
        for (int k = 0; k < in; ++k) expect += double(x[k]) * w[k * out];
        EXPECT_NEAR(fast[0], expect, 1e-5);
      }
    }
  }
}

// The fused epilogue: fast vs reference, and bit for bit equal to MatMulBias followed by
// ActivationForward on the fast path (the same register values). `out` crosses the vector
// widths (4, 8, 16 floats), so the padded column tail is exercised at every size.
TEST(MatMulBiasActTest, FastMatchesReferenceAndUnfusedAcrossTails) {
  Rng rng(5);
  const Activation acts[] = {Activation::kIdentity, Activation::kRelu, Activation::kLeakyRelu,
                             Activation::kTanh};
  for (int rows : TailSizes()) {
    for (int in : {1, 9, 64}) {
      for (int out : {1, 3, 6, 7, 9, 17, 31, 33, 64, 131}) {
        auto x = RandomVector<float>(rows * in, rng);
        auto w = RandomVector<float>(in * out, rng);
        auto b = RandomVector<float>(out, rng);
        for (Activation act : acts) {
          const std::string what = "rows " + std::to_string(rows) + " in " + std::to_string(in) +
                                   " out " + std::to_string(out) + " act " +
                                   std::to_string(static_cast<int>(act));
          std::vector<float> fused(rows * out), unfused(rows * out), ref(rows * out);
          MatMulBiasAct(rows, in, out, x.data(), w.data(), b.data(), act, 0.1f, fused.data());
          MatMulBias(rows, in, out, x.data(), w.data(), b.data(), unfused.data());
          ActivationForward(rows * out, act, 0.1f, unfused.data(), unfused.data());
          ExpectBitwiseEqual(fused.data(), unfused.data(), fused.size(), what + " fused");
          {
            ScopedKernelPath path(KernelPath::kReference);
            MatMulBiasAct(rows, in, out, x.data(), w.data(), b.data(), act, 0.1f, ref.data());
          }
          ExpectSameForward(fused, ref, what);
        }
      }
    }
  }
}

// Leading dimensions (the per-state attention products read strided blocks) and the scalar
// column tail taken beyond 512 inputs.
TEST(RowMatMulTest, StridedBlocksAndLongInputsMatchReference) {
  Rng rng(6);
  for (int rows : TailSizes()) {
    for (auto [in, out] : {std::pair{71, 64}, {33, 17}, {7, 3}, {600, 5}, {600, 19}}) {
      const int ldx = in + 9, ldw = out + 5, ldy = out + 3;
      auto x = RandomVector<float>(rows * ldx, rng);
      auto w = RandomVector<float>(in * ldw, rng);
      std::vector<float> fast(rows * ldy, 7.f), ref(rows * ldy, 7.f);
      internal::RowMatMul(rows, in, out, x.data(), ldx, w.data(), ldw,
                          static_cast<const float*>(nullptr), Activation::kLeakyRelu, 0.2f,
                          fast.data(), ldy);
      {
        ScopedKernelPath path(KernelPath::kReference);
        internal::RowMatMul(rows, in, out, x.data(), ldx, w.data(), ldw,
                            static_cast<const float*>(nullptr), Activation::kLeakyRelu, 0.2f,
                            ref.data(), ldy);
      }
      const std::string what = "rows " + std::to_string(rows) + " in " + std::to_string(in) +
                               " out " + std::to_string(out);
      ExpectAllClose(fast, ref, 1e-5, 1e-5, what);
      for (int i = 0; i < rows; ++i) {  // the gaps between the rows of y are untouched
        for (int j = out; j < ldy; ++j) EXPECT_EQ(fast[i * ldy + j], 7.f) << what;
      }
    }
  }
}

// internal::Gemm's fast path (register tiles, b^T through a stack copy, Eigen for a^T b^T and
// large b^T) against the reference loop, for every transposition, with and without
// accumulation, k crossing the 256-row blocks.
TEST(GemmTest, FastMatchesReferenceAcrossTails) {
  Rng rng(8);
  for (int m : TailSizes()) {
    for (auto [n, k] : {std::pair{1, 1}, {7, 9}, {17, 33}, {64, 71}, {33, 300}, {131, 131}}) {
      for (int t = 0; t < 8; ++t) {
        const bool ta = t & 1, tb = t & 2, acc = t & 4;
        const int lda = (ta ? m : k) + 3, ldb = (tb ? k : n) + 2, ldc = n + 1;
        auto a = RandomVector<float>((ta ? k : m) * lda, rng);
        auto b = RandomVector<float>((tb ? n : k) * ldb, rng);
        auto fast = RandomVector<float>(m * ldc, rng);
        auto ref = fast;
        internal::Gemm(ta, tb, m, n, k, a.data(), lda, b.data(), ldb, fast.data(), ldc, acc);
        {
          ScopedKernelPath path(KernelPath::kReference);
          internal::Gemm(ta, tb, m, n, k, a.data(), lda, b.data(), ldb, ref.data(), ldc, acc);
        }
        ExpectAllClose(fast, ref, 1e-5, 1e-5,
                       "m " + std::to_string(m) + " n " + std::to_string(n) + " k " +
                           std::to_string(k) + " case " + std::to_string(t));
      }
    }
  }
}

TEST(MatMulBiasTest, BatchSplitGivesIdenticalRows) {
  Rng rng(2);
  const int rows = 131, in = 64, out = 64;
  auto x = RandomVector<float>(rows * in, rng);
  auto w = RandomVector<float>(in * out, rng);
  auto b = RandomVector<float>(out, rng);
  std::vector<float> whole(rows * out), parts(rows * out);
  MatMulBias(rows, in, out, x.data(), w.data(), b.data(), whole.data());
  for (int start = 0, piece = 1; start < rows; start += piece, piece = piece % 9 + 2) {
    const int n = std::min(piece, rows - start);
    MatMulBias(n, in, out, x.data() + start * in, w.data(), b.data(), parts.data() + start * out);
  }
  ExpectBitwiseEqual(whole.data(), parts.data(), whole.size(), "split batch");
}

TEST(LinearBackwardTest, FastMatchesReferenceAcrossTails) {
  Rng rng(3);
  for (int rows : TailSizes()) {
    for (int in : {3, 16, 33}) {
      for (int out : {1, 9, 64}) {
        auto x = RandomVector<float>(rows * in, rng);
        auto w = RandomVector<float>(in * out, rng);
        auto dy = RandomVector<float>(rows * out, rng);
        auto dw0 = RandomVector<float>(in * out, rng);  // backward accumulates into this
        std::vector<float> dx_f(rows * in), dx_r(rows * in), dw_f = dw0, dw_r = dw0, db_f(out, 1.f),
                                                             db_r(out, 1.f);
        LinearBackward(rows, in, out, x.data(), w.data(), dy.data(), dx_f.data(), dw_f.data(),
                       db_f.data());
        {
          ScopedKernelPath path(KernelPath::kReference);
          LinearBackward(rows, in, out, x.data(), w.data(), dy.data(), dx_r.data(), dw_r.data(),
                         db_r.data());
        }
        ExpectAllClose(dx_f, dx_r, 1e-5, 1e-5, "dx");
        ExpectAllClose(dw_f, dw_r, 1e-5, 1e-5, "dw");
        ExpectAllClose(db_f, db_r, 1e-5, 1e-5, "db");
      }
    }
  }
}

// Loss = sum(y * r) for fixed random r; returns analytic grads of params and input.
struct MlpCase {
  Activation hidden;
  Activation output;
  std::vector<int> dims;
};

class MlpGradientTest : public ::testing::TestWithParam<MlpCase> {};

TEST_P(MlpGradientTest, FiniteDifferences) {
  const MlpCase c = GetParam();
  for (KernelPath path : {KernelPath::kFast, KernelPath::kReference}) {
    ScopedKernelPath scoped(path);
    const int rows = 5;
    ParameterStore<double> store;
    Mlp<double> mlp(&store, "mlp", c.dims, rows, c.hidden, c.output, 0.1);
    store.Finalize();
    Rng rng(4);
    mlp.Init(rng, store.data());
    for (int i = 0; i < store.size(); ++i) store.data()[i] += 0.05 * rng.Normal();  // nonzero bias
    auto x = RandomVector<double>(rows * mlp.in(), rng);
    auto r = RandomVector<double>(rows * mlp.out(), rng);
    std::vector<double> y(rows * mlp.out()), dx(rows * mlp.in());
    auto loss = [&]() {
      mlp.Forward(store.data(), rows, x.data(), y.data());
      double l = 0;
      for (size_t i = 0; i < y.size(); ++i) l += y[i] * r[i];
      return l;
    };
    loss();
    store.ZeroGrad();
    mlp.Backward(store.data(), store.grad(), r.data(), dx.data());
    std::vector<double> grads(store.grad(), store.grad() + store.size());
    CheckGradient(loss, store.data(), grads.data(), grads.size(), "params");
    CheckGradient(loss, x.data(), dx.data(), dx.size(), "input");
  }
}

INSTANTIATE_TEST_SUITE_P(
    Activations, MlpGradientTest,
    ::testing::Values(MlpCase{Activation::kRelu, Activation::kIdentity, {4, 7, 3}},
                      MlpCase{Activation::kLeakyRelu, Activation::kIdentity, {6, 9, 8, 2}},
                      MlpCase{Activation::kTanh, Activation::kTanh, {3, 5, 4}},
                      MlpCase{Activation::kRelu, Activation::kLeakyRelu, {2, 1}}));

TEST(MlpTest, ForwardMatchesHandComputation) {
  ParameterStore<float> store;
  Mlp<float> mlp(&store, "m", {2, 2, 1}, 1, Activation::kRelu);
  store.Finalize();
  // layer 0: w = [[1, -1], [2, 1]] (in x out), b = [0.5, -4]; layer 1: w = [[3], [5]], b = [1]
  const float p[] = {1, -1, 2, 1, 0.5f, -4, 3, 5, 1};
  std::copy(p, p + 9, store.data());
  const float x[] = {1, 2};  // pre = [1 + 4 + 0.5, -1 + 2 - 4] = [5.5, -3] -> relu [5.5, 0]
  float y = 0;
  mlp.Forward(store.data(), 1, x, &y);
  EXPECT_FLOAT_EQ(y, 5.5f * 3 + 1);
}

TEST(MlpTest, FastMatchesReferenceAcrossTails) {
  for (int rows : TailSizes()) {
    ParameterStore<float> store;
    Mlp<float> mlp(&store, "m", {9, 32, 64}, rows, Activation::kLeakyRelu);
    store.Finalize();
    Rng rng(rows);
    mlp.Init(rng, store.data());
    auto x = RandomVector<float>(rows * 9, rng);
    auto dy = RandomVector<float>(rows * 64, rng);
    std::vector<float> y_f(rows * 64), y_r(rows * 64), dx_f(rows * 9), dx_r(rows * 9);
    mlp.Forward(store.data(), rows, x.data(), y_f.data());
    mlp.Backward(store.data(), store.grad(), dy.data(), dx_f.data());
    std::vector<float> g_f(store.grad(), store.grad() + store.size());
    store.ZeroGrad();
    {
      ScopedKernelPath path(KernelPath::kReference);
      mlp.Forward(store.data(), rows, x.data(), y_r.data());
      mlp.Backward(store.data(), store.grad(), dy.data(), dx_r.data());
    }
    std::vector<float> g_r(store.grad(), store.grad() + store.size());
    ExpectSameForward(y_f, y_r, "forward");
    ExpectAllClose(dx_f, dx_r, 1e-5, 1e-5, "dx");
    ExpectAllClose(g_f, g_r, 1e-5, 1e-5, "grads");
  }
}

TEST(MlpDeathTest, RowsOverCapacityAbort) {
  ParameterStore<float> store;
  Mlp<float> mlp(&store, "m", {2, 2}, 4);
  store.Finalize();
  std::vector<float> x(10), y(10);
  EXPECT_DEATH(mlp.Forward(store.data(), 5, x.data(), y.data()), "capacity");
}

TEST(NodeEmbeddingTest, ScattersTypesAndMatchesFiniteDifferences) {
  // Two states; state 0 has nodes [item, item, cand], state 1 has [item, cand, cand, cand].
  ParameterStore<double> store;
  NodeEmbedding<double> embed(&store, "embed", {{4, 6, 5}, {3, 5}}, 8, Activation::kLeakyRelu);
  store.Finalize();
  Rng rng(5);
  embed.Init(rng, store.data());
  const int rows[2] = {3, 4};
  const int dst0[3] = {0, 1, 3};
  const int dst1[4] = {2, 4, 5, 6};
  auto x0 = RandomVector<double>(3 * 4, rng);
  auto x1 = RandomVector<double>(4 * 3, rng);
  const double* xs[2] = {x0.data(), x1.data()};
  const int* dsts[2] = {dst0, dst1};
  std::vector<double> h(7 * 5, -99.0);
  embed.Forward(store.data(), rows, xs, dsts, h.data());
  // Row 2 came from type 1 row 0: compare against the type-1 MLP alone.
  std::vector<double> alone(4 * 5);
  embed.mlp(1).Forward(store.data(), 4, x1.data(), alone.data());
  for (int j = 0; j < 5; ++j) EXPECT_DOUBLE_EQ(h[2 * 5 + j], alone[j]);
  for (double v : h) EXPECT_NE(v, -99.0);

  auto r = RandomVector<double>(h.size(), rng);
  auto loss = [&]() {
    embed.Forward(store.data(), rows, xs, dsts, h.data());
    double l = 0;
    for (size_t i = 0; i < h.size(); ++i) l += h[i] * r[i];
    return l;
  };
  loss();
  store.ZeroGrad();
  std::vector<double> dx0(x0.size()), dx1(x1.size());
  double* dxs[2] = {dx0.data(), dx1.data()};
  embed.Backward(store.data(), store.grad(), r.data(), dxs);
  std::vector<double> grads(store.grad(), store.grad() + store.size());
  CheckGradient(loss, store.data(), grads.data(), grads.size(), "params");
  CheckGradient(loss, x0.data(), dx0.data(), dx0.size(), "x0");
  CheckGradient(loss, x1.data(), dx1.data(), dx1.size(), "x1");
}

}  // namespace
}  // namespace packtree::kernels
