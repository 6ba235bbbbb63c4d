#include "deploy/robot/pose.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace packtree::deploy::robot {

Vec3 Add(const Vec3& a, const Vec3& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
Vec3 Sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 Scale(const Vec3& a, double s) { return {a[0] * s, a[1] * s, a[2] * s}; }
double Dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 Cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double Norm(const Vec3& a) { return std::sqrt(Dot(a, a)); }

Mat3 MatMul(const Mat3& a, const Mat3& b) {
  Mat3 c{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) c[i][j] += a[i][k] * b[k][j];
  return c;
}

Vec3 MatVec(const Mat3& a, const Vec3& v) { return {Dot(a[0], v), Dot(a[1], v), Dot(a[2], v)}; }

Mat3 Transpose(const Mat3& a) {
  Mat3 t{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) t[i][j] = a[j][i];
  return t;
}

Mat3 RotationX(double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  return Mat3{{{1, 0, 0}, {0, c, -s}, {0, s, c}}};
}

Mat3 RotationZ(double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  return Mat3{{{c, -s, 0}, {s, c, 0}, {0, 0, 1}}};
}

Mat3 RotationFromVector(const Vec3& v) {
  const double angle = Norm(v);
  // Near 0 the series of sin(a)/a and (1 - cos a)/a^2 avoids dividing by a tiny angle.
  double a, b;
  if (angle < 1e-6) {
    a = 1 - angle * angle / 6;
    b = 0.5 - angle * angle / 24;
  } else {
    a = std::sin(angle) / angle;
    b = (1 - std::cos(angle)) / (angle * angle);
  }
  const Mat3 k{{{0, -v[2], v[1]}, {v[2], 0, -v[0]}, {-v[1], v[0], 0}}};
  const Mat3 k2 = MatMul(k, k);
  Mat3 r{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r[i][j] = (i == j ? 1.0 : 0.0) + a * k[i][j] + b * k2[i][j];
  return r;
}

Vec3 VectorFromRotation(const Mat3& r) {
  // w = sin(angle) * axis from the antisymmetric part, cos(angle) from the trace.
  const Vec3 w{0.5 * (r[2][1] - r[1][2]), 0.5 * (r[0][2] - r[2][0]), 0.5 * (r[1][0] - r[0][1])};
  const double s = Norm(w);
  const double c = std::clamp(0.5 * (r[0][0] + r[1][1] + r[2][2] - 1), -1.0, 1.0);
  const double angle = std::atan2(s, c);
  if (c > 0) {
    // Angles below 90 degrees: the antisymmetric part is accurate (angle / s -> 1 at 0).
    const double f = s < 1e-12 ? 1.0 : angle / s;
    return Scale(w, f);
  }
  // Near pi the antisymmetric part vanishes; the symmetric part (1 - c) n n^T gives the axis.
  int k = 0;
  for (int i = 1; i < 3; ++i)
    if (r[i][i] > r[k][k]) k = i;
  Vec3 n;
  for (int i = 0; i < 3; ++i) n[i] = 0.5 * (r[i][k] + r[k][i]) - (i == k ? c : 0.0);
  n = Scale(n, 1 / Norm(n));
  if (s > 1e-15) {
    if (Dot(n, w) < 0) n = Scale(n, -1);
  } else {
    int big = 0;
    for (int i = 1; i < 3; ++i)
      if (std::fabs(n[i]) > std::fabs(n[big]) + 1e-12) big = i;
    if (n[big] < 0) n = Scale(n, -1);
  }
  return Scale(n, angle);
}

Transform Compose(const Transform& a_from_b, const Transform& b_from_c) {
  Transform out;
  out.r = MatMul(a_from_b.r, b_from_c.r);
  out.t = Add(MatVec(a_from_b.r, b_from_c.t), a_from_b.t);
  return out;
}

Transform Inverse(const Transform& a_from_b) {
  Transform out;
  out.r = Transpose(a_from_b.r);
  out.t = Scale(MatVec(out.r, a_from_b.t), -1);
  return out;
}

Vec3 Apply(const Transform& a_from_b, const Vec3& p_b) {
  return Add(MatVec(a_from_b.r, p_b), a_from_b.t);
}

Transform TransformFromPose(const UrPose& pose) {
  Transform t;
  t.r = RotationFromVector(pose.rotation_vector());
  t.t = pose.position();
  return t;
}

UrPose PoseFromTransform(const Transform& t) {
  const Vec3 v = VectorFromRotation(t.r);
  return {t.t[0], t.t[1], t.t[2], v[0], v[1], v[2]};
}

double RotationError(const Mat3& r) {
  const Mat3 rtr = MatMul(Transpose(r), r);
  double err = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) err = std::max(err, std::fabs(rtr[i][j] - (i == j ? 1 : 0)));
  const double det = Dot(r[0], Cross(r[1], r[2]));
  return std::max(err, std::fabs(det - 1));
}

double RotationDistance(const Mat3& a, const Mat3& b) {
  return Norm(VectorFromRotation(MatMul(Transpose(a), b)));
}

std::string FormatNumber(double value) {
  if (std::fabs(value) < 5e-7) value = 0;
  char buf[48];
  std::snprintf(buf, sizeof(buf), "%.6f", value);
  return buf;
}

std::string FormatPose(const UrPose& p) {
  return "p[" + FormatNumber(p.x) + ", " + FormatNumber(p.y) + ", " + FormatNumber(p.z) + ", " +
         FormatNumber(p.rx) + ", " + FormatNumber(p.ry) + ", " + FormatNumber(p.rz) + "]";
}

}  // namespace packtree::deploy::robot
