// The physics verifier on hand-built packings whose verdict is known: they must stand (full
// support, a bridge over two supports) or fall (an overhang past the centre of mass, a tower on a
// corner); the verdicts must not depend on friction or the time step in a sensible range; the
// same input gives bit-identical results.
//
// Tolerances: the verifier's own (PhysicsOptions: 2 cm, 5 degrees). A standing case must keep
// every box within 5 mm (well inside them); a falling case must move a box by more than 5 cm or
// turn it by more than 20 degrees (well outside them).
#include "physics/verifier.h"

#include <gtest/gtest.h>

#include <memory>
#include <vector>

#include "core/evaluate.h"
#include "core/heuristics.h"
#include "core/item_source.h"

namespace packtree::physics {
namespace {

const Size3 kBin{10, 10, 10};  // 1 m container: 10 cm units

struct Case {
  const char* name;
  std::vector<Box3> boxes;
  bool stands;
};

std::vector<Case> HandBuiltCases() {
  return {
      // One box on the floor, one fully on top of it, a third on the floor beside them.
      {"full_support", {{2, 2, 0, 4, 4, 3}, {2, 2, 3, 4, 4, 3}, {6, 2, 0, 2, 2, 2}}, true},
      // A bigger box fully supported by a lower, wider one (its centre far inside).
      {"small_on_large", {{1, 1, 0, 6, 6, 2}, {2, 2, 2, 3, 3, 3}}, true},
      // Two pillars and a slab spanning the gap between them.
      {"bridge", {{1, 2, 0, 2, 4, 3}, {6, 2, 0, 2, 4, 3}, {1, 2, 3, 7, 4, 1}}, true},
      // A bridge carrying a box over the gap (supported only through the slab).
      {"loaded_bridge",
       {{1, 2, 0, 2, 4, 3}, {6, 2, 0, 2, 4, 3}, {1, 2, 3, 7, 4, 1}, {3, 3, 4, 3, 2, 2}},
       true},
      // A plank on a pillar, flush with its left edge: its centre lies 0.5 units (5 cm) past
      // the pillar's right edge.
      {"overhang_past_com", {{2, 3, 0, 2, 4, 3}, {2, 3, 3, 5, 4, 1}}, false},
      // The same with a plank twice as high (a higher centre of mass, the same overhang).
      {"overhang_just_past_com", {{2, 3, 0, 2, 4, 3}, {2, 3, 3, 5, 4, 2}}, false},
      // A two-box tower whose bottom rests on the 1x1 corner of a pillar.
      {"tower_on_corner", {{2, 2, 0, 3, 3, 3}, {4, 4, 3, 3, 3, 3}, {4, 4, 6, 3, 3, 3}}, false},
  };
}

PhysicsOptions Defaults() { return PhysicsOptions(); }

void ExpectVerdict(const Case& c, const PhysicsOptions& o, const std::string& label) {
  StatusOr<EpisodeOutcome> r = SimulateEpisode(kBin, c.boxes, {}, o);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->stands, c.stands) << c.name << " " << label << ": worst displacement "
                                 << r->worst_displacement_m << " m, rotation "
                                 << r->worst_rotation_deg << " deg";
  if (c.stands) {
    EXPECT_LT(r->worst_displacement_m, 0.005) << c.name << " " << label;
    EXPECT_EQ(r->first_moved, -1) << c.name << " " << label;
    for (const BoxOutcome& b : r->boxes) EXPECT_TRUE(b.settled) << c.name << " " << label;
  } else {
    EXPECT_TRUE(r->worst_displacement_m > 0.05 || r->worst_rotation_deg > 20.0)
        << c.name << " " << label;
    EXPECT_GE(r->first_moved, 0) << c.name << " " << label;
    EXPECT_GE(r->moved_during, r->first_moved) << c.name << " " << label;
    EXPECT_EQ(r->blocked_count, 0) << c.name << " " << label;
  }
}

TEST(PhysicsVerifier, HandBuiltVerdicts) {
  for (const Case& c : HandBuiltCases()) ExpectVerdict(c, Defaults(), "defaults");
}

TEST(PhysicsVerifier, FirstMovedIsTheBoxThatFell) {
  // The tower's first box (idx 1) is the one that tips, right at its own release.
  StatusOr<EpisodeOutcome> r = SimulateEpisode(
      kBin, {{2, 2, 0, 3, 3, 3}, {4, 4, 3, 3, 3, 3}, {4, 4, 6, 3, 3, 3}}, {}, Defaults());
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->first_moved, 1);
  EXPECT_EQ(r->moved_during, 1);
  EXPECT_FALSE(r->boxes[0].moved);  // the pillar stays
  EXPECT_TRUE(r->boxes[1].moved);
}

// The verdicts of the hand-built cases must not hinge on the physical constants: friction from
// slippery to grippy cardboard, half and double the time step, no release drop and a 3 cm drop.
TEST(PhysicsVerifier, VerdictsInsensitiveToFrictionAndTimeStep) {
  for (double friction : {0.3, 0.5, 0.8}) {
    for (double dt : {1.0 / 120.0, 1.0 / 240.0, 1.0 / 480.0}) {
      PhysicsOptions o = Defaults();
      o.friction = friction;
      o.time_step_s = dt;
      for (const Case& c : HandBuiltCases())
        ExpectVerdict(c, o, "friction " + std::to_string(friction) + " dt " + std::to_string(dt));
    }
  }
  for (double release : {0.0, 0.03}) {
    PhysicsOptions o = Defaults();
    o.release_height_m = release;
    for (const Case& c : HandBuiltCases())
      ExpectVerdict(c, o, "release " + std::to_string(release));
  }
}

// A real packing: first-fit on pct-s1 sequences (placed with the core world).
std::vector<Box3> PackedEpisode(uint64_t index) {
  StatusOr<Setting> s = NamedSetting("pct-s1");
  PACKTREE_CHECK(s.ok());
  StatusOr<ItemSequence> items = GenerateSequence(*s, 7, index);
  PACKTREE_CHECK(items.ok());
  StatusOr<std::unique_ptr<Policy>> policy = MakeHeuristic("first-fit", *s);
  PACKTREE_CHECK(policy.ok());
  Environment env(*s);
  StatusOr<EpisodeResult> r = RunEpisode(env, **policy, *items, index, true);
  PACKTREE_CHECK(r.ok());
  return r->placements;
}

void ExpectIdentical(const EpisodeOutcome& a, const EpisodeOutcome& b) {
  EXPECT_EQ(a.stands, b.stands);
  EXPECT_EQ(a.first_moved, b.first_moved);
  EXPECT_EQ(a.moved_during, b.moved_during);
  EXPECT_EQ(a.moved_count, b.moved_count);
  EXPECT_EQ(a.steps, b.steps);
  EXPECT_EQ(a.worst_displacement_m, b.worst_displacement_m);
  ASSERT_EQ(a.boxes.size(), b.boxes.size());
  for (size_t i = 0; i < a.boxes.size(); ++i) {
    EXPECT_EQ(a.boxes[i].settled_displacement_m, b.boxes[i].settled_displacement_m) << i;
    EXPECT_EQ(a.boxes[i].final_displacement_m, b.boxes[i].final_displacement_m) << i;
    EXPECT_EQ(a.boxes[i].final_rotation_deg, b.boxes[i].final_rotation_deg) << i;
    EXPECT_EQ(a.boxes[i].settle_steps, b.boxes[i].settle_steps) << i;
    EXPECT_EQ(a.boxes[i].final_pose.cx, b.boxes[i].final_pose.cx) << i;
    EXPECT_EQ(a.boxes[i].final_pose.cz, b.boxes[i].final_pose.cz) << i;
    EXPECT_EQ(a.boxes[i].final_pose.qw, b.boxes[i].final_pose.qw) << i;
  }
}

TEST(PhysicsVerifier, DeterministicAcrossRunsAndOrder) {
  const std::vector<Box3> a = PackedEpisode(0), b = PackedEpisode(1);
  ASSERT_GT(a.size(), 10u);
  StatusOr<EpisodeOutcome> first = SimulateEpisode(kBin, a, {}, Defaults());
  ASSERT_TRUE(first.ok());
  // Another episode in between must not change the next run of the first (fresh world each).
  ASSERT_TRUE(SimulateEpisode(kBin, b, {}, Defaults()).ok());
  StatusOr<EpisodeOutcome> second = SimulateEpisode(kBin, a, {}, Defaults());
  ASSERT_TRUE(second.ok());
  ExpectIdentical(*first, *second);
}

TEST(PhysicsVerifier, DensitiesChangeMassesNotGeometry) {
  // A heavy box on a light one on full support stands whatever the density ratio: the ratio is
  // bounded by min_density (the pct-s3 case that made it necessary: 0.894 on 0.00165, 3x3x3 on
  // a 3x3x1, which slid 16 cm without the bound).
  const std::vector<Box3> boxes = {{2, 2, 0, 4, 4, 3}, {2, 2, 3, 4, 4, 3}};
  StatusOr<EpisodeOutcome> r = SimulateEpisode(kBin, boxes, {0.05f, 1.0f}, Defaults());
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->stands);
  const std::vector<Box3> s3 = {{7, 0, 0, 3, 3, 4}, {7, 0, 4, 3, 3, 1}, {7, 0, 5, 3, 3, 3}};
  r = SimulateEpisode(kBin, s3, {0.5f, 0.00164854527f, 0.894041419f}, Defaults());
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->stands) << r->worst_displacement_m;
}

TEST(PhysicsVerifier, ReleaseIntoAPlaceTakenByAFallenBoxIsBlocked) {
  // The plank falls off its pillar to the right, onto the floor where the last box is planned.
  const std::vector<Box3> boxes = {{1, 3, 0, 2, 4, 3}, {1, 3, 3, 6, 4, 1}, {5, 3, 0, 2, 4, 1}};
  StatusOr<EpisodeOutcome> r = SimulateEpisode(kBin, boxes, {}, Defaults());
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r->stands);
  EXPECT_EQ(r->first_moved, 1);
  EXPECT_EQ(r->blocked_count, 1);
  EXPECT_TRUE(r->boxes[2].blocked);
  EXPECT_TRUE(r->boxes[2].moved);
  EXPECT_FALSE(r->boxes[0].moved);
}

TEST(PhysicsVerifier, OverlappingPlanIsAnError) {
  StatusOr<EpisodeOutcome> r =
      SimulateEpisode(kBin, {{2, 2, 0, 3, 3, 3}, {4, 2, 0, 3, 3, 3}}, {}, Defaults());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("boxes 0 and 1 overlap"), std::string::npos);
}

TEST(PhysicsVerifier, EmptyEpisodeStands) {
  StatusOr<EpisodeOutcome> r = SimulateEpisode(kBin, {}, {}, Defaults());
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->stands);
  EXPECT_EQ(r->steps, 0);
}

TEST(PhysicsVerifier, BadInputsAreErrors) {
  const std::vector<Box3> ok = {{0, 0, 0, 2, 2, 2}};
  EXPECT_EQ(SimulateEpisode(kBin, {{9, 0, 0, 2, 2, 2}}, {}, Defaults()).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(SimulateEpisode(kBin, ok, {1.0f, 1.0f}, Defaults()).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(SimulateEpisode(kBin, ok, {0.0f}, Defaults()).status().code(),
            StatusCode::kInvalidArgument);
  PhysicsOptions o = Defaults();
  o.friction = -1;
  StatusOr<EpisodeOutcome> r = SimulateEpisode(kBin, ok, {}, o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("friction"), std::string::npos);
  o = Defaults();
  o.time_step_s = 0;
  EXPECT_FALSE(ValidateOptions(o).ok());
  o = Defaults();
  o.lateral_clearance_m = 0.5;  // wider than a 10 cm box
  EXPECT_EQ(SimulateEpisode(kBin, ok, {}, o).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace packtree::physics
