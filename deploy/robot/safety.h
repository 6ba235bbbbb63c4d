// The safety gate: every check runs before anything is sent to the robot. A refusal is an
// InvalidArgument (setting) or FailedPrecondition (plan) Status with a one-line reason naming the
// rule, the motion and the value (docs/deploy_robot.md lists the rules).
#pragma once

#include <cstdint>
#include <vector>

#include "core/setting.h"
#include "core/status.h"
#include "deploy/robot/calibration.h"
#include "deploy/robot/planner.h"

namespace packtree::deploy::robot {

// The setting this cell can pack: at most 2 orientations (top-down two-finger grasp: yaw 0/90),
// and a bin that fits the container at the config's grid unit.
Status CheckSetting(const Setting& setting, const CellConfig& config);

// One plan: every TCP position inside the workspace bounds; every move's speed and acceleration
// at most the limit of its kind (movej: joint_limit, movel: linear_limit); the placed box inside
// the container; the fingers' footprint at the release at least wall_clearance_mm inside every
// inner wall; the gripped side within the gripper's opening; the box bottom above the rim at the
// place approach.
Status CheckPlan(const PickPlacePlan& plan, const CellConfig& config);

// The fingers against the boxes already in the container (config.finger_check; OK when off):
// refused when a grid cell under the fingers' footprint at the release, outside the placed box's
// own footprint, has its top above the fingertips less wall_clearance_mm. heights_units: the
// container's tops per grid cell, x-major (cells_x * cells_y), before this box.
Status CheckFingers(const PickPlacePlan& plan, const CellConfig& config,
                    const std::vector<int32_t>& heights_units, int cells_x, int cells_y);

}  // namespace packtree::deploy::robot
