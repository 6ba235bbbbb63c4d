// URScript for one pick-and-place: a `def ... end` program that sets the TCP, runs the plan's
// motions (movej / movel with a= and v= from the plan), the gripper snippets of the config,
// and ends with the completion marker: output integer register `kMarkerRegister` := the
// program's marker (read back over RTDE as output_int_register_0) and a textmsg.
#pragma once

#include <cstdint>
#include <string>

#include "deploy/robot/calibration.h"
#include "deploy/robot/planner.h"

namespace packtree::deploy::robot {

inline constexpr int kMarkerRegister = 0;

// The program's name is packtree_pick_place_<marker>; `marker` > 0 identifies this run.
std::string GenerateUrScript(const PickPlacePlan& plan, const CellConfig& config, int32_t marker);

}  // namespace packtree::deploy::robot
