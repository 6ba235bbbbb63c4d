// PackingState: fast paths against their references on random piles, EMS invariants, capacities.
// Exact integer geometry: no tolerances.
#include "core/packing_state.h"

#include <gtest/gtest.h>

#include <type_traits>

#include "core/candidates.h"
#include "core/environment.h"
#include "core/item_source.h"
#include "tests/core/test_helpers.h"

namespace packtree {
namespace {

using testing_helpers::Drop;
using testing_helpers::SmallSetting;

// PackingState and Environment keep a pointer to their Setting: a temporary one is refused at
// compile time (the trap behind an ASan failure in session 2), a named one is accepted.
static_assert(!std::is_constructible_v<PackingState, Setting&&>);
static_assert(!std::is_constructible_v<Environment, Setting&&>);
static_assert(!std::is_constructible_v<Environment, Setting&&, Workspace*>);
static_assert(std::is_constructible_v<PackingState, const Setting&>);
static_assert(std::is_constructible_v<Environment, Setting&>);

// Random rollouts over candidates; calls check(state) after every placement.
template <typename Check>
void RandomPiles(const Setting& s, int episodes, Check check) {
  Workspace ws(s);
  CandidateSet cands(s.capacity.max_candidates);
  for (int e = 0; e < episodes; ++e) {
    PackingState st(s);
    Rng rng(e);
    for (int step = 0; step < 200; ++step) {
      const Item item{{static_cast<int32_t>(rng.Uniform(s.items.side_min, s.items.side_max)),
                       static_cast<int32_t>(rng.Uniform(s.items.side_min, s.items.side_max)),
                       static_cast<int32_t>(rng.Uniform(s.items.side_min, s.items.side_max))},
                      1.0f};
      ASSERT_TRUE(GenerateCandidates(st, item, ws, rng, &cands).ok());
      if (cands.n == 0) break;
      ASSERT_TRUE(st.Place(cands.placement(rng.Below(cands.n)), 1.0f, ws).ok());
      check(st);
    }
  }
}

TEST(PackingState, LandingHeightAndWasteMatchReference) {
  const Setting s = SmallSetting(StabilityRule::kNone, 6);
  int64_t checked = 0;
  RandomPiles(s, 20, [&](const PackingState& st) {
    for (int32_t l : {1, 3, 5})
      for (int32_t w : {1, 2, 5})
        for (int32_t x = 0; x + l <= 10; ++x)
          for (int32_t y = 0; y + w <= 10; ++y) {
            const int32_t z = st.LandingHeight(x, y, l, w);
            ASSERT_EQ(z, st.LandingHeightReference(x, y, l, w));
            const Box3 b{x, y, z, l, w, 1};
            ASSERT_EQ(st.WastedVolumeBelow(b), st.WastedVolumeBelowReference(b));
            ++checked;
          }
  });
  EXPECT_GT(checked, 50000);
}

TEST(PackingState, EmsInvariantsHold) {
  for (int orientations : {1, 2, 6}) {
    const Setting s = SmallSetting(StabilityRule::kNone, orientations);
    RandomPiles(s, 20, [&](const PackingState& st) {
      for (int32_t e = 0; e < st.num_ems(); ++e) {
        const Box3 m = st.ems(e);
        ASSERT_TRUE(InsideBin(m, s.bin));
        ASSERT_GE(std::min({m.l, m.w, m.h}), s.MinItemSide());
        for (int32_t i = 0; i < st.num_boxes(); ++i) ASSERT_FALSE(BoxesOverlap(m, st.box(i)));
        for (int32_t f = 0; f < st.num_ems(); ++f) {
          if (f == e) continue;
          const Box3 o = st.ems(f);
          const bool inside = m.x >= o.x && m.y >= o.y && m.z >= o.z && m.x2() <= o.x2() &&
                              m.y2() <= o.y2() && m.z2() <= o.z2();
          ASSERT_FALSE(inside) << "EMS " << e << " (" << m.x << "," << m.y << "," << m.z << " "
                               << m.l << "x" << m.w << "x" << m.h << ") inscribed in EMS " << f
                               << " (" << o.x << "," << o.y << "," << o.z << " " << o.l << "x"
                               << o.w << "x" << o.h << "), orientations " << orientations;
        }
      }
      // Every empty unit cell above the top surface lies in some EMS (maximality from above).
      for (int32_t x = 0; x < 10; ++x)
        for (int32_t y = 0; y < 10; ++y)
          for (int32_t z = st.HeightAt(x, y); z < 10; ++z) {
            bool covered = false;
            for (int32_t e = 0; e < st.num_ems() && !covered; ++e) {
              const Box3 m = st.ems(e);
              covered = x >= m.x && x < m.x2() && y >= m.y && y < m.y2() && z >= m.z && z < m.z2();
            }
            ASSERT_TRUE(covered) << "cell " << x << "," << y << "," << z << " in no EMS";
          }
    });
  }
}

TEST(PackingState, ManySmallItemsInALargeBin) {
  // 1x1x1 items in a 10x10x10 bin: 1000 items, far beyond the reference's 80-item limit.
  Setting s = SmallSetting(StabilityRule::kPctMassflow, 2);
  s.capacity.max_items = 1000;
  s.capacity.max_support_edges = 1000;
  Environment env(s);
  ItemSequence items(1000, Item{{1, 1, 1}, 1.0f});
  ASSERT_TRUE(env.Reset(items, 7).ok());
  while (!env.done()) ASSERT_TRUE(env.Step(0).ok());
  EXPECT_EQ(env.num_packed(), 1000);
  EXPECT_DOUBLE_EQ(env.utilization(), 1.0);
}

TEST(PackingState, CapacityOverflowIsAClearError) {
  Setting s = SmallSetting(StabilityRule::kNone, 2);
  s.capacity.max_items = 240;
  Environment env(s);
  ItemSequence items(300, Item{{1, 1, 1}, 1.0f});
  ASSERT_TRUE(env.Reset(items, 1).ok());
  Status last;
  for (int i = 0; i < 300 && !env.done(); ++i) {
    auto r = env.Step(0);
    if (!r.ok()) {
      last = r.status();
      break;
    }
  }
  EXPECT_EQ(last.code(), StatusCode::kCapacityExceeded);
  EXPECT_NE(last.message().find("capacity.max_items"), std::string::npos) << last.message();
  EXPECT_EQ(env.num_packed(), 240);
}

TEST(PackingState, PlaceRejectsFloatingAndOutsidePlacements) {
  const Setting s = SmallSetting(StabilityRule::kNone);
  PackingState st(s);
  Workspace ws(s);
  EXPECT_EQ(st.Place({0, 0, 1, 2, 2, 2}, 1.0f, ws).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(st.Place({9, 0, 0, 2, 2, 2}, 1.0f, ws).code(), StatusCode::kInvalidArgument);
  ASSERT_TRUE(st.Place({0, 0, 0, 2, 2, 2}, 1.0f, ws).ok());
  EXPECT_EQ(st.Place({1, 1, 0, 2, 2, 2}, 1.0f, ws).code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(st.Place(Drop(st, 1, 1, 2, 2, 2), 1.0f, ws).ok());
}

TEST(PackingState, MemoryPerEpisodeIsSmall) {
  StatusOr<Setting> s = NamedSetting("pct-s2");
  ASSERT_TRUE(s.ok());
  PackingState st(*s);
  EXPECT_LE(st.MemoryBytes(), 64 * 1024) << st.MemoryBytes();
}

}  // namespace
}  // namespace packtree
