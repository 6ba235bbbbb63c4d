// The kernel ISA chosen at run time (kernels/kernel_path.h): names, the supported list, SetIsa's
// errors, and every ISA the CPU runs against the reference twin and against each other on the
// register-tile products (the units compiled once per ISA). The whole kernels suite also runs
// once per ISA under PACKTREE_ISA (tests/kernels/CMakeLists.txt).
#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

#include "kernels/internal/attention_rows.h"
#include "kernels/internal/matmul.h"
#include "kernels/kernel_path.h"
#include "kernels/linear.h"
#include "tests/kernels/test_util.h"

namespace packtree::kernels {
namespace {

using testing::ExpectAllClose;
using testing::ExpectBitwiseEqual;
using testing::RandomVector;

// Restores the ISA in use at the end of a test.
class IsaTest : public ::testing::Test {
 protected:
  void TearDown() override { ASSERT_TRUE(SetIsa(initial_).ok()); }
  const Isa initial_ = GetIsa();
};

TEST_F(IsaTest, NamesRoundTripAndUnknownNamesAreErrors) {
  for (Isa isa : {Isa::kBaseline, Isa::kAvx2, Isa::kAvx512, Isa::kNative}) {
    StatusOr<Isa> parsed = ParseIsa(IsaName(isa));
    ASSERT_TRUE(parsed.ok()) << IsaName(isa);
    EXPECT_EQ(*parsed, isa);
  }
  StatusOr<Isa> bad = ParseIsa("avx1024");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().ToString().find("PACKTREE_ISA"), std::string::npos);
  EXPECT_NE(bad.status().ToString().find("avx1024"), std::string::npos);
}

TEST_F(IsaTest, InUseIsSupportedAndUnavailableIsasAreRefused) {
  const std::vector<Isa> supported = SupportedIsas();
  ASSERT_FALSE(supported.empty());
  EXPECT_NE(std::find(supported.begin(), supported.end(), GetIsa()), supported.end());
  const char* env = std::getenv("PACKTREE_ISA");
  if (env == nullptr || *env == '\0') {
    EXPECT_EQ(GetIsa(), supported.back()) << "without PACKTREE_ISA the widest ISA is chosen";
  } else {
    EXPECT_STREQ(IsaName(), env);
  }
  for (Isa isa : {Isa::kBaseline, Isa::kAvx2, Isa::kAvx512, Isa::kNative}) {
    const bool runs = std::find(supported.begin(), supported.end(), isa) != supported.end();
    const Isa before = GetIsa();
    const Status st = SetIsa(isa);
    EXPECT_EQ(st.ok(), runs) << IsaName(isa) << ": " << st.ToString();
    if (runs) {
      EXPECT_EQ(GetIsa(), isa);
    } else {
      EXPECT_EQ(GetIsa(), before) << "a refused SetIsa changes nothing";
      EXPECT_NE(st.ToString().find(IsaName(isa)), std::string::npos) << st.ToString();
    }
  }
  // A build has either the three run-time ISAs or native alone.
  const bool native =
      std::find(supported.begin(), supported.end(), Isa::kNative) != supported.end();
  if (native) {
    EXPECT_EQ(supported.size(), 1u);
  } else {
    EXPECT_EQ(supported.front(), Isa::kBaseline);
  }
}

struct Product {
  std::vector<float> row, row_tanh, gemm_nn, gemm_tn, gemm_nt;
};

// Sizes crossing every tile and tail of the widest ISA (6-row x 4-vector tiles of 16 floats) and
// the k blocks of 256 of TileGemm.
Product Compute(int rows, int in, int out) {
  Rng rng(static_cast<uint64_t>(rows * 1000 + in * 10 + out));
  const std::vector<float> x = RandomVector<float>(static_cast<size_t>(rows) * in, rng);
  const std::vector<float> w = RandomVector<float>(static_cast<size_t>(in) * out, rng);
  const std::vector<float> bias = RandomVector<float>(out, rng);
  const std::vector<float> bt = RandomVector<float>(static_cast<size_t>(out) * in, rng);
  const std::vector<float> xt = RandomVector<float>(static_cast<size_t>(in) * rows, rng);
  Product p;
  p.row.resize(static_cast<size_t>(rows) * out);
  p.row_tanh.resize(p.row.size());
  p.gemm_nn.assign(p.row.size(), 0.5f);
  p.gemm_tn.assign(p.row.size(), 0.5f);
  p.gemm_nt.assign(p.row.size(), 0.5f);
  internal::RowMatMul(rows, in, out, x.data(), in, w.data(), out, bias.data(),
                      Activation::kLeakyRelu, 0.1f, p.row.data(), out);
  internal::RowMatMul(rows, in, out, x.data(), in, w.data(), out, bias.data(), Activation::kTanh,
                      0.f, p.row_tanh.data(), out);
  internal::Gemm(false, false, rows, out, in, x.data(), in, w.data(), out, p.gemm_nn.data(), out,
                 true);
  internal::Gemm(true, false, rows, out, in, xt.data(), rows, w.data(), out, p.gemm_tn.data(), out,
                 true);
  internal::Gemm(false, true, rows, out, in, x.data(), in, bt.data(), in, p.gemm_nt.data(), out,
                 false);
  return p;
}

void ExpectClose(const Product& a, const Product& b, bool bitwise, const std::string& what) {
  if (bitwise) {
    ExpectBitwiseEqual(a.row.data(), b.row.data(), a.row.size(), what + " RowMatMul");
    ExpectBitwiseEqual(a.row_tanh.data(), b.row_tanh.data(), a.row.size(), what + " tanh");
  } else {
    ExpectAllClose(a.row, b.row, 1e-5, 1e-5, what + " RowMatMul");
    ExpectAllClose(a.row_tanh, b.row_tanh, 1e-5, 1e-5, what + " tanh");
  }
  // Gemm's fast path sums in blocks, the reference serially: rounding either way.
  ExpectAllClose(a.gemm_nn, b.gemm_nn, 1e-4, 1e-4, what + " Gemm NN");
  ExpectAllClose(a.gemm_tn, b.gemm_tn, 1e-4, 1e-4, what + " Gemm TN");
  ExpectAllClose(a.gemm_nt, b.gemm_nt, 1e-4, 1e-4, what + " Gemm NT");
}

TEST_F(IsaTest, EverySupportedIsaMatchesTheReferenceAndIsDeterministic) {
  const std::vector<int> rows = {1, 5, 7, 13}, ins = {3, 64, 300}, outs = {1, 15, 17, 64, 70};
  for (int r : rows) {
    for (int in : ins) {
      for (int out : outs) {
        const std::string shape =
            std::to_string(r) + "x" + std::to_string(in) + "x" + std::to_string(out);
        Product reference;
        {
          ScopedKernelPath path(KernelPath::kReference);
          reference = Compute(r, in, out);
        }
        for (Isa isa : SupportedIsas()) {
          ASSERT_TRUE(SetIsa(isa).ok());
          const Product fast = Compute(r, in, out);
          ExpectClose(fast, reference, !IsaMayContract(), shape + " " + IsaName(isa));
          const Product again = Compute(r, in, out);
          ExpectBitwiseEqual(fast.row.data(), again.row.data(), fast.row.size(),
                             shape + " " + IsaName(isa) + " rerun");
          ExpectBitwiseEqual(fast.gemm_tn.data(), again.gemm_tn.data(), fast.gemm_tn.size(),
                             shape + " " + IsaName(isa) + " rerun");
        }
      }
    }
  }
}

// The SW-GAN attention rows (vector_rows.cc, compiled without FMA contraction) give the
// baseline's bits on every ISA of a run-time build, and equal the rows sw_gan.cc computes for
// the reference path's distances.
TEST_F(IsaTest, AttentionRowsAreTheSameBitsOnEveryIsa) {
  const std::vector<Isa> isas = SupportedIsas();
  if (isas.front() == Isa::kNative) GTEST_SKIP() << "a native build has one ISA";
  for (int n : {1, 5, 16, 17, 40}) {
    const int ld = (n + 15) / 16 * 16;
    Rng rng(static_cast<uint64_t>(n));
    const std::vector<float> pos = RandomVector<float>(3 * static_cast<size_t>(n), rng, 5.0);
    const std::vector<float> s = RandomVector<float>(n, rng), t = RandomVector<float>(n, rng);
    std::vector<float> scratch(3 * static_cast<size_t>(ld));
    std::vector<float> dist0, alpha0;
    for (Isa isa : isas) {
      ASSERT_TRUE(SetIsa(isa).ok());
      std::vector<float> dist(static_cast<size_t>(n) * ld), alpha(dist.size());
      internal::FastPairDistances(n, ld, pos.data(), dist.data(), scratch.data());
      internal::FastAttentionSoftmax(n, ld, s.data(), t.data(), 1, dist.data(), 0.3f, 0.2f,
                                     alpha.data(), scratch.data());
      const std::string what = std::to_string(n) + " " + IsaName(isa);
      if (isa == Isa::kBaseline) {
        std::vector<float> d(dist.size()), a(dist.size());
        internal::PairDistances(n, ld, pos.data(), d.data(), scratch.data());
        internal::AttentionSoftmax<false>(n, ld, s.data(), t.data(), 1, d.data(), 0.3f, 0.2f,
                                          a.data(), scratch.data());
        ExpectBitwiseEqual(dist.data(), d.data(), d.size(), what + " distances vs sw_gan.cc's");
        ExpectBitwiseEqual(alpha.data(), a.data(), a.size(), what + " softmax vs sw_gan.cc's");
        dist0 = dist;
        alpha0 = alpha;
      } else {
        ExpectBitwiseEqual(dist.data(), dist0.data(), dist.size(), what + " distances");
        ExpectBitwiseEqual(alpha.data(), alpha0.data(), alpha.size(), what + " softmax");
      }
    }
  }
}

}  // namespace
}  // namespace packtree::kernels
