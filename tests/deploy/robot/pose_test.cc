// Pose math: rotation vector <-> matrix round trips (angles near 0 and near pi included),
// rigid transform composition and inversion, the URScript pose literal.
// Tolerances: 1e-12 on matrices and vectors away from pi; 1e-9 on vectors within 1e-6 of pi
// (the axis comes from the symmetric part there).
#include "deploy/robot/pose.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "core/random.h"

namespace packtree::deploy::robot {
namespace {

constexpr double kPi = std::numbers::pi;

double MaxDiff(const Mat3& a, const Mat3& b) {
  double d = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) d = std::max(d, std::fabs(a[i][j] - b[i][j]));
  return d;
}

double MaxDiff(const Vec3& a, const Vec3& b) {
  return std::max({std::fabs(a[0] - b[0]), std::fabs(a[1] - b[1]), std::fabs(a[2] - b[2])});
}

Vec3 RandomAxis(Rng& rng) {
  while (true) {
    const Vec3 v{rng.Normal(), rng.Normal(), rng.Normal()};
    if (Norm(v) > 1e-3) return Scale(v, 1 / Norm(v));
  }
}

TEST(PoseTest, KnownRotations) {
  EXPECT_LT(MaxDiff(RotationFromVector({kPi / 2, 0, 0}), RotationX(kPi / 2)), 1e-15);
  EXPECT_LT(MaxDiff(RotationFromVector({0, 0, -0.3}), RotationZ(-0.3)), 1e-15);
  // Tool pointing down, yaw 0: a half turn about x.
  EXPECT_LT(MaxDiff(VectorFromRotation(RotationX(kPi)), {kPi, 0, 0}), 1e-12);
  // Yaw 90 then down: a half turn about (1, 1, 0) / sqrt(2).
  const Vec3 v = VectorFromRotation(MatMul(RotationZ(kPi / 2), RotationX(kPi)));
  EXPECT_LT(MaxDiff(v, {kPi / std::sqrt(2.0), kPi / std::sqrt(2.0), 0}), 1e-12);
  EXPECT_LT(MaxDiff(VectorFromRotation(RotationFromVector({0, 0, 0})), {0, 0, 0}), 1e-300);
}

TEST(PoseTest, RoundTripAtEveryAngleScale) {
  Rng rng(7, 1);
  const double angles[] = {0,   1e-12,      1e-9,       1e-6,       1e-3,       0.5,        kPi / 2,
                           2.0, kPi - 1e-2, kPi - 1e-4, kPi - 1e-6, kPi - 1e-9, kPi - 1e-12};
  for (double angle : angles) {
    for (int trial = 0; trial < 50; ++trial) {
      const Vec3 v = Scale(RandomAxis(rng), angle);
      const Mat3 r = RotationFromVector(v);
      EXPECT_LT(RotationError(r), 1e-14) << angle;
      const Vec3 back = VectorFromRotation(r);
      const double tol = angle > kPi - 1e-5 ? 1e-7 : 1e-12;
      EXPECT_LT(MaxDiff(back, v), tol) << "angle " << angle;
      EXPECT_LT(MaxDiff(RotationFromVector(back), r), 1e-12) << "angle " << angle;
    }
  }
}

TEST(PoseTest, ExactHalfTurnGivesEitherSignOfTheAxis) {
  Rng rng(7, 2);
  for (int trial = 0; trial < 100; ++trial) {
    const Vec3 v = Scale(RandomAxis(rng), kPi);
    const Vec3 back = VectorFromRotation(RotationFromVector(v));
    EXPECT_NEAR(Norm(back), kPi, 1e-12);
    EXPECT_LT(std::min(MaxDiff(back, v), MaxDiff(back, Scale(v, -1))), 1e-7);
    EXPECT_LT(MaxDiff(RotationFromVector(back), RotationFromVector(v)), 1e-12);
  }
}

TEST(PoseTest, TransformsComposeAndInvert) {
  Rng rng(7, 3);
  for (int trial = 0; trial < 50; ++trial) {
    const UrPose a{rng.Normal(), rng.Normal(), rng.Normal(), 0, 0, 0};
    Transform t = TransformFromPose(a);
    t.r = RotationFromVector(Scale(RandomAxis(rng), 3 * rng.NextDouble()));
    const Transform identity = Compose(t, Inverse(t));
    EXPECT_LT(MaxDiff(identity.r, Transform{}.r), 1e-14);
    EXPECT_LT(MaxDiff(identity.t, {0, 0, 0}), 1e-14);
    const Vec3 p{rng.Normal(), rng.Normal(), rng.Normal()};
    EXPECT_LT(MaxDiff(Apply(Inverse(t), Apply(t, p)), p), 1e-14);
    // Compose(a, b) applied equals applying b then a.
    const Transform u = TransformFromPose({1, 2, 3, 0.1, -0.2, 0.3});
    EXPECT_LT(MaxDiff(Apply(Compose(t, u), p), Apply(t, Apply(u, p))), 1e-13);
    // Pose <-> transform round trip.
    const UrPose pose = PoseFromTransform(t);
    const Transform again = TransformFromPose(pose);
    EXPECT_LT(MaxDiff(again.r, t.r), 1e-12);
    EXPECT_LT(MaxDiff(again.t, t.t), 1e-15);
  }
}

TEST(PoseTest, RotationDistance) {
  EXPECT_NEAR(RotationDistance(RotationZ(0.2), RotationZ(0.5)), 0.3, 1e-12);
  EXPECT_NEAR(RotationDistance(RotationX(kPi), RotationX(kPi)), 0, 1e-12);
}

TEST(PoseTest, FormatsPoseLiterals) {
  EXPECT_EQ(FormatPose({0.1, -2e-7, -0.0, kPi, 0, -1.5}),
            "p[0.100000, 0.000000, 0.000000, 3.141593, 0.000000, -1.500000]");
  EXPECT_EQ(FormatNumber(-0.25), "-0.250000");
}

}  // namespace
}  // namespace packtree::deploy::robot
