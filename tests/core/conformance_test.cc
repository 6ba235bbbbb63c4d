// Conformance: every named setting x candidate scheme x stability rule, random rollouts through
// core's Environment, every episode checked from scratch by the independent checker
// (tests/core/checker.h). On small bins (<= 16 units a side) every step also checks every offered
// candidate (feasible per core's brute force AllFeasiblePlacements and per the checker), compares
// core's and the checker's brute-force feasible sets, and checks that an episode ends only when
// the checker finds no feasible placement for the next item where the scheme is complete (FC at
// stride 1; EMS, EV and CP under stability none; EP is not complete even under none, see
// KnownLimits.EpIsNotCompleteUnderStabilityNone).
//
// Tolerances: all geometry is integer and compared exactly. pct-massflow decisions on loaded
// boxes within 1e-9 x the bin side of a boundary are "borderline" in the checker (see checker.h)
// and are accepted either way; they are counted and printed at the end of the suite.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "core/candidates.h"
#include "core/environment.h"
#include "core/item_source.h"
#include "core/random.h"
#include "core/setting.h"
#include "core/stability.h"
#include "core/workspace.h"
#include "tests/core/checker.h"

namespace packtree {
namespace {

using Param = std::tuple<std::string, std::string, std::string>;  // setting, scheme, rule

const std::vector<std::string> kSchemes = {"ems", "ev", "ep", "cp", "fc"};
const std::vector<std::string> kRules = {"none", "zhao-area", "pct-massflow", "com-hull"};

constexpr uint64_t kSequenceSeed = 2024;
// Rollouts per combination: 10^3 bins (brute-force checks at every step), 100^3, 1000^3.
constexpr int kSmallRollouts = 10;
constexpr int kMediumRollouts = 6;
constexpr int kLargeRollouts = 4;

// Totals over the suite, printed once at the end (docs/testing.md quotes them).
struct Totals {
  int64_t tests = 0, episodes = 0, steps = 0, candidates = 0, brute_force_steps = 0;
  int64_t brute_force_placements = 0, borderline = 0, end_checks = 0, skipped = 0;
  int64_t scheme_incomplete_ends = 0;
};
Totals g_totals;

// The documented orientation ids (core/geometry.h comment), written out here again.
Size3 OrientById(const Size3& s, int id) {
  const Size3 table[6] = {{s.l, s.w, s.h}, {s.w, s.l, s.h}, {s.l, s.h, s.w},
                          {s.w, s.h, s.l}, {s.h, s.l, s.w}, {s.h, s.w, s.l}};
  return table[id];
}

struct BoxLess {
  bool operator()(const Box3& a, const Box3& b) const {
    return std::tie(a.x, a.y, a.z, a.l, a.w, a.h) < std::tie(b.x, b.y, b.z, b.l, b.w, b.h);
  }
};
using BoxSet = std::set<Box3, BoxLess>;

std::string Str(const Box3& b) { return testing::BoxString(b); }

// Core's brute force (AllFeasiblePlacements) against the checker's: equal up to the checker's
// borderline placements, which may be on either side.
void CompareBruteForce(const std::string& at, const testing::Checker& checker,
                       const std::vector<Box3>& core_all, const std::vector<Box3>& mine,
                       const std::vector<Box3>& near) {
  const BoxSet core_set(core_all.begin(), core_all.end());
  EXPECT_EQ(core_set.size(), core_all.size()) << at << ": AllFeasiblePlacements has duplicates";
  const BoxSet mine_set(mine.begin(), mine.end()), near_set(near.begin(), near.end());
  for (const Box3& p : mine)
    EXPECT_TRUE(core_set.count(p))
        << at << ": checker-feasible " << Str(p) << " missing from AllFeasiblePlacements";
  for (const Box3& p : core_all) {
    if (mine_set.count(p) || near_set.count(p)) continue;
    ADD_FAILURE() << at << ": AllFeasiblePlacements has " << Str(p)
                  << " which the checker rejects:\n"
                  << checker.Evaluate(p).ToString();
  }
}

class Conformance : public ::testing::TestWithParam<Param> {
 public:
  static void TearDownTestSuite() {
    std::printf(
        "[conformance totals] %lld tests (%lld skipped), %lld episodes, %lld steps, %lld "
        "candidates checked, %lld brute-force steps (%lld feasible placements compared), %lld "
        "end-of-episode checks (%lld ended by an incomplete scheme with a stable placement left), "
        "%lld borderline decisions\n",
        (long long)g_totals.tests, (long long)g_totals.skipped, (long long)g_totals.episodes,
        (long long)g_totals.steps, (long long)g_totals.candidates,
        (long long)g_totals.brute_force_steps, (long long)g_totals.brute_force_placements,
        (long long)g_totals.end_checks, (long long)g_totals.scheme_incomplete_ends,
        (long long)g_totals.borderline);
  }
};

TEST_P(Conformance, RandomRolloutsPassTheChecker) {
  const auto& [name, scheme, rule] = GetParam();
  auto named = NamedSetting(name);
  ASSERT_TRUE(named.ok()) << named.status().message();
  Setting setting = *named;
  ASSERT_TRUE(ApplyOverride(setting, "scheme=" + scheme).ok());
  ASSERT_TRUE(ApplyOverride(setting, "stability=" + rule).ok());
  ++g_totals.tests;

  const int32_t longest = std::max({setting.bin.l, setting.bin.w, setting.bin.h});
  const bool small = longest <= 16;
  // Runtime budget (whole suite well under 2 minutes): fewer rollouts on the bigger bins. FC
  // runs everywhere, also on the 1000^3 settings (their fc_stride 10 keeps it to 10^4 anchors
  // an orientation); the brute-force comparisons run on the 10^3 bins only.
  const int rollouts = small ? kSmallRollouts : (longest <= 100 ? kMediumRollouts : kLargeRollouts);

  for (int r = 0; r < rollouts; ++r) {
    auto seq_or = GenerateSequence(setting, kSequenceSeed, r);
    ASSERT_TRUE(seq_or.ok()) << seq_or.status().message();
    const ItemSequence items = *seq_or;
    const uint64_t env_seed = 7 + r;
    const std::string repro = "[setting " + name + ", scheme=" + scheme + ", stability=" + rule +
                              ", GenerateSequence(seed " + std::to_string(kSequenceSeed) +
                              ", index " + std::to_string(r) + "), Reset seed " +
                              std::to_string(env_seed) + ", picks Rng(31, " + std::to_string(r) +
                              ")]";
    Environment env(setting);
    ASSERT_TRUE(env.Reset(items, env_seed).ok()) << repro;
    testing::Checker checker(setting, items);
    Workspace ws(setting);
    Rng pick(31, r);
    ++g_totals.episodes;

    while (!env.done()) {
      const int32_t k = checker.num_placed();
      ASSERT_EQ(env.item_index(), k) << repro;
      const CandidateSet& cands = env.candidates();
      const Item& item = items[k];
      const std::string at = repro + " step " + std::to_string(k);
      ASSERT_GT(cands.n, 0) << at << ": not done but no candidates";
      ASSERT_LE(cands.n, setting.capacity.max_candidates) << at;
      ASSERT_GE(cands.feasible_total, cands.n) << at;
      if (cands.feasible_total <= setting.capacity.max_candidates) {
        EXPECT_EQ(cands.n, cands.feasible_total) << at << ": interception below the cap";
      }

      // Every candidate: its orientation id, distinct, and feasible per the checker.
      BoxSet offered;
      for (int32_t i = 0; i < cands.n; ++i) {
        const Box3 p = cands.placement(i);
        const int o = cands.orientation[i];
        ASSERT_TRUE(o >= 0 && o < setting.orientation_count) << at << " candidate " << i;
        EXPECT_EQ(OrientById(item.size, o), p.size()) << at << " candidate " << i << " " << Str(p);
        EXPECT_TRUE(offered.insert(p).second) << at << ": duplicate candidate " << Str(p);
        const testing::StepCheck c = checker.Evaluate(p);
        ASSERT_TRUE(c.ok()) << at << " candidate " << i << " " << Str(p)
                            << " is infeasible per the checker:\n"
                            << c.ToString();
        g_totals.borderline += static_cast<int64_t>(c.borderline.size());
      }
      g_totals.candidates += cands.n;

      if (small) {
        // Core's brute force against the checker's, and every candidate inside both.
        const std::vector<Box3> core_all = AllFeasiblePlacements(env.state(), item, ws);
        const BoxSet core_set(core_all.begin(), core_all.end());
        std::vector<Box3> near;
        const std::vector<Box3> mine = checker.FeasiblePlacements(&near);
        for (const Box3& p : offered)
          EXPECT_TRUE(core_set.count(p))
              << at << ": candidate " << Str(p) << " not in AllFeasiblePlacements";
        CompareBruteForce(at, checker, core_all, mine, near);
        // FC at stride 1 offers every feasible placement (or a random subset at the cap).
        if (setting.scheme == CandidateScheme::kFc && setting.fc_stride == 1 &&
            cands.feasible_total <= setting.capacity.max_candidates) {
          EXPECT_EQ(offered.size(), core_set.size()) << at << ": FC misses feasible placements";
        }
        ++g_totals.brute_force_steps;
        g_totals.brute_force_placements += static_cast<int64_t>(mine.size() + near.size());
        if (::testing::Test::HasFailure()) return;
      }

      const int32_t choice = static_cast<int32_t>(pick.Below(cands.n));
      const Box3 chosen = cands.placement(choice);
      auto step = env.Step(choice);
      ASSERT_TRUE(step.ok()) << at << " Step(" << choice << ") " << step.status().message();
      ASSERT_EQ(step->placement, chosen) << at;
      const testing::StepCheck placed = checker.Place(step->placement);
      ASSERT_TRUE(placed.ok()) << at << " candidate " << choice << " " << Str(chosen) << ":\n"
                               << placed.ToString();
      ASSERT_EQ(env.state().box(k), chosen) << at;
      ++g_totals.steps;
    }

    // The episode's end: sequence exhausted, or no candidate for the next item. The checker's
    // brute force must then find no feasible placement either where the scheme is complete: FC
    // at stride 1 (every grid position) and, under stability "none", EMS, EV and CP. EP is not
    // complete even under "none" (KnownLimits.EpIsNotCompleteUnderStabilityNone), and EMS, EV,
    // EP and CP under a stability rule may miss a stable placement that is not one of their
    // anchors (e.g. every EMS corner overhangs but a middle position is supported): such endings
    // are counted (g_totals.scheme_incomplete_ends) and printed, not failed; see
    // DISABLED_EpisodeEndsOnlyWhenNothingFits below and docs/testing.md.
    const int32_t n = checker.num_placed();
    ASSERT_EQ(env.num_packed(), n) << repro;
    if (n < static_cast<int32_t>(items.size()) && small) {
      ++g_totals.end_checks;
      std::vector<Box3> near;
      const std::vector<Box3> left = checker.FeasiblePlacements(&near);
      if (testing::SchemeIsComplete(setting)) {
        EXPECT_TRUE(left.empty()) << repro << ": the episode ended at item " << n << " ("
                                  << items[n].size.l << "x" << items[n].size.w << "x"
                                  << items[n].size.h << ") but the checker finds " << left.size()
                                  << " feasible placements, e.g. " << Str(left.front());
      } else if (!left.empty()) {
        ++g_totals.scheme_incomplete_ends;
      }
      // Core's own brute force agrees with the checker's at the end as well.
      CompareBruteForce(repro + " end, item " + std::to_string(n), checker,
                        AllFeasiblePlacements(env.state(), items[n], ws), left, near);
    }
    checker.CheckUtilization(env.utilization());
    const testing::CheckReport& report = checker.report();
    EXPECT_TRUE(report.ok()) << repro << "\n" << report.ToString();
    // And once more from scratch over the recorded placements.
    std::vector<Box3> recorded;
    for (int32_t i = 0; i < env.num_packed(); ++i) recorded.push_back(env.state().box(i));
    const testing::CheckReport again =
        testing::CheckEpisode(setting, items, recorded, env.utilization());
    EXPECT_TRUE(again.ok()) << repro << "\n" << again.ToString();
    g_totals.borderline += static_cast<int64_t>(report.borderline.size());
  }
}

// ---- Core defects this suite found (fixed in 45934e4): minimal reproducers, kept as regressions
// --

// Places every box but the last with StepPlacement(require_stable = false) on a fresh
// Environment, then asks core (IsStable, IsStableReference, StepPlacement with require_stable)
// and the checker about the last one. Items are the boxes as placed, density 1.
struct LastBoxVerdicts {
  bool core_stable = false, core_reference_stable = false, core_accepts = false;
  testing::CheckReport checker;
};
LastBoxVerdicts JudgeLastBox(const Setting& setting, const std::vector<Box3>& boxes) {
  ItemSequence items;
  for (const Box3& b : boxes) items.push_back({b.size(), 1.0f});
  Environment env(setting);
  EXPECT_TRUE(env.Reset(items, 1).ok());
  for (size_t i = 0; i + 1 < boxes.size(); ++i)
    EXPECT_TRUE(env.StepPlacement(boxes[i], /*require_stable=*/false).ok()) << i;
  Workspace ws(setting);
  LastBoxVerdicts v;
  v.core_stable = IsStable(env.state(), boxes.back(), 1.0f, ws);
  v.core_reference_stable = IsStableReference(env.state(), boxes.back(), 1.0f, ws);
  v.core_accepts = env.StepPlacement(boxes.back(), /*require_stable=*/true).ok();
  v.checker = testing::CheckEpisode(setting, items, boxes);
  return v;
}

Setting MassflowBin(Size3 bin) {
  Setting s;
  s.bin = bin;
  s.orientation_count = 1;
  s.stability = StabilityRule::kPctMassflow;
  s.items.side_min = 1;
  s.items.side_max = std::max({bin.l, bin.w, bin.h});
  return s;
}

// Found by AllSettings/Conformance.RandomRolloutsPassTheChecker/seed_e2__ems__pct_massflow
// (seed-c2, then named seed-e2, scheme=ems, stability=pct-massflow, GenerateSequence(seed 2024,
// index 0), Reset seed 7, picks Rng(31, 0)): at step 12 candidate 6, x=16 y=18 z=31 19x41x16, was
// offered although it rests on one contact [16,26) x [36,50) whose 10%-shrunk hull is [16.5, 25.5]
// x [37.4, 48.6] and its centre x = 25.5 lies exactly on the shrunk edge: not strictly inside,
// unstable (core/stability.h: "strictly inside"). 0.9 * 26 + 0.1 * 21 is 25.500000000000004 in
// doubles, which suggests the shrink is computed in floating point. Same defect on seed-c2 with
// ev/ep/cp and on zhao-rs/ep/pct-massflow (index 0, step 8, candidate 3: x=4 y=2 z=5 5x5x3, centre
// (6.5, 4.5) on the shrunk edge of a 6-vertex hull). The exact test: doubled coordinates and the
// shrunk vertices 9 n v + sum(v) in units of 1 / (10 n), all integers.
TEST(CoreRegression, CentreExactlyOnTheShrunkHullEdgeIsNotStable) {
  const Setting s = MassflowBin({100, 100, 100});
  const std::vector<Box3> boxes = {{16, 36, 0, 10, 14, 31}, {16, 18, 31, 19, 41, 16}};
  const LastBoxVerdicts v = JudgeLastBox(s, boxes);
  EXPECT_FALSE(v.checker.ok());  // the checker: centre on the shrunk edge
  EXPECT_FALSE(v.core_stable) << "IsStable accepts a centre exactly on the shrunk hull edge";
  EXPECT_FALSE(v.core_reference_stable) << "IsStableReference accepts it too";
  EXPECT_FALSE(v.core_accepts) << "StepPlacement(require_stable) accepts it";
  // One unit shorter, the centre is inside: both agree.
  const LastBoxVerdicts inside =
      JudgeLastBox(s, {{16, 36, 0, 10, 14, 31}, {16, 18, 31, 18, 41, 16}});
  EXPECT_TRUE(inside.checker.ok()) << inside.checker.ToString();
  EXPECT_TRUE(inside.core_stable);
}

// Found by AllSettings/Conformance.RandomRolloutsPassTheChecker/pct_s2__ev__pct_massflow (pct-s2,
// scheme=ev, stability=pct-massflow, GenerateSequence(seed 2024, index 2), Reset seed 9, picks
// Rng(31, 2), step 12): x=0 y=3 z=5 5x5x4 (item 4x5x5 turned) is feasible per the checker but
// missing from AllFeasiblePlacements. It rests on three boxes; the specified least-squares rows
// give ratios 0.1330, -0.1327, 0.6343 (checked with exact fractions), so the supporter
// x=4 y=3 z=2 1x3x3 (own mass 9) gets a load of -13.27 and a stack mass of -4.27 with its centre
// of mass still at its own centre (4.5, 4.5), strictly inside its shrunk contact hull: by the
// rule in core/stability.h (and the Python reference, which does the same arithmetic) nothing
// tips. Core computes the same loads (PackingState edge loads after a forced placement agree to
// 1e-6) but IsStable and IsStableReference say unstable: a sign-dependent inside test (moments
// compared with mass x hull without dividing flips with a negative mass) or an unwritten rule
// that a negative stack tips. Same on pct-s2/ep (index 0, step 16, x=4 y=1 z=7 5x2x3, stack
// -4.8) and pct-s2/cp (index 2, step 11, x=2 y=6 z=4 4x4x2, stack -3.40). Either core follows
// the written rule, or the rule (docs/stability.md, core/stability.h) and this checker change.
TEST(CoreRegression, NegativeLeastSquaresLoadFollowsTheWrittenRule) {
  const Setting s = MassflowBin({10, 10, 10});
  // A floor slab, three raised supporters, and a 5x5x4 box over them with centre (2.5, 5.5).
  const std::vector<Box3> boxes = {{0, 0, 0, 10, 10, 1},
                                   {0, 7, 1, 1, 1, 2},
                                   {4, 3, 1, 1, 3, 2},
                                   {0, 3, 1, 2, 3, 2},
                                   {0, 3, 3, 5, 5, 4}};
  const LastBoxVerdicts v = JudgeLastBox(s, boxes);
  EXPECT_TRUE(v.checker.ok()) << v.checker.ToString();
  EXPECT_TRUE(v.core_stable) << "IsStable rejects a placement the written rule accepts";
  EXPECT_TRUE(v.core_reference_stable);
  EXPECT_TRUE(v.core_accepts);
}

// Decided: an episode ends when the setting's scheme offers no candidate (PCT's rule,
// core/environment.h), even if a stable position outside the scheme's anchors remains (e.g.
// pct-s1, ems, zhao-area, GenerateSequence(seed 2024, index 1), Reset seed 8, picks Rng(31, 1):
// the episode ends at item 20 while x=4 y=1 z=4 2x5x2 would be feasible). The strict end check
// above applies where the scheme is complete (FC at stride 1, or EMS / EV / CP under stability
// none).

// EP is not complete even under stability none (found by the stress run, docs/reliability.md):
// zhao-rs, scheme=ep, stability=none, seed 1, episode 11, actions {1,2,9,6,5}. After these five
// placements the next item 5x4x4 fits only at x=5 y=6 z=0, which is no extreme point of the
// pile, so EP offers no candidate and the episode ends with a feasible placement left.
TEST(KnownLimits, EpIsNotCompleteUnderStabilityNone) {
  StatusOr<Setting> named = NamedSetting("zhao-rs");
  ASSERT_TRUE(named.ok());
  const Item next{{5, 4, 4}, 1.0f};
  // The candidates of `next` on the pile under `scheme`, and core's brute force.
  auto candidates = [&](const std::string& scheme, std::vector<Box3>* all) {
    Setting s = *named;
    EXPECT_TRUE(ApplyOverride(s, "scheme=" + scheme).ok());
    EXPECT_TRUE(ApplyOverride(s, "stability=none").ok());
    PackingState st(s);
    Workspace ws(s);
    for (const Box3& b : std::vector<Box3>{{0, 0, 0, 2, 4, 5},
                                           {0, 4, 0, 3, 5, 4},
                                           {3, 0, 0, 3, 2, 4},
                                           {2, 2, 4, 3, 5, 3},
                                           {2, 2, 7, 5, 4, 2}})
      EXPECT_TRUE(st.Place(b, 1.0f, ws).ok()) << Str(b);
    CandidateSet cands(s.capacity.max_candidates);
    Rng rng(1, 0);
    EXPECT_TRUE(GenerateCandidates(st, next, ws, rng, &cands).ok());
    if (all) *all = AllFeasiblePlacements(st, next, ws);
    std::vector<Box3> out;
    for (int32_t i = 0; i < cands.n; ++i) out.push_back(cands.placement(i));
    return out;
  };
  std::vector<Box3> all;
  EXPECT_TRUE(candidates("ep", &all).empty());
  ASSERT_EQ(all.size(), 1u);
  EXPECT_EQ(all[0], (Box3{5, 6, 0, 5, 4, 4}));
  // EMS (complete under none) offers it.
  EXPECT_EQ(candidates("ems", nullptr), all);
}

std::string ParamName(const ::testing::TestParamInfo<Param>& info) {
  std::string s =
      std::get<0>(info.param) + "__" + std::get<1>(info.param) + "__" + std::get<2>(info.param);
  for (char& c : s)
    if (c == '-') c = '_';
  return s;
}

INSTANTIATE_TEST_SUITE_P(AllSettings, Conformance,
                         ::testing::Combine(::testing::ValuesIn(NamedSettingNames()),
                                            ::testing::ValuesIn(kSchemes),
                                            ::testing::ValuesIn(kRules)),
                         ParamName);

}  // namespace
}  // namespace packtree
