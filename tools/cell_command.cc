// `packtree cell`: the online packing loop of the robot cell (deploy/cell/cell.h, docs/deploy.md).
#include <cstdio>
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

struct CellCliOptions {
  std::string bundle, camera = "synthetic", robot = "fake", log = "cell_log.jsonl";
  std::string items, placements, cell_config, container_frame;
  int containers = 1, boxes = 60, max_placements = 0;
  uint64_t seed = 1, scene_seed = 1;
  double deadline_s = 30;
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
  if (o.camera != "synthetic")
    return Fail(FailedPrecondition(
        "--camera " + o.camera +
        ": only the synthetic camera is implemented (a folder of captures and librealsense are "
        "open items of docs/deploy.md)"));
  // The synthetic pick area: --boxes items of the bundle's setting, generated from --scene-seed.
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
  cell::SyntheticCamera camera(items, po);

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
  cmd->add_option("--camera", o->camera, "synthetic (a generated pick area)")
      ->capture_default_str();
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
