// A fake UR controller on loopback that speaks the subset of links.h: it records every program
// received on the secondary port, simulates its motion (runtime_state playing, then stopped
// after `motion_duration`, actual_TCP_pose moving to the program's last movej/movel target,
// output_int_register_0 set to the program's marker), answers dashboard commands, streams RTDE
// data packages, and injects faults: protective stop, dropped connection, timeout.
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/status.h"
#include "deploy/robot/links.h"

namespace packtree::deploy::robot {

// What the fake reads from a program: the name of its first `def`, every movej / movel pose
// target in order, and the value of its last `write_output_integer_register(R, N)` (0 if none).
// Also for tests that check every recorded program (e.g. every target inside the workspace).
struct ProgramSummary {
  std::string name;
  std::vector<UrPose> targets;
  int marker = 0;
};
ProgramSummary ParseUrScript(const std::string& text);

struct FakeControllerOptions {
  std::string address = "127.0.0.1";
  int secondary_port = 0;  // 0: an ephemeral port (tests run in parallel)
  int dashboard_port = 0;
  int rtde_port = 0;
  std::chrono::milliseconds motion_duration{20};  // simulated duration of every program
  std::string record_dir;  // when set, program N is also written to record_dir/program_N.script
  bool powered = true;     // start in RUNNING (else POWER_OFF: power on, brake release first)
  UrPose initial_tcp{0.3, 0.0, 0.4, 3.14159265358979, 0, 0};
};

// Applies to the next program received, once. Protective stop and dropped connection strike
// halfway through the simulated motion; a timed-out program never finishes (until "stop").
enum class Fault { kNone, kProtectiveStop, kDropConnection, kTimeout };

class FakeController {
 public:
  static StatusOr<std::unique_ptr<FakeController>> Start(const FakeControllerOptions& options);
  ~FakeController();
  FakeController(const FakeController&) = delete;
  FakeController& operator=(const FakeController&) = delete;

  // Endpoints with the bound ports, for the clients.
  UrEndpoints endpoints() const;
  void InjectFault(Fault fault);
  std::vector<std::string> programs() const;            // every program received, in order
  std::vector<std::string> dashboard_commands() const;  // every command line received
  RobotState state() const;                             // the simulated state now
  int completed_programs() const;
  // Stops the server thread and closes every socket (the destructor calls it).
  void Shutdown();

 private:
  struct Impl;
  explicit FakeController(std::unique_ptr<Impl> impl);
  void Run();
  std::unique_ptr<Impl> impl_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace packtree::deploy::robot
