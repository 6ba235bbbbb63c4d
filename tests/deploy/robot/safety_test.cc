// The safety gate, rule by rule: each refusal happens, is one line and names its rule; the
// plans just inside each limit pass.
#include "deploy/robot/safety.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "core/setting.h"

namespace packtree::deploy::robot {
namespace {

ContainerFrame Frame() {
  ContainerFrame f;
  f.base_from_container.t = {0.5, -0.1, 0.05};
  return f;
}

const Grasp kGrasp{{0.3, -0.4, 0.06}, 0.3, 0.04};

PickPlacePlan Plan(const CellConfig& c, const GridPlacement& p) {
  StatusOr<PickPlacePlan> plan = PlanPickPlace(c, Frame(), kGrasp, p);
  EXPECT_TRUE(plan.ok()) << plan.status().message();
  return *plan;
}

void ExpectRefused(const Status& s, const std::string& reason) {
  ASSERT_FALSE(s.ok()) << "expected a refusal: " << reason;
  EXPECT_NE(s.message().find(reason), std::string::npos) << s.message();
  EXPECT_EQ(s.message().find('\n'), std::string::npos) << "not one line: " << s.message();
}

TEST(SafetyGateTest, SettingOrientations) {
  const CellConfig c;
  Setting s;
  s.bin = {10, 10, 10};
  for (int count : {1, 2}) {
    s.orientation_count = count;
    EXPECT_TRUE(CheckSetting(s, c).ok()) << count;
  }
  s.orientation_count = 6;
  ExpectRefused(CheckSetting(s, c), "allows 6 orientations");
  ExpectRefused(CheckSetting(s, c), "two-finger");
}

TEST(SafetyGateTest, SettingBinMustFitTheContainer) {
  CellConfig c;
  Setting s;
  s.bin = {10, 10, 10};
  c.grid_unit_mm = 25;
  ExpectRefused(CheckSetting(s, c), "bin side x");
  c.grid_unit_mm = 20;
  c.container_inner_mm = {200, 200, 150};
  ExpectRefused(CheckSetting(s, c), "bin side z");
}

TEST(SafetyGateTest, AcceptsAnOrdinaryPlan) {
  const CellConfig c;
  EXPECT_TRUE(CheckPlan(Plan(c, {{2, 3, 0, 3, 2, 2}, 0}), c).ok());
  EXPECT_TRUE(CheckPlan(Plan(c, {{2, 3, 4, 2, 3, 2}, 1}), c).ok());
}

TEST(SafetyGateTest, Workspace) {
  CellConfig c;
  const PickPlacePlan plan = Plan(c, {{2, 3, 0, 3, 2, 2}, 0});
  c.workspace_max_m[2] = 0.3;  // below the place approach
  ExpectRefused(CheckPlan(plan, c), "'place approach' pose z");
  c = CellConfig{};
  c.workspace_min_m[1] = -0.35;  // the pick at y = -0.4 is outside
  ExpectRefused(CheckPlan(plan, c), "outside the workspace");
  c = CellConfig{};
  c.workspace_max_m[0] = 0.55;  // the container's far half
  ExpectRefused(CheckPlan(Plan(c, {{6, 3, 0, 3, 2, 2}, 0}), c), "pose x");
}

TEST(SafetyGateTest, NotANumberNeverPasses) {
  const CellConfig c;
  Grasp broken = kGrasp;
  broken.top_center_m[0] = std::nan("");  // e.g. a failed measurement
  StatusOr<PickPlacePlan> plan = PlanPickPlace(c, Frame(), broken, {{2, 3, 0, 3, 2, 2}, 0});
  ASSERT_TRUE(plan.ok());
  ExpectRefused(CheckPlan(*plan, c), "'pick approach' pose x = nan");
  PickPlacePlan p = Plan(c, {{2, 3, 0, 3, 2, 2}, 0});
  p.finger_footprint_mm[3] = std::nan("");
  ExpectRefused(CheckPlan(p, c), "wall clearance");
}

TEST(SafetyGateTest, SpeedAndAcceleration) {
  CellConfig c;
  c.joint_motion.speed = c.joint_limit.speed + 0.01;
  ExpectRefused(CheckPlan(Plan(c, {{2, 3, 0, 3, 2, 2}, 0}), c), "movej speed");
  c = CellConfig{};
  c.joint_motion.accel = c.joint_limit.accel * 2;
  ExpectRefused(CheckPlan(Plan(c, {{2, 3, 0, 3, 2, 2}, 0}), c), "movej acceleration");
  c = CellConfig{};
  c.linear_motion.speed = c.linear_limit.speed * 1.5;
  ExpectRefused(CheckPlan(Plan(c, {{2, 3, 0, 3, 2, 2}, 0}), c), "'lift' movel speed");
  c = CellConfig{};
  c.contact_motion.accel = c.linear_limit.accel + 1;
  ExpectRefused(CheckPlan(Plan(c, {{2, 3, 0, 3, 2, 2}, 0}), c), "'grasp' movel acceleration");
  c = CellConfig{};
  c.linear_motion.speed = c.linear_limit.speed;  // at the limit is allowed
  EXPECT_TRUE(CheckPlan(Plan(c, {{2, 3, 0, 3, 2, 2}, 0}), c).ok());
}

TEST(SafetyGateTest, WallClearanceOfTheFingers) {
  const CellConfig c;
  // Fingers close along y at orientation 0: a box against the y = 0 wall leaves them no room.
  ExpectRefused(CheckPlan(Plan(c, {{3, 0, 0, 2, 2, 2}, 0}), c), "on y");
  ExpectRefused(CheckPlan(Plan(c, {{3, 8, 0, 2, 2, 2}, 0}), c), "wall clearance");
  // The same box turned (fingers along x) is fine against the y wall, refused against x.
  EXPECT_TRUE(CheckPlan(Plan(c, {{3, 0, 0, 2, 2, 2}, 1}), c).ok());
  ExpectRefused(CheckPlan(Plan(c, {{0, 3, 0, 2, 2, 2}, 1}), c), "on x");
  // A 20 mm wide box centred 30 mm from the y = 0 wall: its fingers end 30 - 10 - 5 - 8 = 7 mm
  // from the wall, inside a 3 mm clearance and refused by a 7.5 mm one.
  const PickPlacePlan near_wall = Plan(c, {{3, 1, 0, 2, 1, 2}, 0});
  EXPECT_NEAR(near_wall.finger_footprint_mm[1], 7, 1e-9);
  EXPECT_TRUE(CheckPlan(near_wall, c).ok());
  CellConfig strict;
  strict.wall_clearance_mm = 7.5;
  ExpectRefused(CheckPlan(near_wall, strict), "wall clearance 7.5");
  // A container marked on the table (no walls): the wall clearance is not checked.
  CellConfig open = c;
  open.container_walls = false;
  EXPECT_TRUE(CheckPlan(Plan(open, {{3, 0, 0, 2, 2, 2}, 0}), open).ok());
  EXPECT_TRUE(CheckPlan(Plan(open, {{0, 0, 0, 2, 2, 2}, 0}), open).ok());
}

// The fingers against the boxes already placed, for both grips: a neighbour whose top is above
// the fingertips at the release (less the clearance) refuses the grip whose fingers come down
// onto it; the other grip, turned 90 degrees, may pass.
TEST(SafetyGateTest, FingersAgainstPlacedBoxes) {
  CellConfig c;
  c.container_walls = false;
  std::vector<int32_t> tops(100, 0);  // 10 x 10 cells, x-major
  // A 2x2x2 box at (4, 4) at orientation 0: across width the fingers close along y, onto the
  // cells at y = 3 and y = 6 (x 4..5); across length along x, onto x = 3 and x = 6.
  const GridPlacement p{{4, 4, 0, 2, 2, 2}, 0};
  const auto plan = [&](GripAxis axis) {
    StatusOr<PickPlacePlan> r = PlanPickPlace(c, Frame(), kGrasp, p, axis);
    EXPECT_TRUE(r.ok()) << r.status().message();
    return *r;
  };
  const PickPlacePlan width = plan(GripAxis::kAcrossWidth), length = plan(GripAxis::kAcrossLength);
  EXPECT_EQ(width.axis, GripAxis::kAcrossWidth);
  // The fingertips at the release: the box bottom 5 mm up, the grip 10 mm below its 40 mm top.
  EXPECT_NEAR(width.fingertip_release_mm, 35, 1e-9);
  EXPECT_TRUE(CheckFingers(width, c, tops, 10, 10).ok());
  EXPECT_TRUE(CheckFingers(length, c, tops, 10, 10).ok());
  // The footprints: across width spans y, across length spans x.
  EXPECT_LT(width.finger_footprint_mm[1], 80);
  EXPECT_GT(width.finger_footprint_mm[3], 120);
  EXPECT_LT(length.finger_footprint_mm[0], 80);
  EXPECT_GT(length.finger_footprint_mm[2], 120);
  // A 40 mm neighbour at (4, 3): its top (40) is above 35 - 3, so across width is refused...
  tops[4 * 10 + 3] = 2;
  ExpectRefused(CheckFingers(width, c, tops, 10, 10), "come down onto cell (4, 3)");
  EXPECT_TRUE(CheckFingers(length, c, tops, 10, 10).ok());  // ...across length is not
  // ...and a 20 mm one (top 20 <= 32) lets both through.
  tops[4 * 10 + 3] = 1;
  EXPECT_TRUE(CheckFingers(width, c, tops, 10, 10).ok());
  // Off in the config: not checked.
  tops[4 * 10 + 3] = 9;
  c.finger_check = false;
  EXPECT_TRUE(CheckFingers(width, c, tops, 10, 10).ok());
  c.finger_check = true;
  EXPECT_FALSE(CheckFingers(width, c, std::vector<int32_t>(7), 10, 10).ok());
  // Across length turns the tool by 90 degrees at the pick and at the place: same box position.
  EXPECT_NEAR(width.center_mm[0], length.center_mm[0], 1e-12);
  EXPECT_NE(width.motions[2].pose.rz, length.motions[2].pose.rz);
}

TEST(SafetyGateTest, BoxInsideTheContainer) {
  const CellConfig c;
  ExpectRefused(CheckPlan(Plan(c, {{9, 3, 0, 2, 2, 2}, 0}), c), "outside the container");
  ExpectRefused(CheckPlan(Plan(c, {{3, 3, 9, 2, 2, 2}, 0}), c), "on z");
  PickPlacePlan turned = Plan(c, {{3, 3, 0, 2, 2, 2}, 0});
  turned.placement.orientation = 4;
  ExpectRefused(CheckPlan(turned, c), "orientation 4");
}

TEST(SafetyGateTest, GripperOpeningAndApproachAboveTheRim) {
  CellConfig c;
  c.gripper_max_opening_mm = 50;
  ExpectRefused(CheckPlan(Plan(c, {{2, 2, 0, 2, 3, 2}, 0}), c), "wider than the gripper");
  c = CellConfig{};
  PickPlacePlan low = Plan(c, {{2, 3, 0, 3, 2, 2}, 0});
  low.approach_bottom_mm = 150;  // a hand-edited plan sliding the box in below the rim
  ExpectRefused(CheckPlan(low, c), "below the rim");
}

}  // namespace
}  // namespace packtree::deploy::robot
