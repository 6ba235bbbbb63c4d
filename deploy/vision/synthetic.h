// A synthetic depth camera for tests and demos: boxes of known size and pose on a (possibly
// tilted) plane, ray-cast per pixel, with a D435-like noise model, holes and quantisation; and a
// chessboard image renderer for the hand-eye calibration test.
#pragma once

#include <cstdint>
#include <vector>

#include "deploy/vision/camera.h"
#include "deploy/vision/handeye.h"

namespace packtree::deploy::vision {

// A box resting on the plane (bottom = 0) or on another box (bottom = that box's top), in the
// plane frame (z = 0 on the plane, z up). Metres and degrees.
struct SyntheticBox {
  double l = 0.04, w = 0.04, h = 0.04;  // l along the box's own x axis
  double x = 0, y = 0;                  // the footprint's centre
  double yaw_deg = 0;                   // the box's x axis from the plane frame's x axis
  double bottom = 0;                    // the bottom face's height above the plane
};

struct SyntheticScene {
  Transform base_from_plane;  // the table: z = 0 of this frame, z pointing up (tilt allowed)
  std::vector<SyntheticBox> boxes;
};

// The D435-like depth noise: sigma(z) = sigma_per_m2 * z^2 (stereo depth error grows with the
// square of the distance; 0.0025 / m gives 0.6 mm at 0.5 m), random dropouts, dropouts next to
// depth jumps (the stereo matcher's invalid band at edges), flying pixels (depths between the
// two sides of a jump) and quantisation to depth_scale.
struct NoiseModel {
  double sigma_per_m2 = 0.0025;  // metres of sigma per metre^2 of depth; 0 = exact depth
  double dropout = 0.01;         // probability that any pixel is invalid (0)
  double edge_dropout = 0.5;     // probability that a pixel next to a depth jump is invalid
  double edge_jump_m = 0.005;    // the depth jump that counts as an edge
  double flying_pixel = 0.3;     // probability that a kept edge pixel mixes its depth with its
                                 // neighbour's across the jump (a "flying pixel")
  uint64_t seed = 1, stream = 0;
};
inline NoiseModel NoNoise() { return {0, 0, 0, 0.005, 0, 1, 0}; }

// The exact depth (metres along the optical axis) of each pixel centre, 0 where the ray hits
// nothing; (height x width) row-major.
std::vector<double> RenderExactDepth(const Intrinsics& in, const Transform& base_from_camera,
                                     const SyntheticScene& scene);
// The depth image the camera would deliver: exact depth, noise, holes, quantisation.
DepthImage RenderDepth(const Intrinsics& in, const Transform& base_from_camera,
                       const SyntheticScene& scene, const NoiseModel& noise);

// A printed chessboard (handeye.h's ChessboardSpec: black outer corner squares, a white margin
// one square wide) in front of a gray background, supersampled `supersample`^2 times per pixel.
GrayImage RenderChessboard(const Intrinsics& in, const Transform& camera_from_board,
                           const ChessboardSpec& board, int supersample = 4);

// A camera at `eye` (base frame) looking at `target`, rolled by `roll_deg` about its optical
// axis (roll 0: the image's x roughly along the base's x).
Transform LookAt(Vec3 eye, Vec3 target, double roll_deg);

// The board captures an integrator would take for the hand-eye calibration, rendered: a board
// lying on the table at base_from_board (z into the board, pointing down), eight arm poses around
// it (0.36-0.45 m above it, tilted about two axes, rolled from -45 to 50 degrees), each image
// seen by a camera at tool_from_camera on the tool.
std::vector<HandEyeSample> SyntheticHandEyeCaptures(const Intrinsics& in,
                                                    const ChessboardSpec& board,
                                                    const Transform& tool_from_camera,
                                                    const Transform& base_from_board);
// The board of SyntheticHandEyeCaptures' demo: on the table at (0.35, 0.10) m, facing up.
Transform ExampleBaseFromBoard();

// A typical wrist mount: the optical axis along the tool's z, the camera 60 mm off the flange
// axis (tool -y) and 40 mm forward (tool z).
Transform ExampleToolFromCamera();
// The arm pose that puts the tool at `tool_position` (base frame) pointing down (tool z = base
// -z), turned by `yaw_deg` about the base z axis and tilted by `tilt_deg` about the base x axis.
Transform DownwardToolPose(Vec3 tool_position, double yaw_deg, double tilt_deg = 0);

}  // namespace packtree::deploy::vision
