// Hand-eye calibration on synthetic board captures with a known camera-to-tool transform.
// Tolerances: the recovered tool_from_camera within 0.3 degrees and 2 mm of the truth (640x480
// board images rendered with 4x4 supersampling, corners to ~0.1 px); the board's pose per image
// within 0.5 degrees and 2 mm.
#include "deploy/vision/handeye.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>

#include "deploy/vision/synthetic.h"

namespace packtree::deploy::vision {
namespace {

const ChessboardSpec kBoard{9, 6, 0.025};
// The board lies on the table, its z axis (into the board) pointing down.
const Transform kBaseFromBoard = ExampleBaseFromBoard();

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
  // Eight arm poses around the board: different heights, tilts about two axes, rolls.
  std::vector<HandEyeSample> samples = SyntheticHandEyeCaptures(in, kBoard, truth, kBaseFromBoard);
  ASSERT_EQ(samples.size(), 8u);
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
  // The captures through a folder (what `packtree calibrate hand-eye` reads): the same result.
  const std::string dir = ::testing::TempDir() + "handeye_dir_" + std::to_string(::getpid());
  ASSERT_EQ(::mkdir(dir.c_str(), 0755), 0);
  samples.pop_back();  // the blank image
  ASSERT_TRUE(WriteHandEyeCaptures(dir, samples).ok());
  StatusOr<std::vector<HandEyeSample>> read = ReadHandEyeCaptures(dir);
  ASSERT_TRUE(read.ok()) << read.status().message();
  ASSERT_EQ(read->size(), samples.size());
  StatusOr<HandEyeResult> from_dir = CalibrateHandEye(*read, in, kBoard);
  ASSERT_TRUE(from_dir.ok()) << from_dir.status().message();
  EXPECT_LT(MaxAbsDifference(from_dir->tool_from_camera, r->tool_from_camera), 1e-9);
  // A pose file missing: the error names it.
  ASSERT_EQ(std::remove((dir + "/board_0002.json").c_str()), 0);
  StatusOr<std::vector<HandEyeSample>> broken = ReadHandEyeCaptures(dir);
  ASSERT_FALSE(broken.ok());
  EXPECT_NE(broken.status().message().find("board_0002.json"), std::string::npos);
  EXPECT_FALSE(ReadHandEyeCaptures(dir + "/none").ok());
  // Too few images is an error that says how many were usable.
  samples.resize(2);
  StatusOr<HandEyeResult> few = CalibrateHandEye(samples, in, kBoard);
  ASSERT_FALSE(few.ok());
  EXPECT_NE(few.status().message().find("found in 2 of 2 images; at least 3"), std::string::npos)
      << few.status().message();
}

}  // namespace
}  // namespace packtree::deploy::vision
