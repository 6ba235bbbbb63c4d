// Rigid transforms and the UR pose convention. A UrPose is p[x, y, z, rx, ry, rz]: position in
// metres and a rotation vector (axis times angle in radians, angle in [0, pi]). A Transform is
// the 4x4 rigid transform [R t; 0 1]; `a_from_b` maps coordinates in frame b to frame a.
#pragma once

#include <array>
#include <string>

namespace packtree::deploy::robot {

using Vec3 = std::array<double, 3>;
using Mat3 = std::array<std::array<double, 3>, 3>;  // row-major: m[row][col]

struct UrPose {
  double x = 0, y = 0, z = 0, rx = 0, ry = 0, rz = 0;
  Vec3 position() const { return {x, y, z}; }
  Vec3 rotation_vector() const { return {rx, ry, rz}; }
};

struct Transform {
  Mat3 r{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  Vec3 t{0, 0, 0};
};

Vec3 Add(const Vec3& a, const Vec3& b);
Vec3 Sub(const Vec3& a, const Vec3& b);
Vec3 Scale(const Vec3& a, double s);
double Dot(const Vec3& a, const Vec3& b);
Vec3 Cross(const Vec3& a, const Vec3& b);
double Norm(const Vec3& a);

Mat3 MatMul(const Mat3& a, const Mat3& b);
Vec3 MatVec(const Mat3& a, const Vec3& v);
Mat3 Transpose(const Mat3& a);
Mat3 RotationX(double angle);
Mat3 RotationZ(double angle);

// Rodrigues: the rotation of `angle = |v|` about `v / |v|` (identity for v = 0).
Mat3 RotationFromVector(const Vec3& v);
// The rotation vector of a rotation matrix, angle in [0, pi]; accurate near 0 and near pi
// (at exactly pi the axis sign is chosen so its largest component is positive).
Vec3 VectorFromRotation(const Mat3& r);

Transform Compose(const Transform& a_from_b, const Transform& b_from_c);  // a_from_c
Transform Inverse(const Transform& a_from_b);                             // b_from_a
Vec3 Apply(const Transform& a_from_b, const Vec3& p_b);                   // p in frame a
Transform TransformFromPose(const UrPose& pose);
UrPose PoseFromTransform(const Transform& t);

// Largest |R^T R - I| entry and |det R - 1|: how far `r` is from a rotation.
double RotationError(const Mat3& r);
// The angle of the rotation a^T b (the geodesic distance between two rotations), radians.
double RotationDistance(const Mat3& a, const Mat3& b);

// "p[x, y, z, rx, ry, rz]" with 6 decimals (URScript pose literal; -0 printed as 0).
std::string FormatPose(const UrPose& pose);
// A number with 6 decimals, trailing zeros kept (deterministic), -0 printed as 0.
std::string FormatNumber(double value);

}  // namespace packtree::deploy::robot
