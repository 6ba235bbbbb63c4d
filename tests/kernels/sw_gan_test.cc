// Tests for kernels/sw_gan.h and kernels/segments.h.
//
// Tolerance policy:
//  - fast vs reference (float): the fast path uses a polynomial exp (rel. error < 2e-7) and
//    Eigen products (other summation order). Outputs: rtol 1e-4, atol 1e-5; gradients summed
//    over up to 131 x 131 pairs: rtol 1e-3, atol 1e-4.
//  - finite differences in double (std::exp on both paths), h = 1e-6:
//    |fd - analytic| <= 1e-8 + 1e-5 * max(|fd|, |analytic|).
//  - batch split and masking: bit-identical outputs (each state is computed on its own rows).
#include "kernels/sw_gan.h"

#include <gtest/gtest.h>

#include "kernels/internal/fast_math.h"
#include "kernels/internal/softmax.h"
#include "kernels/kernel_path.h"
#include "kernels/segments.h"
#include "tests/kernels/test_util.h"

namespace packtree::kernels {
namespace {

using testing::CheckGradient;
using testing::ExpectAllClose;
using testing::ExpectBitwiseEqual;
using testing::RandomVector;
using testing::TailSizes;

std::vector<int> Offsets(const std::vector<int>& sizes) {
  std::vector<int> off(sizes.size() + 1, 0);
  for (size_t b = 0; b < sizes.size(); ++b) off[b + 1] = off[b] + sizes[b];
  return off;
}

SwGanConfig Config(int in, int dh, int heads, double lambda, int max_rows, int max_nodes,
                   int64_t max_pairs, Activation act = Activation::kLeakyRelu) {
  SwGanConfig c;
  c.in_dim = in;
  c.head_dim = dh;
  c.heads = heads;
  c.lambda = lambda;
  c.max_dimension = 10.0;
  c.activation = act;
  c.max_rows = max_rows;
  c.max_nodes_per_state = max_nodes;
  c.max_pairs = max_pairs;
  return c;
}

template <typename T>
std::vector<T> Positions(size_t rows, Rng& rng) {
  std::vector<T> p(rows * 3);
  for (auto& v : p) v = static_cast<T>(10.0 * rng.NextDouble());
  return p;
}

// The fast softmax on rows padded to 16 values and the 16-way dot product against their
// serial twins.
TEST(SoftmaxTest, PaddedRowAndDotMatchSerialAcrossTails) {
  Rng rng(31);
  for (int n : TailSizes()) {
    const int ld = (n + 15) / 16 * 16;
    auto x = testing::RandomVector<float>(ld, rng, 20.0);
    auto y = testing::RandomVector<float>(n, rng);
    std::vector<float> fast = x, ref(x.begin(), x.begin() + n);
    internal::SoftmaxPaddedRow(n, ld, fast.data());
    internal::SoftmaxInPlace(n, ref.data(), true);
    ExpectAllClose(fast.data(), ref.data(), n, 1e-5, 1e-7, "softmax n " + std::to_string(n));
    for (int j = n; j < ld; ++j) EXPECT_EQ(fast[j], 0.f);
    EXPECT_NEAR(internal::DotOf(n, x.data(), y.data()), internal::DotSerial(n, x.data(), y.data()),
                1e-4 * n);
  }
}

TEST(SwGanTest, FastMatchesReferenceAcrossTails) {
  for (int heads : {1, 2}) {
    for (double lambda : {0.0, 1.5}) {
      for (int n : TailSizes()) {
        const std::vector<int> sizes = {n, std::max(1, n / 2), 1};
        const auto off = Offsets(sizes);
        const int rows = off.back();
        ParameterStore<float> store;
        SwGanLayer<float> layer(&store, "gat", Config(16, 8, heads, lambda, rows, n, 3 * n * n));
        store.Finalize();
        Rng rng(100 + n);
        layer.Init(rng, store.data());
        auto h = RandomVector<float>(rows * 16, rng);
        auto p = Positions<float>(rows, rng);
        auto dout = RandomVector<float>(rows * layer.out_dim(), rng);
        std::vector<float> out_f(rows * layer.out_dim()), out_r(out_f.size()), dh_f(h.size()),
            dh_r(h.size());
        layer.Forward(store.data(), 3, off.data(), h.data(), p.data(), out_f.data(), true);
        layer.Backward(store.data(), store.grad(), dout.data(), dh_f.data());
        std::vector<float> g_f(store.grad(), store.grad() + store.size());
        store.ZeroGrad();
        {
          ScopedKernelPath path(KernelPath::kReference);
          layer.Forward(store.data(), 3, off.data(), h.data(), p.data(), out_r.data(), true);
          layer.Backward(store.data(), store.grad(), dout.data(), dh_r.data());
        }
        std::vector<float> g_r(store.grad(), store.grad() + store.size());
        const std::string what = "n " + std::to_string(n) + " heads " + std::to_string(heads);
        ExpectAllClose(out_f, out_r, 1e-4, 1e-5, what + " out");
        ExpectAllClose(dh_f, dh_r, 1e-3, 1e-4, what + " dh");
        ExpectAllClose(g_f, g_r, 1e-3, 1e-4, what + " grads");
      }
    }
  }
}

struct GradCase {
  int heads;
  double lambda;
  Activation act;
};

class SwGanGradientTest : public ::testing::TestWithParam<GradCase> {};

TEST_P(SwGanGradientTest, FiniteDifferences) {
  const GradCase gc = GetParam();
  for (KernelPath path : {KernelPath::kFast, KernelPath::kReference}) {
    ScopedKernelPath scoped(path);
    const std::vector<int> sizes = {1, 4, 6};
    const auto off = Offsets(sizes);
    const int rows = off.back();
    ParameterStore<double> store;
    SwGanLayer<double> layer(&store, "gat", Config(5, 3, gc.heads, gc.lambda, rows, 6, 64, gc.act));
    store.Finalize();
    Rng rng(7);
    layer.Init(rng, store.data());
    // Larger attention vectors so the scores spread over both LeakyReLU branches.
    for (int i = 0; i < store.size(); ++i) store.data()[i] *= 2.0;
    auto h = RandomVector<double>(rows * 5, rng);
    auto p = Positions<double>(rows, rng);
    auto r = RandomVector<double>(rows * layer.out_dim(), rng);
    std::vector<double> out(r.size()), dh(h.size());
    auto loss = [&]() {
      layer.Forward(store.data(), 3, off.data(), h.data(), p.data(), out.data(), true);
      double l = 0;
      for (size_t i = 0; i < out.size(); ++i) l += out[i] * r[i];
      return l;
    };
    loss();
    store.ZeroGrad();
    layer.Backward(store.data(), store.grad(), r.data(), dh.data());
    std::vector<double> grads(store.grad(), store.grad() + store.size());
    CheckGradient(loss, store.data(), grads.data(), grads.size(), "params");
    CheckGradient(loss, h.data(), dh.data(), dh.size(), "h");
  }
}

INSTANTIATE_TEST_SUITE_P(Cases, SwGanGradientTest,
                         ::testing::Values(GradCase{1, 0.0, Activation::kLeakyRelu},
                                           GradCase{1, 2.0, Activation::kLeakyRelu},
                                           GradCase{2, 0.8, Activation::kTanh},
                                           GradCase{3, 5.0, Activation::kIdentity}));

TEST(SwGanTest, DistancePenaltyFavoursNearNodes) {
  // Zero attention vectors: the scores reduce to the distance penalty, so a far node gets
  // almost no weight, and with lambda = 0 the attention is uniform.
  ParameterStore<double> store;
  SwGanLayer<double> layer(&store, "gat", Config(2, 2, 1, 50.0, 3, 3, 9, Activation::kIdentity));
  store.Finalize();
  // W = I, a = 0: the raw scores are all zero, only -lambda * d / d_m remains.
  double* w = store.data();
  w[0] = 1;
  w[3] = 1;
  const int off[2] = {0, 3};
  const double h[6] = {1, 0, 0, 1, 5, 5};
  const double p[9] = {0, 0, 0, 0.1, 0, 0, 9, 9, 9};  // node 2 is far away
  double out[6];
  layer.Forward(store.data(), 1, off, h, p, out, false);
  // Node 0 attends mostly to itself and node 1 (penalty 0 and 50 * 0.01), almost not to node 2.
  const double e01 = std::exp(0.2 * -0.5), e02 = std::exp(0.2 * -50.0 * std::sqrt(243.0) / 10.0);
  const double z = 1 + e01 + e02;
  EXPECT_NEAR(out[0], (1 + 5 * e02) / z, 1e-12);
  EXPECT_NEAR(out[1], (e01 + 5 * e02) / z, 1e-12);
  // lambda = 0: positions are ignored, uniform attention (all scores zero).
  SwGanConfig c0 = layer.config();
  c0.lambda = 0;
  ParameterStore<double> store0;
  SwGanLayer<double> plain(&store0, "gat", c0);
  store0.Finalize();
  std::copy(store.data(), store.data() + store.size(), store0.data());
  plain.Forward(store0.data(), 1, off, h, p, out, false);
  EXPECT_NEAR(out[0], 2.0, 1e-12);
  EXPECT_NEAR(out[1], 2.0, 1e-12);
}

TEST(SwGanTest, BatchSplitGivesIdenticalOutputs) {
  const std::vector<int> sizes = {71, 3, 131, 1, 40};
  const auto off = Offsets(sizes);
  const int rows = off.back();
  ParameterStore<float> store;
  SwGanLayer<float> layer(&store, "gat", Config(64, 32, 2, 1.0, rows, 131, 131 * 131 * 5));
  store.Finalize();
  Rng rng(9);
  layer.Init(rng, store.data());
  auto h = RandomVector<float>(rows * 64, rng);
  auto p = Positions<float>(rows, rng);
  std::vector<float> whole(rows * 64), parts(rows * 64);
  layer.Forward(store.data(), 5, off.data(), h.data(), p.data(), whole.data(), false);
  for (size_t b = 0; b < sizes.size(); ++b) {
    const int one[2] = {0, sizes[b]};
    layer.Forward(store.data(), 1, one, h.data() + off[b] * 64, p.data() + off[b] * 3,
                  parts.data() + off[b] * 64, false);
  }
  ExpectBitwiseEqual(whole.data(), parts.data(), whole.size(), "split");
  // Keeping the attention for backward must not change the forward result.
  std::vector<float> kept(rows * 64);
  layer.Forward(store.data(), 5, off.data(), h.data(), p.data(), kept.data(), true);
  ExpectBitwiseEqual(whole.data(), kept.data(), whole.size(), "kept");
}

TEST(SwGanTest, MaskedSlotsAreExcludedExactly) {
  // Padded batch: 2 states x 6 slots, garbage (huge values) in masked slots.
  const int slots = 6, in = 4;
  const uint8_t mask[12] = {1, 0, 1, 1, 0, 0, 0, 1, 0, 0, 0, 1};
  Rng rng(10);
  auto padded_h = RandomVector<float>(12 * in, rng);
  auto padded_p = Positions<float>(12, rng);
  for (int s = 0; s < 12; ++s) {
    if (!mask[s]) {
      for (int j = 0; j < in; ++j) padded_h[s * in + j] = 1e30f;
    }
  }
  int off[3], src[12];
  const int rows = BuildSegments(2, slots, mask, off, src);
  ASSERT_EQ(rows, 5);
  EXPECT_EQ(off[1], 3);
  EXPECT_EQ(src[3], 7);
  std::vector<float> h(rows * in), p(rows * 3);
  GatherRows(rows, in, src, padded_h.data(), h.data());
  GatherRows(rows, 3, src, padded_p.data(), p.data());
  ParameterStore<float> store;
  SwGanLayer<float> layer(&store, "gat", Config(in, 4, 1, 1.0, rows, 6, 64));
  store.Finalize();
  layer.Init(rng, store.data());
  std::vector<float> out(rows * 4), dh(rows * in);
  layer.Forward(store.data(), 2, off, h.data(), p.data(), out.data(), true);
  for (float v : out) EXPECT_TRUE(std::isfinite(v));
  std::vector<float> ones(rows * 4, 1.f);
  layer.Backward(store.data(), store.grad(), ones.data(), dh.data());
  for (int i = 0; i < store.size(); ++i) EXPECT_TRUE(std::isfinite(store.grad()[i]));
  // Same as running on the valid nodes only, state by state.
  const int only0[2] = {0, 3};
  std::vector<float> out0(3 * 4);
  layer.Forward(store.data(), 1, only0, h.data(), p.data(), out0.data(), false);
  ExpectBitwiseEqual(out.data(), out0.data(), out0.size(), "state 0");
}

TEST(SegmentMeanTest, ValuesAndGradient) {
  const int off[4] = {0, 2, 3, 7};
  Rng rng(11);
  auto x = RandomVector<double>(7 * 3, rng);
  std::vector<double> y(9);
  SegmentMeanForward(3, off, 3, x.data(), y.data());
  EXPECT_NEAR(y[0], (x[0] + x[3]) / 2, 1e-15);
  EXPECT_NEAR(y[3 + 1], x[2 * 3 + 1], 1e-15);
  EXPECT_NEAR(y[6 + 2], (x[3 * 3 + 2] + x[4 * 3 + 2] + x[5 * 3 + 2] + x[6 * 3 + 2]) / 4, 1e-15);
  auto r = RandomVector<double>(9, rng);
  std::vector<double> dx(x.size());
  SegmentMeanBackward(3, off, 3, r.data(), dx.data());
  auto loss = [&]() {
    SegmentMeanForward(3, off, 3, x.data(), y.data());
    double l = 0;
    for (int i = 0; i < 9; ++i) l += y[i] * r[i];
    return l;
  };
  CheckGradient(loss, x.data(), dx.data(), dx.size(), "x");
}

}  // namespace
}  // namespace packtree::kernels
