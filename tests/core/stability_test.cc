// Hand-built cases for each stability rule, and the fast support statistics against the box scan.
// Exact integer geometry: no tolerances.
#include "core/stability.h"

#include <gtest/gtest.h>

#include "core/candidates.h"
#include "core/item_source.h"
#include "tests/core/test_helpers.h"

namespace packtree {
namespace {

using testing_helpers::Drop;
using testing_helpers::PlaceAll;
using testing_helpers::SmallSetting;

// Setting::gripper: the fingers need a strip beside the box along x or along y whose tops stay
// grip_depth below the box's top; with walls the strips must lie inside the bin.
TEST(Gripper, RoomBesideTheBoxAlongXOrY) {
  Setting s = SmallSetting(StabilityRule::kNone);
  s.gripper.fingers = 1;
  PackingState st(s);
  Workspace ws(s);
  PlaceAll(st, ws, {{0, 0, 2, 2, 3}});  // a 3-tall block in the corner
  const auto both = [&](const Box3& b) {
    const bool fast = IsStable(st, b, 1.0f, ws);
    EXPECT_EQ(fast, IsStableReference(st, b, 1.0f, ws)) << b.x << "," << b.y;
    return fast;
  };
  // Beside the block along x: the x strip holds the block (3 > 0 + 1 - 1), but along y the
  // strips are the floor (y = 2) and outside the bin (y = -1): it fits.
  EXPECT_TRUE(both(Drop(st, 2, 0, 2, 2, 1)));
  // Boxed in along x by the block and along y by another block: no room.
  PlaceAll(st, ws, {{2, 2, 2, 2, 3}});
  EXPECT_FALSE(both(Drop(st, 2, 0, 2, 2, 1)));
  // A taller box next to the block: the block is below its top by 1 = grip_depth: it fits.
  EXPECT_TRUE(both(Drop(st, 2, 0, 2, 2, 4)));
  // The finger's span is the middle of the box: a 3-wide box at y = 4 whose middle cell (y = 5)
  // has the floor beside it along x, though its neighbours along x are blocked elsewhere.
  PlaceAll(st, ws, {{5, 4, 1, 1, 5}, {5, 6, 1, 1, 5}, {8, 4, 1, 1, 5}, {8, 6, 1, 1, 5}});
  PlaceAll(st, ws, {{6, 3, 2, 1, 5}, {6, 7, 2, 1, 5}});  // and along y: blocked
  EXPECT_TRUE(both(Drop(st, 6, 4, 2, 3, 1)));
  PlaceAll(st, ws, {{5, 5, 1, 1, 5}});  // now the finger's cell at x = 5 is blocked too
  EXPECT_FALSE(both(Drop(st, 6, 4, 2, 3, 1)));
  // Walls: a strip outside the bin is a wall.
  Setting w = s;
  w.gripper.walls = true;
  PackingState sw(w);
  EXPECT_FALSE(IsStable(sw, Drop(sw, 0, 0, 2, 2, 1), 1.0f, ws));  // the corner
  EXPECT_TRUE(IsStable(sw, Drop(sw, 1, 0, 2, 2, 1), 1.0f, ws));   // room along x
  EXPECT_FALSE(IsStable(sw, Drop(sw, 9, 9, 1, 1, 1), 1.0f, ws));  // the far corner
  EXPECT_TRUE(both(Drop(st, 9, 9, 1, 1, 1)));  // without walls, outside the bin is free
  // Off by default, and refused with 6 orientations.
  EXPECT_FALSE(Setting{}.gripper.on());
  Setting six = s;
  six.orientation_count = 6;
  EXPECT_FALSE(six.Validate().ok());
}

TEST(Massflow, OverhangPastTheShrunkHullFails) {
  const Setting s = SmallSetting(StabilityRule::kPctMassflow);
  PackingState st(s);
  Workspace ws(s);
  PlaceAll(st, ws, {{0, 0, 2, 2, 1}});
  // Contact [0,2] shrunk to [0.1,1.9]: a 4-long box centred at x = 2 tips, a 3-long one holds.
  EXPECT_FALSE(IsStable(st, Drop(st, 0, 0, 4, 2, 1), 1.0f, ws));
  EXPECT_TRUE(IsStable(st, Drop(st, 0, 0, 3, 2, 1), 1.0f, ws));
  // On the floor everything is stable.
  EXPECT_TRUE(IsStable(st, Drop(st, 5, 5, 5, 5, 5), 1.0f, ws));
}

TEST(Massflow, BridgeOverTwoSupportersHolds) {
  const Setting s = SmallSetting(StabilityRule::kPctMassflow);
  PackingState st(s);
  Workspace ws(s);
  PlaceAll(st, ws, {{0, 0, 2, 2, 2}, {4, 0, 2, 2, 2}});
  const Box3 bridge = Drop(st, 0, 0, 6, 2, 1);
  ASSERT_EQ(bridge.z, 2);
  EXPECT_TRUE(IsStable(st, bridge, 1.0f, ws));
  ASSERT_TRUE(st.Place(bridge, 1.0f, ws).ok());
  // The lever rule splits the 12 units of mass evenly between the two pillars.
  ASSERT_EQ(st.edge_count(2), 2);
  EXPECT_DOUBLE_EQ(st.edge_load_mass(st.edge_begin(2)), 6.0);
  EXPECT_DOUBLE_EQ(st.edge_load_mass(st.edge_begin(2) + 1), 6.0);
  EXPECT_DOUBLE_EQ(st.stack_mass(0), 8.0 + 6.0);
}

TEST(Massflow, LoadOnTopTipsALowerBox) {
  const Setting s = SmallSetting(StabilityRule::kPctMassflow, 2);
  PackingState st(s);
  Workspace ws(s);
  // A on the floor; B overhangs A to the right but its centre (x = 3) is inside A's shrunk
  // contact [1.15, 3.85].
  PlaceAll(st, ws, {{0, 0, 4, 4, 1}, {1, 0, 4, 4, 1}});
  // C rests on B's overhang only. Alone it is fine (its contact is B's top), but its weight moves
  // B's stack centre to (16*3 + 24*4.5) / 40 = 3.9, outside B's shrunk contact: B would tip.
  const Box3 tall = Drop(st, 4, 0, 1, 4, 6);
  ASSERT_EQ(tall.z, 2);
  EXPECT_FALSE(IsStable(st, tall, 1.0f, ws));
  // A lighter load keeps B's centre at (48 + 18) / 20 = 3.3: stable.
  EXPECT_TRUE(IsStable(st, Drop(st, 4, 0, 1, 4, 1), 1.0f, ws));
  // com-hull judges the new item only and accepts the tall box.
  const Setting hull = SmallSetting(StabilityRule::kComHull, 2);
  PackingState st2(hull);
  Workspace ws2(hull);
  PlaceAll(st2, ws2, {{0, 0, 4, 4, 1}, {1, 0, 4, 4, 1}});
  EXPECT_TRUE(IsStable(st2, Drop(st2, 4, 0, 1, 4, 6), 1.0f, ws2));
}

TEST(Massflow, DensityChangesTheVerdict) {
  const Setting s = SmallSetting(StabilityRule::kPctMassflow, 2);
  PackingState st(s);
  Workspace ws(s);
  PlaceAll(st, ws, {{0, 0, 4, 4, 1}, {1, 0, 4, 4, 1}});
  const Box3 c = Drop(st, 4, 0, 1, 4, 1);
  EXPECT_TRUE(IsStable(st, c, 1.0f, ws));    // B's centre (48 + 18) / 20 = 3.3
  EXPECT_FALSE(IsStable(st, c, 10.0f, ws));  // (48 + 180) / 56 = 4.07 > 3.85
}

TEST(Massflow, LeastSquaresSplitFollowsTheReferenceRows) {
  // Four symmetric supporters. The reference implementation's pairwise rows read
  // r_i - (|d_j| / m_i) r_j = 0 with a signed m_i, which for a centre between two supporters
  // becomes r_i + r_j = 0; with the "sum to 1" row the least-squares answer is r = 0.1 each, so
  // only 40% of the mass passes down. We keep that rule for comparability with published
  // figures (docs/stability.md); the test pins it so a change is deliberate.
  const Setting s = SmallSetting(StabilityRule::kPctMassflow, 2);
  PackingState st(s);
  Workspace ws(s);
  PlaceAll(st, ws, {{0, 0, 2, 2, 1}, {3, 0, 2, 2, 1}, {0, 3, 2, 2, 1}, {3, 3, 2, 2, 1}});
  const Box3 top = Drop(st, 0, 0, 5, 5, 1);
  EXPECT_TRUE(IsStable(st, top, 1.0f, ws));
  ASSERT_TRUE(st.Place(top, 1.0f, ws).ok());
  ASSERT_EQ(st.edge_count(4), 4);
  for (int32_t e = st.edge_begin(4); e < st.edge_begin(4) + 4; ++e)
    EXPECT_NEAR(st.edge_load_mass(e), 2.5, 1e-9);  // 0.1 * 25, symmetric
}

TEST(Massflow, ShrunkHullMarginSnapsNearPointsOntoTheBoundary) {
  // Contact [0,2]^2 shrunk 10%: [0.1,1.9]^2, i.e. [0.2,3.8] in doubled coordinates. A point one
  // rounding error inside the edge is inside for the exact test (margin 0) and on the edge for a
  // margin of 1e-9 (what pct-massflow uses for a loaded stack's centre, core/stability.h).
  const Setting s = SmallSetting(StabilityRule::kPctMassflow);
  Workspace ws(s);
  const int32_t rx[1] = {0}, ry[1] = {0}, rl[1] = {2}, rw[1] = {2};
  const double near_edge = 3.8 - 1e-12;
  EXPECT_TRUE(InsideShrunkHull(rx, ry, rl, rw, 1, near_edge, 2.0, 1, ws));
  EXPECT_FALSE(InsideShrunkHull(rx, ry, rl, rw, 1, near_edge, 2.0, 1, ws, 1e-9));
  EXPECT_TRUE(InsideShrunkHull(rx, ry, rl, rw, 1, 3.8 - 1e-6, 2.0, 1, ws, 1e-9));
  // An integral point uses the exact test without a margin and the margin with one.
  EXPECT_TRUE(InsideShrunkHull(rx, ry, rl, rw, 1, 3.0, 2.0, 1, ws, 1e-9));
  EXPECT_FALSE(InsideShrunkHull(rx, ry, rl, rw, 1, 4.0, 2.0, 1, ws, 1e-9));
}

TEST(ZhaoArea, CornerAndAreaThresholds) {
  const Setting s = SmallSetting(StabilityRule::kZhaoArea);
  {
    PackingState st(s);
    Workspace ws(s);
    PlaceAll(st, ws, {{0, 0, 4, 4, 1}, {4, 0, 1, 1, 1}});
    // 17/20 = 85% with corners (0,0), (4,0), (0,3): 3 corners > 80%: stable.
    const Box3 b = Drop(st, 0, 0, 5, 4, 1);
    EXPECT_EQ(ComputeSupport(st, b).supported_corners, 3);
    EXPECT_EQ(ComputeSupport(st, b).supported_area, 17);
    EXPECT_TRUE(IsStable(st, b, 1.0f, ws));
  }
  {
    PackingState st(s);
    Workspace ws(s);
    PlaceAll(st, ws, {{0, 0, 4, 4, 1}, {4, 1, 1, 1, 1}});
    // Same 85% but only 2 corners: needs > 95%.
    const Box3 b = Drop(st, 0, 0, 5, 4, 1);
    EXPECT_EQ(ComputeSupport(st, b).supported_corners, 2);
    EXPECT_FALSE(IsStable(st, b, 1.0f, ws));
  }
  {
    PackingState st(s);
    Workspace ws(s);
    PlaceAll(st, ws, {{0, 0, 1, 4, 1}, {3, 0, 2, 4, 1}});
    // 12/20 = 60% with 4 corners: not > 60%.
    const Box3 b = Drop(st, 0, 0, 5, 4, 1);
    EXPECT_EQ(ComputeSupport(st, b).supported_corners, 4);
    EXPECT_FALSE(IsStable(st, b, 1.0f, ws));
  }
  {
    PackingState st(s);
    Workspace ws(s);
    PlaceAll(st, ws, {{0, 0, 2, 4, 1}, {3, 0, 2, 4, 1}});
    // 16/20 = 80% with 4 corners: stable (a bridge).
    EXPECT_TRUE(IsStable(st, Drop(st, 0, 0, 5, 4, 1), 1.0f, ws));
  }
}

TEST(ComHull, HalfSupportOrCentreInHull) {
  const Setting s = SmallSetting(StabilityRule::kComHull);
  PackingState st(s);
  Workspace ws(s);
  PlaceAll(st, ws, {{0, 0, 1, 1, 1}, {4, 0, 1, 1, 1}});
  // 2/5 support, centre (2.5, 0.5) on the hull's edge y = ... inside the hull of [0,1]x[0,1] and
  // [4,5]x[0,1]: the centre y = 0.5 is strictly inside, x = 2.5 strictly inside.
  EXPECT_TRUE(IsStable(st, Drop(st, 0, 0, 5, 1, 1), 1.0f, ws));
  // Centre outside: a box over the first pillar reaching right.
  EXPECT_FALSE(IsStable(st, Drop(st, 0, 0, 3, 1, 1), 1.0f, ws));
}

TEST(None, AlwaysStable) {
  const Setting s = SmallSetting(StabilityRule::kNone);
  PackingState st(s);
  Workspace ws(s);
  PlaceAll(st, ws, {{0, 0, 1, 1, 1}});
  EXPECT_TRUE(IsStable(st, Drop(st, 0, 0, 5, 5, 1), 1.0f, ws));
}

// The height-map support statistics equal the box-scan reference on random piles.
TEST(Support, FastMatchesReferenceOnRandomPiles) {
  for (StabilityRule rule : {StabilityRule::kZhaoArea, StabilityRule::kComHull}) {
    const Setting s = SmallSetting(rule, 6);
    Workspace ws(s);
    CandidateSet cands(s.capacity.max_candidates);
    int64_t checked = 0;
    for (uint64_t seed = 0; seed < 30; ++seed) {
      PackingState st(s);
      Rng rng(seed);
      for (int step = 0; step < 60; ++step) {
        const Item item{
            {static_cast<int32_t>(rng.Uniform(1, 5)), static_cast<int32_t>(rng.Uniform(1, 5)),
             static_cast<int32_t>(rng.Uniform(1, 5))},
            1.0f};
        for (int32_t x = 0; x + item.size.l <= 10; ++x)
          for (int32_t y = 0; y + item.size.w <= 10; ++y) {
            const Box3 b = Drop(st, x, y, item.size.l, item.size.w, item.size.h);
            const SupportStats f = ComputeSupport(st, b), r = ComputeSupportReference(st, b);
            ASSERT_EQ(f.supported_area, r.supported_area);
            ASSERT_EQ(f.supported_corners, r.supported_corners);
            ASSERT_EQ(IsStable(st, b, 1.0f, ws), IsStableReference(st, b, 1.0f, ws));
            ++checked;
          }
        ASSERT_TRUE(GenerateCandidates(st, item, ws, rng, &cands).ok());
        if (cands.n == 0) break;
        ASSERT_TRUE(st.Place(cands.placement(rng.Below(cands.n)), 1.0f, ws).ok());
      }
    }
    EXPECT_GT(checked, 10000);
  }
}

}  // namespace
}  // namespace packtree
