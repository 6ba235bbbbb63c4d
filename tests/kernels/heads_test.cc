// Tests for kernels/heads.h, kernels/losses.h and kernels/optimizer.h.
//
// Tolerance policy:
//  - fast vs reference (float): products in another summation order; rtol 1e-4, atol 1e-5.
//  - finite differences in double, h = 1e-6: |fd - analytic| <= 1e-8 + 1e-5 * max(|fd|, |an|).
//  - Adam's first step is checked against its closed form lr * g / (|g| + eps') in double to
//    1e-12; clipping to the exact norm to 1e-9 relative.
#include "kernels/heads.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "kernels/kernel_path.h"
#include "kernels/losses.h"
#include "kernels/optimizer.h"
#include "tests/kernels/test_util.h"

namespace packtree::kernels {
namespace {

using testing::CheckGradient;
using testing::ExpectAllClose;
using testing::RandomVector;
using testing::TailSizes;

PointerHeadConfig PointerConfig(int dim, int key_dim, int max_states, int max_candidates) {
  PointerHeadConfig c;
  c.dim = dim;
  c.key_dim = key_dim;
  c.max_states = max_states;
  c.max_candidates = max_candidates;
  return c;
}

// Three states with 1, 4 and 5 candidates; two masked candidates in state 2.
struct PointerCase {
  std::vector<int> off = {0, 1, 5, 10};
  std::vector<uint8_t> mask = {1, 1, 1, 1, 1, 1, 0, 1, 1, 0};
};

TEST(PointerHeadTest, MaskedLogSoftmaxAndClipping) {
  PointerCase pc;
  ParameterStore<double> store;
  PointerHead<double> head(&store, "ptr", PointerConfig(4, 3, 3, 10));
  store.Finalize();
  Rng rng(1);
  head.Init(rng, store.data());
  for (int i = 0; i < store.size(); ++i) store.data()[i] *= 20.0;  // saturate tanh
  auto hbar = RandomVector<double>(3 * 4, rng);
  auto cand = RandomVector<double>(10 * 4, rng);
  std::vector<double> logp(10);
  head.Forward(store.data(), 3, pc.off.data(), hbar.data(), cand.data(), pc.mask.data(),
               logp.data());
  EXPECT_DOUBLE_EQ(logp[0], 0.0);  // one candidate: probability 1
  for (int b = 0; b < 3; ++b) {
    double total = 0, lo = 0, hi = -1e9;
    lo = 1e9;
    for (int j = pc.off[b]; j < pc.off[b + 1]; ++j) {
      if (!pc.mask[j]) {
        EXPECT_EQ(logp[j], -std::numeric_limits<double>::infinity());
        continue;
      }
      total += std::exp(logp[j]);
      lo = std::min(lo, logp[j]);
      hi = std::max(hi, logp[j]);
    }
    EXPECT_NEAR(total, 1.0, 1e-12);
    EXPECT_LE(hi - lo, 20.0 + 1e-12);  // logits lie in [-10, 10]
  }
}

TEST(PointerHeadTest, FiniteDifferencesWithMaskAndClipping) {
  for (double scale : {1.0, 8.0}) {  // 8: most tanh are saturated
    PointerCase pc;
    ParameterStore<double> store;
    PointerHead<double> head(&store, "ptr", PointerConfig(4, 3, 3, 10));
    store.Finalize();
    Rng rng(2);
    head.Init(rng, store.data());
    for (int i = 0; i < store.size(); ++i) store.data()[i] *= scale;
    auto hbar = RandomVector<double>(3 * 4, rng);
    auto cand = RandomVector<double>(10 * 4, rng);
    auto r = RandomVector<double>(10, rng);
    std::vector<double> logp(10);
    auto loss = [&]() {
      head.Forward(store.data(), 3, pc.off.data(), hbar.data(), cand.data(), pc.mask.data(),
                   logp.data());
      double l = 0;
      for (int j = 0; j < 10; ++j) l += pc.mask[j] ? r[j] * logp[j] : 0.0;
      return l;
    };
    loss();
    store.ZeroGrad();
    std::vector<double> dhbar(hbar.size()), dcand(cand.size(), 7.0);
    head.Backward(store.data(), store.grad(), r.data(), dhbar.data(), dcand.data());
    std::vector<double> grads(store.grad(), store.grad() + store.size());
    CheckGradient(loss, store.data(), grads.data(), grads.size(), "params");
    CheckGradient(loss, hbar.data(), dhbar.data(), dhbar.size(), "hbar");
    CheckGradient(loss, cand.data(), dcand.data(), dcand.size(), "candidates");
    for (int c = 0; c < 4; ++c) EXPECT_EQ(dcand[6 * 4 + c], 0.0);  // masked: exactly zero
  }
}

TEST(PointerHeadTest, FastMatchesReferenceAcrossTails) {
  for (int n : TailSizes()) {
    const std::vector<int> off = {0, n, n + std::max(1, n / 3)};
    const int total = off.back();
    std::vector<uint8_t> mask(total, 1);
    for (int j = 2; j < total; j += 3) mask[j] = 0;
    ParameterStore<float> store;
    PointerHead<float> head(&store, "ptr", PointerConfig(64, 64, 2, total));
    store.Finalize();
    Rng rng(n);
    head.Init(rng, store.data());
    auto hbar = RandomVector<float>(2 * 64, rng);
    auto cand = RandomVector<float>(total * 64, rng);
    auto g = RandomVector<float>(total, rng);
    std::vector<float> lp_f(total), lp_r(total), dh_f(hbar.size()), dh_r(hbar.size()),
        dc_f(cand.size()), dc_r(cand.size());
    head.Forward(store.data(), 2, off.data(), hbar.data(), cand.data(), mask.data(), lp_f.data());
    head.Backward(store.data(), store.grad(), g.data(), dh_f.data(), dc_f.data());
    std::vector<float> gr_f(store.grad(), store.grad() + store.size());
    store.ZeroGrad();
    {
      ScopedKernelPath path(KernelPath::kReference);
      head.Forward(store.data(), 2, off.data(), hbar.data(), cand.data(), mask.data(), lp_r.data());
      head.Backward(store.data(), store.grad(), g.data(), dh_r.data(), dc_r.data());
    }
    std::vector<float> gr_r(store.grad(), store.grad() + store.size());
    ExpectAllClose(lp_f, lp_r, 1e-4, 1e-5, "log_probs");
    ExpectAllClose(dh_f, dh_r, 1e-4, 1e-5, "dhbar");
    ExpectAllClose(dc_f, dc_r, 1e-4, 1e-5, "dcand");
    ExpectAllClose(gr_f, gr_r, 1e-4, 1e-5, "grads");
  }
}

TEST(PpoLossTest, FiniteDifferencesInLogProbs) {
  // Free log-probabilities (the loss is a function of them alone).
  PointerCase pc;
  Rng rng(3);
  std::vector<double> logp(10);
  for (int j = 0; j < 10; ++j) logp[j] = pc.mask[j] ? -0.5 - rng.NextDouble() : -INFINITY;
  logp[0] = -0.1;
  const int actions[3] = {0, 2, 3};
  // Ratios exp(logp[a] - old): state 0 inside the clip, state 1 above it, state 2 below.
  const double old_lp[3] = {logp[0] - 0.05, logp[3] - 0.6, logp[8] + 0.7};
  const double adv[3] = {1.5, 0.8, -2.0};
  PpoConfig config;
  config.entropy_coef = 0.05;
  std::vector<double> dlogp(10);
  const PpoStats st = PpoLoss(3, pc.off.data(), logp.data(), pc.mask.data(), actions, old_lp, adv,
                              config, dlogp.data());
  EXPECT_NEAR(st.loss, st.policy_loss - 0.05 * st.entropy, 1e-15);
  EXPECT_GT(st.entropy, 0.0);
  EXPECT_NEAR(st.clip_fraction, 2.0 / 3.0, 1e-15);  // states 1 and 2 leave [0.8, 1.2]
  auto loss = [&]() {
    std::vector<double> scratch(10);
    return PpoLoss(3, pc.off.data(), logp.data(), pc.mask.data(), actions, old_lp, adv, config,
                   scratch.data())
        .loss;
  };
  // Only the valid entries are differentiable inputs.
  for (int j = 0; j < 10; ++j) {
    if (!pc.mask[j]) {
      EXPECT_EQ(dlogp[j], 0.0);
      continue;
    }
    CheckGradient(loss, &logp[j], &dlogp[j], 1, "logp " + std::to_string(j));
  }
}

TEST(PpoLossTest, ThroughThePointerHead) {
  PointerCase pc;
  ParameterStore<double> store;
  PointerHead<double> head(&store, "ptr", PointerConfig(5, 4, 3, 10));
  store.Finalize();
  Rng rng(4);
  head.Init(rng, store.data());
  for (int i = 0; i < store.size(); ++i) store.data()[i] *= 3.0;
  auto hbar = RandomVector<double>(3 * 5, rng);
  auto cand = RandomVector<double>(10 * 5, rng);
  const int actions[3] = {0, 1, 3};
  std::vector<double> logp(10), dlogp(10);
  head.Forward(store.data(), 3, pc.off.data(), hbar.data(), cand.data(), pc.mask.data(),
               logp.data());
  // Ratios: inside the clip, below it (with A < 0: clipped, no gradient), above it (A > 0).
  const double old_lp[3] = {logp[0] - 0.01, logp[2] + 0.5, logp[8] - 0.4};
  const double adv[3] = {0.7, -1.1, 2.0};
  PpoConfig config;
  auto loss = [&]() {
    head.Forward(store.data(), 3, pc.off.data(), hbar.data(), cand.data(), pc.mask.data(),
                 logp.data());
    return PpoLoss(3, pc.off.data(), logp.data(), pc.mask.data(), actions, old_lp, adv, config,
                   dlogp.data())
        .loss;
  };
  loss();
  store.ZeroGrad();
  std::vector<double> dhbar(hbar.size()), dcand(cand.size());
  head.Backward(store.data(), store.grad(), dlogp.data(), dhbar.data(), dcand.data());
  std::vector<double> grads(store.grad(), store.grad() + store.size());
  CheckGradient(loss, store.data(), grads.data(), grads.size(), "params");
  CheckGradient(loss, hbar.data(), dhbar.data(), dhbar.size(), "hbar");
  CheckGradient(loss, cand.data(), dcand.data(), dcand.size(), "candidates");
}

TEST(PpoLossTest, ClippedRatioHasNoPolicyGradient) {
  const int off[2] = {0, 2};
  const double logp[2] = {std::log(0.9), std::log(0.1)};
  const int action = 0;
  const double old_lp = std::log(0.5);  // ratio 1.8 > 1.2
  const double adv = 1.0;
  PpoConfig config;
  config.entropy_coef = 0.0;
  double dlogp[2];
  const PpoStats st = PpoLoss(1, off, logp, nullptr, &action, &old_lp, &adv, config, dlogp);
  EXPECT_NEAR(st.policy_loss, -1.2, 1e-12);
  EXPECT_EQ(dlogp[0], 0.0);
  EXPECT_EQ(dlogp[1], 0.0);
  EXPECT_NEAR(st.clip_fraction, 1.0, 1e-15);
}

TEST(ValueLossTest, FiniteDifferences) {
  Rng rng(5);
  auto v = RandomVector<double>(6, rng);
  auto ret = RandomVector<double>(6, rng);
  auto old = RandomVector<double>(6, rng);
  for (double clip : {0.0, 0.2}) {
    std::vector<double> dv(6);
    const double l = ValueLoss(6, v.data(), ret.data(), old.data(), clip, dv.data());
    if (clip == 0) {
      double expect = 0;
      for (int b = 0; b < 6; ++b) expect += 0.5 * (v[b] - ret[b]) * (v[b] - ret[b]) / 6;
      EXPECT_NEAR(l, expect, 1e-15);
    }
    auto loss = [&]() {
      std::vector<double> s(6);
      return ValueLoss(6, v.data(), ret.data(), old.data(), clip, s.data());
    };
    CheckGradient(loss, v.data(), dv.data(), 6, "values clip " + std::to_string(clip));
  }
}

TEST(MseLossTest, FiniteDifferences) {
  Rng rng(6);
  auto p = RandomVector<double>(9, rng);
  auto t = RandomVector<double>(9, rng);
  std::vector<double> dp(9);
  MseLoss(9, p.data(), t.data(), dp.data());
  auto loss = [&]() {
    std::vector<double> s(9);
    return MseLoss(9, p.data(), t.data(), s.data());
  };
  CheckGradient(loss, p.data(), dp.data(), 9, "pred");
}

TEST(ValueHeadTest, FiniteDifferences) {
  ParameterStore<double> store;
  ValueHead<double> head(&store, "value", {6, 5, 1}, 4);
  store.Finalize();
  Rng rng(7);
  head.Init(rng, store.data());
  auto hbar = RandomVector<double>(4 * 6, rng);
  auto r = RandomVector<double>(4, rng);
  std::vector<double> v(4), dh(hbar.size());
  auto loss = [&]() {
    head.Forward(store.data(), 4, hbar.data(), v.data());
    return v[0] * r[0] + v[1] * r[1] + v[2] * r[2] + v[3] * r[3];
  };
  loss();
  head.Backward(store.data(), store.grad(), r.data(), dh.data());
  std::vector<double> grads(store.grad(), store.grad() + store.size());
  CheckGradient(loss, store.data(), grads.data(), grads.size(), "params");
  CheckGradient(loss, hbar.data(), dh.data(), dh.size(), "hbar");
}

TEST(AdamTest, FirstStepIsSignedLearningRate) {
  AdamConfig c;
  c.learning_rate = 0.01;
  std::vector<double> p = {1.0, -2.0, 0.5}, g = {0.3, -4.0, 1e-3};
  Adam<double> adam(3, c);
  const std::vector<double> p0 = p, g0 = g;
  adam.Step(p.data(), g.data());
  for (int i = 0; i < 3; ++i) {
    // m_hat = g, v_hat = g^2: p - lr * g / (|g| + eps)
    EXPECT_NEAR(p[i], p0[i] - 0.01 * g0[i] / (std::fabs(g0[i]) + 1e-8), 1e-12);
  }
  EXPECT_EQ(adam.step(), 1);
}

TEST(AdamTest, WeightDecayFormsDiffer) {
  AdamConfig c;
  c.learning_rate = 0.1;
  c.weight_decay = 0.5;
  std::vector<double> g = {0.0};
  // AdamW with zero gradient: only the decay acts.
  c.decoupled_weight_decay = true;
  std::vector<double> p = {2.0};
  Adam<double> adamw(1, c);
  adamw.Step(p.data(), g.data());
  EXPECT_NEAR(p[0], 2.0 * (1 - 0.1 * 0.5), 1e-12);
  // Adam (L2): gradient becomes wd * p = 1.0, first step moves by lr.
  c.decoupled_weight_decay = false;
  p = {2.0};
  g = {0.0};
  Adam<double> adam(1, c);
  adam.Step(p.data(), g.data());
  EXPECT_NEAR(p[0], 2.0 - 0.1 * 1.0 / (1.0 + 1e-8), 1e-12);
}

TEST(AdamTest, ClipsTheGlobalNorm) {
  std::vector<float> g = {3.f, 4.f, 0.f, 12.f};  // norm 13
  const double norm = ClipGradNorm(4, g.data(), 1.0);
  EXPECT_NEAR(norm, 13.0, 1e-6);
  EXPECT_NEAR(GlobalGradNorm(4, g.data()), 1.0, 1e-6);
  std::vector<float> small = {0.1f, 0.2f};
  ClipGradNorm(2, small.data(), 1.0);
  EXPECT_EQ(small[0], 0.1f);  // below the limit: untouched
  // Through Adam: the clipped gradient drives the moments.
  AdamConfig c;
  c.max_grad_norm = 1.0;
  Adam<float> adam(4, c);
  std::vector<float> p(4, 0.f), g2 = {3.f, 4.f, 0.f, 12.f};
  EXPECT_NEAR(adam.Step(p.data(), g2.data()), 13.0, 1e-5);
  EXPECT_NEAR(adam.first_moment()[3], 0.1f * 12.f / 13.f, 1e-6);
}

}  // namespace
}  // namespace packtree::kernels
