// `packtree cell`: the online packing loop of the robot cell (deploy/cell/cell.h, docs/deploy.md).
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "core/item_source.h"
#include "deploy/cell/cell.h"
#include "deploy/robot/fake_controller.h"
#include "tools/cli_common.h"
#include "tools/commands.h"

namespace packtree::cli {
namespace {

namespace cell = packtree::deploy::cell;
namespace robot = packtree::deploy::robot;
namespace vision = packtree::deploy::vision;

struct CellCliOptions {
  std::string bundle, camera = "synthetic", robot = "fake", log = "cell_log.jsonl";
  std::string items, placements, cell_config, container_frame, record, tool_from_camera;
  int containers = 1, boxes = 60, max_placements = 0;
  uint64_t seed = 1, scene_seed = 1;
  double deadline_s = 30, check_mm = 0, view_height_mm = 550;
  std::vector<double> nudge;  // synthetic camera: placement, dx_mm, dy_mm
  bool dry_run = false, resume = false;
};

int RunCellCommand(const CellCliOptions& o) {
  StatusOr<std::unique_ptr<deploy::Runtime>> rt = deploy::Runtime::Open(o.bundle);
  if (!rt.ok()) return Fail(rt.status());
  robot::CellConfig config;
  config.container_walls = false;  // the synthetic cell's container is marked on the table
  if (!o.cell_config.empty()) {
    StatusOr<robot::CellConfig> c = robot::ReadCellConfig(o.cell_config);
    if (!c.ok()) return Fail(c.status());
    config = *c;
  }
  robot::ContainerFrame frame = cell::SyntheticContainerFrame();
  if (!o.container_frame.empty()) {
    StatusOr<robot::ContainerFrame> f = robot::ReadContainerFrame(o.container_frame);
    if (!f.ok()) return Fail(f.status());
    frame = *f;
  }
  std::unique_ptr<cell::Camera> source;
  if (o.camera == "realsense") {
    return Fail(FailedPrecondition(
        "--camera realsense: this build has no RealSense back end (librealsense2 is not in "
        "Debian 12); record the D435i's aligned depth with the arm pose into a folder "
        "(docs/deploy.md, \"A folder of captures\") and pass --camera DIR"));
  } else if (o.camera == "synthetic") {
    // The synthetic pick area: --boxes items of the bundle's setting, from --scene-seed.
    std::vector<Size3> items;
    for (uint64_t k = 0; static_cast<int>(items.size()) < o.boxes; ++k) {
      StatusOr<ItemSequence> s = GenerateSequence((*rt)->setting(), o.scene_seed, k);
      if (!s.ok()) return Fail(s.status());
      for (const Item& i : *s) items.push_back(i.size);
    }
    items.resize(o.boxes);
    cell::SyntheticPickOptions po;
    po.grid_mm = config.grid_unit_mm;
    po.seed = o.scene_seed;
    if (!o.nudge.empty()) {
      if (o.nudge.size() != 3 || o.nudge[0] < 0 || o.nudge[0] != static_cast<int>(o.nudge[0]))
        return Fail(InvalidArgument("--nudge: give K,DX,DY (placement K >= 0, millimetres)"));
      po.nudge_placement = static_cast<int>(o.nudge[0]);
      po.nudge_mm[0] = o.nudge[1];
      po.nudge_mm[1] = o.nudge[2];
    }
    source = std::make_unique<cell::SyntheticCamera>(items, po);
  } else if (std::filesystem::is_directory(o.camera)) {
    const std::string f =
        o.tool_from_camera.empty() ? o.camera + "/tool_from_camera.json" : o.tool_from_camera;
    StatusOr<vision::Transform> t = vision::ReadTransformJson(f, "tool_from_camera");
    if (!t.ok()) return Fail(t.status());
    StatusOr<std::unique_ptr<cell::DirectoryCamera>> d = cell::DirectoryCamera::Open(o.camera, *t);
    if (!d.ok()) return Fail(d.status());
    source = std::move(*d);
  } else {
    return Fail(InvalidArgument("--camera " + o.camera +
                                ": not 'synthetic', 'realsense' or a folder of captures"));
  }
  if (!o.nudge.empty() && o.camera != "synthetic")
    return Fail(InvalidArgument("--nudge: only the synthetic camera moves boxes"));
  std::unique_ptr<cell::RecordingCamera> recorder;
  if (!o.record.empty()) {
    if (Status st = MakeFolder(o.record, "--record"); !st.ok()) return Fail(st);
    recorder = std::make_unique<cell::RecordingCamera>(*source, o.record);
  }
  cell::Camera& camera = recorder ? static_cast<cell::Camera&>(*recorder) : *source;

  std::unique_ptr<robot::FakeController> fake;
  std::unique_ptr<robot::UrRobot> ur;
  if (!o.dry_run) {
    robot::UrEndpoints e;
    if (o.robot == "fake") {
      robot::FakeControllerOptions fo;
      fo.motion_duration = std::chrono::milliseconds(20);
      StatusOr<std::unique_ptr<robot::FakeController>> f = robot::FakeController::Start(fo);
      if (!f.ok()) return Fail(f.status());
      fake = std::move(*f);
      e = fake->endpoints();
    } else {
      e.host = o.robot;
    }
    ur = std::make_unique<robot::UrRobot>(e);
    if (Status st = ur->Connect(); !st.ok())
      return Fail(Status(st.code(), "--robot " + o.robot + ": " + st.message()));
  }
  std::vector<cell::CellEvent> resume;
  if (o.resume) {
    StatusOr<std::vector<cell::CellEvent>> ev = cell::ReadCellLog(o.log);
    if (!ev.ok()) return Fail(ev.status());
    resume = std::move(*ev);
  }
  cell::CellOptions co;
  co.containers = o.containers;
  co.seed = o.seed;
  co.dry_run = o.dry_run;
  co.max_placements = o.max_placements;
  co.motion_deadline = std::chrono::milliseconds(static_cast<int64_t>(o.deadline_s * 1000));
  co.measure.grid_mm = config.grid_unit_mm;
  co.log_path = o.log;
  co.items_path = o.items;
  co.placements_path = o.placements;
  co.container_check = o.check_mm > 0;
  co.check.tolerance_mm = o.check_mm;
  co.view_height_mm = o.view_height_mm;
  StatusOr<cell::CellSummary> s = cell::RunCell(**rt, camera, ur.get(), config, frame, co, resume);
  if (!s.ok()) return Fail(s.status());
  std::printf("cell: %d container(s), %d boxes placed, %d set aside; %s (log %s)\n", s->containers,
              s->boxes_placed, s->boxes_set_aside,
              s->stopped()         ? ("stopped: " + s->stop_reason).c_str()
              : s->pick_area_empty ? "the pick area is empty"
              : s->all_full        ? "every container is full"
                                   : "paused",
              o.log.c_str());
  return s->stopped() ? 3 : 0;
}

}  // namespace

void AddCellCommand(CLI::App& app, std::function<int()>& run) {
  auto o = std::make_shared<CellCliOptions>();
  auto* cmd = app.add_subcommand(
      "cell", "The robot cell's online loop: measure a box, decide, plan, send, observe");
  cmd->add_option("--bundle", o->bundle, "Bundle written by packtree export")->required();
  cmd->add_option("--camera", o->camera,
                  "synthetic (a generated pick area), DIR (a folder of captures) or realsense")
      ->capture_default_str();
  cmd->add_option("--record", o->record, "Write every capture into this folder (--camera DIR)");
  cmd->add_option("--tool-from-camera", o->tool_from_camera,
                  "--camera DIR: the hand-eye file (default DIR/tool_from_camera.json)");
  cmd->add_option("--container-check", o->check_mm,
                  "After each placement, look at the container: stop when a height differs by "
                  "more than this many mm (0: off)")
      ->capture_default_str();
  cmd->add_option("--view-height", o->view_height_mm,
                  "Container check: the camera's height above the container floor (mm)")
      ->capture_default_str();
  cmd->add_option("--nudge", o->nudge,
                  "Synthetic camera: the K-th placement's box lands DX,DY mm off (K,DX,DY)")
      ->delimiter(',');
  cmd->add_option("--robot", o->robot, "fake (a fake UR controller on loopback) or a UR's host")
      ->capture_default_str();
  cmd->add_flag("--dry-run", o->dry_run, "Plan and gate every motion, send nothing");
  cmd->add_option("--containers", o->containers, "Containers to fill")->capture_default_str();
  cmd->add_option("--seed", o->seed, "Container k is the episode TestEpisodeSeed(seed, k)")
      ->capture_default_str();
  cmd->add_option("--boxes", o->boxes, "Synthetic camera: boxes in the pick area")
      ->capture_default_str();
  cmd->add_option("--scene-seed", o->scene_seed, "Synthetic camera: its boxes and noise")
      ->capture_default_str();
  cmd->add_option("--max-placements", o->max_placements, "Pause after this many (0: none)")
      ->capture_default_str();
  cmd->add_option("--deadline", o->deadline_s, "Seconds a pick-and-place may take")
      ->capture_default_str();
  cmd->add_option("--log", o->log, "JSON-lines event log (appended)")->capture_default_str();
  cmd->add_flag("--resume", o->resume, "Continue the run of --log");
  cmd->add_option("--items", o->items, "Write the measured items (sequence CSV)");
  cmd->add_option("--placements", o->placements, "Write the placements (placements CSV)");
  cmd->add_option("--cell-config", o->cell_config, "Cell config JSON (packtree calibrate)");
  cmd->add_option("--container-frame", o->container_frame, "Container frame JSON");
  cmd->callback([o, &run] { run = [o] { return RunCellCommand(*o); }; });
}

}  // namespace packtree::cli
