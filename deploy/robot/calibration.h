// The cell's calibration files (JSON, docs/deploy_robot.md): the container frame, computed from
// three points taught with the tool, and the cell config. Every error names the file and field.
#pragma once

#include <string>

#include "core/status.h"
#include "deploy/robot/pose.h"

namespace packtree::deploy::robot {

// Three TCP positions (base frame, metres) taught with the tool touching the container's inner
// floor: its corner (the origin), a point along the +x inner wall, and a point on the floor
// toward +y (anywhere off the x line, on the +y side).
struct TaughtPoints {
  Vec3 origin{}, x_point{}, y_point{};
};

// base <- container: origin at the inner floor corner, x and y along the inner walls, z up.
struct ContainerFrame {
  Transform base_from_container;
};

// The frame from three taught points: x along origin -> x_point, z normal to the floor
// (x cross (y_point - origin)), y = z cross x. Refuses points closer than `min_separation_m`
// to the origin or to the x line (degenerate or collinear) and a z axis pointing down
// (the y point on the wrong side: the frame would be left-handed seen from above).
StatusOr<ContainerFrame> ContainerFrameFromPoints(const TaughtPoints& points,
                                                  double min_separation_m = 0.02);

// One motion class's speed and acceleration: joint motions (movej) in rad/s and rad/s^2,
// linear motions (movel) in m/s and m/s^2.
struct SpeedAccel {
  double speed = 0, accel = 0;
};

struct CellConfig {
  double grid_unit_mm = 20;                // one policy grid unit
  Vec3 container_inner_mm{200, 200, 200};  // inner length (x), width (y), height (z)
  double approach_mm = 80;                 // place side: the approach pose above the release
  double retreat_mm = 80;                  // place side: the retreat above the release
  double release_height_mm = 5;            // box bottom above its landing surface at release
  double wall_clearance_mm = 3;            // the fingers' footprint keeps this from the walls
  // false: the container is an area marked on the table, without walls (the seed paper's "a
  // container of 200 x 200 x 200 mm is defined in front of the arm"): the wall clearance is not
  // checked.
  bool container_walls = true;
  // The fingers against the boxes already placed (safety.h's CheckFingers, the cell's grip
  // choice): a box whose top is above the fingertips at the release, less wall_clearance_mm,
  // must not be under the fingers' footprint.
  bool finger_check = true;
  UrPose tcp_offset{0, 0, 0.16, 0, 0, 0};   // flange -> TCP (the gripper's fingertip centre)
  Vec3 workspace_min_m{-0.9, -0.9, -0.05};  // base frame bounds of every TCP position
  Vec3 workspace_max_m{0.9, 0.9, 0.9};
  // The motions the programs use, and the limits the safety gate allows.
  SpeedAccel joint_motion{1.0, 1.4}, linear_motion{0.25, 1.2}, contact_motion{0.05, 0.5};
  SpeedAccel joint_limit{1.5, 3.0}, linear_limit{0.5, 2.0};
  // Gripper (BY-E140): fingers close along the tool's y axis. URScript snippets (any lines).
  std::string gripper_open = "set_tool_digital_out(0, False)";
  std::string gripper_close = "set_tool_digital_out(0, True)";
  double gripper_settle_s = 0.5;        // wait after open / close
  double gripper_max_opening_mm = 140;  // the widest box side it can grip
  double finger_width_mm = 20;          // finger extent across the closing axis
  double finger_thickness_mm = 8;       // finger extent along the closing axis
  double release_gap_mm = 5;            // finger inner face to the box side after opening
  // Pick side: the vision unit gives the top-face centre; the TCP grips `grasp_depth_mm` below it.
  double grasp_depth_mm = 10;
  double pick_approach_mm = 80;  // approach pose above the grasp
  double pick_retreat_mm = 120;  // lift after gripping
};

// Reads and validates the files; the message names the file and the field.
StatusOr<ContainerFrame> ReadContainerFrame(const std::string& path);
StatusOr<CellConfig> ReadCellConfig(const std::string& path);
StatusOr<TaughtPoints> ReadTaughtPoints(const std::string& path);
// Written atomically (temporary file, rename).
Status WriteContainerFrame(const std::string& path, const ContainerFrame& frame);
Status WriteCellConfig(const std::string& path, const CellConfig& config);
// Every field of `config` is in range (the message names the field).
Status ValidateCellConfig(const CellConfig& config);

}  // namespace packtree::deploy::robot
