// Camera-to-tool (hand-eye, eye-in-hand) calibration from chessboard images taken at several arm
// poses: detect the corners (cv::findChessboardCorners + cv::cornerSubPix), the board's pose per
// image (cv::solvePnP), then cv::calibrateHandEye with the arm poses. docs/deploy_vision.md gives
// the integrator's procedure.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/status.h"
#include "deploy/vision/camera.h"

namespace packtree::deploy::vision {

// A chessboard of (cols + 1) x (rows + 1) squares; cols x rows inner corners. The board frame's
// origin is the first inner corner, x along a row of corners (cols), y along the rows, z into the
// board (so a board facing the camera has camera_from_board's rotation near the identity). The
// outer square touching the origin corner is black; with cols odd and rows even (the default)
// the board has no 180-degree symmetry and the detected corner order is made unique by it.
struct ChessboardSpec {
  int cols = 9, rows = 6;
  double square_m = 0.025;
};

// camera_from_board from one image, or nullopt when the board is not found (all corners).
// `reprojection_px` (optional) receives the RMS reprojection error of the corners.
std::optional<Transform> DetectBoardPose(const GrayImage& image, const Intrinsics& in,
                                         const ChessboardSpec& board,
                                         double* reprojection_px = nullptr);

struct HandEyeSample {
  GrayImage image;
  Transform base_from_tool;  // the arm pose when the image was taken
};

struct HandEyeResult {
  Transform tool_from_camera;
  int images_used = 0;
  std::vector<int> skipped;        // sample indices where the board was not found
  double reprojection_rms_px = 0;  // over all corners of the used images
  // The board is fixed in the base frame: the spread of base_from_board over the images (the
  // largest distance of one image's board origin from their mean) checks the result.
  double board_spread_mm = 0;
};

// Needs >= 3 samples with the board found and arm rotations about at least two different axes.
StatusOr<HandEyeResult> CalibrateHandEye(const std::vector<HandEyeSample>& samples,
                                         const Intrinsics& in, const ChessboardSpec& board);

// Writes {"tool_from_camera": 4x4, "notes": "..."} (camera.h's transform file).
Status WriteHandEyeResult(const std::string& path, const HandEyeResult& result);

// A folder of board captures (`packtree calibrate hand-eye`): board_<k>.png (8-bit gray, or
// colour converted to gray) and board_<k>.json ({"base_from_tool": 4x4, metres}) for k = 0, 1,
// ... zero-padded to 4 digits, up to the first missing image. Errors name the file.
StatusOr<std::vector<HandEyeSample>> ReadHandEyeCaptures(const std::string& dir);
Status WriteHandEyeCaptures(const std::string& dir, const std::vector<HandEyeSample>& samples);

}  // namespace packtree::deploy::vision
