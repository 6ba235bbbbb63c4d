// Placement -> tool poses: the release, approach and retreat poses for both yaws, a yawed
// container frame, the half-turn choice (least wrist travel), the pick-side poses and the
// fingers' footprint at corners and walls. Tolerance 1e-9 m / 1e-9 rad (double arithmetic).
#include "deploy/robot/planner.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace packtree::deploy::robot {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTol = 1e-9;

ContainerFrame FrameAt(const Vec3& origin, double yaw) {
  ContainerFrame f;
  f.base_from_container.r = RotationZ(yaw);
  f.base_from_container.t = origin;
  return f;
}

const Grasp kGrasp{{0.3, -0.3, 0.05}, 0.2, 0.06};

const Motion& Find(const PickPlacePlan& plan, const std::string& label) {
  for (const Motion& m : plan.motions)
    if (m.label == label) return m;
  ADD_FAILURE() << "no motion " << label;
  return plan.motions.front();
}

Vec3 Column(const Mat3& r, int k) { return {r[0][k], r[1][k], r[2][k]}; }
Mat3 RotationOf(const UrPose& p) { return RotationFromVector(p.rotation_vector()); }

void ExpectNear(const Vec3& a, const Vec3& b) {
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(a[i], b[i], kTol) << "axis " << i;
}

TEST(PlannerTest, ReleasePoseYawZero) {
  const CellConfig c;
  StatusOr<PickPlacePlan> plan =
      PlanPickPlace(c, FrameAt({0.5, 0, 0.1}, 0), kGrasp, {{0, 0, 0, 2, 3, 3}, 0});
  ASSERT_TRUE(plan.ok()) << plan.status().message();
  // Centre (20, 30) mm; TCP = landing 0 + release 5 + (60 - 10) mm hanging below the TCP.
  const Motion& release = Find(*plan, "release");
  ExpectNear(release.pose.position(), {0.52, 0.03, 0.155});
  const Vec3 rv = release.pose.rotation_vector();
  ExpectNear(rv, {kPi, 0, 0});  // tool down, tool x along container x
  EXPECT_EQ(release.kind, Motion::Kind::kMoveL);
  EXPECT_EQ(release.speed.speed, c.contact_motion.speed);
  // Approach: box bottom `approach_mm` above the rim (200 mm): TCP at 200 + 80 + 50 mm.
  ExpectNear(Find(*plan, "place approach").pose.position(), {0.52, 0.03, 0.1 + 0.33});
  ExpectNear(Find(*plan, "retreat").pose.position(), {0.52, 0.03, 0.1 + 0.28});
  EXPECT_NEAR(plan->approach_bottom_mm, 280, kTol);
  // Fingers close along the container's y at yaw 0, on the 60 mm side: 30 + 5 + 8 = 43 mm each
  // side of the centre (so this placement against the y = 0 wall is for the gate to refuse).
  EXPECT_NEAR(plan->finger_footprint_mm[0], 10, kTol);
  EXPECT_NEAR(plan->finger_footprint_mm[1], -13, kTol);
  EXPECT_NEAR(plan->finger_footprint_mm[2], 30, kTol);
  EXPECT_NEAR(plan->finger_footprint_mm[3], 73, kTol);
  EXPECT_NEAR(plan->grip_width_mm, 60, kTol);
}

TEST(PlannerTest, ReleasePoseYawNinety) {
  const CellConfig c;
  StatusOr<PickPlacePlan> plan =
      PlanPickPlace(c, FrameAt({0.5, 0, 0.1}, 0), kGrasp, {{4, 5, 2, 3, 2, 3}, 1});
  ASSERT_TRUE(plan.ok()) << plan.status().message();
  const Motion& release = Find(*plan, "release");
  ExpectNear(release.pose.position(), {0.5 + 0.11, 0.12, 0.1 + 0.04 + 0.055});
  const Mat3 r = RotationOf(release.pose);
  ExpectNear(Column(r, 2), {0, 0, -1});
  EXPECT_NEAR(std::fabs(Column(r, 0)[1]), 1, kTol);  // tool x along container y
  // Fingers close along the container's x at yaw 90; the gripped side is the placed l.
  EXPECT_NEAR(plan->finger_footprint_mm[0], 110 - 43, kTol);
  EXPECT_NEAR(plan->finger_footprint_mm[2], 110 + 43, kTol);
  EXPECT_NEAR(plan->finger_footprint_mm[1], 120 - 10, kTol);
  EXPECT_NEAR(plan->grip_width_mm, 60, kTol);
  // Inside the container the rim sets the approach: the same height on the floor and on a stack.
  StatusOr<PickPlacePlan> high =
      PlanPickPlace(c, FrameAt({0.5, 0, 0.1}, 0), kGrasp, {{4, 5, 6, 3, 2, 3}, 1});
  ASSERT_TRUE(high.ok());
  EXPECT_NEAR(Find(*high, "place approach").pose.z, Find(*plan, "place approach").pose.z, kTol);
  EXPECT_NEAR(Find(*high, "release").pose.z - Find(*plan, "release").pose.z, 0.08, kTol);
}

TEST(PlannerTest, YawedFrameAndLeastWristTravel) {
  const CellConfig c;
  for (double frame_yaw : {-2.5, -0.7, 0.0, 0.4, 1.9, 3.0}) {
    const ContainerFrame f = FrameAt({0.4, 0.2, 0.0}, frame_yaw);
    for (double pick_yaw : {-3.0, -1.5, -0.2, 0.0, 0.9, 1.6, 2.8}) {
      for (int o : {0, 1}) {
        Grasp g = kGrasp;
        g.yaw_rad = pick_yaw;
        StatusOr<PickPlacePlan> plan = PlanPickPlace(c, f, g, {{3, 3, 0, 2, 2, 2}, o});
        ASSERT_TRUE(plan.ok());
        const Mat3 place = RotationOf(Find(*plan, "release").pose);
        const Mat3 pick = RotationOf(Find(*plan, "grasp").pose);
        ExpectNear(Column(place, 2), {0, 0, -1});
        ExpectNear(Column(pick, 2), {0, 0, -1});
        const Vec3 axis = Column(f.base_from_container.r, o == 0 ? 0 : 1);
        EXPECT_NEAR(std::fabs(Dot(Column(place, 0), axis)), 1, kTol);
        // The box turns by at most a quarter turn between pick and place.
        EXPECT_LE(RotationDistance(pick, place), kPi / 2 + kTol)
            << frame_yaw << " " << pick_yaw << " " << o;
        // Footprint centre (80, 80) mm in the yawed frame.
        ExpectNear(Find(*plan, "release").pose.position(),
                   Apply(f.base_from_container, {0.08, 0.08, 0.005 + 0.05}));
      }
    }
  }
}

TEST(PlannerTest, PickSidePoses) {
  const CellConfig c;
  StatusOr<PickPlacePlan> plan =
      PlanPickPlace(c, FrameAt({0.5, 0, 0.1}, 0), kGrasp, {{0, 0, 0, 2, 3, 3}, 0});
  ASSERT_TRUE(plan.ok());
  ExpectNear(Find(*plan, "grasp").pose.position(), {0.3, -0.3, 0.04});
  ExpectNear(Find(*plan, "pick approach").pose.position(), {0.3, -0.3, 0.13});
  ExpectNear(Find(*plan, "lift").pose.position(), {0.3, -0.3, 0.16});
  EXPECT_NEAR(RotationDistance(RotationOf(Find(*plan, "grasp").pose),
                               MatMul(RotationZ(0.2), RotationX(kPi))),
              0, kTol);
  // A flat box: the TCP grips at most half its height below the top.
  Grasp flat = kGrasp;
  flat.box_height_m = 0.012;
  plan = PlanPickPlace(c, FrameAt({0.5, 0, 0.1}, 0), flat, {{0, 0, 0, 2, 3, 1}, 0});
  ASSERT_TRUE(plan.ok());
  ExpectNear(Find(*plan, "grasp").pose.position(), {0.3, -0.3, 0.044});
  // Motion order: approach, open, grasp, close, lift, place approach, release, open, retreat.
  using K = Motion::Kind;
  const K order[] = {K::kMoveJ, K::kGripperOpen, K::kMoveL,       K::kGripperClose, K::kMoveL,
                     K::kMoveJ, K::kMoveL,       K::kGripperOpen, K::kMoveL};
  ASSERT_EQ(plan->motions.size(), std::size(order));
  for (size_t i = 0; i < std::size(order); ++i) EXPECT_EQ(plan->motions[i].kind, order[i]) << i;
}

TEST(PlannerTest, CornerAndWallFootprints) {
  const CellConfig c;
  const ContainerFrame f = FrameAt({0.5, 0, 0.1}, 0);
  // Far corner, 2 x 2 box: centre (180, 180), fingers along y reach 180 + 20 + 13 = 213 mm.
  StatusOr<PickPlacePlan> plan = PlanPickPlace(c, f, kGrasp, {{8, 8, 0, 2, 2, 2}, 0});
  ASSERT_TRUE(plan.ok());
  EXPECT_NEAR(plan->finger_footprint_mm[3], 213, kTol);
  EXPECT_NEAR(plan->finger_footprint_mm[2], 190, kTol);  // across: finger width 20 mm
  // Against the x = 0 wall at yaw 0 the fingers (along y) stay off that wall.
  plan = PlanPickPlace(c, f, kGrasp, {{0, 3, 0, 2, 4, 2}, 0});
  ASSERT_TRUE(plan.ok());
  EXPECT_NEAR(plan->finger_footprint_mm[0], 10, kTol);
  EXPECT_NEAR(plan->finger_footprint_mm[1], 100 - 53, kTol);
}

TEST(PlannerTest, RefusesOrientationsATopDownGraspCannotDo) {
  StatusOr<PickPlacePlan> plan =
      PlanPickPlace(CellConfig{}, FrameAt({0.5, 0, 0.1}, 0), kGrasp, {{0, 0, 0, 2, 3, 3}, 2});
  ASSERT_FALSE(plan.ok());
  EXPECT_NE(plan.status().message().find("only 0 and 1"), std::string::npos);
  EXPECT_FALSE(
      PlanPickPlace(CellConfig{}, FrameAt({0, 0, 0}, 0), kGrasp, {{0, 0, 0, 0, 3, 3}, 0}).ok());
}

TEST(PlannerTest, PlacementOfAnItem) {
  StatusOr<GridPlacement> p = PlacementOf({3, 2, 4}, {1, 2, 0, 3, 2, 4});
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->orientation, 0);
  EXPECT_EQ(p->box, (Box3{1, 2, 0, 3, 2, 4}));
  p = PlacementOf({3, 2, 4}, {1, 2, 0, 2, 3, 4});
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->orientation, 1);
  EXPECT_EQ(PlacementOf({2, 2, 4}, {0, 0, 0, 2, 2, 4})->orientation, 0);
  p = PlacementOf({3, 2, 4}, {0, 0, 0, 3, 4, 2});  // height turned sideways
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().message().find("3 x 4 x 2"), std::string::npos) << p.status().message();
}

}  // namespace
}  // namespace packtree::deploy::robot
