// Box measurement from one depth image of the pick area (docs/deploy_vision.md):
//   deproject -> RANSAC plane (the table) -> points above it -> top faces (a top-view height
//   map split at height steps) -> choose one box (fully visible, highest, reachable) -> length
//   and width from cv::minAreaRect on its top face's metric coordinates, height from the plane
//   (or from the box it is stacked on) -> bias correction -> snap to the grid with a tolerance.
// The entry point for the cell loop is MeasureNextBox.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "core/status.h"
#include "deploy/vision/camera.h"

namespace packtree::deploy::vision {

// Where the arm can grasp: an axis-aligned box in the base frame (metres); unbounded by default.
struct PickRegion {
  double x_min = -std::numeric_limits<double>::infinity();
  double x_max = std::numeric_limits<double>::infinity();
  double y_min = -std::numeric_limits<double>::infinity();
  double y_max = std::numeric_limits<double>::infinity();
  double z_min = -std::numeric_limits<double>::infinity();
  double z_max = std::numeric_limits<double>::infinity();
  bool Contains(Vec3 p) const {
    return p.x >= x_min && p.x <= x_max && p.y >= y_min && p.y <= y_max && p.z >= z_min &&
           p.z <= z_max;
  }
};

struct MeasureOptions {
  // The setting's grid (pct-s1: 20 mm units, sides of 1..5 units).
  double grid_mm = 20;
  int min_units = 1, max_units = 5;
  // A side snaps to k units when |side - k grid| <= snap_tolerance_mm; otherwise the box is
  // reported unmeasurable (never guessed).
  double snap_tolerance_mm = 5;
  // Added to the measured sides and height (mm): minus the median signed error of the
  // uncorrected pipeline on the synthetic D435 scenes (`packtree measure-accuracy --seed 2
  // --scenes 200 --calibrate-bias`, docs/deploy_vision.md; calibrate again on the real cell).
  double bias_length_mm = -0.24, bias_width_mm = -0.32, bias_height_mm = 0;
  // The table plane: RANSAC (seeded, deterministic) then least squares on the inliers.
  int ransac_iterations = 300;
  double plane_inlier_mm = 4;
  double max_plane_tilt_deg = 30;  // from the base frame's z axis (the table is roughly level)
  uint64_t seed = 1;
  // Segmentation.
  double min_height_mm = 8;       // points higher than this above the plane belong to boxes
  double cell_mm = 2;             // the top-view height map's cell (at least 1.5 pixel spacings)
  double level_tolerance_mm = 4;  // neighbouring cells closer in height are one top face
  double min_face_mm2 = 150;      // smaller top faces are ignored (noise, slivers)
  double min_fill = 0.8;          // top face area / its rectangle below this: not a full box
  int border_margin_px = 2;       // a top face this close to the image border is cut
  PickRegion pick_region;
};

// A plane in the camera frame: height(p) = normal . p + offset, normal towards the camera.
struct Plane {
  Vec3 normal{0, 0, -1};
  double offset = 0;
  int inliers = 0;
  double Height(Vec3 p) const { return Dot(normal, p) + offset; }
};
// RANSAC over `points` (camera frame, metres) for the plane with the most inliers whose normal is
// within max_plane_tilt_deg of `up` (the expected up direction in the camera frame), refined by
// least squares on its inliers. Fails when fewer than 3 points or no plane is found.
StatusOr<Plane> FitPlane(const std::vector<Vec3>& points, Vec3 up, const MeasureOptions& options);

// OpenCV 4.6's cv::RotatedRect from minAreaRect: `angle` in (0, 90] degrees, counterclockwise
// in a right-handed (x, y) frame, is the direction of the side called `width` (height is the
// side at angle + 90). This returns length >= width and the length side's yaw in [0, 180).
void NormalizeRect(double rect_width, double rect_height, double rect_angle_deg, double* length,
                   double* width, double* yaw_deg);

// Snapping one side (mm) to the grid: units (0 when it does not snap) and the reason.
struct Snap {
  int units = 0;
  std::string reason;  // empty when it snapped
};
Snap SnapToGrid(double side_mm, const char* side_name, const MeasureOptions& options);

// One top face found above the plane (a box, or the visible part of one).
struct Segment {
  double top_mm = 0;      // the top face's height above the plane
  double support_mm = 0;  // what it stands on: 0 (the plane) or a lower box's top
  double length_mm = 0, width_mm = 0, height_mm = 0;  // bias-corrected, length >= width
  double yaw_deg = 0;      // the length side in the plane frame, [0, 180)
  Vec3 top_centre_camera;  // the top face's centre (camera frame, metres)
  int cells = 0;           // top-view cells of the face
  double fill = 0;         // face area / rectangle area
  std::string rejected;    // why it was not chosen (empty for the chosen one)
};

struct MeasuredBox {
  // Measurable: every side snapped; then *_units hold the grid size. Otherwise `reason` says
  // which side did not snap (or why the face is not a full box) and *_units are 0.
  bool measurable = false;
  std::string reason;
  int length_units = 0, width_units = 0, height_units = 0;  // length >= width
  double length_mm = 0, width_mm = 0, height_mm = 0;        // bias-corrected measurements
  // The grasp: the top face's centre in the base frame (metres) and the length side's yaw about
  // the base z axis in [0, 180) degrees. base_from_top: x along the length side, z = the plane's
  // normal (up), origin the top face's centre.
  Vec3 grasp_position_base;
  double grasp_yaw_deg = 0;
  Transform base_from_top;
  bool stacked = false;  // standing on another box (height measured from that box's top)
  // Everything seen, for the log: every segment (the chosen one at `chosen`) and the plane.
  std::vector<Segment> segments;
  int chosen = -1;
  Plane plane;
};

// Measures the next box to pick: the highest top face that is fully visible (not cut by the
// image border, not next to a higher face, a full rectangle) and whose grasp point lies in the
// pick region. Errors: invalid image, no plane, nothing above the plane, no eligible box (the
// message lists why each face was rejected). An unmeasurable box is a result, not an error.
// The NotFound message of MeasureNextBox when nothing stands on the table: the pick area is empty
// (other NotFound messages: boxes are there but none can be picked).
inline constexpr const char* kEmptyPickArea = "no box above the table plane";
StatusOr<MeasuredBox> MeasureNextBox(const DepthImage& image, const CaptureContext& capture,
                                     const MeasureOptions& options);

// ---- the container check: after a placement, compare the container's measured height map with
// the expected one (the packing state's, in grid units).
struct ContainerCheckOptions {
  double grid_mm = 20;
  int cells_x = 10, cells_y = 10;    // the container's floor in grid cells
  double tolerance_mm = 10;          // half a grid unit by default
  double cell_inner_fraction = 0.6;  // use points in the central part of each cell only
  int min_points = 5;                // fewer points: the cell is unobserved
  // A pixel counts only if its 4 neighbours' depths are within edge_mm of its own (0: all count):
  // flying pixels and the sides of boxes, seen obliquely, are not a top surface. Without it a
  // cell half hidden behind a taller box reads the flying pixels of that box's edge.
  double edge_mm = 4;
  double floor_offset_mm = 0;  // measured height of the empty floor (container frame z)
};
struct ContainerCheck {
  std::vector<double> measured_mm;  // (cells_x * cells_y) x-major (index x * cells_y + y); NaN
                                    // where unobserved
  std::vector<int> differing;       // cell indices beyond the tolerance
  int unobserved = 0;
  bool ok = true;
  std::string message;  // "ok" or the differing cells with measured and expected heights
};
// base_from_container: the container's frame (origin at the inner floor corner, x along
// cells_x, y along cells_y, z up). expected_units: (cells_x * cells_y) x-major heights in units.
StatusOr<ContainerCheck> CheckContainer(const DepthImage& image, const CaptureContext& capture,
                                        const Transform& base_from_container,
                                        const std::vector<int32_t>& expected_units,
                                        const ContainerCheckOptions& options);

}  // namespace packtree::deploy::vision
