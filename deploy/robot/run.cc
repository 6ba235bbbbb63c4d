#include "deploy/robot/run.h"

#include "deploy/robot/safety.h"
#include "deploy/robot/urscript.h"

namespace packtree::deploy::robot {
namespace {

using internal::Clock;

RunResult Finish(RunResult r, Outcome outcome, Status status) {
  r.outcome = outcome;
  r.status = std::move(status);
  return r;
}

}  // namespace

const char* ToString(Outcome outcome) {
  switch (outcome) {
    case Outcome::kDone:
      return "done";
    case Outcome::kRefused:
      return "refused";
    case Outcome::kProtectiveStop:
      return "protective stop";
    case Outcome::kAborted:
      return "aborted";
    case Outcome::kLostConnection:
      return "lost connection";
    case Outcome::kTimeout:
      return "timeout";
  }
  return "?";
}

RunResult RunPickAndPlace(RobotLink& robot, const PickPlacePlan& plan, const CellConfig& config,
                          int32_t marker, std::chrono::milliseconds deadline) {
  RunResult r;
  const auto end = Clock::now() + deadline;
  const Status gate = CheckPlan(plan, config);
  if (!gate.ok()) return Finish(std::move(r), Outcome::kRefused, gate);
  if (marker <= 0) return Finish(std::move(r), Outcome::kRefused, InvalidArgument("marker <= 0"));
  r.script = GenerateUrScript(plan, config, marker);

  StatusOr<RobotState> before = robot.ReadLatestState();
  if (!before.ok()) return Finish(std::move(r), Outcome::kLostConnection, before.status());
  r.last_state = *before;
  if (before->safety_status == kSafetyProtectiveStop)
    return Finish(std::move(r), Outcome::kProtectiveStop,
                  FailedPrecondition("robot is in a protective stop: nothing sent"));
  if (before->safety_status != kSafetyNormal || before->robot_mode != kRobotModeRunning)
    return Finish(std::move(r), Outcome::kRefused,
                  FailedPrecondition("robot not ready (robot_mode " +
                                     std::to_string(before->robot_mode) + ", safety_status " +
                                     std::to_string(before->safety_status) + "): nothing sent"));
  if (before->marker == marker)
    return Finish(std::move(r), Outcome::kRefused,
                  InvalidArgument("marker " + std::to_string(marker) +
                                  " is already in the robot's register: use a new one"));

  const Status sent = robot.Send(r.script);
  if (!sent.ok()) {
    robot.StopSafely();
    return Finish(std::move(r), Outcome::kLostConnection, sent);
  }
  bool seen_playing = false;
  while (true) {
    StatusOr<RobotState> s = robot.ReadState();
    if (!s.ok()) {
      robot.StopSafely();
      return Finish(std::move(r), Outcome::kLostConnection, s.status());
    }
    r.last_state = *s;
    if (s->safety_status == kSafetyProtectiveStop) {
      robot.StopSafely();
      return Finish(
          std::move(r), Outcome::kProtectiveStop,
          FailedPrecondition("protective stop during pick-and-place " + std::to_string(marker)));
    }
    if (s->marker == marker && s->runtime_state == kRuntimeStopped)
      return Finish(std::move(r), Outcome::kDone, Status::Ok());
    if (s->runtime_state == kRuntimePlaying) seen_playing = true;
    if (seen_playing && s->runtime_state == kRuntimeStopped) {
      robot.StopSafely();
      return Finish(std::move(r), Outcome::kAborted,
                    FailedPrecondition("pick-and-place " + std::to_string(marker) +
                                       " stopped without its completion marker"));
    }
    if (Clock::now() >= end) {
      robot.StopSafely();
      return Finish(
          std::move(r), Outcome::kTimeout,
          FailedPrecondition("pick-and-place " + std::to_string(marker) + " not finished within " +
                             std::to_string(deadline.count()) + " ms"));
    }
  }
}

}  // namespace packtree::deploy::robot
