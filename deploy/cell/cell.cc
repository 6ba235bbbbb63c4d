#include "deploy/cell/cell.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/formats.h"
#include "core/random.h"
#include "deploy/robot/planner.h"
#include "deploy/robot/safety.h"

namespace packtree::deploy::cell {
namespace {

using Json = nlohmann::json;

vision::Vec3 TopCentre(const vision::SyntheticScene& scene, const vision::SyntheticBox& b) {
  return scene.base_from_plane.Apply({b.x, b.y, b.bottom + b.h});
}

}  // namespace

// ---- the synthetic pick area

SyntheticCamera::SyntheticCamera(std::vector<Size3> items, const SyntheticPickOptions& options)
    : items_(std::move(items)), options_(options) {
  intrinsics_ = vision::D435Intrinsics(640, 480);
  tool_from_camera_ = vision::ExampleToolFromCamera();
  const vision::Vec3 c = options_.table_center_base;
  scene_.base_from_plane = vision::Transform::Identity();
  scene_.base_from_plane.t = c;
  // The tool looks down from capture_height_m, shifted so that the camera is above the centre.
  base_from_tool_ = vision::DownwardToolPose({c.x, c.y, c.z + options_.capture_height_m}, 0);
  const vision::Vec3 cam = (base_from_tool_ * tool_from_camera_).t;
  base_from_tool_.t = base_from_tool_.t + vision::Vec3{c.x - cam.x, c.y - cam.y, 0};
  Refill();
}

void SyntheticCamera::Refill() {
  if (!scene_.boxes.empty() || next_ >= items_.size()) return;
  Rng rng(options_.seed, 0x5ce0 + static_cast<uint64_t>(refills_++));
  const int n = std::min<int>(options_.per_refill, static_cast<int>(items_.size() - next_));
  const int cols = 3, rows = (n + cols - 1) / cols;
  const double g = options_.grid_mm / 1000.0;
  for (int i = 0; i < n; ++i) {
    const Size3& s = items_[next_++];
    vision::SyntheticBox b;
    b.l = s.l * g;
    b.w = s.w * g;
    b.h = s.h * g;
    b.x = (i % cols - (cols - 1) / 2.0) * options_.pitch_m;
    b.y = (i / cols - (rows - 1) / 2.0) * options_.pitch_m;
    b.yaw_deg = (2 * rng.NextDouble() - 1) * options_.yaw_jitter_deg;
    scene_.boxes.push_back(b);
  }
}

StatusOr<vision::DepthImage> SyntheticCamera::Capture(vision::CaptureContext* context) {
  Refill();
  vision::NoiseModel noise = options_.noise;
  noise.seed = options_.seed;
  // The noise of a capture depends on what is on the table (how many boxes left it so far), not
  // on how many captures came before, so a resumed run sees the images an uninterrupted one did.
  noise.stream = static_cast<uint64_t>(removed_);
  context->base_from_tool = base_from_tool_;
  context->tool_from_camera = tool_from_camera_;
  return vision::RenderDepth(intrinsics_, base_from_tool_ * tool_from_camera_, scene_, noise);
}

void SyntheticCamera::Removed(const vision::Vec3& grasp) {
  size_t best = scene_.boxes.size();
  double best_d = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < scene_.boxes.size(); ++i) {
    const vision::Vec3 d = TopCentre(scene_, scene_.boxes[i]) - grasp;
    const double dist = std::hypot(d.x, d.y);
    if (dist < best_d) best_d = dist, best = i;
  }
  if (best < scene_.boxes.size()) scene_.boxes.erase(scene_.boxes.begin() + best);
  ++removed_;
  Refill();
}

robot::ContainerFrame SyntheticContainerFrame() {
  robot::ContainerFrame f;
  f.base_from_container.t = {0.30, 0.10, 0.0};
  return f;
}

// ---- the loop

namespace {

Json Vec(const vision::Vec3& v) { return Json::array({v.x, v.y, v.z}); }

// The JSON-lines log: each event is flushed as a whole line, so a run stopped at any moment
// leaves whole lines behind.
class Log {
 public:
  Status Open(const std::string& path) {
    path_ = path;
    out_.open(path, std::ios::app);
    if (!out_) return IoError(path + ": cannot open the cell log for appending");
    return Status::Ok();
  }
  Status Write(const Json& j) {
    out_ << j.dump() << "\n";
    out_.flush();
    if (!out_) return IoError(path_ + ": cannot write the cell log (disk full?)");
    return Status::Ok();
  }

 private:
  std::string path_;
  std::ofstream out_;
};

struct Files {
  SequenceFile items;
  PlacementFile placements;
  void Start(int container) {
    items.ids.push_back(container);
    items.sequences.emplace_back();
    placements.ids.push_back(container);
    placements.placements.emplace_back();
  }
  void Add(const Size3& item, const Box3& p) {
    items.sequences.back().push_back({item, 1.0f});
    placements.placements.back().push_back(p);
  }
  Status Write(const CellOptions& o) const {
    if (!o.items_path.empty()) PACKTREE_RETURN_IF_ERROR(WriteSequenceCsv(o.items_path, items));
    if (!o.placements_path.empty())
      PACKTREE_RETURN_IF_ERROR(WritePlacementsCsv(o.placements_path, placements));
    return Status::Ok();
  }
};

std::string Show(const Box3& b) {
  char text[96];
  std::snprintf(text, sizeof text, "(%d, %d, %d) %dx%dx%d", b.x, b.y, b.z, b.l, b.w, b.h);
  return text;
}

}  // namespace

StatusOr<CellSummary> RunCell(Runtime& runtime, Camera& camera, robot::RobotLink* robot,
                              const robot::CellConfig& config, const robot::ContainerFrame& frame,
                              const CellOptions& options, const std::vector<CellEvent>& resume) {
  if (!robot && !options.dry_run)
    return InvalidArgument("cell: no robot link (use the dry run to plan without a robot)");
  if (options.containers < 1) return InvalidArgument("cell: --containers must be at least 1");
  if (runtime.setting().orientation_count > 2)
    return FailedPrecondition(
        "cell: the bundle's setting '" + runtime.setting().name + "' allows " +
        std::to_string(runtime.setting().orientation_count) +
        " orientations; a top-down two-finger grasp realises only the 2 that keep the item's "
        "height vertical (export a 2-orientation policy for this cell)");
  Log log;
  PACKTREE_RETURN_IF_ERROR(log.Open(options.log_path));
  CellSummary summary;
  Files files;
  int container = 0;
  const auto start_container = [&](int k) {
    runtime.Reset(TestEpisodeSeed(options.seed, k));
    files.Start(k);
    summary.containers = k + 1;
  };
  start_container(0);

  // Resume: the logged boxes again, in order.
  for (const CellEvent& e : resume) {
    if (e.event == "placed") {
      while (container < e.container) start_container(++container);
      StatusOr<std::optional<Placement>> d = runtime.Decide(Item{e.item, 1.0f});
      if (!d.ok()) return d.status();
      if (!d->has_value() || !((*d)->box == e.placement))
        return FailedPrecondition(
            "cell resume: the bundle decides " +
            (d->has_value() ? Show((*d)->box) : std::string("no placement")) + " for the item " +
            std::to_string(e.item.l) + "x" + std::to_string(e.item.w) + "x" +
            std::to_string(e.item.h) + " of container " + std::to_string(e.container) +
            ", the log says " + Show(e.placement) + " (another bundle or seed?)");
      PACKTREE_RETURN_IF_ERROR(runtime.Observe(**d));
      files.Add(e.item, e.placement);
      camera.Removed(e.grasp);
      ++summary.boxes_placed;
    } else if (e.event == "set_aside") {
      camera.Removed(e.grasp);
      ++summary.boxes_set_aside;
    }
  }
  PACKTREE_RETURN_IF_ERROR(log.Write({{"event", "start"},
                                      {"bundle_sha256", runtime.info().sha256},
                                      {"setting", runtime.setting().name},
                                      {"seed", options.seed},
                                      {"containers", options.containers},
                                      {"resumed_events", resume.size()},
                                      {"dry_run", options.dry_run}}));
  int32_t marker = 1;
  int placed_now = 0;
  if (robot && !options.dry_run) {
    StatusOr<robot::RobotState> s = robot->ReadLatestState();
    if (s.ok()) marker = s->marker + 1;
  }
  const auto stop = [&](robot::Outcome outcome,
                        const std::string& reason) -> StatusOr<CellSummary> {
    summary.stop = outcome;
    summary.stop_reason = reason;
    PACKTREE_RETURN_IF_ERROR(log.Write({{"event", "stopped"},
                                        {"container", container},
                                        {"outcome", robot::ToString(outcome)},
                                        {"reason", reason}}));
    PACKTREE_RETURN_IF_ERROR(files.Write(options));
    return summary;
  };

  for (;;) {
    vision::CaptureContext context;
    StatusOr<vision::DepthImage> image = camera.Capture(&context);
    if (!image.ok()) return image.status();
    StatusOr<vision::MeasuredBox> box = vision::MeasureNextBox(*image, context, options.measure);
    if (!box.ok()) {
      if (box.status().code() == StatusCode::kNotFound &&
          box.status().message() == vision::kEmptyPickArea) {
        summary.pick_area_empty = true;
        PACKTREE_RETURN_IF_ERROR(
            log.Write({{"event", "pick_area_empty"}, {"container", container}}));
        PACKTREE_RETURN_IF_ERROR(files.Write(options));
        return summary;
      }
      return stop(robot::Outcome::kRefused, "measurement: " + box.status().message());
    }
    const vision::MeasuredBox& m = *box;
    Json measured = {{"measured_mm", {m.length_mm, m.width_mm, m.height_mm}},
                     {"grasp", Vec(m.grasp_position_base)},
                     {"yaw_deg", m.grasp_yaw_deg}};
    if (!m.measurable) {  // set aside, reported, never guessed
      Json j = {{"event", "set_aside"}, {"container", container}, {"reason", m.reason}};
      j.update(measured);
      PACKTREE_RETURN_IF_ERROR(log.Write(j));
      camera.Removed(m.grasp_position_base);
      ++summary.boxes_set_aside;
      continue;
    }
    const Size3 item{m.length_units, m.width_units, m.height_units};
    StatusOr<std::optional<Placement>> decided = runtime.Decide(Item{item, 1.0f});
    if (!decided.ok()) return decided.status();
    if (!decided->has_value()) {  // the container is full for this box
      PACKTREE_RETURN_IF_ERROR(log.Write({{"event", "container_full"},
                                          {"container", container},
                                          {"boxes", runtime.environment().num_packed()},
                                          {"utilization", runtime.environment().utilization()}}));
      if (container + 1 >= options.containers) {
        summary.all_full = true;
        PACKTREE_RETURN_IF_ERROR(files.Write(options));
        return summary;
      }
      start_container(++container);
      continue;  // the same box, measured again, for the new container
    }
    const Placement& p = **decided;
    StatusOr<robot::GridPlacement> gp = robot::PlacementOf(item, p.box);
    if (!gp.ok()) return stop(robot::Outcome::kRefused, gp.status().message());
    robot::Grasp grasp;
    grasp.top_center_m = {m.grasp_position_base.x, m.grasp_position_base.y,
                          m.grasp_position_base.z};
    grasp.yaw_rad = m.grasp_yaw_deg * M_PI / 180.0;
    grasp.box_height_m = m.height_mm / 1000.0;
    StatusOr<robot::PickPlacePlan> plan = robot::PlanPickPlace(config, frame, grasp, *gp);
    if (!plan.ok()) return stop(robot::Outcome::kRefused, plan.status().message());
    Json placed = {{"event", "placed"},
                   {"container", container},
                   {"step", runtime.environment().num_packed()},
                   {"item", {item.l, item.w, item.h}},
                   {"placement", {p.box.x, p.box.y, p.box.z, p.box.l, p.box.w, p.box.h}},
                   {"orientation", gp->orientation},
                   {"proposal", p.from_proposal}};
    placed.update(measured);
    if (options.dry_run) {
      if (Status gate = robot::CheckPlan(*plan, config); !gate.ok())
        return stop(robot::Outcome::kRefused, gate.message());
    } else {
      const robot::RunResult r =
          robot::RunPickAndPlace(*robot, *plan, config, marker, options.motion_deadline);
      if (!r.ok()) return stop(r.outcome, r.status.message());
      placed["program"] = marker++;
    }
    PACKTREE_RETURN_IF_ERROR(runtime.Observe(p));
    PACKTREE_RETURN_IF_ERROR(log.Write(placed));
    files.Add(item, p.box);
    camera.Removed(m.grasp_position_base);
    ++summary.boxes_placed;
    if (options.max_placements > 0 && ++placed_now >= options.max_placements) {
      summary.paused = true;
      PACKTREE_RETURN_IF_ERROR(log.Write({{"event", "paused"}, {"container", container}}));
      PACKTREE_RETURN_IF_ERROR(files.Write(options));
      return summary;
    }
  }
}

StatusOr<std::vector<CellEvent>> ReadCellLog(const std::string& path) {
  std::ifstream in(path);
  if (!in) return IoError(path + ": cannot open the cell log");
  std::vector<CellEvent> events;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    const std::string where = path + ":" + std::to_string(n) + ": ";
    Json j = Json::parse(line, nullptr, false);
    if (j.is_discarded() || !j.is_object() || !j.contains("event") || !j["event"].is_string())
      return DataLoss(where + "not a cell log event (a JSON object with \"event\")");
    CellEvent e;
    e.event = j["event"];
    try {
      if (j.contains("container")) e.container = j["container"].get<int>();
      if (e.event == "placed") {
        const auto it = j.at("item"), pl = j.at("placement");
        e.item = {it.at(0).get<int32_t>(), it.at(1).get<int32_t>(), it.at(2).get<int32_t>()};
        e.placement = {pl.at(0).get<int32_t>(), pl.at(1).get<int32_t>(), pl.at(2).get<int32_t>(),
                       pl.at(3).get<int32_t>(), pl.at(4).get<int32_t>(), pl.at(5).get<int32_t>()};
      }
      if (e.event == "placed" || e.event == "set_aside") {
        const auto g = j.at("grasp");
        e.grasp = {g.at(0).get<double>(), g.at(1).get<double>(), g.at(2).get<double>()};
      }
    } catch (const Json::exception& x) {
      return DataLoss(where + "event '" + e.event + "': " + x.what());
    }
    if (e.container < 0) return DataLoss(where + "negative container");
    events.push_back(e);
  }
  return events;
}

}  // namespace packtree::deploy::cell
