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

// `tool` moved at right angles to `up` so that the camera it carries (tool_from_camera) is where
// the tool was, at the tool's height: a capture pose with the camera above a point.
vision::Transform WithCameraAt(vision::Transform tool, const vision::Transform& tool_from_camera,
                               const vision::Vec3& up) {
  vision::Vec3 d = tool.t - (tool * tool_from_camera).t;
  d = d - Dot(d, up) * up;
  tool.t = tool.t + d;
  return tool;
}

}  // namespace

StatusOr<vision::DepthImage> Camera::CaptureContainer(int, const vision::Transform&,
                                                      const vision::Transform&,
                                                      vision::CaptureContext*) {
  return FailedPrecondition("this camera cannot look at the container (the container check)");
}

// ---- the synthetic pick area

SyntheticCamera::SyntheticCamera(std::vector<Size3> items, const SyntheticPickOptions& options)
    : items_(std::move(items)), options_(options) {
  intrinsics_ = vision::D435Intrinsics(640, 480);
  tool_from_camera_ = vision::ExampleToolFromCamera();
  const vision::Vec3 c = options_.table_center_base;
  scene_.base_from_plane = vision::Transform::Identity();
  scene_.base_from_plane.t = c;
  // The tool looks down from capture_height_m, shifted so that the camera is above the centre.
  base_from_tool_ =
      WithCameraAt(vision::DownwardToolPose({c.x, c.y, c.z + options_.capture_height_m}, 0),
                   tool_from_camera_, {0, 0, 1});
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

void SyntheticCamera::Placed(int container, const Box3& p) {
  if (container < 0) return;
  if (static_cast<int>(landed_.size()) <= container) landed_.resize(container + 1);
  const double g = options_.grid_mm / 1000.0;
  vision::SyntheticBox b;
  b.l = p.l * g;
  b.w = p.w * g;
  b.h = p.h * g;
  b.x = (p.x + 0.5 * p.l) * g;
  b.y = (p.y + 0.5 * p.w) * g;
  b.bottom = p.z * g;
  if (placements_++ == options_.nudge_placement) {
    b.x += options_.nudge_mm[0] / 1000.0;
    b.y += options_.nudge_mm[1] / 1000.0;
  }
  landed_[container].push_back(b);
}

StatusOr<vision::DepthImage> SyntheticCamera::CaptureContainer(
    int container, const vision::Transform& base_from_tool,
    const vision::Transform& base_from_container, vision::CaptureContext* context) {
  vision::SyntheticScene scene;
  scene.base_from_plane = base_from_container;
  if (container >= 0 && container < static_cast<int>(landed_.size()))
    scene.boxes = landed_[container];
  vision::NoiseModel noise = options_.noise;
  noise.seed = options_.seed;
  noise.stream = 0x10000 + static_cast<uint64_t>(placements_);
  context->base_from_tool = base_from_tool;
  context->tool_from_camera = tool_from_camera_;
  return vision::RenderDepth(intrinsics_, base_from_tool * tool_from_camera_, scene, noise);
}

// ---- a folder of captures, and recording one

StatusOr<std::unique_ptr<DirectoryCamera>> DirectoryCamera::Open(
    const std::string& dir, const vision::Transform& tool_from_camera) {
  StatusOr<vision::Intrinsics> in = vision::ReadIntrinsicsJson(dir + "/intrinsics.json");
  if (!in.ok()) return in.status();
  std::unique_ptr<DirectoryCamera> c(new DirectoryCamera());
  c->dir_ = dir;
  c->intrinsics_ = *in;
  c->tool_from_camera_ = tool_from_camera;
  return c;
}

StatusOr<vision::DepthImage> DirectoryCamera::Read(const std::string& stem,
                                                   vision::CaptureContext* context) {
  const std::string png = stem + ".png", json = stem + ".json";
  StatusOr<vision::Transform> pose = vision::ReadTransformJson(json, "base_from_tool");
  if (!pose.ok()) return pose.status();
  StatusOr<vision::DepthImage> image = vision::ReadDepthPng(png, intrinsics_);
  if (!image.ok()) return image.status();
  context->base_from_tool = *pose;
  context->tool_from_camera = tool_from_camera_;
  return image;
}

StatusOr<vision::DepthImage> DirectoryCamera::Capture(vision::CaptureContext* context) {
  return Read(vision::CaptureStem(dir_, "pick", removed_), context);
}

StatusOr<vision::DepthImage> DirectoryCamera::CaptureContainer(int, const vision::Transform&,
                                                               const vision::Transform&,
                                                               vision::CaptureContext* context) {
  return Read(vision::CaptureStem(dir_, "container", placements_ - 1), context);
}

Status RecordingCamera::Write(const std::string& stem, const vision::DepthImage& image,
                              const vision::CaptureContext& context) {
  if (!wrote_intrinsics_) {
    PACKTREE_RETURN_IF_ERROR(
        vision::WriteIntrinsicsJson(dir_ + "/intrinsics.json", image.intrinsics));
    PACKTREE_RETURN_IF_ERROR(vision::WriteTransformJson(
        dir_ + "/tool_from_camera.json", "tool_from_camera", context.tool_from_camera,
        "the camera's calibration of the recorded session"));
    wrote_intrinsics_ = true;
  }
  PACKTREE_RETURN_IF_ERROR(vision::WriteDepthPng(stem + ".png", image));
  return vision::WriteTransformJson(stem + ".json", "base_from_tool", context.base_from_tool);
}

StatusOr<vision::DepthImage> RecordingCamera::Capture(vision::CaptureContext* context) {
  StatusOr<vision::DepthImage> image = inner_.Capture(context);
  if (image.ok())
    PACKTREE_RETURN_IF_ERROR(Write(vision::CaptureStem(dir_, "pick", removed_), *image, *context));
  return image;
}

void RecordingCamera::Removed(const vision::Vec3& grasp) {
  ++removed_;
  inner_.Removed(grasp);
}

void RecordingCamera::Placed(int container, const Box3& placement) {
  ++placements_;
  inner_.Placed(container, placement);
}

StatusOr<vision::DepthImage> RecordingCamera::CaptureContainer(
    int container, const vision::Transform& base_from_tool,
    const vision::Transform& base_from_container, vision::CaptureContext* context) {
  StatusOr<vision::DepthImage> image =
      inner_.CaptureContainer(container, base_from_tool, base_from_container, context);
  if (image.ok())
    PACKTREE_RETURN_IF_ERROR(
        Write(vision::CaptureStem(dir_, "container", placements_ - 1), *image, *context));
  return image;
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

vision::Transform ToVision(const robot::Transform& t) {
  vision::Transform v;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) v.r[3 * r + c] = t.r[r][c];
  v.t = {t.t[0], t.t[1], t.t[2]};
  return v;
}

robot::Transform ToRobot(const vision::Transform& v) {
  robot::Transform t;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) t.r[r][c] = v.r[3 * r + c];
  t.t = {v.t.x, v.t.y, v.t.z};
  return t;
}

// The container check's view pose: the tool pointing down at yaw 0 of the container, the camera
// (tool_from_camera) height_mm above the centre of the container's floor.
vision::Transform ViewPose(const robot::CellConfig& c, const robot::ContainerFrame& frame,
                           const vision::Transform& tool_from_camera, double height_mm) {
  const vision::Transform bc = ToVision(frame.base_from_container);
  const vision::Vec3 centre =
      bc.Apply({c.container_inner_mm[0] / 2000.0, c.container_inner_mm[1] / 2000.0, 0});
  robot::Transform down;
  down.r = robot::ToolDownRotation(frame.base_from_container.r, 0);
  vision::Transform tool = ToVision(down);
  const vision::Vec3 up = bc.ApplyLinear({0, 0, 1});
  tool.t = centre + (height_mm / 1000.0) * up;
  return WithCameraAt(tool, tool_from_camera, up);
}

// The packing state's heights over the container's cells (x-major, grid units).
std::vector<int32_t> ExpectedHeights(const Environment& env, int cells_x, int cells_y) {
  std::vector<int32_t> h(static_cast<size_t>(cells_x) * cells_y);
  for (int x = 0; x < cells_x; ++x)
    for (int y = 0; y < cells_y; ++y) h[x * cells_y + y] = env.state().LandingHeight(x, y, 1, 1);
  return h;
}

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
  vision::ContainerCheckOptions check = options.check;
  if (options.container_check) {
    const Size3& bin = runtime.setting().bin;
    check.grid_mm = config.grid_unit_mm;
    check.cells_x = bin.l;
    check.cells_y = bin.w;
    if (bin.l * config.grid_unit_mm > config.container_inner_mm[0] + 1e-6 ||
        bin.w * config.grid_unit_mm > config.container_inner_mm[1] + 1e-6)
      return InvalidArgument("cell: the container check needs the setting's bin (" +
                             std::to_string(bin.l) + " x " + std::to_string(bin.w) +
                             " units) inside the cell config's container_inner_mm");
  }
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
      camera.Placed(e.container, e.placement);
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
    // The grip: across the box's width, or across its length when only that leaves the fingers
    // room beside it (the gate and the finger check decide; the first refusal is the reason).
    const Size3& bin = runtime.setting().bin;
    const std::vector<int32_t> tops = ExpectedHeights(runtime.environment(), bin.l, bin.w);
    StatusOr<robot::PickPlacePlan> plan = InvalidArgument("no grip");
    std::string refused;
    for (robot::GripAxis axis : {robot::GripAxis::kAcrossWidth, robot::GripAxis::kAcrossLength}) {
      StatusOr<robot::PickPlacePlan> p_axis = robot::PlanPickPlace(config, frame, grasp, *gp, axis);
      Status fits = p_axis.ok() ? robot::CheckPlan(*p_axis, config) : p_axis.status();
      if (fits.ok()) fits = robot::CheckFingers(*p_axis, config, tops, bin.l, bin.w);
      if (fits.ok()) {
        plan = std::move(p_axis);
        break;
      }
      refused += (refused.empty() ? "" : "; ") + fits.message();
    }
    if (!plan.ok()) return stop(robot::Outcome::kRefused, "no grip fits: " + refused);
    Json placed = {{"event", "placed"},
                   {"container", container},
                   {"step", runtime.environment().num_packed()},
                   {"item", {item.l, item.w, item.h}},
                   {"placement", {p.box.x, p.box.y, p.box.z, p.box.l, p.box.w, p.box.h}},
                   {"orientation", gp->orientation},
                   {"grip", robot::ToString(plan->axis)},
                   {"proposal", p.from_proposal}};
    placed.update(measured);
    vision::Transform view;
    if (options.container_check) {  // the program ends above the container, for the camera
      view = ViewPose(config, frame, context.tool_from_camera, options.view_height_mm);
      plan->motions.push_back({robot::Motion::Kind::kMoveJ, robot::PoseFromTransform(ToRobot(view)),
                               config.joint_motion, "container view"});
    }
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
    camera.Placed(container, p.box);
    ++summary.boxes_placed;
    if (options.container_check) {
      vision::CaptureContext at;
      StatusOr<vision::DepthImage> seen =
          camera.CaptureContainer(container, view, ToVision(frame.base_from_container), &at);
      if (!seen.ok()) return seen.status();
      StatusOr<vision::ContainerCheck> c = vision::CheckContainer(
          *seen, at, ToVision(frame.base_from_container),
          ExpectedHeights(runtime.environment(), check.cells_x, check.cells_y), check);
      if (!c.ok()) return c.status();
      PACKTREE_RETURN_IF_ERROR(log.Write({{"event", "container_checked"},
                                          {"container", container},
                                          {"step", runtime.environment().num_packed()},
                                          {"ok", c->ok},
                                          {"differing_cells", c->differing.size()},
                                          {"unobserved_cells", c->unobserved}}));
      if (!c->ok) return stop(robot::Outcome::kRefused, c->message);
    }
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
