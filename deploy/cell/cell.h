// The online packing loop of the robot cell (docs/deploy.md): capture -> choose and measure a box
// -> decide -> tool poses -> safety gate -> send -> wait for completion -> observe -> next.
// It joins the three units of deploy/: vision (measurement), runtime (the bundle's decisions) and
// robot (poses, URScript, the gate and the links). Every event goes to a JSON-lines log, from which
// a stopped run resumes (RunCell's `resume`), and every container's items and placements go to CSV
// files that `packtree eval` and `packtree render` read.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/status.h"
#include "deploy/robot/calibration.h"
#include "deploy/robot/links.h"
#include "deploy/robot/run.h"
#include "deploy/runtime/runtime.h"
#include "deploy/vision/measure.h"
#include "deploy/vision/synthetic.h"

namespace packtree::deploy::cell {

// Where the depth images of the pick area come from.
class Camera {
 public:
  virtual ~Camera() = default;
  // A depth image of the pick area and the arm pose it was taken at.
  virtual StatusOr<vision::DepthImage> Capture(vision::CaptureContext* context) = 0;
  // The box whose top face is at `grasp` (base frame) left the pick area: placed, or set aside.
  virtual void Removed(const vision::Vec3& grasp) = 0;
  // The box of `placement` (grid units, container frame) was released into container
  // `container` (also for each placement a resume replays).
  virtual void Placed(int container, const Box3& placement) {}
  // The container check (CellOptions::container_check): a depth image of container `container`
  // taken with the arm at `base_from_tool` (the cell's view pose above it) after the last
  // Placed. The default: this camera cannot look at the container (FailedPrecondition).
  virtual StatusOr<vision::DepthImage> CaptureContainer(
      int container, const vision::Transform& base_from_tool,
      const vision::Transform& base_from_container, vision::CaptureContext* context);
};

// A synthetic pick area for tests and demos: the boxes of `items` (grid units; sides times grid_mm,
// the height vertical) on a table, `per_refill` at a time in a row-major layout with a little yaw
// jitter and no two touching, the next batch laid when the table is empty; a D435-like camera
// (vision/synthetic.h) looks down at it from capture_height_m.
struct SyntheticPickOptions {
  double grid_mm = 20;
  int per_refill = 6;
  double pitch_m = 0.13;  // centre to centre of neighbouring boxes
  vision::Vec3 table_center_base{0.45, -0.35, 0.0};
  double capture_height_m = 0.55;  // the tool above the table at capture
  double yaw_jitter_deg = 8;
  vision::NoiseModel noise;
  uint64_t seed = 1;  // jitter and noise
  // The container check's fault: the box of the nudge_placement-th placement of the run (0-based,
  // counted over all containers; -1: none) lands nudge_mm off its placement, along x and y.
  int nudge_placement = -1;
  double nudge_mm[2] = {0, 0};
};
class SyntheticCamera final : public Camera {
 public:
  SyntheticCamera(std::vector<Size3> items, const SyntheticPickOptions& options);
  StatusOr<vision::DepthImage> Capture(vision::CaptureContext* context) override;
  void Removed(const vision::Vec3& grasp) override;
  // Renders the container's boxes as they landed: every placement so far, the nudged one off.
  void Placed(int container, const Box3& placement) override;
  StatusOr<vision::DepthImage> CaptureContainer(int container,
                                                const vision::Transform& base_from_tool,
                                                const vision::Transform& base_from_container,
                                                vision::CaptureContext* context) override;
  // Boxes on the table and not yet laid out.
  int on_table() const { return static_cast<int>(scene_.boxes.size()); }
  int remaining() const { return on_table() + static_cast<int>(items_.size() - next_); }

 private:
  void Refill();
  std::vector<Size3> items_;
  size_t next_ = 0;
  SyntheticPickOptions options_;
  vision::SyntheticScene scene_;
  vision::Intrinsics intrinsics_;
  vision::Transform tool_from_camera_, base_from_tool_;
  int removed_ = 0, refills_ = 0;
  int placements_ = 0;                                     // Placed calls so far
  std::vector<std::vector<vision::SyntheticBox>> landed_;  // per container, container frame
};

// A folder of captures (docs/deploy.md, "A folder of captures"): DIR/intrinsics.json, the k-th
// capture of the pick area DIR/pick_<k>.png (16-bit depth) with DIR/pick_<k>.json
// ({"base_from_tool": 4x4}), k the boxes that left the pick area before it (zero-padded to 4
// digits), and for the container check DIR/container_<n>.png / .json after the n-th placement (from
// 0). tool_from_camera comes from the hand-eye file (`packtree calibrate hand-eye`).
class DirectoryCamera final : public Camera {
 public:
  // Reads DIR/intrinsics.json; errors name the file.
  static StatusOr<std::unique_ptr<DirectoryCamera>> Open(const std::string& dir,
                                                         const vision::Transform& tool_from_camera);
  StatusOr<vision::DepthImage> Capture(vision::CaptureContext* context) override;
  void Removed(const vision::Vec3&) override { ++removed_; }
  void Placed(int, const Box3&) override { ++placements_; }
  StatusOr<vision::DepthImage> CaptureContainer(int container,
                                                const vision::Transform& base_from_tool,
                                                const vision::Transform& base_from_container,
                                                vision::CaptureContext* context) override;

 private:
  DirectoryCamera() = default;
  StatusOr<vision::DepthImage> Read(const std::string& stem, vision::CaptureContext* context);
  std::string dir_;
  vision::Intrinsics intrinsics_;
  vision::Transform tool_from_camera_;
  int removed_ = 0, placements_ = 0;
};

// Passes another camera's images through and writes each into DIR in DirectoryCamera's layout
// (a recorded session that `--camera DIR` plays back). Existing files are overwritten.
class RecordingCamera final : public Camera {
 public:
  RecordingCamera(Camera& inner, std::string dir) : inner_(inner), dir_(std::move(dir)) {}
  StatusOr<vision::DepthImage> Capture(vision::CaptureContext* context) override;
  void Removed(const vision::Vec3& grasp) override;
  void Placed(int container, const Box3& placement) override;
  StatusOr<vision::DepthImage> CaptureContainer(int container,
                                                const vision::Transform& base_from_tool,
                                                const vision::Transform& base_from_container,
                                                vision::CaptureContext* context) override;

 private:
  Status Write(const std::string& stem, const vision::DepthImage& image,
               const vision::CaptureContext& context);
  Camera& inner_;
  std::string dir_;
  int removed_ = 0, placements_ = 0;
  bool wrote_intrinsics_ = false;
};

struct CellOptions {
  int containers = 1;    // containers to fill; a full one starts the next (the operator's word)
  uint64_t seed = 1;     // container k is the runtime's episode TestEpisodeSeed(seed, k), as eval
  bool dry_run = false;  // no robot: every plan is gated and logged, nothing is sent
  std::chrono::milliseconds motion_deadline{30000};
  int max_placements = 0;  // > 0: pause after this many boxes placed in this run (resumable)
  vision::MeasureOptions measure;
  std::string log_path;         // JSON lines, one per event, appended (required)
  std::string items_path;       // the measured items of every container (sequence CSV), or ""
  std::string placements_path;  // the placements made in every container (placements CSV), or ""
  // The container check (vision::CheckContainer): after each placement the program ends at a view
  // pose, the tool down view_height_mm above the container floor's centre (the camera over it),
  // the camera takes the container, and a measured height beyond check.tolerance_mm of the
  // packing state's stops the run ("container check: ..."; the box stays placed and logged, so
  // a resume after the operator put it right goes on).
  bool container_check = false;
  double view_height_mm = 550;
  vision::ContainerCheckOptions check;  // grid_mm and the cells are set from the setting
};

// One line of the log (the fields a resume needs; the log holds more for people).
struct CellEvent {
  std::string event;  // "placed", "set_aside", "container_full", "stopped", "pick_area_empty",
                      // "paused", "container_checked"
  int container = 0;
  Size3 item;          // placed: the measured item (grid units, l >= w)
  Box3 placement;      // placed: where it went (grid units, container frame)
  vision::Vec3 grasp;  // placed / set_aside: the top face's centre (base frame)
};

struct CellSummary {
  int containers = 0;  // containers started
  int boxes_placed = 0, boxes_set_aside = 0;
  bool pick_area_empty = false;
  bool all_full = false;  // stopped because `containers` were full
  bool paused = false;    // stopped after options.max_placements
  // A stop before either: the robot's outcome (kDone otherwise) and the reason.
  robot::Outcome stop = robot::Outcome::kDone;
  std::string stop_reason;
  bool stopped() const { return !stop_reason.empty(); }
};

// Runs the loop on `runtime` until the pick area is empty, `options.containers` are full, or a
// refusal or robot fault stops it (the robot left stopped, the box not observed: it stays in the
// pick area and is measured again on resume). `robot` may be null only with dry_run. resume: the
// events of the earlier run's log (ReadCellLog): its placed boxes are decided again (each decision
// must equal the logged one) and observed, and they and the set-aside ones leave the camera, before
// the loop goes on. Errors (a camera, log or file failure, a resumed decision that differs) name
// what failed; a fault of the robot is a summary with stopped(), not an error.
StatusOr<CellSummary> RunCell(Runtime& runtime, Camera& camera, robot::RobotLink* robot,
                              const robot::CellConfig& config, const robot::ContainerFrame& frame,
                              const CellOptions& options,
                              const std::vector<CellEvent>& resume = {});

// The events of a log written by RunCell. Errors name the file and line.
StatusOr<std::vector<CellEvent>> ReadCellLog(const std::string& path);

// A container frame for the synthetic cell: the container's inner floor corner at
// (0.30, 0.10, 0.0) in the base frame, axes along the base's.
robot::ContainerFrame SyntheticContainerFrame();

}  // namespace packtree::deploy::cell
