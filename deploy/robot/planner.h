// Placement -> tool poses. A policy placement (grid units, container frame) and the vision
// unit's grasp (base frame) become the motions of one pick-and-place: tool pointing down,
// yaw 0 or 90 degrees in the container by orientation, approach / release / retreat poses.
#pragma once

#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/status.h"
#include "deploy/robot/calibration.h"
#include "deploy/robot/pose.h"

namespace packtree::deploy::robot {

// What the vision unit reports for the box to pick (a plain struct: no dependency on vision).
struct Grasp {
  Vec3 top_center_m{};      // base frame: centre of the box's top face
  double yaw_rad = 0;       // base frame: direction of the box's l side (the item's first side)
  double box_height_m = 0;  // measured height (top face above the pick surface)
};

// A policy placement: min corner and placed sides in grid units, orientation 0 (l along x) or
// 1 (l along y): the only two a top-down two-finger grasp realises.
struct GridPlacement {
  Box3 box;
  int orientation = 0;
};

// The placement of `item` (its sides as measured, l first) placed as `placed` by the policy:
// orientation 0 when the placed sides are (l, w, h), 1 when (w, l, h) (0 for a square
// footprint); InvalidArgument when the placed sides are neither (an orientation that turns
// the item's height, impossible for this cell).
StatusOr<GridPlacement> PlacementOf(const Size3& item, const Box3& placed);

// Which pair of the box's vertical sides the fingers hold: its two l sides (closing across w,
// the default) or its two w sides (closing across l; the tool turned 90 degrees at the pick and
// at the place, so the placement is the same).
enum class GripAxis { kAcrossWidth = 0, kAcrossLength = 1 };
const char* ToString(GripAxis axis);

struct Motion {
  enum class Kind { kMoveJ, kMoveL, kGripperOpen, kGripperClose };
  Kind kind = Kind::kMoveJ;
  UrPose pose;        // TCP target (base frame), kMoveJ / kMoveL
  SpeedAccel speed;   // v= and a= of the move
  std::string label;  // "pick approach", "release", ... (a comment in the script)
};

// One pick-and-place: the motions in order, plus what the safety gate checks at the release.
struct PickPlacePlan {
  std::vector<Motion> motions;
  GridPlacement placement;
  // Container frame, mm: the placed box's footprint centre and the fingers' footprint at release
  // (x0, y0, x1, y1), and the box bottom at the place approach.
  double center_mm[2] = {0, 0};
  double finger_footprint_mm[4] = {0, 0, 0, 0};
  double approach_bottom_mm = 0;
  double grip_width_mm = 0;  // the box side between the fingers
  GripAxis axis = GripAxis::kAcrossWidth;
  double fingertip_release_mm = 0;  // container frame z of the fingertips (the TCP) at release
};

// The TCP rotation pointing down (tool z = -frame z) with tool x at `yaw` about the frame's z.
Mat3 ToolDownRotation(const Mat3& frame, double yaw);

// The motions for picking at `grasp` and placing at `placement`. Refuses (InvalidArgument) an
// orientation other than 0 or 1 or a non-positive box; the safety gate checks everything else.
StatusOr<PickPlacePlan> PlanPickPlace(const CellConfig& config, const ContainerFrame& frame,
                                      const Grasp& grasp, const GridPlacement& placement,
                                      GripAxis axis = GripAxis::kAcrossWidth);

}  // namespace packtree::deploy::robot
