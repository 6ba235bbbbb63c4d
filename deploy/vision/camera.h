// The depth camera and the frames of the cell: intrinsics (RealSense D435i conventions), rigid
// transforms, deprojection, depth and gray images, and the calibration files (JSON).
//
// Frames (docs/deploy_vision.md): `base` (the UR5 base), `tool` (the flange/TCP at capture),
// `camera` (the depth camera's optical frame: x right, y down, z forward along the view, the
// RealSense convention). A transform named `a_from_b` maps points in frame b to frame a, so
// base_from_camera = base_from_tool * tool_from_camera. Units: metres and degrees at this boundary.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"

namespace packtree::deploy::vision {

struct Vec3 {
  double x = 0, y = 0, z = 0;
};
inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator*(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline double Dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 Cross(Vec3 a, Vec3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
double Norm(Vec3 a);
Vec3 Normalized(Vec3 a);  // a / |a|; a must not be zero

// A rigid transform: rotation (row-major 3x3, orthonormal, det +1) and translation (metres).
// As a 4x4 matrix it is [r t; 0 0 0 1].
struct Transform {
  std::array<double, 9> r{1, 0, 0, 0, 1, 0, 0, 0, 1};  // (3 x 3) row-major
  Vec3 t;

  static Transform Identity() { return {}; }
  // Rotation about the axis (any length > 0) by `degrees` (right hand), then the translation.
  static Transform FromAxisAngle(Vec3 axis, double degrees, Vec3 translation = {});
  Vec3 Apply(Vec3 p) const;        // r p + t
  Vec3 ApplyLinear(Vec3 v) const;  // r v (directions)
  Transform Inverse() const;
  Vec3 Column(int c) const { return {r[c], r[3 + c], r[6 + c]}; }
};
Transform operator*(const Transform& a, const Transform& b);  // a after b
// The largest |entry| of a's 4x4 minus b's (rotation and metres mixed: a test tolerance).
double MaxAbsDifference(const Transform& a, const Transform& b);
// The angle of a.r^T b.r in degrees and |a.t - b.t| in metres.
double RotationDistanceDegrees(const Transform& a, const Transform& b);
double TranslationDistance(const Transform& a, const Transform& b);

// Depth camera intrinsics, the D435i conventions: z16 depth where 0 means no data and
// depth_m = value * depth_scale; pixel (u, v) = (column, row), (0, 0) the centre of the top-left
// pixel; no distortion (the D435i depth stream reports none: Brown-Conrady with zero coefficients).
struct Intrinsics {
  int width = 640, height = 480;
  double fx = 615, fy = 615, ppx = 319.5, ppy = 239.5;
  double depth_scale = 0.001;  // metres per depth unit (D435i default: 1 mm)
};
// Checks sizes > 0, focal lengths > 0, the principal point inside the image, the scale > 0.
Status ValidateIntrinsics(const Intrinsics& in, const std::string& where);
// The D435i's depth stream at a given resolution (its ~87 x 58 degree field of view).
Intrinsics D435Intrinsics(int width, int height);

// The camera-frame point of pixel (u, v) at depth `depth_m` (along the optical axis).
Vec3 Deproject(const Intrinsics& in, double u, double v, double depth_m);
// The pixel of a camera-frame point with p.z > 0 (the inverse of Deproject).
void Project(const Intrinsics& in, Vec3 p, double* u, double* v);

// A 16-bit depth image, row-major.
struct DepthImage {
  Intrinsics intrinsics;
  std::vector<uint16_t> depth;  // (height x width), 0 = no data
  uint16_t at(int row, int col) const {
    return depth[static_cast<size_t>(row) * intrinsics.width + col];
  }
};
// An 8-bit gray image, row-major (the board images of the hand-eye calibration).
struct GrayImage {
  int width = 0, height = 0;
  std::vector<uint8_t> pixels;  // (height x width)
};

// What the measurement needs besides the image: where the arm was and where the camera sits.
struct CaptureContext {
  Transform base_from_tool;    // the arm pose at capture (from the controller)
  Transform tool_from_camera;  // the hand-eye calibration (handeye.h)
  Transform BaseFromCamera() const { return base_from_tool * tool_from_camera; }
};

// ---- files (JSON). Errors name the file and the field. Writes are atomic (temp file + rename).
// Intrinsics: {"width": 640, "height": 480, "fx": .., "fy": .., "ppx": .., "ppy": ..,
// "depth_scale": 0.001}.
StatusOr<Intrinsics> ReadIntrinsicsJson(const std::string& path);
Status WriteIntrinsicsJson(const std::string& path, const Intrinsics& in);
// A transform file holds one or more named 4x4 matrices (row-major nested arrays, metres), e.g.
// {"tool_from_camera": [[r00, r01, r02, tx], [..], [..], [0, 0, 0, 1]]}. The reader checks the
// shape, the last row and that the rotation is orthonormal with det +1 (within 1e-6).
StatusOr<Transform> ReadTransformJson(const std::string& path, const std::string& field);
// Writes {field: matrix} plus `notes` (a string field, if not empty).
Status WriteTransformJson(const std::string& path, const std::string& field, const Transform& t,
                          const std::string& notes = "");

// 16-bit PNG depth images (the DIR camera and the demos), the intrinsics kept elsewhere.
StatusOr<DepthImage> ReadDepthPng(const std::string& path, const Intrinsics& in);
Status WriteDepthPng(const std::string& path, const DepthImage& image);
// "DIR/STEM_0007": the k-th capture of a folder (the cell's pick_ / container_, the hand-eye
// board_), k zero-padded to 4 digits; add ".png" / ".json".
std::string CaptureStem(const std::string& dir, const std::string& stem, int64_t k);

// 8-bit gray PNG images (the hand-eye board captures); a colour image is converted to gray.
StatusOr<GrayImage> ReadGrayPng(const std::string& path);
Status WriteGrayPng(const std::string& path, const GrayImage& image);

}  // namespace packtree::deploy::vision
