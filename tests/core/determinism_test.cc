// Determinism: the same seed gives the same placements bit for bit (two Environments, stepped
// side by side or one after the other, or one Environment reset twice); different seeds give
// different sequences and, where the candidate interception samples, different candidate sets;
// GenerateSequence(setting, seed, i) is a pure function of its arguments.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "core/environment.h"
#include "core/item_source.h"
#include "core/random.h"
#include "core/setting.h"

namespace packtree {
namespace {

// Everything an episode shows, recorded step by step.
struct Trace {
  std::vector<Box3> placements;
  std::vector<uint64_t> reward_bits;
  std::vector<std::vector<int32_t>> candidates;  // per step: x,y,z,l,w,h,orientation of each
  std::vector<int32_t> feasible_total;
  uint64_t utilization_bits = 0;
  uint64_t return_bits = 0;
};

uint64_t Bits(double v) {
  uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}

void RecordCandidates(const Environment& env, Trace* t) {
  const CandidateSet& c = env.candidates();
  std::vector<int32_t> row;
  for (int32_t i = 0; i < c.n; ++i) {
    const Box3 p = c.placement(i);
    row.insert(row.end(), {p.x, p.y, p.z, p.l, p.w, p.h, c.orientation[i]});
  }
  t->candidates.push_back(std::move(row));
  t->feasible_total.push_back(c.feasible_total);
}

// One step with a seeded uniform choice; false when the episode was already over.
bool StepOnce(Environment& env, Rng& pick, Trace* t) {
  if (env.done()) return false;
  RecordCandidates(env, t);
  auto r = env.Step(static_cast<int32_t>(pick.Below(env.candidates().n)));
  EXPECT_TRUE(r.ok()) << r.status().message();
  if (!r.ok()) return false;
  t->placements.push_back(r->placement);
  t->reward_bits.push_back(Bits(r->reward));
  return true;
}

void Finish(const Environment& env, Trace* t) {
  t->utilization_bits = Bits(env.utilization());
  t->return_bits = Bits(env.episode_return());
}

Trace Rollout(const Setting& s, const ItemSequence& items, uint64_t env_seed, uint64_t pick_seed) {
  Environment env(s);
  EXPECT_TRUE(env.Reset(items, env_seed).ok());
  Rng pick(pick_seed);
  Trace t;
  while (StepOnce(env, pick, &t)) {
  }
  Finish(env, &t);
  return t;
}

void ExpectSame(const Trace& a, const Trace& b, const std::string& what) {
  EXPECT_EQ(a.placements, b.placements) << what;
  EXPECT_EQ(a.reward_bits, b.reward_bits) << what;
  EXPECT_EQ(a.candidates, b.candidates) << what;
  EXPECT_EQ(a.feasible_total, b.feasible_total) << what;
  EXPECT_EQ(a.utilization_bits, b.utilization_bits) << what;
  EXPECT_EQ(a.return_bits, b.return_bits) << what;
}

Setting Named(const std::string& name, std::vector<std::string> overrides = {}) {
  auto s = NamedSetting(name);
  EXPECT_TRUE(s.ok()) << name;
  Setting out = s.ok() ? *s : Setting{};
  for (const auto& o : overrides) EXPECT_TRUE(ApplyOverride(out, o).ok()) << o;
  return out;
}

// Settings that exercise every item source, rule and (through a small leaf cap) interception.
std::vector<Setting> Variety() {
  return {Named("pct-s1"),
          Named("pct-s3", {"scheme=fc", "capacity.max_candidates=8"}),
          Named("pct-s2", {"scheme=ev"}),
          Named("pct-c1", {"scheme=ep"}),
          Named("pct-c2", {"scheme=ems", "capacity.max_candidates=10"}),
          Named("zhao-cut1", {"scheme=cp"}),
          Named("zhao-cut2"),
          Named("seed-c2", {"stability=com-hull"})};
}

TEST(Determinism, SameSeedSamePlacementsBitForBit) {
  for (const Setting& s : Variety()) {
    for (uint64_t index = 0; index < 3; ++index) {
      auto items = GenerateSequence(s, 99, index);
      ASSERT_TRUE(items.ok());
      const Trace a = Rollout(s, *items, 5 + index, 17 + index);
      const Trace b = Rollout(s, *items, 5 + index, 17 + index);
      ASSERT_FALSE(a.placements.empty()) << s.name;
      ExpectSame(a, b, s.name + " index " + std::to_string(index));
    }
  }
}

TEST(Determinism, InterleavedEnvironmentsDoNotInterfere) {
  // Two Environments stepped alternately (and a third on another sequence in between) give the
  // same trace as one run alone.
  for (const Setting& s : Variety()) {
    const ItemSequence items = *GenerateSequence(s, 3, 0);
    const ItemSequence other = *GenerateSequence(s, 3, 1);
    const Trace alone = Rollout(s, items, 11, 23);
    Environment a(s), b(s), c(s);
    ASSERT_TRUE(a.Reset(items, 11).ok());
    ASSERT_TRUE(b.Reset(items, 11).ok());
    ASSERT_TRUE(c.Reset(other, 12).ok());
    Rng pa(23), pb(23), pc(24);
    Trace ta, tb, tc;
    bool more = true;
    while (more) {
      more = StepOnce(a, pa, &ta);
      StepOnce(c, pc, &tc);
      more = StepOnce(b, pb, &tb) || more;
    }
    Finish(a, &ta);
    Finish(b, &tb);
    ExpectSame(alone, ta, s.name + " interleaved a");
    ExpectSame(alone, tb, s.name + " interleaved b");
  }
}

TEST(Determinism, ResetReusesAnEnvironmentExactly) {
  for (const Setting& s : Variety()) {
    const ItemSequence first = *GenerateSequence(s, 8, 0);
    const ItemSequence second = *GenerateSequence(s, 8, 1);
    const Trace fresh = Rollout(s, second, 4, 6);
    Environment env(s);
    Rng warm(1);
    Trace ignored;
    ASSERT_TRUE(env.Reset(first, 3).ok());
    while (StepOnce(env, warm, &ignored)) {
    }
    ASSERT_TRUE(env.Reset(second, 4).ok());
    Rng pick(6);
    Trace reused;
    while (StepOnce(env, pick, &reused)) {
    }
    Finish(env, &reused);
    ExpectSame(fresh, reused, s.name + " after Reset");
  }
}

TEST(Determinism, DifferentSeedsGiveDifferentSequences) {
  for (const std::string& name : NamedSettingNames()) {
    const Setting s = Named(name);
    const ItemSequence a = *GenerateSequence(s, 1, 0);
    EXPECT_NE(a, *GenerateSequence(s, 2, 0)) << name << ": seeds 1 and 2";
    EXPECT_NE(a, *GenerateSequence(s, 1, 1)) << name << ": indices 0 and 1";
  }
}

TEST(Determinism, DifferentResetSeedsChangeTheInterception) {
  // FC with a leaf cap of 5 samples 5 of many feasible placements at every step: the Reset seed
  // must matter (and, with the same choices, the placements then differ).
  const Setting s = Named("pct-s2", {"scheme=fc", "capacity.max_candidates=5"});
  const ItemSequence items = *GenerateSequence(s, 1, 0);
  const Trace a = Rollout(s, items, 1, 9);
  const Trace b = Rollout(s, items, 2, 9);
  EXPECT_NE(a.candidates, b.candidates);
  EXPECT_NE(a.placements, b.placements);
  // Without interception (cap above any feasible count) the Reset seed changes nothing.
  const Setting wide = Named("pct-s2", {"scheme=ems", "capacity.max_candidates=1000"});
  ExpectSame(Rollout(wide, items, 1, 9), Rollout(wide, items, 2, 9), "no interception");
}

TEST(Determinism, DifferentPolicySeedsGiveDifferentPlacements) {
  const Setting s = Named("pct-s1");
  const ItemSequence items = *GenerateSequence(s, 1, 0);
  EXPECT_NE(Rollout(s, items, 1, 1).placements, Rollout(s, items, 1, 2).placements);
}

TEST(Determinism, GenerateSequenceIsAPureFunctionOfSeedAndIndex) {
  for (const std::string& name : NamedSettingNames()) {
    const Setting s = Named(name);
    constexpr int kCount = 10;
    std::vector<ItemSequence> forward, backward(kCount);
    for (int i = 0; i < kCount; ++i) forward.push_back(*GenerateSequence(s, 42, i));
    for (int i = kCount - 1; i >= 0; --i) backward[i] = *GenerateSequence(s, 42, i);
    // Index 7 alone, from a fresh call with other seeds generated in between.
    (void)GenerateSequence(s, 43, 7);
    (void)GenerateSequence(s, 42, 1000);
    const ItemSequence alone = *GenerateSequence(s, 42, 7);
    const ItemSequence again = *GenerateSequence(s, 42, 7);
    for (int i = 0; i < kCount; ++i) {
      EXPECT_EQ(forward[i], backward[i]) << name << " index " << i;
      ASSERT_FALSE(forward[i].empty()) << name;
    }
    EXPECT_EQ(alone, forward[7]) << name;
    EXPECT_EQ(again, forward[7]) << name;
    // Item == compares the float density exactly; check the bits too for U(0,1] densities.
    for (size_t k = 0; k < alone.size(); ++k)
      EXPECT_EQ(std::memcmp(&alone[k].density, &forward[7][k].density, sizeof(float)), 0);
  }
}

TEST(Determinism, GenerateCutIsAPureFunctionOfTheRng) {
  for (bool dependency : {false, true}) {
    Rng a(5, 1), b(5, 1), c(5, 2);
    const CutSequence x = GenerateCut({10, 10, 10}, 2, 5, dependency, a);
    const CutSequence y = GenerateCut({10, 10, 10}, 2, 5, dependency, b);
    const CutSequence z = GenerateCut({10, 10, 10}, 2, 5, dependency, c);
    EXPECT_EQ(x.items, y.items);
    EXPECT_EQ(x.positions, y.positions);
    EXPECT_NE(x.positions, z.positions);
  }
}

}  // namespace
}  // namespace packtree
