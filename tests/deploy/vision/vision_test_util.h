// The synthetic cell the vision tests share: a D435 at 640x480 on the wrist
// (ExampleToolFromCamera), the tool 0.55 m above the base's z = 0 pointing down, the table plane
// through z = 0.
#pragma once

#include "deploy/vision/camera.h"
#include "deploy/vision/measure.h"
#include "deploy/vision/synthetic.h"

namespace packtree::deploy::vision::testing {

struct TestCell {
  Intrinsics in = D435Intrinsics(640, 480);
  CaptureContext capture;
  SyntheticScene scene;
  // Where the optical axis meets the table (plane frame, metres): put boxes around it.
  double cx = 0, cy = 0;
};

// tilt_deg tilts the table about the base's y axis (the camera stays level).
inline TestCell MakeTestCell(double tilt_deg = 0, double tool_height = 0.55) {
  TestCell cell;
  cell.capture.base_from_tool = DownwardToolPose({0.45, 0.0, tool_height}, 0);
  cell.capture.tool_from_camera = ExampleToolFromCamera();
  cell.scene.base_from_plane = Transform::FromAxisAngle({0, 1, 0}, tilt_deg, {0.45, 0.05, 0});
  const Transform plane_from_camera =
      cell.scene.base_from_plane.Inverse() * cell.capture.BaseFromCamera();
  const Vec3 o = plane_from_camera.Apply({0, 0, 0});
  const Vec3 d = plane_from_camera.ApplyLinear({0, 0, 1});
  const double t = -o.z / d.z;
  cell.cx = o.x + t * d.x;
  cell.cy = o.y + t * d.y;
  return cell;
}

inline SyntheticBox BoxAt(const TestCell& cell, double l_mm, double w_mm, double h_mm, double dx_mm,
                          double dy_mm, double yaw_deg, double bottom_mm = 0) {
  return {l_mm * 1e-3, w_mm * 1e-3,     h_mm * 1e-3, cell.cx + dx_mm * 1e-3, cell.cy + dy_mm * 1e-3,
          yaw_deg,     bottom_mm * 1e-3};
}

inline DepthImage Render(const TestCell& cell, const NoiseModel& noise) {
  return RenderDepth(cell.in, cell.capture.BaseFromCamera(), cell.scene, noise);
}

// A box's top-face centre in the base frame.
inline Vec3 TopCentreBase(const TestCell& cell, const SyntheticBox& b) {
  return cell.scene.base_from_plane.Apply({b.x, b.y, b.bottom + b.h});
}

// |a - b| on the half turn (yaws in [0, 180)).
inline double YawDistance(double a, double b) {
  double d = std::fmod(std::abs(a - b), 180.0);
  return std::min(d, 180.0 - d);
}

}  // namespace packtree::deploy::vision::testing
