#include "deploy/robot/planner.h"

#include <cmath>
#include <numbers>

namespace packtree::deploy::robot {
namespace {

constexpr double kPi = std::numbers::pi;

// `a` wrapped into (-pi, pi].
double WrapAngle(double a) {
  a = std::fmod(a, 2 * kPi);
  if (a <= -kPi) a += 2 * kPi;
  if (a > kPi) a -= 2 * kPi;
  return a;
}

UrPose PoseAt(const Vec3& position, const Mat3& rotation) {
  Transform t;
  t.r = rotation;
  t.t = position;
  return PoseFromTransform(t);
}

Motion Move(Motion::Kind kind, const UrPose& pose, const SpeedAccel& speed, const char* label) {
  return {kind, pose, speed, label};
}

Motion Gripper(Motion::Kind kind, const char* label) { return {kind, {}, {}, label}; }

}  // namespace

const char* ToString(GripAxis axis) {
  return axis == GripAxis::kAcrossWidth ? "across width" : "across length";
}

StatusOr<GridPlacement> PlacementOf(const Size3& item, const Box3& placed) {
  for (int orientation = 0; orientation < 2; ++orientation)
    if (Orient(item, orientation) == placed.size()) return GridPlacement{placed, orientation};
  auto sides = [](const Size3& s) {
    return std::to_string(s.l) + " x " + std::to_string(s.w) + " x " + std::to_string(s.h);
  };
  return InvalidArgument("placed sides " + sides(placed.size()) + " are not the item " +
                         sides(item) + " at yaw 0 or 90 (a top-down grasp keeps the height)");
}

Mat3 ToolDownRotation(const Mat3& frame, double yaw) {
  return MatMul(frame, MatMul(RotationZ(yaw), RotationX(kPi)));
}

StatusOr<PickPlacePlan> PlanPickPlace(const CellConfig& c, const ContainerFrame& frame,
                                      const Grasp& grasp, const GridPlacement& placement,
                                      GripAxis axis) {
  const Box3& b = placement.box;
  if (placement.orientation != 0 && placement.orientation != 1)
    return InvalidArgument("placement orientation " + std::to_string(placement.orientation) +
                           ": a top-down two-finger grasp realises only 0 and 1 (yaw 0/90)");
  if (b.l <= 0 || b.w <= 0 || b.h <= 0) return InvalidArgument("placement has a side <= 0");
  if (!(grasp.box_height_m > 0)) return InvalidArgument("grasp box_height_m must be > 0");
  const double mm = 0.001, u = c.grid_unit_mm;
  const Mat3 base = Transform{}.r;  // the pick side is in the base frame itself
  const Vec3 up{0, 0, 1};
  const double height_mm = grasp.box_height_m / mm;
  const double depth_mm = std::min(c.grasp_depth_mm, height_mm / 2);
  const double hang_mm = height_mm - depth_mm;  // TCP down to the box bottom

  // Pick: a two-finger grasp is symmetric under a half turn, so the yaw is taken in (-90, 90].
  // Across length: tool x along the box's w side, so the fingers (tool y) close across l.
  const double turn = axis == GripAxis::kAcrossLength ? kPi / 2 : 0.0;
  double pick_yaw = WrapAngle(grasp.yaw_rad + turn);
  if (pick_yaw > kPi / 2) pick_yaw -= kPi;
  if (pick_yaw <= -kPi / 2) pick_yaw += kPi;
  const Mat3 pick_rotation = ToolDownRotation(base, pick_yaw);
  const Vec3 grip = Sub(grasp.top_center_m, Scale(up, depth_mm * mm));

  // Place: tool x along the item's l side, so yaw 0 (orientation 0) or 90 degrees in the
  // container; of the two equivalent half turns, the one nearer the pick yaw (less wrist travel).
  const Transform& bc = frame.base_from_container;
  const double frame_yaw = std::atan2(bc.r[1][0], bc.r[0][0]);
  double place_yaw = (placement.orientation == 0 ? 0.0 : kPi / 2) + turn;
  if (std::fabs(WrapAngle(frame_yaw + place_yaw - pick_yaw)) >
      std::fabs(WrapAngle(frame_yaw + place_yaw + kPi - pick_yaw)))
    place_yaw += kPi;
  const Mat3 place_rotation = ToolDownRotation(bc.r, place_yaw);

  PickPlacePlan plan;
  plan.placement = placement;
  const double cx = (b.x + 0.5 * b.l) * u, cy = (b.y + 0.5 * b.w) * u;
  plan.center_mm[0] = cx;
  plan.center_mm[1] = cy;
  const double release_tcp_mm = b.z * u + c.release_height_mm + hang_mm;
  const double rim_mm = c.container_inner_mm[2];
  // Above the release by the offset, and never with the box bottom (approach) or the fingertips
  // (retreat) below the container's rim.
  const double approach_tcp_mm =
      std::max(release_tcp_mm + c.approach_mm, rim_mm + c.approach_mm + hang_mm);
  const double retreat_tcp_mm = std::max(release_tcp_mm + c.retreat_mm, rim_mm + c.retreat_mm);
  plan.approach_bottom_mm = approach_tcp_mm - hang_mm;
  auto place_pose = [&](double tcp_z_mm) {
    return PoseAt(Apply(bc, {cx * mm, cy * mm, tcp_z_mm * mm}), place_rotation);
  };

  // The fingers close along the tool's y axis: the container's y at orientation 0, its x at 1,
  // the other way round across length.
  const bool fingers_along_x = (placement.orientation == 1) != (axis == GripAxis::kAcrossLength);
  plan.axis = axis;
  plan.fingertip_release_mm = release_tcp_mm;
  const double gripped_mm = (fingers_along_x ? b.l : b.w) * u;
  plan.grip_width_mm = gripped_mm;
  const double half_closing = gripped_mm / 2 + c.release_gap_mm + c.finger_thickness_mm;
  const double half_across = c.finger_width_mm / 2;
  const double hx = fingers_along_x ? half_closing : half_across;
  const double hy = fingers_along_x ? half_across : half_closing;
  plan.finger_footprint_mm[0] = cx - hx;
  plan.finger_footprint_mm[1] = cy - hy;
  plan.finger_footprint_mm[2] = cx + hx;
  plan.finger_footprint_mm[3] = cy + hy;

  using K = Motion::Kind;
  auto& m = plan.motions;
  m.push_back(Move(
      K::kMoveJ, PoseAt(Add(grip, Scale(up, (depth_mm + c.pick_approach_mm) * mm)), pick_rotation),
      c.joint_motion, "pick approach"));
  m.push_back(Gripper(K::kGripperOpen, "open before the grasp"));
  m.push_back(Move(K::kMoveL, PoseAt(grip, pick_rotation), c.contact_motion, "grasp"));
  m.push_back(Gripper(K::kGripperClose, "grip"));
  m.push_back(Move(K::kMoveL, PoseAt(Add(grip, Scale(up, c.pick_retreat_mm * mm)), pick_rotation),
                   c.linear_motion, "lift"));
  m.push_back(Move(K::kMoveJ, place_pose(approach_tcp_mm), c.joint_motion, "place approach"));
  m.push_back(Move(K::kMoveL, place_pose(release_tcp_mm), c.contact_motion, "release"));
  m.push_back(Gripper(K::kGripperOpen, "let go"));
  m.push_back(Move(K::kMoveL, place_pose(retreat_tcp_mm), c.linear_motion, "retreat"));
  return plan;
}

}  // namespace packtree::deploy::robot
