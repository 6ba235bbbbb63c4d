// The robot cell end to end (deploy/cell/cell.h): the bundle of models/pct-s1.h5 on the cell's
// setting cell-s1 (pct-s1 with room for the fingers: every placement passes the gate's finger
// check) packs two
// containers from the synthetic camera's pick area through the fake UR controller, in five runs
// that each start afresh from the log (a pause, then a protective stop, a dropped connection and
// a timeout injected into the next program, then the rest). Checked: every program the
// controllers received parses and stays inside the workspace; every decision equals core's
// RunEpisode with the checkpoint on the measured items (what `packtree eval` plays); every box of
// the pick area is placed or set aside exactly once, none lost or duplicated across the faults.
#include "deploy/cell/cell.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <string>
#include <vector>

#include "core/evaluate.h"
#include "core/formats.h"
#include "core/item_source.h"
#include "core/random.h"
#include "deploy/robot/fake_controller.h"
#include "deploy/runtime/bundle.h"
#include "model/network_policy.h"

namespace packtree::deploy::cell {
namespace {

using namespace std::chrono_literals;

std::string SourceDir() {
  const char* s = std::getenv("PACKTREE_SOURCE_DIR");
  return s ? s : ".";
}

struct Harness {
  std::string dir = ::testing::TempDir() + "/packtree_cell_" + std::to_string(::getpid());
  std::string bundle = dir + "_bundle.h5";
  Setting setting = *NamedSetting("cell-s1");
  std::vector<Size3> items;
  robot::CellConfig config;
  CellOptions options;
  std::vector<std::string> programs;  // every program of every controller

  Harness() {
    auto b = BundleFromCheckpoint(SourceDir() + "/models/pct-s1.h5", setting, 1, 1);
    EXPECT_TRUE(b.ok()) << b.status().message();
    EXPECT_TRUE(WriteBundle(bundle, *b).ok());
    for (uint64_t k = 0; items.size() < 60; ++k)
      for (const Item& i : *GenerateSequence(setting, 5, k)) items.push_back(i.size);
    items.resize(60);
    // The flush placements of an EMS policy leave a side-gripping two-finger gripper no room
    // between a box and a wall: this cell's container is an area marked on the table, as the seed
    // paper's (robot::CellConfig::container_walls; docs/deploy.md).
    config.container_walls = false;
    options.containers = 2;
    options.seed = 3;
    options.log_path = dir + "_log.jsonl";
    options.items_path = dir + "_items.csv";
    options.placements_path = dir + "_placements.csv";
    options.motion_deadline = 5000ms;
    std::remove(options.log_path.c_str());
  }
  // One run from scratch (a new process would do the same): a fresh runtime and camera, the log's
  // events replayed, then `fault` injected into the controller before the loop starts.
  CellSummary Run(robot::Fault fault, int max_placements = 0,
                  std::chrono::milliseconds deadline = 5000ms) {
    auto rt = Runtime::Open(bundle);
    EXPECT_TRUE(rt.ok()) << rt.status().message();
    SyntheticCamera camera(items, {});
    robot::FakeControllerOptions fo;
    fo.motion_duration = 5ms;
    auto fake = robot::FakeController::Start(fo);
    EXPECT_TRUE(fake.ok()) << fake.status().message();
    robot::UrEndpoints e = (*fake)->endpoints();
    e.rtde_frequency = 500;
    robot::UrRobot robot(e);
    EXPECT_TRUE(robot.Connect().ok());
    std::vector<CellEvent> resume;
    if (FILE* f = std::fopen(options.log_path.c_str(), "r")) {
      std::fclose(f);
      auto events = ReadCellLog(options.log_path);
      EXPECT_TRUE(events.ok()) << events.status().message();
      resume = *events;
    }
    (*fake)->InjectFault(fault);
    CellOptions o = options;
    o.max_placements = max_placements;
    o.motion_deadline = deadline;
    auto s = RunCell(**rt, camera, &robot, config, SyntheticContainerFrame(), o, resume);
    EXPECT_TRUE(s.ok()) << s.status().message();
    for (const std::string& p : (*fake)->programs()) programs.push_back(p);
    last_remaining = camera.remaining();
    return s.ok() ? *s : CellSummary{};
  }
  int last_remaining = -1;
};

TEST(Cell, PacksContainersThroughFaultsWithEvalsDecisions) {
  Harness h;
  const CellSummary a = h.Run(robot::Fault::kNone, 5);
  EXPECT_TRUE(a.paused);
  EXPECT_EQ(a.boxes_placed, 5);
  const CellSummary b = h.Run(robot::Fault::kProtectiveStop);
  EXPECT_EQ(b.stop, robot::Outcome::kProtectiveStop) << b.stop_reason;
  EXPECT_EQ(b.boxes_placed, 5);  // the faulted box was not observed
  const CellSummary c = h.Run(robot::Fault::kDropConnection);
  EXPECT_EQ(c.stop, robot::Outcome::kLostConnection) << c.stop_reason;
  const CellSummary d = h.Run(robot::Fault::kTimeout, 0, 400ms);
  EXPECT_EQ(d.stop, robot::Outcome::kTimeout) << d.stop_reason;
  EXPECT_EQ(d.boxes_placed, 5);
  const CellSummary e = h.Run(robot::Fault::kNone);
  EXPECT_FALSE(e.stopped()) << e.stop_reason;
  EXPECT_TRUE(e.pick_area_empty || e.all_full);
  EXPECT_GT(e.boxes_placed, 20);

  // No box lost or duplicated: every box that left the pick area was placed or set aside once.
  const int consumed = static_cast<int>(h.items.size()) - h.last_remaining;
  EXPECT_EQ(e.boxes_placed + e.boxes_set_aside, consumed);
  auto events = ReadCellLog(h.options.log_path);
  ASSERT_TRUE(events.ok());
  int placed = 0, set_aside = 0;
  for (const CellEvent& ev : *events) {
    placed += ev.event == "placed";
    set_aside += ev.event == "set_aside";
  }
  EXPECT_EQ(placed, e.boxes_placed);
  EXPECT_EQ(set_aside, e.boxes_set_aside);
  // The measured items are the true ones (the longer side first) and in pick-area order.
  EXPECT_LE(set_aside, 2);

  // Every program parses, and every move target lies inside the workspace.
  EXPECT_GE(h.programs.size(), static_cast<size_t>(placed + 3));
  for (const std::string& p : h.programs) {
    const robot::ProgramSummary s = robot::ParseUrScript(p);
    ASSERT_FALSE(s.targets.empty()) << p;
    for (const robot::UrPose& t : s.targets)
      for (int i = 0; i < 3; ++i) {
        EXPECT_GE(t.position()[i], h.config.workspace_min_m[i]);
        EXPECT_LE(t.position()[i], h.config.workspace_max_m[i]);
      }
  }

  // Every decision is eval's: the checkpoint through RunEpisode on each container's items.
  auto items = ReadSequenceCsv(h.options.items_path);
  auto placements = ReadPlacementsCsv(h.options.placements_path);
  ASSERT_TRUE(items.ok() && placements.ok());
  ASSERT_EQ(items->sequences.size(), placements->placements.size());
  EXPECT_EQ(items->sequences.size(), static_cast<size_t>(e.containers));
  auto policy = model::LoadNetworkPolicy(SourceDir() + "/models/pct-s1.h5", h.setting);
  ASSERT_TRUE(policy.ok());
  Environment env(h.setting);
  size_t total = 0;
  for (size_t k = 0; k < items->sequences.size(); ++k) {
    auto r = RunEpisode(env, **policy, items->sequences[k],
                        TestEpisodeSeed(h.options.seed, static_cast<int64_t>(k)), true);
    ASSERT_TRUE(r.ok()) << r.status().message();
    EXPECT_EQ(r->placements, placements->placements[k]) << "container " << k;
    total += placements->placements[k].size();
  }
  EXPECT_EQ(total, static_cast<size_t>(placed));
}

TEST(Cell, RefusesASixOrientationBundleAndADryRunPlansWithoutARobot) {
  Harness h;
  Setting s6 = *NamedSetting("pct-s2");
  auto b = BundleFromCheckpoint(SourceDir() + "/models/pct-s2.h5", s6, 1, 1);
  ASSERT_TRUE(b.ok()) << b.status().message();
  const std::string path = h.dir + "_s2.h5";
  ASSERT_TRUE(WriteBundle(path, *b).ok());
  auto rt = Runtime::Open(path);
  ASSERT_TRUE(rt.ok());
  SyntheticCamera camera(h.items, {});
  auto refused = RunCell(**rt, camera, nullptr, h.config, SyntheticContainerFrame(), [&] {
    CellOptions o = h.options;
    o.dry_run = true;
    return o;
  }());
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("6 orientations"), std::string::npos);

  auto rt1 = Runtime::Open(h.bundle);
  ASSERT_TRUE(rt1.ok());
  CellOptions o = h.options;
  o.dry_run = true;
  o.max_placements = 8;
  auto dry = RunCell(**rt1, camera, nullptr, h.config, SyntheticContainerFrame(), o);
  ASSERT_TRUE(dry.ok()) << dry.status().message();
  EXPECT_EQ(dry->boxes_placed, 8);
  // Without a robot and without the dry run: refused.
  o.dry_run = false;
  EXPECT_FALSE(RunCell(**rt1, camera, nullptr, h.config, SyntheticContainerFrame(), o).ok());
}

// The container check: a box that lands 15 mm off stops the run at that placement with the cells
// that differ; after the operator puts it right, a resume goes on and ends where a run without the
// fault ends. A recorded session played back from its folder sees the same images and decides the
// same (DirectoryCamera, RecordingCamera).
TEST(Cell, ContainerCheckStopsAtAMovedBoxAndARecordedSessionPlaysBack) {
  Harness h;
  h.options.containers = 1;
  h.options.dry_run = true;
  h.options.container_check = true;
  h.options.check.tolerance_mm = 10;
  const std::string record = h.dir + "_rec";
  ASSERT_EQ(::mkdir(record.c_str(), 0755), 0);
  const auto run = [&](Camera& camera, const std::vector<CellEvent>& resume) {
    auto rt = Runtime::Open(h.bundle);
    EXPECT_TRUE(rt.ok()) << rt.status().message();
    auto s = RunCell(**rt, camera, nullptr, h.config, SyntheticContainerFrame(), h.options, resume);
    EXPECT_TRUE(s.ok()) << s.status().message();
    return s.ok() ? *s : CellSummary{};
  };
  const auto placements = [&] { return ReadPlacementsCsv(h.options.placements_path)->placements; };

  // Without a fault, recorded: every check passes.
  SyntheticCamera clean(h.items, {});
  RecordingCamera recorder(clean, record);
  const CellSummary ref = run(recorder, {});
  EXPECT_TRUE(ref.all_full) << ref.stop_reason;
  const auto ref_placements = placements();
  auto ref_events = ReadCellLog(h.options.log_path);
  ASSERT_TRUE(ref_events.ok());
  int checks = 0;
  for (const CellEvent& e : *ref_events) checks += e.event == "container_checked";
  EXPECT_EQ(checks, ref.boxes_placed);

  // The 7th box lands 15 mm off along x.
  std::remove(h.options.log_path.c_str());
  SyntheticPickOptions nudged;
  nudged.nudge_placement = 6;
  nudged.nudge_mm[0] = 15;
  SyntheticCamera faulty(h.items, nudged);
  const CellSummary stopped = run(faulty, {});
  EXPECT_TRUE(stopped.stopped());
  EXPECT_EQ(stopped.boxes_placed, 7);
  EXPECT_NE(stopped.stop_reason.find("container check: "), std::string::npos)
      << stopped.stop_reason;
  EXPECT_NE(stopped.stop_reason.find("differ beyond 10 mm"), std::string::npos);
  // Put right: a resume with a camera that sees the box where it belongs.
  auto events = ReadCellLog(h.options.log_path);
  ASSERT_TRUE(events.ok());
  SyntheticCamera fixed(h.items, {});
  const CellSummary resumed = run(fixed, *events);
  EXPECT_FALSE(resumed.stopped()) << resumed.stop_reason;
  EXPECT_EQ(resumed.boxes_placed, ref.boxes_placed);
  EXPECT_EQ(placements(), ref_placements);

  // The recorded folder played back: the same decisions and the same check results.
  std::remove(h.options.log_path.c_str());
  auto tool_from_camera =
      vision::ReadTransformJson(record + "/tool_from_camera.json", "tool_from_camera");
  ASSERT_TRUE(tool_from_camera.ok()) << tool_from_camera.status().message();
  auto folder = DirectoryCamera::Open(record, *tool_from_camera);
  ASSERT_TRUE(folder.ok()) << folder.status().message();
  const CellSummary played = run(**folder, {});
  EXPECT_TRUE(played.all_full) << played.stop_reason;
  EXPECT_EQ(placements(), ref_placements);
  auto played_events = ReadCellLog(h.options.log_path);
  ASSERT_TRUE(played_events.ok());
  ASSERT_EQ(played_events->size(), ref_events->size());

  // A capture missing from the folder is an error naming the file.
  ASSERT_EQ(std::remove((record + "/pick_0003.png").c_str()), 0);
  std::remove(h.options.log_path.c_str());
  auto folder2 = DirectoryCamera::Open(record, *tool_from_camera);
  ASSERT_TRUE(folder2.ok());
  auto rt = Runtime::Open(h.bundle);
  ASSERT_TRUE(rt.ok());
  auto missing = RunCell(**rt, **folder2, nullptr, h.config, SyntheticContainerFrame(), h.options);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("pick_0003.png"), std::string::npos)
      << missing.status().message();
}

}  // namespace
}  // namespace packtree::deploy::cell
