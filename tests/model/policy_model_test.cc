// PolicyModel: the parameter layout of each encoder, and the denoiser inside that layout: a spec
// with a denoiser has exactly the layout of one without (every committed checkpoint's) plus the
// denoiser's tensors after it, and its samples are drawn on the hbar of the model's own Forward.
#include "model/policy_model.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "core/environment.h"
#include "core/item_source.h"
#include "model/observation.h"

namespace packtree::model {
namespace {

bool Has(const std::vector<std::string>& v, const std::string& n) {
  return std::find(v.begin(), v.end(), n) != v.end();
}

TEST(PolicyModel, ReferenceBuildsTheAttentionEncoder) {
  const Setting s = *NamedSetting("pct-s1");
  ModelSpec sw, ref;
  ref.encoder = Encoder::kReference;
  PolicyModel a(sw, s, 2, true), b(ref, s, 2, true);
  const std::vector<std::string> na = a.ParamNames(), nb = b.ParamNames();
  EXPECT_TRUE(Has(na, "policy.gan.w"));
  EXPECT_FALSE(Has(na, "policy.attn.wqkv"));
  EXPECT_TRUE(Has(nb, "policy.attn.wqkv"));
  EXPECT_TRUE(Has(nb, "policy.attn.wo"));
  EXPECT_FALSE(Has(nb, "policy.gan.w"));
  // Same embedding and heads; the encoders: Wqkv + Wo + FF (32,960) vs W + a_src + a_dst + FF
  // (20,800) at dim 64, ff_hidden 128.
  EXPECT_EQ(b.store().size() - a.store().size(), 32960 - 20800);
}

// Two mid-episode pct-s1 states (a few first-candidate steps into sequences 0 and 1).
struct TwoStates {
  Setting setting = *NamedSetting("pct-s1");
  Environment env0{setting}, env1{setting};
  BatchObservation obs;
  explicit TwoStates(int32_t cand_dim = kCandFeatures) {
    Environment* envs[2] = {&env0, &env1};
    for (int k = 0; k < 2; ++k) {
      PACKTREE_CHECK(envs[k]->Reset(*GenerateSequence(setting, 1, k), 7 + k).ok());
      for (int step = 0; step < 3 + 2 * k; ++step) PACKTREE_CHECK(envs[k]->Step(0).ok());
    }
    AllocateObservation(2, setting.capacity.max_items, setting.capacity.max_candidates, &obs,
                        cand_dim);
    const int32_t nb[2] = {env0.num_packed(), env1.num_packed()};
    const int32_t nc[2] = {env0.candidates().n, env1.candidates().n};
    LayoutObservation(2, nb, nc, &obs);
    for (int k = 0; k < 2; ++k) WriteStateRows(setting.bin, k, View(*envs[k]), &obs);
  }
};

TEST(PolicyModel, TheDenoiserComesAfterTodaysLayoutAndLeavesItUnchanged) {
  const Setting s = *NamedSetting("pct-s1");
  for (Encoder encoder : {Encoder::kSwGan, Encoder::kReference}) {
    ModelSpec plain;
    plain.encoder = encoder;
    ModelSpec with = plain;
    with.denoiser.emplace();
    with.cand_features = kCandFeaturesWithOrigin;
    PolicyModel a(plain, s, 2, false), b(with, s, 2, false);
    EXPECT_EQ(a.denoiser(), nullptr);
    ASSERT_NE(b.denoiser(), nullptr);
    const std::vector<std::string> na = a.ParamNames(), nb = b.ParamNames();
    const std::vector<int32_t> ra = a.ParamRows(), rb = b.ParamRows();
    const std::vector<int32_t> ca = a.ParamCols(), cb = b.ParamCols();
    ASSERT_GT(nb.size(), na.size());
    // Today's tensors first, same names and shapes, except that the candidate embedding's first
    // layer reads one more feature (the origin): one more row.
    int widened = 0;
    for (size_t i = 0; i < na.size(); ++i) {
      EXPECT_EQ(nb[i], na[i]);
      EXPECT_EQ(cb[i], ca[i]);
      if (rb[i] != ra[i]) {
        EXPECT_EQ(ra[i], kCandFeatures) << na[i];
        EXPECT_EQ(rb[i], kCandFeaturesWithOrigin) << na[i];
        ++widened;
      }
    }
    EXPECT_EQ(widened, 1);
    for (size_t i = na.size(); i < nb.size(); ++i)
      EXPECT_EQ(nb[i].rfind("denoiser.", 0), 0u) << nb[i];
    EXPECT_EQ(nb[na.size()], "denoiser.time_embedding");
    // The denoiser's tensors, as kernels::Denoiser registers them on its own.
    kernels::ParameterStore<float> alone;
    kernels::Denoiser<float> d(&alone, "denoiser", with.DenoiserConfig(2));
    alone.Finalize();
    // Plus the origin feature's row of the candidate embedding.
    EXPECT_EQ(b.store().size() - a.store().size(), alone.size() + with.embed_hidden);
  }
}

TEST(PolicyModel, TheDenoiserSamplesOnTheModelsHbar) {
  TwoStates t(kCandFeaturesWithOrigin);
  ModelSpec spec;
  spec.denoiser.emplace();
  spec.cand_features = kCandFeaturesWithOrigin;
  spec.denoiser->samples = 5;
  spec.denoiser->steps = 20;
  PolicyModel m(spec, t.setting, 2, false);
  Rng init(11);
  m.Init(init, m.store().data());
  std::vector<float> log_probs(t.obs.num_candidates), values(2);
  m.Forward(m.store().data(), t.obs, log_probs.data(), values.data(), false);
  const int dim = spec.dim, rows = 2 * spec.denoiser->samples;
  const std::vector<float> hbar(m.net().hbar(), m.net().hbar() + 2 * dim);

  std::vector<Rng> rngs = {Rng(3, 0), Rng(3, 1)};
  std::vector<float> out(rows * 6, -1.0f);
  m.SampleDenoiser(m.store().data(), rngs.data(), out.data());
  for (float v : out) EXPECT_TRUE(std::isfinite(v));

  // The same samples from a denoiser of its own, given the model's denoiser tensors and hbar.
  kernels::ParameterStore<float> alone;
  kernels::Denoiser<float> d(&alone, "denoiser", spec.DenoiserConfig(2));
  alone.Finalize();
  const int first = m.store().size() - alone.size();  // the denoiser is the last part
  std::copy(m.store().data() + first, m.store().data() + m.store().size(), alone.data());
  std::vector<Rng> rngs2 = {Rng(3, 0), Rng(3, 1)};
  std::vector<float> expected(rows * 6);
  d.Sample(alone.data(), 2, spec.denoiser->samples, hbar.data(), rngs2.data(), expected.data(),
           spec.denoiser->sample_steps);
  EXPECT_EQ(out, expected);

  // It is conditioned on that hbar: another state's hbar gives other samples.
  std::vector<float> swapped(hbar.begin() + dim, hbar.end());
  swapped.insert(swapped.end(), hbar.begin(), hbar.begin() + dim);
  std::vector<Rng> rngs3 = {Rng(3, 0), Rng(3, 1)};
  std::vector<float> other(rows * 6);
  d.Sample(alone.data(), 2, spec.denoiser->samples, swapped.data(), rngs3.data(), other.data(),
           spec.denoiser->sample_steps);
  EXPECT_NE(other, expected);
  // Ancestral sampling (all T steps) is another sampler: other samples from the same start.
  std::vector<Rng> rngs4 = {Rng(3, 0), Rng(3, 1)};
  std::vector<float> ancestral(rows * 6);
  m.SampleDenoiser(m.store().data(), rngs4.data(), ancestral.data(), 0);
  EXPECT_NE(ancestral, out);
}

// A batch split into slices (SliceObservation) and run on another model gives every state's
// log-probabilities, value, hbar and denoiser samples bit for bit as the whole batch does: what
// lets the trainer spread one decision's passes over threads without changing a run.
TEST(PolicyModel, SlicesOfABatchGiveTheSameBitsAsTheWholeBatch) {
  const Setting s = *NamedSetting("pct-s1");
  constexpr int32_t kStates = 7;
  std::vector<std::unique_ptr<Environment>> envs;
  int32_t nb[kStates], nc[kStates];
  for (int32_t k = 0; k < kStates; ++k) {
    envs.push_back(std::make_unique<Environment>(s));
    PACKTREE_CHECK(envs[k]->Reset(*GenerateSequence(s, 2, k), 5 + k).ok());
    for (int step = 0; step < 2 * k && !envs[k]->done(); ++step)
      PACKTREE_CHECK(envs[k]->Step(step % envs[k]->candidates().n).ok());
    nb[k] = envs[k]->num_packed();
    nc[k] = envs[k]->candidates().n;
  }
  BatchObservation whole, part;
  AllocateObservation(kStates, s.capacity.max_items, s.capacity.max_candidates, &whole,
                      kCandFeaturesWithOrigin);
  AllocateObservation(3, s.capacity.max_items, s.capacity.max_candidates, &part,
                      kCandFeaturesWithOrigin);
  LayoutObservation(kStates, nb, nc, &whole);
  for (int32_t k = 0; k < kStates; ++k) WriteStateRows(s.bin, k, View(*envs[k]), &whole);
  ModelSpec spec;
  spec.denoiser.emplace();
  spec.cand_features = kCandFeaturesWithOrigin;
  spec.denoiser->samples = 4;
  spec.denoiser->steps = 20;
  spec.denoiser->sample_steps = 5;
  PolicyModel big(spec, s, kStates, false), small(spec, s, 3, false);
  Rng init(13);
  big.Init(init, big.store().data());
  const float* params = big.store().data();
  const int dim = spec.dim, na = spec.denoiser->samples;
  std::vector<float> lp(whole.num_candidates), v(kStates), samples(kStates * na * 6);
  big.Forward(params, whole, lp.data(), v.data(), false);
  const std::vector<float> hbar(big.hbar(), big.hbar() + kStates * dim);
  std::vector<Rng> rngs;
  for (int32_t k = 0; k < kStates; ++k) rngs.emplace_back(9, k);
  big.SampleDenoiser(params, rngs.data(), samples.data());

  std::vector<float> lp2(whole.num_candidates), v2(kStates), hbar2(kStates * dim),
      samples2(kStates * na * 6);
  for (int32_t first : {0, 3, 5}) {
    const int32_t count = std::min<int32_t>(3, kStates - first) - (first == 3 ? 1 : 0);
    SliceObservation(whole, first, count, &part);
    small.Forward(params, part, lp2.data() + whole.cand_offsets[first], v2.data() + first, false);
    std::copy_n(small.hbar(), count * dim, hbar2.begin() + int64_t{first} * dim);
    std::vector<Rng> r;
    for (int32_t k = first; k < first + count; ++k) r.emplace_back(9, k);
    small.SampleDenoiser(params, r.data(), samples2.data() + int64_t{first} * na * 6);
  }
  EXPECT_EQ(std::memcmp(lp.data(), lp2.data(), lp.size() * sizeof(float)), 0);
  EXPECT_EQ(std::memcmp(v.data(), v2.data(), v.size() * sizeof(float)), 0);
  EXPECT_EQ(std::memcmp(hbar.data(), hbar2.data(), hbar.size() * sizeof(float)), 0);
  EXPECT_EQ(std::memcmp(samples.data(), samples2.data(), samples.size() * sizeof(float)), 0);
}

TEST(PolicyModel, GreedyCandidateIsTheFirstHighest) {
  const float lp[] = {-3.0f, -0.5f, -2.0f, -0.5f};
  EXPECT_EQ(GreedyCandidate(lp, 4), 1);
  EXPECT_EQ(GreedyCandidate(lp, 1), 0);
  EXPECT_EQ(GreedyCandidate(lp + 2, 2), 1);
}

}  // namespace
}  // namespace packtree::model
