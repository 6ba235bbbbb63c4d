// Tests for kernels/diffusion.h.
//
// Tolerance policy:
//  - schedule and closed forms in double: 1e-12 relative.
//  - sampler with the exact noise predictor of a point mass: recovers the point to 1e-9
//    (double); of a Gaussian N(m, s^2): sample mean within 0.05 and std within 5% over 20,000
//    draws (about 5 standard errors).
//  - finite differences in double, h = 1e-6: |fd - an| <= 1e-8 + 1e-5 * max(|fd|, |an|).
//  - fast vs reference (float): rtol 1e-4, atol 1e-5; sampling: bit-identical across splits.
#include "kernels/diffusion.h"

#include <gtest/gtest.h>

#include <cmath>

#include "kernels/kernel_path.h"
#include "kernels/losses.h"
#include "kernels/optimizer.h"
#include "tests/kernels/test_util.h"

namespace packtree::kernels {
namespace {

using testing::CheckGradient;
using testing::ExpectAllClose;
using testing::ExpectBitwiseEqual;
using testing::RandomVector;
using testing::TailSizes;

TEST(DiffusionScheduleTest, LinearBetas) {
  const auto s = DiffusionSchedule::Linear(1000);
  ASSERT_EQ(s.steps(), 1000);
  EXPECT_DOUBLE_EQ(s.beta[0], 1e-4);
  EXPECT_NEAR(s.beta[999], 0.02, 1e-15);
  EXPECT_NEAR(s.beta[500] - s.beta[499], (0.02 - 1e-4) / 999, 1e-15);
  double bar = 1;
  for (int t = 0; t < 1000; ++t) bar *= 1 - s.beta[t];
  EXPECT_NEAR(s.alpha_bar[999], bar, 1e-15);
  EXPECT_NEAR(s.alpha_bar[999], 4.036e-5, 1e-7);  // the well-known DDPM value
  EXPECT_EQ(DdimTimesteps(100, 10), (std::vector<int>{91, 81, 71, 61, 51, 41, 31, 21, 11, 1}));
}

TEST(DiffusionTest, QSampleAndReverseMeanClosedForms) {
  const auto s = DiffusionSchedule::Linear(50);
  const double x0[2] = {0.3, -1.0}, noise[2] = {1.5, 0.25};
  const int t[1] = {20};
  double xt[2];
  DiffusionQSample(s, 1, 2, t, x0, noise, xt);
  const double ab = s.alpha_bar[19];
  EXPECT_NEAR(xt[0], std::sqrt(ab) * 0.3 + std::sqrt(1 - ab) * 1.5, 1e-12);
  double mean[2];
  DiffusionReverseMean(s, 1, 2, 20, xt, noise, mean);
  EXPECT_NEAR(mean[1], (xt[1] - s.beta[19] / std::sqrt(1 - ab) * 0.25) / std::sqrt(s.alpha[19]),
              1e-12);
}

// The exact eps predictor when x_0 ~ N(m, s^2) per dimension (s = 0: a point mass at m).
void OptimalEps(const DiffusionSchedule& sch, int n, int t, double m, double sd, const double* x,
                double* eps) {
  const double ab = sch.alpha_bar[t - 1];
  for (int i = 0; i < n; ++i) {
    eps[i] = std::sqrt(1 - ab) * (x[i] - std::sqrt(ab) * m) / (ab * sd * sd + 1 - ab);
  }
}

TEST(DiffusionTest, SamplersWithTheExactPredictor) {
  const auto sch = DiffusionSchedule::Linear(100);
  const int n = 20000;
  for (double sd : {0.0, 0.5}) {
    for (int mode = 0; mode < 3; ++mode) {  // 0 DDPM, 1 DDIM eta 0, 2 DDIM eta 1
      Rng rng(11 + mode);
      std::vector<double> x(n), eps(n), z(n);
      // Start from the exact marginal of x_T: with T = 100 this schedule ends at
      // alpha_bar_T = 0.37, far from pure noise, and the sampler math is what is tested here.
      const double ab = sch.alpha_bar[99];
      for (double& v : x) {
        v = std::sqrt(ab) * 0.7 + std::sqrt(ab * sd * sd + 1 - ab) * rng.Normal();
      }
      if (mode == 0) {
        for (int t = 100; t >= 1; --t) {
          OptimalEps(sch, n, t, 0.7, sd, x.data(), eps.data());
          for (double& v : z) v = rng.Normal();
          DdpmStep(sch, n, 1, t, eps.data(), z.data(), x.data());
        }
      } else {
        // Deterministic DDIM with 10 coarse steps shrinks the spread by ~5% (discretisation);
        // 50 steps stay within the tolerance.
        const auto taus = DdimTimesteps(100, 50);
        for (size_t i = 0; i < taus.size(); ++i) {
          OptimalEps(sch, n, taus[i], 0.7, sd, x.data(), eps.data());
          for (double& v : z) v = rng.Normal();
          DdimStep(sch, n, 1, taus[i], i + 1 < taus.size() ? taus[i + 1] : 0, mode == 1 ? 0.0 : 1.0,
                   eps.data(), z.data(), x.data());
        }
      }
      double mean = 0, var = 0;
      for (double v : x) mean += v / n;
      for (double v : x) var += (v - mean) * (v - mean) / n;
      const std::string what = "sd " + std::to_string(sd) + " mode " + std::to_string(mode);
      if (sd == 0.0) {
        for (int i = 0; i < 10; ++i) EXPECT_NEAR(x[i], 0.7, 1e-9) << what;
      } else {
        EXPECT_NEAR(mean, 0.7, 0.05) << what;
        EXPECT_NEAR(std::sqrt(var), sd, 0.05 * sd) << what;
      }
    }
  }
}

DenoiserConfig SmallConfig(int max_rows) {
  DenoiserConfig c;
  c.action_dim = 3;
  c.context_dim = 4;
  c.time_dim = 5;
  c.steps = 6;
  c.hidden = {7, 6};
  c.max_rows = max_rows;
  return c;
}

TEST(DenoiserTest, FiniteDifferences) {
  for (KernelPath path : {KernelPath::kFast, KernelPath::kReference}) {
    ScopedKernelPath scoped(path);
    ParameterStore<double> store;
    Denoiser<double> den(&store, "den", SmallConfig(5));
    store.Finalize();
    Rng rng(3);
    den.Init(rng, store.data());
    const int rows = 5;
    const int t[rows] = {1, 6, 3, 3, 2};  // repeated steps share an embedding row
    const int ctx[rows] = {0, 1, 1, 0, 1};
    auto x = RandomVector<double>(rows * 3, rng);
    auto hbar = RandomVector<double>(2 * 4, rng);
    auto target = RandomVector<double>(rows * 3, rng);
    std::vector<double> eps(rows * 3), deps(rows * 3);
    auto loss = [&]() {
      den.Predict(store.data(), rows, x.data(), t, ctx, hbar.data(), eps.data());
      return MseLoss(rows * 3, eps.data(), target.data(), deps.data());
    };
    loss();
    store.ZeroGrad();
    std::vector<double> dhbar(hbar.size()), dx(x.size());
    den.Backward(store.data(), store.grad(), deps.data(), 2, dhbar.data(), dx.data());
    std::vector<double> grads(store.grad(), store.grad() + store.size());
    // Embedding rows of t = 4, 5 are unused: their gradient must be exactly zero.
    for (int d = 0; d < 5; ++d) EXPECT_EQ(grads[3 * 5 + d], 0.0);
    CheckGradient(loss, store.data(), grads.data(), grads.size(), "params");
    CheckGradient(loss, hbar.data(), dhbar.data(), dhbar.size(), "hbar");
    CheckGradient(loss, x.data(), dx.data(), dx.size(), "x_t");
  }
}

TEST(DenoiserTest, FastMatchesReferenceAcrossTails) {
  for (int rows : TailSizes()) {
    DenoiserConfig c;
    c.max_rows = rows;
    ParameterStore<float> store;
    Denoiser<float> den(&store, "den", c);
    store.Finalize();
    Rng rng(rows);
    den.Init(rng, store.data());
    auto x = RandomVector<float>(rows * 6, rng);
    auto hbar = RandomVector<float>(rows * 64, rng);
    auto deps = RandomVector<float>(rows * 6, rng);
    std::vector<int> t(rows);
    for (int r = 0; r < rows; ++r) t[r] = 1 + r % 100;
    std::vector<float> e_f(rows * 6), e_r(rows * 6), dh_f(hbar.size()), dh_r(hbar.size());
    den.Predict(store.data(), rows, x.data(), t.data(), nullptr, hbar.data(), e_f.data());
    den.Backward(store.data(), store.grad(), deps.data(), rows, dh_f.data(), nullptr);
    std::vector<float> g_f(store.grad(), store.grad() + store.size());
    store.ZeroGrad();
    {
      ScopedKernelPath path(KernelPath::kReference);
      den.Predict(store.data(), rows, x.data(), t.data(), nullptr, hbar.data(), e_r.data());
      den.Backward(store.data(), store.grad(), deps.data(), rows, dh_r.data(), nullptr);
    }
    std::vector<float> g_r(store.grad(), store.grad() + store.size());
    ExpectAllClose(e_f, e_r, 1e-4, 1e-5, "eps");
    ExpectAllClose(dh_f, dh_r, 1e-4, 1e-5, "dhbar");
    ExpectAllClose(g_f, g_r, 1e-4, 1e-5, "grads");
  }
}

TEST(DenoiserTest, SamplingIsDeterministicAndSplitInvariant) {
  DenoiserConfig c;
  c.steps = 20;
  c.max_rows = 3 * 16;
  ParameterStore<float> store;
  Denoiser<float> den(&store, "den", c);
  store.Finalize();
  Rng init(5);
  den.Init(init, store.data());
  Rng hrng(6);
  auto hbar = RandomVector<float>(3 * 64, hrng);
  for (int ddim : {0, 5}) {
    for (double eta : {0.0, 0.5}) {
      std::vector<Rng> rngs = {Rng(1, 0), Rng(1, 1), Rng(1, 2)};
      std::vector<float> whole(3 * 16 * 6), again(whole.size()), parts(whole.size());
      den.Sample(store.data(), 3, 16, hbar.data(), rngs.data(), whole.data(), ddim, eta);
      rngs = {Rng(1, 0), Rng(1, 1), Rng(1, 2)};
      den.Sample(store.data(), 3, 16, hbar.data(), rngs.data(), again.data(), ddim, eta);
      ExpectBitwiseEqual(whole.data(), again.data(), whole.size(), "same seeds");
      for (int b = 0; b < 3; ++b) {
        Rng one(1, b);
        den.Sample(store.data(), 1, 16, hbar.data() + b * 64, &one, parts.data() + b * 16 * 6, ddim,
                   eta);
      }
      ExpectBitwiseEqual(whole.data(), parts.data(), whole.size(), "split");
      bool differ = false;
      for (int i = 0; i < 16 * 6; ++i) differ |= whole[i] != whole[16 * 6 + i];
      EXPECT_TRUE(differ) << "states with other seeds and contexts give other samples";
      for (float v : whole) EXPECT_TRUE(std::isfinite(v));
    }
  }
}

TEST(DenoiserTest, SamplingSplitFirstLayerMatchesPredict) {
  // Sample factors the first layer (hbar and E[t] parts once per state / step); one DDIM step
  // must equal the same step built from Predict.
  ParameterStore<double> store;
  DenoiserConfig c = SmallConfig(8);
  Denoiser<double> den(&store, "den", c);
  store.Finalize();
  Rng rng(12);
  den.Init(rng, store.data());
  auto hbar = RandomVector<double>(2 * 4, rng);
  std::vector<double> sampled(8 * 3);
  std::vector<Rng> rngs = {Rng(3, 0), Rng(3, 1)};
  den.Sample(store.data(), 2, 4, hbar.data(), rngs.data(), sampled.data(), 1, 0.0);
  // By hand: x_T from the same streams, eps from Predict at t = 1 (DdimTimesteps(T, 1) = {1}).
  std::vector<double> x(8 * 3), eps(8 * 3);
  rngs = {Rng(3, 0), Rng(3, 1)};
  for (int r = 0; r < 8; ++r) {
    for (int d = 0; d < 3; ++d) x[r * 3 + d] = rngs[r / 4].Normal();
  }
  const std::vector<int> t(8, 1), ctx = {0, 0, 0, 0, 1, 1, 1, 1};
  den.Predict(store.data(), 8, x.data(), t.data(), ctx.data(), hbar.data(), eps.data());
  DdimStep(den.schedule(), 8, 3, 1, 0, 0.0, eps.data(), eps.data(), x.data());
  ExpectAllClose(sampled, x, 1e-12, 1e-12, "split first layer");
}

TEST(DenoiserTest, TrainingReducesTheNoiseLoss) {
  // Two contexts, each with its own target placement: the noise MSE must drop well below the
  // untrained value (about 1 for unit noise).
  DenoiserConfig c;
  c.action_dim = 2;
  c.context_dim = 2;
  c.time_dim = 8;
  c.steps = 20;
  c.hidden = {64, 64};
  c.max_rows = 128;
  ParameterStore<float> store;
  Denoiser<float> den(&store, "den", c);
  store.Finalize();
  Rng rng(8);
  den.Init(rng, store.data());
  AdamConfig ac;
  ac.learning_rate = 3e-3;
  ac.max_grad_norm = 1.0;
  Adam<float> adam(store.size(), ac);
  const float hbar[4] = {1, 0, 0, 1};
  const float goal[4] = {0.5f, -0.5f, -0.8f, 0.3f};
  std::vector<float> x0(128 * 2), noise(128 * 2), xt(128 * 2), eps(128 * 2), deps(128 * 2);
  std::vector<int> t(128), ctx(128);
  auto batch_loss = [&](bool train) {
    for (int r = 0; r < 128; ++r) {
      ctx[r] = r % 2;
      t[r] = 1 + static_cast<int>(rng.NextDouble() * 20);
      for (int d = 0; d < 2; ++d) {
        x0[r * 2 + d] = goal[ctx[r] * 2 + d];
        noise[r * 2 + d] = static_cast<float>(rng.Normal());
      }
    }
    DiffusionQSample(den.schedule(), 128, 2, t.data(), x0.data(), noise.data(), xt.data());
    den.Predict(store.data(), 128, xt.data(), t.data(), ctx.data(), hbar, eps.data());
    const double l = MseLoss(256, eps.data(), noise.data(), deps.data());
    if (train) {
      store.ZeroGrad();
      den.Backward(store.data(), store.grad(), deps.data(), 2, nullptr, nullptr);
      adam.Step(store.data(), store.grad());
    }
    return l;
  };
  double before = 0, after = 0;
  for (int i = 0; i < 10; ++i) before += batch_loss(false) / 10;
  for (int i = 0; i < 400; ++i) batch_loss(true);
  for (int i = 0; i < 10; ++i) after += batch_loss(false) / 10;
  EXPECT_LT(after, 0.5 * before) << "before " << before << " after " << after;
}

}  // namespace
}  // namespace packtree::kernels
