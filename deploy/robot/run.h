// One pick-and-place on a robot: the safety gate, the program, the wait for its completion
// marker with a deadline, and a safe stop (dashboard "stop") on every failure after sending.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

#include "core/status.h"
#include "deploy/robot/calibration.h"
#include "deploy/robot/links.h"
#include "deploy/robot/planner.h"

namespace packtree::deploy::robot {

enum class Outcome {
  kDone,            // the program ran to its completion marker
  kRefused,         // the safety gate or the robot's state refused it; nothing was sent
  kProtectiveStop,  // the controller reported a protective stop
  kAborted,         // the program stopped without its marker (stopped by someone, or not started)
  kLostConnection,  // a link failed or went silent
  kTimeout,         // not finished by the deadline (the robot was told to stop)
};
const char* ToString(Outcome outcome);

struct RunResult {
  Outcome outcome = Outcome::kDone;
  Status status;  // OK for kDone, else the one-line reason
  std::string script;
  RobotState last_state;  // the last RTDE state read
  bool ok() const { return outcome == Outcome::kDone; }
};

// Gates `plan` (CheckPlan), sends its URScript with `marker` (> 0, different from the robot's
// current marker register), and waits until the program's marker appears with the runtime
// stopped, a protective stop, a lost link, an abort, or `deadline` from now. `robot` must be
// connected. On every failure after sending it calls robot.StopSafely() (UrRobot: "stop" on
// the dashboard, reconnecting once if that link was lost); the robot is left stopped.
RunResult RunPickAndPlace(RobotLink& robot, const PickPlacePlan& plan, const CellConfig& config,
                          int32_t marker, std::chrono::milliseconds deadline);

}  // namespace packtree::deploy::robot
