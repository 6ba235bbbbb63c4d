// Hand-eye calibration on synthetic board captures with a known camera-to-tool transform.
// Tolerances: the recovered tool_from_camera within 0.3 degrees and 2 mm of the truth (640x480
// board images rendered with 4x4 supersampling, corners to ~0.1 px); the board's pose per image
// within 0.5 degrees and 2 mm.
#include "deploy/vision/handeye.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>

#include "deploy/vision/synthetic.h"

namespace packtree::deploy::vision {
namespace {

// A camera at `eye` looking at `target`, rolled by `roll_deg` about its optical axis.
Transform LookAt(Vec3 eye, Vec3 target, double roll_deg) {
  const Vec3 z = Normalized(target - eye);
  const Vec3 x0 = Normalized(Cross({0, -1, 0}, z));  // the image's x roughly along base x
  const Vec3 y0 = Cross(z, x0);
  const double a = roll_deg * M_PI / 180;
  const Vec3 x = std::cos(a) * x0 + std::sin(a) * y0, y = Cross(z, x);
  Transform t;
  t.r = {x.x, y.x, z.x, x.y, y.y, z.y, x.z, y.z, z.z};
  t.t = eye;
  return t;
}

const ChessboardSpec kBoard{9, 6, 0.025};
// The board lies on the table, its z axis (into the board) pointing down.
const Transform kBaseFromBoard = Transform::FromAxisAngle({1, 0, 0}, 180, {0.35, 0.1, 0.0});

TEST(DetectBoardPose, RecoversTheBoardPoseAndTheCornerOrder) {
  const Intrinsics in = D435Intrinsics(640, 480);
  const Vec3 centre = kBaseFromBoard.Apply({0.1, 0.0625, 0});
  // Rolls past 90 degrees turn the board upside down in the image: the order must still be ours.
  for (double roll : {0.0, 60.0, 170.0, -120.0}) {
    const Transform base_from_camera = LookAt(centre + Vec3{0.05, -0.08, 0.4}, centre, roll);
    const Transform camera_from_board = base_from_camera.Inverse() * kBaseFromBoard;
    double rms = 0;
    const auto pose =
        DetectBoardPose(RenderChessboard(in, camera_from_board, kBoard), in, kBoard, &rms);
    ASSERT_TRUE(pose.has_value()) << roll;
    EXPECT_LT(RotationDistanceDegrees(*pose, camera_from_board), 0.5) << roll;
    EXPECT_LT(TranslationDistance(*pose, camera_from_board), 0.002) << roll;
    EXPECT_LT(rms, 0.3) << roll;
  }
  // No board in view.
  GrayImage blank{640, 480, std::vector<uint8_t>(640 * 480, 128)};
  EXPECT_FALSE(DetectBoardPose(blank, in, kBoard).has_value());
}

TEST(CalibrateHandEye, RecoversAKnownCameraToToolTransform) {
  const Intrinsics in = D435Intrinsics(640, 480);
  const Transform truth = ExampleToolFromCamera();
  const Vec3 centre = kBaseFromBoard.Apply({0.1, 0.0625, 0});
  // Eight arm poses around the board: different heights, tilts about two axes, rolls.
  const double poses[8][5] = {{0.00, 0.00, 0.40, 0},    {0.10, 0.00, 0.38, 20},
                              {-0.10, 0.02, 0.42, -15}, {0.00, 0.12, 0.40, 35},
                              {0.02, -0.12, 0.36, -30}, {0.08, 0.08, 0.45, 10},
                              {-0.08, -0.08, 0.40, 50}, {0.12, -0.05, 0.42, -45}};
  std::vector<HandEyeSample> samples;
  for (const auto& p : poses) {
    const Transform base_from_camera = LookAt(centre + Vec3{p[0], p[1], p[2]}, centre, p[3]);
    HandEyeSample s;
    s.base_from_tool = base_from_camera * truth.Inverse();
    s.image = RenderChessboard(in, base_from_camera.Inverse() * kBaseFromBoard, kBoard);
    samples.push_back(std::move(s));
  }
  // One image without the board is skipped, not fatal.
  samples.push_back(
      {GrayImage{640, 480, std::vector<uint8_t>(640 * 480, 128)}, Transform::Identity()});
  StatusOr<HandEyeResult> r = CalibrateHandEye(samples, in, kBoard);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->images_used, 8);
  EXPECT_EQ(r->skipped, std::vector<int>{8});
  EXPECT_LT(RotationDistanceDegrees(r->tool_from_camera, truth), 0.3);
  EXPECT_LT(TranslationDistance(r->tool_from_camera, truth), 0.002);
  EXPECT_LT(r->board_spread_mm, 3);
  // The result file reads back.
  const std::string path = ::testing::TempDir() + "handeye_" + std::to_string(::getpid()) + ".json";
  ASSERT_TRUE(WriteHandEyeResult(path, *r).ok());
  StatusOr<Transform> back = ReadTransformJson(path, "tool_from_camera");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_LT(MaxAbsDifference(*back, r->tool_from_camera), 1e-12);
  std::remove(path.c_str());
  // Too few images is an error that says how many were usable.
  samples.resize(2);
  StatusOr<HandEyeResult> few = CalibrateHandEye(samples, in, kBoard);
  ASSERT_FALSE(few.ok());
  EXPECT_NE(few.status().message().find("found in 2 of 2 images; at least 3"), std::string::npos)
      << few.status().message();
}

}  // namespace
}  // namespace packtree::deploy::vision
