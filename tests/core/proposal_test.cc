// Proposals -> placements (core/proposal.h): every feasible placement survives the round trip
// through normalised units; the projection picks the nearest allowed orientation, rounds and
// clamps the corner into the bin and drops the item to its landing height; non-finite samples
// still give a placement in the bin. The proposal room (capacity.max_proposals) leaves the
// scheme's leaves exactly as without it, and a dry-run admission keeps nothing. Scheme none (the
// diffusion-only arm): random proposals are the only leaves, every placement passes the
// independent checker, and an item with no admitted proposal ends the episode.
#include "core/proposal.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/candidates.h"
#include "core/environment.h"
#include "core/evaluate.h"
#include "core/item_source.h"
#include "core/random.h"
#include "tests/core/checker.h"
#include "tests/core/test_helpers.h"

namespace packtree {
namespace {

using testing::Checker;
using testing::StepCheck;
using testing_helpers::PlaceAll;
using testing_helpers::SmallSetting;

TEST(Proposal, EveryFeasiblePlacementRoundTrips) {
  for (int orientations : {1, 2, 6}) {
    SCOPED_TRACE(orientations);
    const Setting s = SmallSetting(StabilityRule::kPctMassflow, orientations, {10, 8, 12});
    PackingState st(s);
    Workspace ws(s);
    PlaceAll(st, ws, {{0, 0, 4, 3, 2}, {5, 0, 3, 3, 5}, {0, 4, 6, 4, 1}});
    for (const Size3 size : {Size3{2, 3, 4}, Size3{5, 1, 1}, Size3{3, 3, 3}}) {
      const Item item{size, 1.0f};
      const std::vector<Box3> all = AllFeasiblePlacements(st, item, ws);
      ASSERT_FALSE(all.empty());
      for (const Box3& p : all) {
        float v[kProposalDim];
        NormalizePlacement(s.bin, p, v);
        for (float x : v) EXPECT_TRUE(x >= -1.0f && x <= 1.0f);
        EXPECT_EQ(ProjectProposal(st, item, v), p);
      }
    }
  }
}

TEST(Proposal, NearestOrientationRoundedClampedAndDropped) {
  const Setting s = SmallSetting(StabilityRule::kNone, 6);
  PackingState st(s);
  Workspace ws(s);
  PlaceAll(st, ws, {{0, 0, 10, 10, 3}});  // a floor of height 3
  const Item item{{1, 2, 5}, 1.0f};
  // Size (5, 2, 1) is the orientation nearest to (4.6, 2.2, 1.4) units.
  const auto n = [](double units, int side) { return static_cast<float>(2 * units / side - 1); };
  const float sample[6] = {n(3.4, 10), n(7.6, 10), n(9.0, 10), n(4.6, 10), n(2.2, 10), n(1.4, 10)};
  const Box3 p = ProjectProposal(st, item, sample);
  EXPECT_EQ(p.size(), (Size3{5, 2, 1}));
  EXPECT_EQ(p.x, 3);  // 3.4 rounds to 3
  EXPECT_EQ(p.y, 8);  // 7.6 rounds to 8 = 10 - w: still in the bin
  EXPECT_EQ(p.z, 3);  // on the floor of boxes, whatever the sample's z
  // A corner beyond the bin is clamped so that the footprint stays inside.
  const float far[6] = {5.0f, -7.0f, 0.0f, n(4.6, 10), n(2.2, 10), n(1.4, 10)};
  const Box3 q = ProjectProposal(st, item, far);
  EXPECT_EQ(q.x, 10 - 5);
  EXPECT_EQ(q.y, 0);
  // Non-finite values count as 0 (the middle of the axis).
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  const float bad[6] = {nan, inf, nan, nan, -inf, nan};
  const Box3 r = ProjectProposal(st, item, bad);
  EXPECT_TRUE(r.x >= 0 && r.x + r.l <= 10 && r.y >= 0 && r.y + r.w <= 10);
  EXPECT_EQ(r.z, st.LandingHeight(r.x, r.y, r.l, r.w));
  Orientations ors = DistinctOrientations(item.size, 6);
  bool allowed = false;
  for (int u = 0; u < ors.count; ++u) allowed |= ors.size[u] == r.size();
  EXPECT_TRUE(allowed);
}

TEST(Proposal, ProposalRoomLeavesTheSchemesLeavesUnchanged) {
  Setting s = SmallSetting(StabilityRule::kPctMassflow, 2);
  s.capacity.max_candidates = 5;  // below the feasible count: interception draws
  Setting room = s;
  room.capacity.max_proposals = 7;
  EXPECT_EQ(room.capacity.max_leaves(), 12);
  ReserveProposalRoom(16, &room);  // an explicit room is kept
  EXPECT_EQ(room.capacity.max_proposals, 7);
  Setting defaulted = s;
  ReserveProposalRoom(16, &defaulted);
  EXPECT_EQ(defaulted.capacity.max_proposals, 16);

  const ItemSequence items = *GenerateSequence(s, 3, 0);
  Environment a(s), b(room);
  ASSERT_TRUE(a.Reset(items, 9).ok());
  ASSERT_TRUE(b.Reset(items, 9).ok());
  for (int step = 0; step < 6 && !a.done(); ++step) {
    ASSERT_EQ(a.candidates().n, b.candidates().n);
    EXPECT_EQ(b.candidates().capacity, 12);
    for (int32_t i = 0; i < a.candidates().n; ++i)
      EXPECT_EQ(a.candidates().placement(i), b.candidates().placement(i));
    // A dry run tests without keeping; a real admission then appends after the scheme's leaves.
    const int32_t n0 = b.candidates().n;
    std::vector<Box3> offers;
    for (const Box3& p : AllFeasiblePlacements(b.state(), b.current_item(), b.workspace()))
      offers.push_back(p);
    std::vector<AdmitResult> dry(offers.size()), real(offers.size());
    auto tested = b.AdmitCandidates(offers.data(), static_cast<int32_t>(offers.size()),
                                    CandidateSource::kProposer, dry.data(), /*dry_run=*/true);
    ASSERT_TRUE(tested.ok());
    EXPECT_EQ(b.candidates().n, n0);
    EXPECT_EQ(*tested, static_cast<int32_t>(offers.size()) - n0);  // all new ones but the dups
    auto admitted = b.AdmitCandidates(offers.data(), static_cast<int32_t>(offers.size()),
                                      CandidateSource::kProposer, real.data());
    ASSERT_TRUE(admitted.ok());
    EXPECT_EQ(b.candidates().n, std::min(12, n0 + *tested));
    for (int32_t i = n0; i < b.candidates().n; ++i)
      EXPECT_EQ(b.candidates().source[i], static_cast<uint8_t>(CandidateSource::kProposer));
    ASSERT_TRUE(a.Step(0).ok());
    ASSERT_TRUE(b.Step(0).ok());
  }
}

TEST(Proposal, SchemeNoneShowsNoLeafAndEndsWithoutAnAdmittedProposal) {
  for (StabilityRule rule : {StabilityRule::kNone, StabilityRule::kPctMassflow}) {
    for (int orientations : {2, 6}) {
      Setting s = SmallSetting(rule, orientations);
      ASSERT_TRUE(ApplyOverride(s, "scheme=none").ok());
      ReserveProposalRoom(8, &s);
      Rng rng(17, static_cast<uint64_t>(orientations));
      for (uint64_t seq = 0; seq < 20; ++seq) {
        const ItemSequence items = *GenerateSequence(s, 5, seq);
        Environment env(s);
        ASSERT_TRUE(env.Reset(items, seq).ok());
        Checker checker(s, items);
        int steps = 0;
        while (!env.done()) {
          ASSERT_EQ(env.candidates().n, 0);  // shown without leaves
          ASSERT_EQ(env.phase(), EnvPhase::kShowing);
          float sample[kProposalDim];
          std::vector<Box3> offers;
          for (int k = 0; k < 8; ++k) {
            for (float& v : sample) v = static_cast<float>(2 * rng.NextDouble() - 1);
            offers.push_back(ProjectProposal(env.state(), env.current_item(), sample));
          }
          ASSERT_TRUE(env.AdmitCandidates(offers.data(), 8).ok());
          if (env.candidates().n == 0) {
            EXPECT_TRUE(env.EndWithoutLeaves());
            break;
          }
          EXPECT_FALSE(env.EndWithoutLeaves());  // a no-op with leaves
          const int32_t pick = static_cast<int32_t>(rng.Below(env.candidates().n));
          const Box3 p = env.candidates().placement(pick);
          EXPECT_EQ(env.candidates().source[pick],
                    static_cast<uint8_t>(CandidateSource::kProposer));
          const StepCheck check = checker.Place(p);
          ASSERT_TRUE(check.ok()) << "sequence " << seq << " step " << steps;
          ASSERT_TRUE(env.Step(pick).ok());
          ++steps;
        }
        EXPECT_TRUE(env.done());
        checker.CheckUtilization(env.utilization());
        EXPECT_TRUE(checker.report().ok());
        EXPECT_GT(steps, 0);  // the empty bin admits any projected sample
      }
    }
  }
  // RunEpisode ends the episode at a policy's "no placement" (Decision::none()).
  struct NoPlacement final : Policy {
    std::string name() const override { return "none"; }
    Decision Decide(const Environment&, Rng&) override { return {}; }
    std::unique_ptr<Policy> Clone() const override { return std::make_unique<NoPlacement>(); }
  } none;
  Setting s = SmallSetting(StabilityRule::kPctMassflow, 2);
  ASSERT_TRUE(ApplyOverride(s, "scheme=none").ok());
  Environment env(s);
  auto r = RunEpisode(env, none, *GenerateSequence(s, 5, 0), 1, true);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->num_packed, 0);
  EXPECT_TRUE(env.done());
  EXPECT_FALSE(ApplyOverride(s, "scheme=nothing").ok());
}

}  // namespace
}  // namespace packtree
