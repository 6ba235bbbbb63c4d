// The UR links against the fake controller on loopback (ephemeral ports): dashboard commands,
// the RTDE handshake and stream, programs on the secondary port, RunPickAndPlace end to end,
// and every injected fault turning into its Outcome within its deadline, the robot left
// stopped. Simulated motions last 20 ms; the bounds on elapsed time only prove "no hang"
// (deadline plus one read timeout plus a second of slack), they measure no speed.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "deploy/robot/fake_controller.h"
#include "deploy/robot/run.h"
#include "deploy/robot/safety.h"
#include "deploy/robot/urscript.h"

namespace packtree::deploy::robot {
namespace {

using std::chrono::milliseconds;
using Clock = std::chrono::steady_clock;

constexpr milliseconds kReadTimeout{400};
constexpr milliseconds kDeadline{2000};

std::unique_ptr<FakeController> StartFake(FakeControllerOptions options = {}) {
  StatusOr<std::unique_ptr<FakeController>> fake = FakeController::Start(options);
  EXPECT_TRUE(fake.ok()) << fake.status().message();
  return std::move(*fake);
}

UrEndpoints Endpoints(const FakeController& fake) {
  UrEndpoints e = fake.endpoints();
  e.read_timeout = kReadTimeout;
  e.connect_timeout = kReadTimeout;
  e.rtde_frequency = 500;
  return e;
}

PickPlacePlan Plan(const CellConfig& c, const GridPlacement& p) {
  ContainerFrame frame;
  frame.base_from_container.t = {0.45, -0.1, 0.02};
  StatusOr<PickPlacePlan> plan = PlanPickPlace(c, frame, {{0.25, -0.4, 0.07}, 0.1, 0.05}, p);
  EXPECT_TRUE(plan.ok());
  return *plan;
}

bool Received(const FakeController& fake, const std::string& command) {
  const auto commands = fake.dashboard_commands();
  return std::find(commands.begin(), commands.end(), command) != commands.end();
}

double Elapsed(Clock::time_point since) {
  return std::chrono::duration<double, std::milli>(Clock::now() - since).count();
}

const double kNoHangMs = kDeadline.count() + kReadTimeout.count() + 1000.0;

TEST(DashboardTest, CommandsAndReplies) {
  FakeControllerOptions options;
  options.powered = false;
  auto fake = StartFake(options);
  DashboardClient d;
  ASSERT_TRUE(d.Connect(Endpoints(*fake)).ok());
  EXPECT_EQ(*d.RobotMode(), "POWER_OFF");
  EXPECT_FALSE(d.BrakeRelease().ok());  // refused while powered off, with the reply
  EXPECT_TRUE(d.PowerOn().ok());
  EXPECT_EQ(*d.RobotMode(), "IDLE");
  EXPECT_TRUE(d.BrakeRelease().ok());
  EXPECT_EQ(*d.RobotMode(), "RUNNING");
  EXPECT_EQ(*d.SafetyStatus(), "NORMAL");
  EXPECT_EQ(*d.ProgramState(), "STOPPED <unnamed>");
  const Status play = d.Play();  // nothing to play yet
  ASSERT_FALSE(play.ok());
  EXPECT_NE(play.message().find("Failed to execute: play"), std::string::npos);
  EXPECT_TRUE(d.Stop().ok());
  EXPECT_EQ(*d.Command("hello"), "could not understand: 'hello'");
  EXPECT_EQ(fake->dashboard_commands().size(), 11u);
}

TEST(RtdeClientTest, HandshakeAndStream) {
  auto fake = StartFake();
  RtdeClient rtde;
  ASSERT_TRUE(rtde.Connect(Endpoints(*fake)).ok());
  EXPECT_EQ(rtde.recipe().names, kStateOutputs);
  StatusOr<RobotState> a = rtde.ReadState();
  ASSERT_TRUE(a.ok()) << a.status().message();
  EXPECT_EQ(a->runtime_state, kRuntimeStopped);
  EXPECT_EQ(a->safety_status, kSafetyNormal);
  EXPECT_EQ(a->robot_mode, 7);
  EXPECT_EQ(a->actual_tcp.z, FakeControllerOptions{}.initial_tcp.z);
  StatusOr<RobotState> b = rtde.ReadState();
  ASSERT_TRUE(b.ok());
  EXPECT_GT(b->timestamp, a->timestamp);
}

TEST(LinksTest, ReadsTimeOutAndLostLinksAreErrors) {
  // A listener that never answers: the RTDE handshake and the dashboard greeting time out.
  int port = 0;
  StatusOr<internal::Socket> silent = internal::ListenTcp("127.0.0.1", 0, &port);
  ASSERT_TRUE(silent.ok());
  UrEndpoints e;
  e.rtde_port = e.dashboard_port = port;
  e.read_timeout = milliseconds(100);
  const auto start = Clock::now();
  RtdeClient rtde;
  const Status r = rtde.Connect(e);
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.message().find("timed out"), std::string::npos) << r.message();
  DashboardClient d;
  EXPECT_FALSE(d.Connect(e).ok());
  EXPECT_LT(Elapsed(start), 1000.0 + 2 * 100);
  // A controller that goes away: the next read is an error, not a hang.
  auto fake = StartFake();
  UrRobot robot(Endpoints(*fake));
  ASSERT_TRUE(robot.Connect().ok());
  fake->Shutdown();
  const auto lost = Clock::now();
  StatusOr<RobotState> s = robot.rtde().ReadState();
  while (s.ok()) s = robot.rtde().ReadState();  // packages already buffered
  EXPECT_EQ(s.status().code(), StatusCode::kIoError);
  EXPECT_FALSE(robot.dashboard().Command("robotmode").ok());
  EXPECT_LT(Elapsed(lost), kReadTimeout.count() + 1000.0);
  EXPECT_FALSE(SendProgram(Endpoints(*fake), "def a():\nend\n").ok());
}

TEST(FakeControllerTest, RecordsEveryProgramOnTheSecondaryPort) {
  const std::string dir = testing::TempDir() + "/robot_programs_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  FakeControllerOptions options;
  options.record_dir = dir;
  auto fake = StartFake(options);
  const UrEndpoints e = Endpoints(*fake);
  StatusOr<internal::Socket> s = internal::ConnectTcp(e.host, e.secondary_port, kReadTimeout);
  ASSERT_TRUE(s.ok());
  const std::string text =
      "textmsg(\"outside a program\")\ndef first():\n  movel(p[0.1, 0.2, 0.3, 0, 3.14, 0], a=1, "
      "v=0.1)\n  if True:\n    sleep(0.01)\n  end\nend\ndef second():\n  "
      "write_output_integer_register(0, 5)\nend\n";
  ASSERT_TRUE(internal::SendAll(s->fd(), text, Clock::now() + kReadTimeout, "test").ok());
  ::shutdown(s->fd(), SHUT_WR);
  for (int i = 0; i < 400 && fake->programs().size() < 2; ++i)
    std::this_thread::sleep_for(milliseconds(5));
  const auto programs = fake->programs();
  ASSERT_EQ(programs.size(), 2u);
  EXPECT_EQ(programs[0].rfind("def first():\n", 0), 0u);
  EXPECT_NE(programs[0].find("  end\nend\n"), std::string::npos);  // the nested end is kept
  EXPECT_EQ(programs[1], "def second():\n  write_output_integer_register(0, 5)\nend\n");
  std::ifstream recorded(dir + "/program_0002.script");
  std::stringstream text2;
  text2 << recorded.rdbuf();
  EXPECT_EQ(text2.str(), programs[1]);
}

TEST(RunPickAndPlaceTest, RunsToCompletion) {
  auto fake = StartFake();
  const CellConfig c;
  UrRobot robot(Endpoints(*fake));
  ASSERT_TRUE(robot.Connect().ok());
  for (int32_t marker = 1; marker <= 3; ++marker) {
    const PickPlacePlan plan = Plan(c, {{marker, 2, 0, 2, 3, 2}, marker % 2});
    const RunResult r = RunPickAndPlace(robot, plan, c, marker, kDeadline);
    ASSERT_TRUE(r.ok()) << ToString(r.outcome) << ": " << r.status.message();
    EXPECT_EQ(r.last_state.marker, marker);
    // The robot ends at the program's last target, the retreat.
    const UrPose end = fake->state().actual_tcp, target = plan.motions.back().pose;
    EXPECT_NEAR(end.x, target.x, 1e-6);
    EXPECT_NEAR(end.z, target.z, 1e-6);
    EXPECT_NEAR(end.rz, target.rz, 1e-6);
    ASSERT_EQ(fake->programs().size(), static_cast<size_t>(marker));
    EXPECT_EQ(fake->programs().back(), r.script);
  }
  EXPECT_EQ(fake->completed_programs(), 3);
  EXPECT_FALSE(Received(*fake, "stop"));
  // "play" runs the last program again.
  ASSERT_TRUE(robot.dashboard().Play().ok());
  EXPECT_EQ(robot.dashboard().ProgramState()->rfind("PLAYING packtree_pick_place_3", 0), 0u);
}

TEST(RunPickAndPlaceTest, GateAndRobotStateRefuseBeforeSending) {
  auto fake = StartFake();
  const CellConfig c;
  UrRobot robot(Endpoints(*fake));
  ASSERT_TRUE(robot.Connect().ok());
  RunResult r = RunPickAndPlace(robot, Plan(c, {{0, 0, 0, 2, 2, 2}, 0}), c, 1, kDeadline);
  EXPECT_EQ(r.outcome, Outcome::kRefused);
  EXPECT_NE(r.status.message().find("wall clearance"), std::string::npos);
  ASSERT_TRUE(robot.dashboard().Command("power off").ok());
  // Wait until the stream shows it (packages sent before the command are still on their way).
  for (int i = 0; i < 100 && robot.rtde().ReadLatestState()->robot_mode == 7; ++i) {
  }
  r = RunPickAndPlace(robot, Plan(c, {{3, 3, 0, 2, 2, 2}, 0}), c, 1, kDeadline);
  EXPECT_EQ(r.outcome, Outcome::kRefused);
  EXPECT_NE(r.status.message().find("not ready"), std::string::npos) << r.status.message();
  EXPECT_TRUE(fake->programs().empty());
}

TEST(RunPickAndPlaceTest, ProtectiveStop) {
  auto fake = StartFake();
  const CellConfig c;
  UrRobot robot(Endpoints(*fake));
  ASSERT_TRUE(robot.Connect().ok());
  fake->InjectFault(Fault::kProtectiveStop);
  const PickPlacePlan plan = Plan(c, {{3, 3, 0, 2, 2, 2}, 0});
  const auto start = Clock::now();
  RunResult r = RunPickAndPlace(robot, plan, c, 1, kDeadline);
  EXPECT_LT(Elapsed(start), kNoHangMs);
  EXPECT_EQ(r.outcome, Outcome::kProtectiveStop) << r.status.message();
  EXPECT_EQ(*robot.dashboard().SafetyStatus(), "PROTECTIVE_STOP");
  EXPECT_TRUE(Received(*fake, "stop"));
  EXPECT_EQ(fake->state().runtime_state, kRuntimeStopped);
  // While stopped nothing more is sent; after the operator unlocks, the same box goes again.
  r = RunPickAndPlace(robot, plan, c, 2, kDeadline);
  EXPECT_EQ(r.outcome, Outcome::kProtectiveStop);
  EXPECT_EQ(fake->programs().size(), 1u);
  ASSERT_TRUE(robot.dashboard().UnlockProtectiveStop().ok());
  r = RunPickAndPlace(robot, plan, c, 3, kDeadline);
  EXPECT_TRUE(r.ok()) << r.status.message();
  EXPECT_EQ(fake->completed_programs(), 1);
}

TEST(RunPickAndPlaceTest, DroppedConnection) {
  auto fake = StartFake();
  const CellConfig c;
  UrRobot robot(Endpoints(*fake));
  ASSERT_TRUE(robot.Connect().ok());
  fake->InjectFault(Fault::kDropConnection);
  const PickPlacePlan plan = Plan(c, {{3, 3, 0, 2, 2, 2}, 0});
  const auto start = Clock::now();
  RunResult r = RunPickAndPlace(robot, plan, c, 1, kDeadline);
  EXPECT_LT(Elapsed(start), kNoHangMs);
  EXPECT_EQ(r.outcome, Outcome::kLostConnection) << r.status.message();
  EXPECT_EQ(r.status.code(), StatusCode::kIoError);
  // The stop went through a fresh dashboard connection; the cell resumes after reconnecting.
  EXPECT_TRUE(Received(*fake, "stop"));
  EXPECT_EQ(fake->completed_programs(), 0);
  ASSERT_TRUE(robot.Connect().ok());
  r = RunPickAndPlace(robot, plan, c, 2, kDeadline);
  EXPECT_TRUE(r.ok()) << r.status.message();
}

TEST(RunPickAndPlaceTest, Timeout) {
  auto fake = StartFake();
  const CellConfig c;
  UrRobot robot(Endpoints(*fake));
  ASSERT_TRUE(robot.Connect().ok());
  fake->InjectFault(Fault::kTimeout);
  const milliseconds deadline{150};
  const auto start = Clock::now();
  RunResult r = RunPickAndPlace(robot, Plan(c, {{3, 3, 0, 2, 2, 2}, 0}), c, 1, deadline);
  const double elapsed = Elapsed(start);
  EXPECT_EQ(r.outcome, Outcome::kTimeout) << r.status.message();
  EXPECT_GE(elapsed, deadline.count());
  EXPECT_LT(elapsed, deadline.count() + kReadTimeout.count() + 1000.0);
  EXPECT_TRUE(Received(*fake, "stop"));
  EXPECT_EQ(fake->state().runtime_state, kRuntimeStopped);
  EXPECT_EQ(fake->state().marker, 0);
}

TEST(RunPickAndPlaceTest, StoppedFromOutsideIsAnAbort) {
  FakeControllerOptions options;
  options.motion_duration = milliseconds(300);
  auto fake = StartFake(options);
  const CellConfig c;
  UrRobot robot(Endpoints(*fake));
  ASSERT_TRUE(robot.Connect().ok());
  std::thread operator_stop([&] {
    std::this_thread::sleep_for(milliseconds(100));
    DashboardClient d;
    if (d.Connect(Endpoints(*fake)).ok()) (void)d.Stop();
  });
  RunResult r = RunPickAndPlace(robot, Plan(c, {{3, 3, 0, 2, 2, 2}, 0}), c, 1, kDeadline);
  operator_stop.join();
  EXPECT_EQ(r.outcome, Outcome::kAborted) << r.status.message();
}

}  // namespace
}  // namespace packtree::deploy::robot
