// The safety gate: every check runs before anything is sent to the robot. A refusal is an
// InvalidArgument (setting) or FailedPrecondition (plan) Status with a one-line reason naming the
// rule, the motion and the value (docs/deploy_robot.md lists the rules).
#pragma once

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

}  // namespace packtree::deploy::robot
