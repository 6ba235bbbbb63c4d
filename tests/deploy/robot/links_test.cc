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
#include <cstdint>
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

constexpr milliseconds kReadTimeout{
    2000};  // generous: a loaded CI machine must not look like a lost link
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
  EXPECT_EQ(a->robot_mode, kRobotModeRunning);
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

// A scripted robot: each read returns the next state of `states` (the last one repeats), or an
// IoError at index `fail_at`; it records what was sent and whether it was stopped.
class ScriptedRobot : public RobotLink {
 public:
  std::vector<RobotState> states;
  size_t fail_at = SIZE_MAX;
  std::vector<std::string> sent;
  int stops = 0;
  Status Send(const std::string& script) override {
    sent.push_back(script);
    return Status::Ok();
  }
  StatusOr<RobotState> ReadState() override {
    if (next_ == fail_at) return IoError("scripted: link lost");
    const RobotState s = states[std::min(next_, states.size() - 1)];
    ++next_;
    return s;
  }
  StatusOr<RobotState> ReadLatestState() override { return ReadState(); }
  void StopSafely() override { ++stops; }

 private:
  size_t next_ = 0;
};

RobotState State(int runtime, int marker, int safety = kSafetyNormal) {
  RobotState s;
  s.runtime_state = runtime;
  s.marker = marker;
  s.safety_status = safety;
  s.robot_mode = kRobotModeRunning;
  return s;
}

TEST(RunPickAndPlaceLogicTest, EachStateSequenceGivesItsOutcome) {
  const CellConfig c;
  const PickPlacePlan plan = Plan(c, {{3, 3, 0, 2, 2, 2}, 0});
  const int S = kRuntimeStopped, P = kRuntimePlaying;
  struct Case {
    std::vector<RobotState> states;
    size_t fail_at;
    Outcome outcome;
    int stops;
    size_t sent;
  };
  const Case cases[] = {
      {{State(S, 0), State(S, 0), State(P, 0), State(P, 0), State(S, 5)},
       SIZE_MAX,
       Outcome::kDone,
       0,
       1},
      {{State(S, 0), State(S, 5)}, SIZE_MAX, Outcome::kDone, 0, 1},  // too quick to see playing
      {{State(S, 0), State(P, 0), State(S, 0)}, SIZE_MAX, Outcome::kAborted, 1, 1},
      {{State(S, 0), State(P, 0), State(P, 0, kSafetyProtectiveStop)},
       SIZE_MAX,
       Outcome::kProtectiveStop,
       1,
       1},
      {{State(S, 0), State(P, 0)}, 3, Outcome::kLostConnection, 1, 1},
      {{State(S, 0)}, 0, Outcome::kLostConnection, 0, 0},  // lost before sending
      {{State(S, 0, kSafetyProtectiveStop)}, SIZE_MAX, Outcome::kProtectiveStop, 0, 0},
      {{State(S, 5)}, SIZE_MAX, Outcome::kRefused, 0, 0},  // marker already there
      {{State(S, 0), State(P, 0)}, SIZE_MAX, Outcome::kTimeout, 1, 1},
  };
  for (size_t k = 0; k < std::size(cases); ++k) {
    ScriptedRobot robot;
    robot.states = cases[k].states;
    robot.fail_at = cases[k].fail_at;
    const RunResult r = RunPickAndPlace(robot, plan, c, 5, milliseconds(30));
    EXPECT_EQ(r.outcome, cases[k].outcome) << "case " << k << ": " << r.status.message();
    EXPECT_EQ(robot.stops, cases[k].stops) << "case " << k;
    EXPECT_EQ(robot.sent.size(), cases[k].sent) << "case " << k;
    EXPECT_EQ(r.ok(), r.status.ok()) << "case " << k;
  }
}

// A fake controller and a robot connected to it.
class RunPickAndPlaceTest : public testing::Test {
 protected:
  void Start(FakeControllerOptions options = {}) {
    fake_ = StartFake(options);
    robot_ = std::make_unique<UrRobot>(Endpoints(*fake_));
    ASSERT_TRUE(robot_->Connect().ok());
  }
  RunResult Run(const GridPlacement& p, int32_t marker, milliseconds deadline = kDeadline) {
    return RunPickAndPlace(*robot_, Plan(config_, p), config_, marker, deadline);
  }
  const CellConfig config_;
  std::unique_ptr<FakeController> fake_;
  std::unique_ptr<UrRobot> robot_;
};

const GridPlacement kMiddle{{3, 3, 0, 2, 2, 2}, 0};

TEST_F(RunPickAndPlaceTest, RunsToCompletion) {
  Start();
  for (int32_t marker = 1; marker <= 3; ++marker) {
    const PickPlacePlan plan = Plan(config_, {{marker, 2, 0, 2, 3, 2}, marker % 2});
    const RunResult r = RunPickAndPlace(*robot_, plan, config_, marker, kDeadline);
    ASSERT_TRUE(r.ok()) << ToString(r.outcome) << ": " << r.status.message();
    EXPECT_EQ(r.last_state.marker, marker);
    // The robot ends at the program's last target, the retreat.
    const UrPose end = fake_->state().actual_tcp, target = plan.motions.back().pose;
    EXPECT_NEAR(end.x, target.x, 1e-6);
    EXPECT_NEAR(end.z, target.z, 1e-6);
    EXPECT_NEAR(end.rz, target.rz, 1e-6);
    ASSERT_EQ(fake_->programs().size(), static_cast<size_t>(marker));
    EXPECT_EQ(fake_->programs().back(), r.script);
    // The recorded program parses back to the plan's moves (6 decimals), all in the workspace.
    const ProgramSummary parsed = ParseUrScript(fake_->programs().back());
    EXPECT_EQ(parsed.name, "packtree_pick_place_" + std::to_string(marker));
    EXPECT_EQ(parsed.marker, marker);
    size_t k = 0;
    for (const Motion& m : plan.motions) {
      if (m.kind != Motion::Kind::kMoveJ && m.kind != Motion::Kind::kMoveL) continue;
      ASSERT_LT(k, parsed.targets.size());
      const UrPose& t = parsed.targets[k++];
      EXPECT_NEAR(t.y, m.pose.y, 6e-7);  // half the last printed digit, and a rounding
      EXPECT_NEAR(t.rx, m.pose.rx, 6e-7);
      for (int i = 0; i < 3; ++i) {
        EXPECT_GE(t.position()[i], config_.workspace_min_m[i]);
        EXPECT_LE(t.position()[i], config_.workspace_max_m[i]);
      }
    }
    EXPECT_EQ(k, parsed.targets.size());
  }
  EXPECT_EQ(fake_->completed_programs(), 3);
  EXPECT_FALSE(Received(*fake_, "stop"));
  // "play" runs the last program again.
  ASSERT_TRUE(robot_->dashboard().Play().ok());
  EXPECT_EQ(robot_->dashboard().ProgramState()->rfind("PLAYING packtree_pick_place_3", 0), 0u);
}

TEST_F(RunPickAndPlaceTest, GateAndRobotStateRefuseBeforeSending) {
  Start();
  RunResult r = Run({{0, 0, 0, 2, 2, 2}, 0}, 1);
  EXPECT_EQ(r.outcome, Outcome::kRefused);
  EXPECT_NE(r.status.message().find("wall clearance"), std::string::npos);
  ASSERT_TRUE(robot_->dashboard().Command("power off").ok());
  // Wait until the stream shows it (packages sent before the command are still on their way).
  for (int i = 0; i < 100 && robot_->rtde().ReadLatestState()->robot_mode == kRobotModeRunning;
       ++i) {
  }
  r = Run(kMiddle, 1);
  EXPECT_EQ(r.outcome, Outcome::kRefused);
  EXPECT_NE(r.status.message().find("not ready"), std::string::npos) << r.status.message();
  EXPECT_TRUE(fake_->programs().empty());
}

TEST_F(RunPickAndPlaceTest, ProtectiveStop) {
  Start();
  fake_->InjectFault(Fault::kProtectiveStop);
  const auto start = Clock::now();
  RunResult r = Run(kMiddle, 1);
  EXPECT_LT(Elapsed(start), kNoHangMs);
  EXPECT_EQ(r.outcome, Outcome::kProtectiveStop) << r.status.message();
  EXPECT_EQ(*robot_->dashboard().SafetyStatus(), "PROTECTIVE_STOP");
  EXPECT_TRUE(Received(*fake_, "stop"));
  EXPECT_EQ(fake_->state().runtime_state, kRuntimeStopped);
  // While stopped nothing more is sent; after the operator unlocks, the same box goes again.
  r = Run(kMiddle, 2);
  EXPECT_EQ(r.outcome, Outcome::kProtectiveStop);
  EXPECT_EQ(fake_->programs().size(), 1u);
  ASSERT_TRUE(robot_->dashboard().UnlockProtectiveStop().ok());
  r = Run(kMiddle, 3);
  EXPECT_TRUE(r.ok()) << r.status.message();
  EXPECT_EQ(fake_->completed_programs(), 1);
}

TEST_F(RunPickAndPlaceTest, DroppedConnection) {
  Start();
  fake_->InjectFault(Fault::kDropConnection);
  const auto start = Clock::now();
  RunResult r = Run(kMiddle, 1);
  EXPECT_LT(Elapsed(start), kNoHangMs);
  EXPECT_EQ(r.outcome, Outcome::kLostConnection) << r.status.message();
  EXPECT_EQ(r.status.code(), StatusCode::kIoError);
  // The stop went through a fresh dashboard connection; the cell resumes after reconnecting.
  EXPECT_TRUE(Received(*fake_, "stop"));
  EXPECT_EQ(fake_->completed_programs(), 0);
  ASSERT_TRUE(robot_->Connect().ok());
  r = Run(kMiddle, 2);
  EXPECT_TRUE(r.ok()) << r.status.message();
}

TEST_F(RunPickAndPlaceTest, Timeout) {
  Start();
  fake_->InjectFault(Fault::kTimeout);
  const milliseconds deadline{150};
  const auto start = Clock::now();
  RunResult r = Run(kMiddle, 1, deadline);
  const double elapsed = Elapsed(start);
  EXPECT_EQ(r.outcome, Outcome::kTimeout) << r.status.message();
  EXPECT_GE(elapsed, deadline.count());
  EXPECT_LT(elapsed, deadline.count() + kReadTimeout.count() + 1000.0);
  EXPECT_TRUE(Received(*fake_, "stop"));
  EXPECT_EQ(fake_->state().runtime_state, kRuntimeStopped);
  EXPECT_EQ(fake_->state().marker, 0);
}

TEST_F(RunPickAndPlaceTest, StoppedFromOutsideIsAnAbort) {
  FakeControllerOptions options;
  options.motion_duration = milliseconds(300);
  Start(options);
  std::thread operator_stop([&] {
    std::this_thread::sleep_for(milliseconds(100));
    DashboardClient d;
    if (d.Connect(Endpoints(*fake_)).ok()) (void)d.Stop();
  });
  RunResult r = Run(kMiddle, 1);
  operator_stop.join();
  EXPECT_EQ(r.outcome, Outcome::kAborted) << r.status.message();
}

}  // namespace
}  // namespace packtree::deploy::robot
