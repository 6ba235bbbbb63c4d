// Candidate schemes: feasibility against the brute-force oracle, deduplication, interception.
// Exact integer geometry: no tolerances.
#include "core/candidates.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <set>
#include <tuple>

#include "core/environment.h"
#include "core/item_source.h"
#include "tests/core/test_helpers.h"

namespace packtree {
namespace {

auto Key(const Box3& b) { return std::make_tuple(b.x, b.y, b.z, b.l, b.w, b.h); }

class SchemeTest : public ::testing::TestWithParam<std::tuple<CandidateScheme, StabilityRule>> {};

TEST_P(SchemeTest, CandidatesAreFeasibleDistinctAndFcIsComplete) {
  const auto [scheme, rule] = GetParam();
  Setting s = testing_helpers::SmallSetting(rule, 6);
  s.scheme = scheme;
  s.capacity.max_candidates = 4096;  // no interception: compare whole sets
  Workspace ws(s);
  CandidateSet cands(s.capacity.max_candidates);
  int64_t checked = 0;
  for (uint64_t seed = 0; seed < 8; ++seed) {
    PackingState st(s);
    Rng rng(seed);
    for (int step = 0; step < 80; ++step) {
      const Item item{
          {static_cast<int32_t>(rng.Uniform(1, 5)), static_cast<int32_t>(rng.Uniform(1, 5)),
           static_cast<int32_t>(rng.Uniform(1, 5))},
          1.0f};
      ASSERT_TRUE(GenerateCandidates(st, item, ws, rng, &cands).ok());
      const std::vector<Box3> all = AllFeasiblePlacements(st, item, ws);
      std::set<decltype(Key(Box3{}))> oracle, seen;
      for (const Box3& b : all) oracle.insert(Key(b));
      for (int32_t i = 0; i < cands.n; ++i) {
        const Box3 b = cands.placement(i);
        ASSERT_TRUE(oracle.count(Key(b)))
            << "infeasible candidate " << b.x << "," << b.y << "," << b.z;
        ASSERT_TRUE(seen.insert(Key(b)).second) << "duplicate candidate";
        ASSERT_TRUE(IsAllowedOrientation(item.size, b.size(), 6));
        ASSERT_EQ(Orient(item.size, cands.orientation[i]), b.size());
        ++checked;
      }
      EXPECT_EQ(cands.feasible_total, cands.n);
      if (scheme == CandidateScheme::kFc) {
        ASSERT_EQ(seen, oracle);
      }
      if (cands.n == 0) {
        // The schemes may miss positions, but never all of them when the bin is empty.
        ASSERT_GT(st.num_boxes(), 0);
        break;
      }
      ASSERT_TRUE(st.Place(cands.placement(rng.Below(cands.n)), 1.0f, ws).ok());
    }
  }
  EXPECT_GT(checked, 100);
}

INSTANTIATE_TEST_SUITE_P(
    AllSchemesAndRules, SchemeTest,
    ::testing::Combine(::testing::Values(CandidateScheme::kEms, CandidateScheme::kEv,
                                         CandidateScheme::kEp, CandidateScheme::kCp,
                                         CandidateScheme::kFc),
                       ::testing::Values(StabilityRule::kNone, StabilityRule::kZhaoArea,
                                         StabilityRule::kPctMassflow, StabilityRule::kComHull)),
    [](const auto& info) {
      std::string n =
          std::string(ToString(std::get<0>(info.param))) + "_" + ToString(std::get<1>(info.param));
      std::replace(n.begin(), n.end(), '-', '_');
      return n;
    });

TEST(Interception, KeepsASeededSubsetInGenerationOrder) {
  Setting s = testing_helpers::SmallSetting(StabilityRule::kNone, 6);
  s.scheme = CandidateScheme::kFc;
  Setting wide = s;
  wide.capacity.max_candidates = 4096;
  s.capacity.max_candidates = 10;
  PackingState st(s), st_wide(wide);
  Workspace ws(wide);
  CandidateSet small(10), full(4096), again(10);
  const Item item{{2, 3, 4}, 1.0f};
  Rng r1(5), r2(5), r3(6), r_full(0);
  ASSERT_TRUE(GenerateCandidates(st_wide, item, ws, r_full, &full).ok());
  ASSERT_TRUE(GenerateCandidates(st, item, ws, r1, &small).ok());
  ASSERT_EQ(small.n, 10);
  EXPECT_EQ(small.feasible_total, full.n);
  // Same seed, same subset; another seed, another subset.
  ASSERT_TRUE(GenerateCandidates(st, item, ws, r2, &again).ok());
  bool same = true;
  for (int i = 0; i < 10; ++i) same &= Key(small.placement(i)) == Key(again.placement(i));
  EXPECT_TRUE(same);
  ASSERT_TRUE(GenerateCandidates(st, item, ws, r3, &again).ok());
  bool differs = false;
  for (int i = 0; i < 10; ++i) differs |= Key(small.placement(i)) != Key(again.placement(i));
  EXPECT_TRUE(differs);
  // A subset of the full set, in its order.
  int32_t pos = -1;
  for (int i = 0; i < 10; ++i) {
    int32_t found = -1;
    for (int32_t j = 0; j < full.n; ++j)
      if (Key(full.placement(j)) == Key(small.placement(i))) found = j;
    ASSERT_GT(found, pos);
    pos = found;
  }
}

// fc_range=reference is the PCT reference's grid loop: x < L - l and y < W - w with the unrotated
// item's l and w for every orientation. On an empty 10^3 bin without stability that is exactly
// the floor positions below, and never a position flush with the right or back wall.
TEST(Candidates, FcReferenceRangeIsTheReferenceLoop) {
  Setting full = testing_helpers::SmallSetting(StabilityRule::kNone, 2);
  full.scheme = CandidateScheme::kFc;
  full.capacity.max_candidates = 4096;
  Setting ref = full;
  ref.fc_range = FcRange::kReference;
  PackingState st_full(full), st_ref(ref);
  Workspace ws(full);
  const Item item{{3, 5, 2}, 1.0f};
  Rng r1(1), r2(1);
  CandidateSet c_full(4096), c_ref(4096);
  ASSERT_TRUE(GenerateCandidates(st_full, item, ws, r1, &c_full).ok());
  ASSERT_TRUE(GenerateCandidates(st_ref, item, ws, r2, &c_ref).ok());
  std::set<std::tuple<int32_t, int32_t, int32_t, int32_t>> expected;  // (x, y, l, w)
  for (int32_t x = 0; x < 10 - 3; ++x)
    for (int32_t y = 0; y < 10 - 5; ++y) {
      expected.insert({x, y, 3, 5});
      if (x + 5 <= 10 && y + 3 <= 10) expected.insert({x, y, 5, 3});  // the rotation, if inside
    }
  std::set<std::tuple<int32_t, int32_t, int32_t, int32_t>> got;
  for (int32_t i = 0; i < c_ref.n; ++i) {
    const Box3 b = c_ref.placement(i);
    EXPECT_EQ(b.z, 0);
    got.insert({b.x, b.y, b.l, b.w});
  }
  EXPECT_EQ(got, expected);
  EXPECT_EQ(c_full.n, 8 * 6 + 6 * 8);  // every position of both orientations
  // An item as long as the bin has no reference position at all: the reference ends there.
  CandidateSet none(4096);
  Rng r3(1);
  ASSERT_TRUE(GenerateCandidates(st_ref, Item{{10, 2, 2}, 1.0f}, ws, r3, &none).ok());
  EXPECT_EQ(none.n, 0);
  // With a stride: 0, s, 2s, ... below L - l, no flush position.
  ref.fc_stride = 3;
  PackingState st_stride(ref);
  CandidateSet strided(4096);
  Rng r4(1);
  ASSERT_TRUE(GenerateCandidates(st_stride, Item{{4, 4, 1}, 1.0f}, ws, r4, &strided).ok());
  std::set<std::pair<int32_t, int32_t>> xy;
  for (int32_t i = 0; i < strided.n; ++i)
    xy.insert({strided.placement(i).x, strided.placement(i).y});
  EXPECT_EQ(xy, (std::set<std::pair<int32_t, int32_t>>{{0, 0}, {0, 3}, {3, 0}, {3, 3}}));
}

TEST(Candidates, AnchorBudgetOverflowIsAnError) {
  Setting s = testing_helpers::SmallSetting(StabilityRule::kNone, 6);
  s.scheme = CandidateScheme::kFc;
  s.capacity.max_anchors = 20;
  PackingState st(s);
  Workspace ws(s);
  CandidateSet c(s.capacity.max_candidates);
  Rng rng(1);
  const Status status = GenerateCandidates(st, Item{{1, 1, 1}, 1.0f}, ws, rng, &c);
  EXPECT_EQ(status.code(), StatusCode::kCapacityExceeded);
  EXPECT_NE(status.message().find("capacity.max_anchors"), std::string::npos);
}

TEST(Environment, EpisodeEndsAtFirstItemWithoutPlacement) {
  Setting s = testing_helpers::SmallSetting(StabilityRule::kNone, 1);
  Environment env(s);
  // Two 10x10x5 slabs fill the bin; the third item cannot be placed.
  ItemSequence items{
      {{10, 10, 5}, 1.0f}, {{10, 10, 5}, 1.0f}, {{1, 1, 1}, 1.0f}, {{1, 1, 1}, 1.0f}};
  ASSERT_TRUE(env.Reset(items, 0).ok());
  ASSERT_TRUE(env.Step(0).ok());
  auto r = env.Step(0);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->done);
  EXPECT_EQ(env.num_packed(), 2);
  EXPECT_DOUBLE_EQ(env.utilization(), 1.0);
  EXPECT_NEAR(env.episode_return(), 10.0, 1e-12);  // alpha = 10, reward 10 * v / V
}

TEST(Environment, RewardPenalisesWastedSpace) {
  Setting s = testing_helpers::SmallSetting(StabilityRule::kNone, 1);
  s.reward.beta = 1.0;
  Environment env(s);
  ItemSequence items{{{2, 2, 2}, 1.0f}, {{4, 2, 1}, 1.0f}};
  ASSERT_TRUE(env.Reset(items, 0).ok());
  ASSERT_TRUE(env.StepPlacement({0, 0, 0, 2, 2, 2}).ok());
  // A 4x2 slab on the 2x2x2 cube leaves a 2x2x2 hole under its free half: S_w = 8 / 1000.
  auto r = env.StepPlacement({0, 0, 2, 4, 2, 1}, /*require_stable=*/false);
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r->reward, 10.0 * 8 / 1000 - 8.0 / 1000, 1e-12);
}

}  // namespace
}  // namespace packtree
