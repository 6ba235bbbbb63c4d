// Clients of the three UR controller interfaces packtree uses (docs/deploy_robot.md):
// the secondary interface (a program as text), the dashboard server (a line protocol) and RTDE
// (robot state). Every read has a timeout; a lost connection is an IoError Status.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"
#include "deploy/robot/internal/socket.h"
#include "deploy/robot/pose.h"
#include "deploy/robot/rtde.h"

namespace packtree::deploy::robot {

// Where the controller listens and how long to wait.
struct UrEndpoints {
  std::string host = "127.0.0.1";
  int secondary_port = 30002;
  int dashboard_port = 29999;
  int rtde_port = 30004;
  std::chrono::milliseconds connect_timeout{2000};
  std::chrono::milliseconds read_timeout{1000};  // per reply / per RTDE package
  double rtde_frequency = 125;                   // Hz asked for the output recipe
};

// Sends one program (a `def ... end` block) to the secondary interface: connect, send, shut the
// write side, drain what the controller sends for at most 100 ms, close. (The controller runs
// programs from this port in remote control mode only.)
Status SendProgram(const UrEndpoints& endpoints, const std::string& script);

// The dashboard server: one command line, one reply line.
class DashboardClient {
 public:
  // Connects and reads the greeting ("Connected: Universal Robots Dashboard Server").
  Status Connect(const UrEndpoints& endpoints);
  bool connected() const { return link_.socket.is_open(); }
  void Close() { link_.socket.Close(); }
  // Sends `command` and returns the reply line.
  StatusOr<std::string> Command(const std::string& command);
  // Each checks the reply and returns FailedPrecondition with it when the controller refused.
  Status PowerOn();                      // "Powering on"
  Status BrakeRelease();                 // "Brake releasing"
  Status Play();                         // "Starting program"
  Status Stop();                         // "Stopped"
  Status UnlockProtectiveStop();         // "Protective stop releasing"
  StatusOr<std::string> ProgramState();  // "PLAYING name" / "STOPPED name" / "PAUSED name"
  StatusOr<std::string> RobotMode();     // "RUNNING", "IDLE", "POWER_OFF", ...
  StatusOr<std::string> SafetyStatus();  // "NORMAL", "PROTECTIVE_STOP", ...

 private:
  Status Expect(const std::string& command, const std::string& reply_prefix);
  StatusOr<std::string> Value(const std::string& command, const std::string& reply_prefix);
  internal::Link link_;
};

// RTDE runtime_state, safety_status and robot_mode values packtree reads.
inline constexpr int kRuntimeStopped = 1;
inline constexpr int kRuntimePlaying = 2;
inline constexpr int kSafetyNormal = 1;
inline constexpr int kSafetyProtectiveStop = 3;
inline constexpr int kRobotModePowerOff = 3;
inline constexpr int kRobotModeIdle = 5;
inline constexpr int kRobotModeRunning = 7;

// The state packtree subscribes to (kStateOutputs, in this order).
struct RobotState {
  double timestamp = 0;   // s since the controller started
  UrPose actual_tcp;      // actual_TCP_pose
  int runtime_state = 0;  // 1 stopped, 2 playing, ...
  int safety_status = 0;  // 1 normal, 3 protective stop, ...
  int robot_mode = 0;     // 7 running, ...
  int marker = 0;         // output_int_register_0: the last finished program's marker
};
extern const std::vector<std::string> kStateOutputs;

// RTDE: protocol version 2, an output recipe, start, then data packages.
class RtdeClient {
 public:
  // Connects, negotiates version 2, sets up kStateOutputs and starts the stream.
  Status Connect(const UrEndpoints& endpoints);
  bool connected() const { return link_.socket.is_open(); }
  void Close() { link_.socket.Close(); }
  // The next data package (text messages are skipped); IoError when none comes within the read
  // timeout or the connection is lost.
  StatusOr<RobotState> ReadState();
  // The newest state: reads one package, then every package that has already arrived.
  StatusOr<RobotState> ReadLatestState();
  const rtde::Recipe& recipe() const { return recipe_; }

 private:
  StatusOr<rtde::Package> Request(uint8_t type, const std::string& payload);
  StatusOr<rtde::Package> NextPackage();
  StatusOr<RobotState> Decode(const rtde::Package& p) const;
  internal::Link link_;
  rtde::Recipe recipe_;
};

// What RunPickAndPlace needs from a robot: UrRobot (the links above), or another back end
// (ur_rtde, once it is packaged; a test double) behind the same calls.
class RobotLink {
 public:
  virtual ~RobotLink() = default;
  virtual Status Send(const std::string& script) = 0;
  virtual StatusOr<RobotState> ReadState() = 0;        // the next state, within a timeout
  virtual StatusOr<RobotState> ReadLatestState() = 0;  // the newest state
  // Best effort, never fails: the robot ends stopped (program stopped).
  virtual void StopSafely() = 0;
};

// The three links to one controller.
class UrRobot : public RobotLink {
 public:
  explicit UrRobot(UrEndpoints endpoints) : endpoints_(std::move(endpoints)) {}
  // Connects the dashboard and RTDE (the secondary link connects per program).
  Status Connect();
  const UrEndpoints& endpoints() const { return endpoints_; }
  DashboardClient& dashboard() { return dashboard_; }
  RtdeClient& rtde() { return rtde_; }
  Status Send(const std::string& script) override { return SendProgram(endpoints_, script); }
  StatusOr<RobotState> ReadState() override { return rtde_.ReadState(); }
  StatusOr<RobotState> ReadLatestState() override { return rtde_.ReadLatestState(); }
  // "stop" on the dashboard; when that link is lost, on a fresh connection.
  void StopSafely() override;

 private:
  UrEndpoints endpoints_;
  DashboardClient dashboard_;
  RtdeClient rtde_;
};

}  // namespace packtree::deploy::robot
