// Heuristic policies: expected choices on hand-built states, the grid kernels against their
// reference twins, dbl/hm/br-paper against brute-force oracles, feasibility of every decision on
// random rollouts (checked against AllFeasiblePlacements), determinism, and refusals.
#include "core/heuristics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <set>
#include <tuple>

#include "core/candidates.h"
#include "core/environment.h"
#include "core/evaluate.h"
#include "core/item_source.h"
#include "core/random.h"
#include "core/stability.h"
#include "tests/core/test_helpers.h"

namespace packtree {
namespace {

using testing_helpers::SmallSetting;

std::unique_ptr<Policy> Make(const std::string& name, const Setting& s) {
  StatusOr<std::unique_ptr<Policy>> p = MakeHeuristic(name, s);
  EXPECT_TRUE(p.ok()) << name << ": " << p.status().message();
  return std::move(p).value();
}

// An environment whose state holds `placed` (exact placements) with `next` as the current item.
struct HandState {
  // The Environment keeps a pointer to its Setting (core/environment.h): keep a copy alive here,
  // the callers pass temporaries.
  HandState(const Setting& s, const std::vector<Box3>& placed, Size3 next)
      : setting(s), env(setting) {
    ItemSequence items;
    for (const Box3& b : placed) items.push_back({b.size(), 1.0f});
    items.push_back({next, 1.0f});
    EXPECT_TRUE(env.Reset(items, 7).ok());
    for (const Box3& b : placed) {
      StatusOr<StepResult> r = env.StepPlacement(b, true);
      EXPECT_TRUE(r.ok()) << r.status().message();
    }
    EXPECT_FALSE(env.done());
  }
  Box3 Choose(Policy& p) {
    Rng rng(1, 1);
    const Decision d = p.Decide(env, rng);
    return d.candidate >= 0 ? env.candidates().placement(d.candidate) : d.placement;
  }
  Setting setting;
  Environment env;
};

Setting Scheme(Setting s, CandidateScheme scheme) {
  s.scheme = scheme;
  return s;
}

// ---- kernels ----

TEST(HeuristicKernels, SlidingWindowMaxMatchesReference) {
  Rng rng(3, 0);
  for (int32_t rows : {1, 3, 7, 10, 17}) {
    for (int32_t cols : {1, 4, 9, 16}) {
      std::vector<int32_t> in(rows * cols), fast(rows * cols), ref(rows * cols);
      std::vector<int32_t> scratch(rows * cols), dq(std::max(rows, cols));
      for (auto& v : in) v = static_cast<int32_t>(rng.Below(20));
      for (int32_t l = 1; l <= rows; l += 2)
        for (int32_t w = 1; w <= cols; w += 3) {
          SlidingWindowMax2D(rows, cols, in.data(), l, w, fast.data(), scratch.data(), dq.data());
          SlidingWindowMax2DReference(rows, cols, in.data(), l, w, ref.data());
          const int32_t n = (rows - l + 1) * (cols - w + 1);
          for (int32_t i = 0; i < n; ++i)
            ASSERT_EQ(fast[i], ref[i]) << rows << "x" << cols << " window " << l << "x" << w;
        }
    }
  }
}

TEST(HeuristicKernels, LargestAccessibleRectangleMatchesReference) {
  Rng rng(5, 0);
  for (int trial = 0; trial < 200; ++trial) {
    const int32_t rows = 1 + static_cast<int32_t>(rng.Below(8));
    const int32_t cols = 1 + static_cast<int32_t>(rng.Below(8));
    std::vector<int32_t> h(rows * cols), hist(cols + 1), stack(cols + 1);
    for (auto& v : h) v = static_cast<int32_t>(rng.Below(4));
    Box3 blocked{};
    if (trial % 2) {
      blocked.x = static_cast<int32_t>(rng.Below(rows));
      blocked.y = static_cast<int32_t>(rng.Below(cols));
      blocked.l = 1 + static_cast<int32_t>(rng.Below(rows - blocked.x));
      blocked.w = 1 + static_cast<int32_t>(rng.Below(cols - blocked.y));
    }
    for (int32_t level = 0; level < 4; ++level) {
      Box3 where{};
      const int64_t area = LargestAccessibleRectangle(rows, cols, h.data(), level, blocked,
                                                      hist.data(), stack.data(), &where);
      ASSERT_EQ(area, LargestAccessibleRectangleReference(rows, cols, h.data(), level, blocked))
          << "trial " << trial << " level " << level;
      if (area == 0) continue;
      // The reported rectangle has that area and only accessible cells.
      ASSERT_EQ(int64_t{where.l} * where.w, area);
      for (int32_t x = where.x; x < where.x2(); ++x)
        for (int32_t y = where.y; y < where.y2(); ++y) {
          ASSERT_LE(h[x * cols + y], level);
          ASSERT_FALSE(blocked.l > 0 && x >= blocked.x && x < blocked.x2() && y >= blocked.y &&
                       y < blocked.y2());
        }
    }
  }
}

TEST(HeuristicKernels, LargestAccessibleRectangleKnownGrid) {
  // 4 x 5 grid; cells of height 0 form a 3 x 2 block and a lone cell.
  const int32_t h[] = {0, 0, 1, 1, 0,  //
                       0, 0, 1, 1, 1,  //
                       0, 0, 2, 2, 2,  //
                       1, 1, 1, 1, 1};
  int32_t hist[6], stack[6];
  EXPECT_EQ(LargestAccessibleRectangle(4, 5, h, 0, {}, hist, stack), 6);
  EXPECT_EQ(LargestAccessibleRectangle(4, 5, h, 1, {}, hist, stack), 10);
  EXPECT_EQ(LargestAccessibleRectangle(4, 5, h, 2, {}, hist, stack), 20);
  EXPECT_EQ(LargestAccessibleRectangle(4, 5, h, 2, {0, 0, 0, 4, 1, 0}, hist, stack), 16);
}

// ---- expected choices on hand-built states (10^3 bin, pct-massflow, 2 orientations) ----

const Setting kS = SmallSetting(StabilityRule::kPctMassflow, 2);

TEST(HeuristicChoice, DblTakesTheLowestThenSmallestXPlusY) {
  // Two slabs leave a 2-wide trench at y in [4, 6).
  HandState h(Scheme(kS, CandidateScheme::kFc), {{0, 0, 0, 10, 4, 2}, {0, 6, 0, 10, 4, 2}},
              {10, 2, 2});
  auto p = Make("dbl", h.env.setting());
  EXPECT_EQ(h.Choose(*p), (Box3{0, 4, 0, 10, 2, 2}));
}

TEST(HeuristicChoice, DblWithTheReferenceRangeNeverTouchesTheRightWall) {
  // A 7 x 9 slab leaves the floor free at x in [7, 10): flush with the right wall for a 3-long
  // item. The full range takes it; the reference's range(L - l) stops at x = 6 and stacks. (A
  // 7 x 10 slab would end the episode at once: range(W - 10) is empty, as in the reference.)
  const std::vector<Box3> slab = {{0, 0, 0, 7, 9, 5}};
  Setting s = Scheme(kS, CandidateScheme::kFc);
  HandState full(s, slab, {3, 3, 1});
  EXPECT_EQ(full.Choose(*Make("dbl", s)), (Box3{7, 0, 0, 3, 3, 1}));
  s.fc_range = FcRange::kReference;
  HandState ref(s, slab, {3, 3, 1});
  EXPECT_EQ(ref.Choose(*Make("dbl", s)), (Box3{0, 0, 5, 3, 3, 1}));
}

TEST(HeuristicChoice, HmPrefersTheSmallestHeightMapThenXPlusY) {
  // In the trench and on the front slab the height-map sum grows by the same 40; x + y decides.
  HandState h(Scheme(kS, CandidateScheme::kFc), {{0, 0, 0, 10, 4, 2}, {0, 6, 0, 10, 4, 2}},
              {10, 2, 2});
  auto p = Make("hm", h.env.setting());
  EXPECT_EQ(h.Choose(*p), (Box3{0, 0, 2, 10, 2, 2}));
}

TEST(HeuristicChoice, HmAvoidsWastedSpace) {
  // A 2x2x4 pillar at the origin. On the floor beside it the map grows by 9; on the pillar by
  // 9 * 5 - 16 = 29. Among the floor positions (0, 2) and (2, 0) tie on x + y; x decides.
  HandState h(Scheme(kS, CandidateScheme::kFc), {{0, 0, 0, 2, 2, 4}}, {3, 3, 1});
  auto p = Make("hm", h.env.setting());
  EXPECT_EQ(h.Choose(*p), (Box3{0, 2, 0, 3, 3, 1}));
}

TEST(HeuristicChoice, LsahMinimizesThePileBoundingBox) {
  // On top of the 4x4x4 cube the pile stays 4x4x6 (area 64); beside it, 8x4x4 (80).
  HandState h(kS, {{0, 0, 0, 4, 4, 4}}, {4, 4, 2});
  auto p = Make("lsah", h.env.setting());
  EXPECT_EQ(h.Choose(*p), (Box3{0, 0, 4, 4, 4, 2}));
  auto dbl = Make("dbl", h.env.setting());
  EXPECT_EQ(h.Choose(*dbl).z, 0);  // the deepest-bottom-left rule would not stack
}

TEST(HeuristicChoice, LsahRefCountsTheNewItemsTopNotThePiles) {
  // The PCT port scores the box up to the new item's top: on the cube 4 * 4 + 6 * 4 + 6 * 4 = 64;
  // beside it on the floor (front-left corner of the EMS right of or behind the cube)
  // 8 * 4 + 2 * 4 + 2 * 8 = 56, so it does not stack (lsah does, test above).
  HandState h(kS, {{0, 0, 0, 4, 4, 4}}, {4, 4, 2});
  auto p = Make("lsah-ref", h.env.setting());
  const Box3 c = h.Choose(*p);
  EXPECT_EQ(c.z, 0);
  EXPECT_TRUE((c.x == 4 && c.y == 0) || (c.x == 0 && c.y == 4)) << c.x << "," << c.y;
}

TEST(HeuristicChoice, LsahRefFlagsTheWholeBinBoxAsFallback) {
  // The pile spans the floor; a 10 x 10 x 5 item can only go on top, touching the ceiling, so the
  // box is the whole bin (area 300 = the bin's half surface): outside the reference's search
  // (it starts at that bound with a strict <). A 10 x 10 x 4 item stays below it (280).
  HandState ceiling(kS, {{0, 0, 0, 10, 10, 5}}, {10, 10, 5});
  auto ref = Make("lsah-ref", ceiling.env.setting());
  Rng rng(1, 1);
  Decision d = ref->Decide(ceiling.env, rng);
  EXPECT_TRUE(d.fallback);
  EXPECT_EQ(d.placement, (Box3{0, 0, 5, 10, 10, 5}));  // still the placement by default
  auto lsah = Make("lsah", ceiling.env.setting());
  EXPECT_FALSE(lsah->Decide(ceiling.env, rng).fallback);  // the stated rule has no such bound

  HandState below(kS, {{0, 0, 0, 10, 10, 5}}, {10, 10, 4});
  d = ref->Decide(below.env, rng);
  EXPECT_FALSE(d.fallback);
  EXPECT_EQ(d.placement, (Box3{0, 0, 5, 10, 10, 4}));
}

// Takes the environment's first candidate; flags the decision on item `flag_at` as a fallback.
class FlaggingPolicy final : public Policy {
 public:
  explicit FlaggingPolicy(int32_t flag_at) : flag_at_(flag_at) {}
  std::string name() const override { return "flagging"; }
  Decision Decide(const Environment& env, Rng&) override {
    return {0, {}, env.item_index() == flag_at_};
  }
  std::unique_ptr<Policy> Clone() const override { return std::make_unique<FlaggingPolicy>(*this); }

 private:
  int32_t flag_at_;
};

TEST(HeuristicEpisodeEnd, EndOnFallbackStopsBeforeTheFlaggedDecision) {
  const Setting s = SmallSetting(StabilityRule::kNone, 2);
  Environment env(s);
  const ItemSequence items(12, Item{{2, 2, 2}, 1.0f});
  FlaggingPolicy policy(3);
  StatusOr<EpisodeResult> stopped = RunEpisode(env, policy, items, 5, true, true);
  ASSERT_TRUE(stopped.ok()) << stopped.status().message();
  EXPECT_EQ(stopped->num_packed, 3);
  EXPECT_EQ(stopped->placements.size(), 3u);
  EXPECT_DOUBLE_EQ(stopped->utilization, 3 * 8 / 1000.0);
  StatusOr<EpisodeResult> full = RunEpisode(env, policy, items, 5, true);
  ASSERT_TRUE(full.ok()) << full.status().message();
  EXPECT_EQ(full->num_packed, 12);  // by default a flagged decision is placed like any other
  for (int32_t k = 0; k < 3; ++k) EXPECT_EQ(full->placements[k], stopped->placements[k]);
}

TEST(HeuristicChoice, OnlineBphFirstTakesTheFirstEmsAndOrientation) {
  // EMS in (z, y, x) order: right of the cube (4, 0, 0) comes first; orientation 0 is 3 x 5.
  HandState h(kS, {{0, 0, 0, 4, 4, 4}}, {3, 5, 1});
  auto p = Make("onlinebph-first", h.env.setting());
  EXPECT_EQ(h.Choose(*p), (Box3{4, 0, 0, 3, 5, 1}));
}

TEST(HeuristicChoice, OnlineBphPicksTheSmallestMarginOrientation) {
  // In the 6 x 10 x 10 EMS right of the cube: 3 x 5 leaves margin 3, 5 x 3 leaves margin 1.
  HandState h(kS, {{0, 0, 0, 4, 4, 4}}, {3, 5, 1});
  auto p = Make("onlinebph", h.env.setting());
  EXPECT_EQ(h.Choose(*p), (Box3{4, 0, 0, 5, 3, 1}));
}

TEST(HeuristicChoice, MacsKeepsTheLargestAccessibleSpace) {
  // A 10x5x5 slab on the front half. On the floor behind it the 5x5x5 cube costs 25 cells on
  // 5 levels; on top of the slab it would cost 50 cells on 5 levels.
  HandState h(kS, {{0, 0, 0, 10, 5, 5}}, {5, 5, 5});
  auto p = Make("macs", h.env.setting());
  EXPECT_EQ(h.Choose(*p), (Box3{0, 5, 0, 5, 5, 5}));
}

TEST(HeuristicChoice, BrPicksTheLargestScoringEmsFrontLeftCorner) {
  // EMS after a 4x3x2 box: right 6x10x10 (600), back 10x7x10 (700), top 10x10x8 (800); all hold
  // every type, so the top EMS wins and the item lands on the box at its front-left corner.
  HandState h(kS, {{0, 0, 0, 4, 3, 2}}, {2, 2, 2});
  auto p = Make("br", h.env.setting());
  EXPECT_EQ(h.Choose(*p), (Box3{0, 0, 2, 2, 2, 2}));
}

TEST(HeuristicChoice, BmfPicksTheSmallestMarginThenLowestDeepestLeftmost) {
  // The 6 x 5 x 7 orientation fills the right EMS (6 wide) exactly: margin 0.
  HandState h(kS, {{0, 0, 0, 4, 3, 2}}, {5, 6, 7});
  auto p = Make("bmf", h.env.setting());
  EXPECT_EQ(h.Choose(*p), (Box3{4, 0, 0, 6, 5, 7}));
}

TEST(HeuristicChoice, BestFitEpPicksTheLowestExtremePoint) {
  // Extreme points (4, 0) and (0, 3) are on the floor; (0, 0) would land on the box.
  HandState h(Scheme(kS, CandidateScheme::kEp), {{0, 0, 0, 4, 3, 2}}, {2, 2, 2});
  auto p = Make("bestfit-ep", h.env.setting());
  EXPECT_EQ(h.Choose(*p), (Box3{0, 3, 0, 2, 2, 2}));
}

// ---- oracles over all feasible placements ----

// Index of `b`'s oriented size among the distinct orientations of `item`, in orientation-id order.
int DistinctOrientationIndex(const Size3& item, int count, const Box3& b) {
  std::vector<Size3> seen;
  for (int o = 0; o < count; ++o) {
    const Size3 v = Orient(item, o);
    if (std::find(seen.begin(), seen.end(), v) != seen.end()) continue;
    if (v == b.size()) return static_cast<int>(seen.size());
    seen.push_back(v);
  }
  return -1;
}

// Rolls out `episodes` episodes of `policy` on `setting`, calling check(env, chosen placement)
// before every step.
template <typename Check>
void Rollout(const Setting& setting, Policy& policy, int episodes, uint64_t seed, Check check) {
  Environment env(setting);
  for (int ep = 0; ep < episodes; ++ep) {
    StatusOr<ItemSequence> items = GenerateSequence(setting, seed, ep);
    ASSERT_TRUE(items.ok());
    ASSERT_TRUE(env.Reset(*items, seed + ep).ok());
    Rng rng(seed + ep, 1);
    while (!env.done()) {
      const Decision d = policy.Decide(env, rng);
      const Box3 b = d.candidate >= 0 ? env.candidates().placement(d.candidate) : d.placement;
      check(env, b);
      StatusOr<StepResult> r =
          d.candidate >= 0 ? env.Step(d.candidate) : env.StepPlacement(d.placement, true);
      ASSERT_TRUE(r.ok()) << policy.name() << ": " << r.status().message();
    }
  }
}

TEST(HeuristicOracle, DblAndHmMatchBruteForce) {
  for (StabilityRule rule : {StabilityRule::kPctMassflow, StabilityRule::kNone})
    for (FcRange range : {FcRange::kFull, FcRange::kReference}) {
      Setting s =
          Scheme(SmallSetting(rule, rule == StabilityRule::kNone ? 6 : 2), CandidateScheme::kFc);
      s.fc_range = range;
      const bool reference = range == FcRange::kReference;
      for (const char* name : {"dbl", "hm"}) {
        auto p = Make(name, s);
        const bool hm = std::string(name) == "hm";
        Workspace ws(s);
        Rollout(s, *p, 6, 11, [&](const Environment& env, const Box3& chosen) {
          const PackingState& st = env.state();
          const Item& item = env.current_item();
          int64_t before = 0;
          for (int32_t x = 0; x < 10; ++x)
            for (int32_t y = 0; y < 10; ++y) before += st.HeightAt(x, y);
          std::tuple<int64_t, int64_t, int32_t, int32_t, int> best{INT64_MAX, 0, 0, 0, 0};
          Box3 best_box{};
          for (const Box3& b : AllFeasiblePlacements(st, item, ws)) {
            // The reference's range(L - l), range(W - w) with the unrotated item.
            if (reference && (b.x >= 10 - item.size.l || b.y >= 10 - item.size.w)) continue;
            int64_t after = before;
            for (int32_t x = b.x; x < b.x2(); ++x)
              for (int32_t y = b.y; y < b.y2(); ++y) after += b.z2() - st.HeightAt(x, y);
            const int u = DistinctOrientationIndex(item.size, s.orientation_count, b);
            const auto key = std::make_tuple(hm ? after : b.z, int64_t{b.x + b.y}, b.x, b.y, u);
            if (key < best) best = key, best_box = b;
          }
          ASSERT_EQ(chosen, best_box) << name << (reference ? " (fc_range=reference)" : "")
                                      << " at item " << env.item_index();
        });
      }
    }
}

// br-paper against the real EMS update: every stable candidate is placed on a copy of the state
// and the EMS set it leaves is scored (volume + fitting types + 10 if all 125 fit).
TEST(HeuristicOracle, BrPaperMaximizesTheSpareCuboidScore) {
  const Setting s = kS;
  auto p = Make("br-paper", s);
  Workspace ws(s);
  auto ems_score = [](const Box3& m) {
    auto c = [](int32_t side) { return int64_t{std::min(side, 5)}; };
    const int64_t fit = c(m.l) * c(m.w) * c(m.h);
    return m.Volume() + fit + (fit == 125 ? 10 : 0);
  };
  Rollout(s, *p, 4, 21, [&](const Environment& env, const Box3& chosen) {
    const PackingState& st = env.state();
    auto score_after = [&](const Box3& b) {
      PackingState copy = st;
      EXPECT_TRUE(copy.Place(b, 1.0f, ws).ok());
      int64_t total = 0;
      for (int32_t e = 0; e < copy.num_ems(); ++e) total += ems_score(copy.ems(e));
      return total;
    };
    int64_t best = INT64_MIN;
    const Item& item = env.current_item();
    for (int32_t e = 0; e < st.num_ems(); ++e) {
      const Box3 m = st.ems(e);
      for (int o = 0; o < s.orientation_count; ++o) {
        const Size3 d = Orient(item.size, o);
        if (m.l < d.l || m.w < d.w || m.h < d.h) continue;
        for (int k = 0; k < 4; ++k) {
          const int32_t x = (k & 1) ? m.x2() - d.l : m.x, y = (k & 2) ? m.y2() - d.w : m.y;
          const Box3 b{x, y, st.LandingHeight(x, y, d.l, d.w), d.l, d.w, d.h};
          if (b.z2() > 10 || !IsStable(st, b, item.density, ws)) continue;
          best = std::max(best, score_after(b));
        }
      }
    }
    if (best == INT64_MIN) return;  // fallback to the environment's candidates
    ASSERT_EQ(score_after(chosen), best) << "item " << env.item_index();
  });
}

// ---- feasibility on random rollouts ----

Setting RolloutSetting(const std::string& heuristic, StabilityRule rule, int orientations) {
  Setting s = SmallSetting(rule, orientations);
  if (heuristic == "random" || IsGridHeuristic(heuristic)) s.scheme = CandidateScheme::kFc;
  if (heuristic == "bestfit-ep") s.scheme = CandidateScheme::kEp;
  if (heuristic == "macs") s.scheme = CandidateScheme::kEms;
  return s;
}

TEST(HeuristicFeasibility, EveryDecisionIsAFeasiblePlacement) {
  for (const std::string& name : HeuristicNames()) {
    for (auto [rule, orientations] :
         {std::pair{StabilityRule::kPctMassflow, 2}, std::pair{StabilityRule::kZhaoArea, 2},
          std::pair{StabilityRule::kNone, 6}, std::pair{StabilityRule::kComHull, 1}}) {
      const Setting s = RolloutSetting(name, rule, orientations);
      auto p = Make(name, s);
      Workspace ws(s);
      int64_t steps = 0;
      Rollout(s, *p, 5, 31, [&](const Environment& env, const Box3& chosen) {
        const std::vector<Box3> all = AllFeasiblePlacements(env.state(), env.current_item(), ws);
        ASSERT_NE(std::find(all.begin(), all.end(), chosen), all.end())
            << name << " under " << ToString(rule) << ": infeasible placement at item "
            << env.item_index();
        ++steps;
      });
      EXPECT_GT(steps, 20) << name << " under " << ToString(rule);
    }
  }
}

TEST(HeuristicFeasibility, ContinuousSettingsRunTheNonGridHeuristics) {
  StatusOr<Setting> c1 = NamedSetting("pct-c1");
  ASSERT_TRUE(c1.ok());
  for (const char* name :
       {"lsah", "lsah-ref", "onlinebph-first", "onlinebph", "br", "br-paper", "bmf"}) {
    auto p = Make(name, *c1);
    int64_t steps = 0;
    Rollout(*c1, *p, 2, 41, [&](const Environment& env, const Box3& chosen) {
      EXPECT_TRUE(InsideBin(chosen, c1->bin));
      EXPECT_EQ(chosen.z, env.state().LandingHeight(chosen.x, chosen.y, chosen.l, chosen.w));
      ++steps;
    });
    EXPECT_GT(steps, 5) << name;
  }
}

TEST(HeuristicFeasibility, DeterministicAcrossRunsAndClones) {
  for (const std::string& name : HeuristicNames()) {
    const Setting rs = RolloutSetting(name, StabilityRule::kPctMassflow, 2);
    auto a = Make(name, rs);
    auto b = a->Clone();
    std::vector<Box3> first, second;
    Rollout(rs, *a, 2, 51, [&](const Environment&, const Box3& c) { first.push_back(c); });
    Rollout(rs, *b, 2, 51, [&](const Environment&, const Box3& c) { second.push_back(c); });
    EXPECT_EQ(first, second) << name;
    EXPECT_FALSE(first.empty());
  }
}

// ---- refusals ----

TEST(HeuristicRefusal, GridHeuristicsRefuseContinuousSettings) {
  for (const char* setting : {"pct-c1", "pct-c2"}) {
    StatusOr<Setting> s = NamedSetting(setting);
    ASSERT_TRUE(s.ok());
    for (const char* name : {"dbl", "hm", "macs"}) {
      StatusOr<std::unique_ptr<Policy>> p = MakeHeuristic(name, *s);
      ASSERT_FALSE(p.ok()) << name << " on " << setting;
      EXPECT_EQ(p.status().code(), StatusCode::kInvalidArgument);
      EXPECT_NE(p.status().message().find(std::string("'") + name + "'"), std::string::npos);
      EXPECT_NE(p.status().message().find(setting), std::string::npos);
    }
  }
  StatusOr<Setting> e1 = NamedSetting("seed-e1");  // 100 x 100 columns: a grid is fine
  ASSERT_TRUE(e1.ok());
  EXPECT_TRUE(MakeHeuristic("dbl", *e1).ok());
}

TEST(HeuristicRefusal, BestFitEpNeedsTheEpSchemeAndUnknownNamesAreListed) {
  StatusOr<std::unique_ptr<Policy>> p = MakeHeuristic("bestfit-ep", kS);
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(p.status().message().find("scheme=ep"), std::string::npos);
  StatusOr<std::unique_ptr<Policy>> q = MakeHeuristic("nope", kS);
  ASSERT_FALSE(q.ok());
  EXPECT_EQ(q.status().code(), StatusCode::kNotFound);
  EXPECT_NE(q.status().message().find("onlinebph-first"), std::string::npos);
}

}  // namespace
}  // namespace packtree
