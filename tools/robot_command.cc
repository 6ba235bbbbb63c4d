// `packtree fake-robot` (the fake UR controller on loopback) and `packtree calibrate` (the
// container frame from three taught points; a cell config template). docs/deploy_robot.md.
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <memory>
#include <numbers>
#include <thread>

#include "deploy/robot/calibration.h"
#include "deploy/robot/fake_controller.h"
#include "tools/cli_common.h"
#include "tools/commands.h"

namespace packtree::cli {
namespace {

namespace robot = packtree::deploy::robot;

std::atomic<bool> g_interrupted{false};
void OnSignal(int) { g_interrupted = true; }

// The command listens on the UR ports by default (a cell on this machine finds it as a robot);
// 0 picks an ephemeral port.
robot::FakeControllerOptions UrPorts() {
  robot::FakeControllerOptions o;
  o.secondary_port = 30002;
  o.dashboard_port = 29999;
  o.rtde_port = 30004;
  return o;
}

struct FakeRobotOptions {
  robot::FakeControllerOptions fake = UrPorts();
  int64_t motion_ms = 2000;
  double seconds = 0;  // 0: until interrupted
  std::string fault = "none";
  bool power_off = false;
};

StatusOr<robot::Fault> ParseFault(const std::string& name) {
  if (name == "none") return robot::Fault::kNone;
  if (name == "protective-stop") return robot::Fault::kProtectiveStop;
  if (name == "drop") return robot::Fault::kDropConnection;
  if (name == "timeout") return robot::Fault::kTimeout;
  return InvalidArgument("--fault: '" + name + "' is not none, protective-stop, drop or timeout");
}

int RunFakeRobot(FakeRobotOptions o) {
  StatusOr<robot::Fault> fault = ParseFault(o.fault);
  if (!fault.ok()) return Fail(fault.status());
  o.fake.motion_duration = std::chrono::milliseconds(o.motion_ms);
  o.fake.powered = !o.power_off;
  StatusOr<std::unique_ptr<robot::FakeController>> fake = robot::FakeController::Start(o.fake);
  if (!fake.ok()) return Fail(fake.status());
  (*fake)->InjectFault(*fault);
  const robot::UrEndpoints e = (*fake)->endpoints();
  std::printf("fake-robot on %s: secondary %d, dashboard %d, rtde %d (Ctrl-C stops)\n",
              e.host.c_str(), e.secondary_port, e.dashboard_port, e.rtde_port);
  std::fflush(stdout);
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(o.seconds);
  while (!g_interrupted && (o.seconds <= 0 || std::chrono::steady_clock::now() < end))
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const size_t programs = (*fake)->programs().size();
  const int completed = (*fake)->completed_programs();
  (*fake)->Shutdown();
  std::printf("fake-robot: %zu programs received, %d completed\n", programs, completed);
  return 0;
}

int RunCalibrateContainer(const std::string& points_path, const std::string& out,
                          double min_separation_mm) {
  StatusOr<robot::TaughtPoints> points = robot::ReadTaughtPoints(points_path);
  if (!points.ok()) return Fail(points.status());
  StatusOr<robot::ContainerFrame> frame =
      robot::ContainerFrameFromPoints(*points, min_separation_mm / 1000);
  if (!frame.ok())
    return Fail(Status(frame.status().code(), points_path + ": " + frame.status().message()));
  const Status written = robot::WriteContainerFrame(out, *frame);
  if (!written.ok()) return Fail(written);
  const robot::Transform& t = frame->base_from_container;
  const double deg = 180 / std::numbers::pi;
  std::printf("container frame written to %s\n", out.c_str());
  std::printf("  origin (base, m): %.4f %.4f %.4f\n", t.t[0], t.t[1], t.t[2]);
  std::printf("  yaw of +x about base z: %.3f deg; floor tilt from base xy: %.3f deg\n",
              std::atan2(t.r[1][0], t.r[0][0]) * deg, std::acos(std::min(1.0, t.r[2][2])) * deg);
  return 0;
}

int RunCalibrateCell(const std::string& out, const std::string& check) {
  if (!check.empty()) {
    StatusOr<robot::CellConfig> c = robot::ReadCellConfig(check);
    if (!c.ok()) return Fail(c.status());
    std::printf("%s: valid cell config\n", check.c_str());
    return 0;
  }
  if (out.empty()) return Fail(InvalidArgument("calibrate cell: give --out or --check"));
  const Status written = robot::WriteCellConfig(out, robot::CellConfig{});
  if (!written.ok()) return Fail(written);
  std::printf("cell config template (the defaults) written to %s: edit it for your cell\n",
              out.c_str());
  return 0;
}

}  // namespace

void AddRobotCommands(CLI::App& app, std::function<int()>& run) {
  auto o = std::make_shared<FakeRobotOptions>();
  auto* fake = app.add_subcommand("fake-robot", "Run the fake UR controller on loopback");
  fake->add_option("--address", o->fake.address, "IPv4 address to listen on")
      ->capture_default_str();
  fake->add_option("--secondary-port", o->fake.secondary_port, "0: ephemeral")
      ->capture_default_str();
  fake->add_option("--dashboard-port", o->fake.dashboard_port, "0: ephemeral")
      ->capture_default_str();
  fake->add_option("--rtde-port", o->fake.rtde_port, "0: ephemeral")->capture_default_str();
  fake->add_option("--motion-ms", o->motion_ms, "simulated duration of every program")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  fake->add_option("--record", o->fake.record_dir, "write every program to DIR/program_N.script")
      ->check(CLI::ExistingDirectory);
  fake->add_option("--fault", o->fault,
                   "fault for the first program: none, protective-stop, drop, timeout")
      ->capture_default_str();
  fake->add_flag("--power-off", o->power_off, "start powered off (power on, brake release first)");
  fake->add_option("--seconds", o->seconds, "stop after this long (0: at Ctrl-C)")
      ->capture_default_str();
  fake->callback([&run, o] { run = [o] { return RunFakeRobot(*o); }; });

  auto* calibrate = app.add_subcommand("calibrate", "Write the robot cell's calibration files");
  calibrate->require_subcommand(1);
  auto paths = std::make_shared<std::array<std::string, 3>>();  // points, out, check
  auto separation = std::make_shared<double>(20);
  auto* container = calibrate->add_subcommand(
      "container", "The container frame from three points taught with the tool");
  container->add_option("--points", (*paths)[0], "JSON: origin, x_point, y_point (base, metres)")
      ->required()
      ->check(CLI::ExistingFile);
  container->add_option("--out", (*paths)[1], "container frame JSON to write")->required();
  container
      ->add_option("--min-separation-mm", *separation,
                   "refuse points closer than this to the origin or the x line")
      ->capture_default_str();
  container->callback([&run, paths, separation] {
    run = [paths, separation] {
      return RunCalibrateContainer((*paths)[0], (*paths)[1], *separation);
    };
  });
  auto* cell = calibrate->add_subcommand("cell", "Write a cell config template, or check one");
  cell->add_option("--out", (*paths)[1], "write the default cell config here");
  cell->add_option("--check", (*paths)[2], "validate this cell config")->check(CLI::ExistingFile);
  cell->callback(
      [&run, paths] { run = [paths] { return RunCalibrateCell((*paths)[1], (*paths)[2]); }; });
}

}  // namespace packtree::cli
