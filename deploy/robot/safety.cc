#include "deploy/robot/safety.h"

#include <cstdio>
#include <string>

namespace packtree::deploy::robot {
namespace {

Status Refuse(const char* format, auto... args) {
  char buf[320];
  std::snprintf(buf, sizeof(buf), format, args...);
  return FailedPrecondition(std::string("safety gate: ") + buf);
}

}  // namespace

Status CheckSetting(const Setting& setting, const CellConfig& config) {
  if (setting.orientation_count > 2)
    return InvalidArgument("safety gate: setting '" + setting.name + "' allows " +
                           std::to_string(setting.orientation_count) +
                           " orientations; this cell's top-down two-finger grasp realises only "
                           "2 (yaw 0/90, height kept): use orientations=2");
  const int32_t sides[3] = {setting.bin.l, setting.bin.w, setting.bin.h};
  const char* axes = "xyz";
  for (int i = 0; i < 3; ++i) {
    const double mm = sides[i] * config.grid_unit_mm;
    if (mm > config.container_inner_mm[i] + 1e-9)
      return InvalidArgument("safety gate: setting '" + setting.name + "' bin side " +
                             std::string(1, axes[i]) + " is " + std::to_string(mm) +
                             " mm at grid_unit_mm " + std::to_string(config.grid_unit_mm) +
                             ", larger than the container's " +
                             std::to_string(config.container_inner_mm[i]) + " mm");
  }
  return Status::Ok();
}

Status CheckPlan(const PickPlacePlan& plan, const CellConfig& c) {
  const auto& box = plan.placement.box;
  if (plan.placement.orientation != 0 && plan.placement.orientation != 1)
    return Refuse("orientation %d is not realisable by a top-down grasp (only 0 and 1)",
                  plan.placement.orientation);
  const double u = c.grid_unit_mm;
  const double lo[3] = {box.x * u, box.y * u, box.z * u};
  const double hi[3] = {box.x2() * u, box.y2() * u, box.z2() * u};
  for (int i = 0; i < 3; ++i)
    if (lo[i] < 0 || hi[i] > c.container_inner_mm[i] + 1e-9)
      return Refuse("the placed box spans %.1f..%.1f mm on %c, outside the container (0..%.1f)",
                    lo[i], hi[i], "xyz"[i], c.container_inner_mm[i]);
  for (const Motion& m : plan.motions) {
    if (m.kind != Motion::Kind::kMoveJ && m.kind != Motion::Kind::kMoveL) continue;
    const Vec3 p = m.pose.position();
    for (int i = 0; i < 3; ++i)
      if (!(p[i] >= c.workspace_min_m[i] && p[i] <= c.workspace_max_m[i]))  // NaN fails too
        return Refuse("'%s' pose %c = %.4f m is outside the workspace [%.4f, %.4f]",
                      m.label.c_str(), "xyz"[i], p[i], c.workspace_min_m[i], c.workspace_max_m[i]);
    const bool joint = m.kind == Motion::Kind::kMoveJ;
    const SpeedAccel& limit = joint ? c.joint_limit : c.linear_limit;
    const char* name = joint ? "movej" : "movel";
    if (!(m.speed.speed > 0 && m.speed.speed <= limit.speed))
      return Refuse("'%s' %s speed %.4f is outside (0, %.4f]", m.label.c_str(), name, m.speed.speed,
                    limit.speed);
    if (!(m.speed.accel > 0 && m.speed.accel <= limit.accel))
      return Refuse("'%s' %s acceleration %.4f is outside (0, %.4f]", m.label.c_str(), name,
                    m.speed.accel, limit.accel);
  }
  const double* f = plan.finger_footprint_mm;
  const double k = c.wall_clearance_mm;
  const double room[2] = {c.container_inner_mm[0], c.container_inner_mm[1]};
  for (int i = 0; i < 2 && c.container_walls; ++i)
    if (!(f[i] >= k && f[i + 2] <= room[i] - k))
      return Refuse(
          "at the release the fingers span %.1f..%.1f mm on %c, closer than the wall clearance "
          "%.1f mm to a wall (inner 0..%.1f)",
          f[i], f[i + 2], "xy"[i], k, room[i]);
  if (!(plan.grip_width_mm <= c.gripper_max_opening_mm))
    return Refuse("the gripped side is %.1f mm, wider than the gripper's opening %.1f mm",
                  plan.grip_width_mm, c.gripper_max_opening_mm);
  if (!(plan.approach_bottom_mm >= c.container_inner_mm[2]))
    return Refuse("at the place approach the box bottom is %.1f mm, below the rim (%.1f mm)",
                  plan.approach_bottom_mm, c.container_inner_mm[2]);
  return Status::Ok();
}

Status CheckFingers(const PickPlacePlan& plan, const CellConfig& c,
                    const std::vector<int32_t>& heights_units, int cells_x, int cells_y) {
  if (!c.finger_check) return Status::Ok();
  if (heights_units.size() != static_cast<size_t>(cells_x) * cells_y)
    return InvalidArgument("finger check: the height map does not have cells_x * cells_y cells");
  const double u = c.grid_unit_mm, *f = plan.finger_footprint_mm;
  const Box3& b = plan.placement.box;
  const double limit = plan.fingertip_release_mm - c.wall_clearance_mm;
  for (int x = 0; x < cells_x; ++x)
    for (int y = 0; y < cells_y; ++y) {
      if (x >= b.x && x < b.x + b.l && y >= b.y && y < b.y + b.w) continue;  // under the box
      if (!(x * u < f[2] && (x + 1) * u > f[0] && y * u < f[3] && (y + 1) * u > f[1])) continue;
      const double top = heights_units[static_cast<size_t>(x) * cells_y + y] * u;
      if (top > limit)
        return Refuse(
            "gripping %s, at the release the fingers (%.1f..%.1f x %.1f..%.1f mm) come down onto "
            "cell (%d, %d), whose top at %.1f mm is above the fingertips (%.1f mm) less the "
            "clearance %.1f mm",
            ToString(plan.axis), f[0], f[2], f[1], f[3], x, y, top, plan.fingertip_release_mm,
            c.wall_clearance_mm);
    }
  return Status::Ok();
}

}  // namespace packtree::deploy::robot
