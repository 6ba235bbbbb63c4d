// The container frame from three taught points (known answer, noisy points, degenerate points
// refused) and the calibration files (round trips; errors naming the file and the field).
// Tolerances: 1e-12 for exact points; for +-0.5 mm noise on a 180 mm / 150 mm teaching
// triangle, 1 mm on the origin and 0.012 rad on the rotation (the worst case is about
// 2 * 0.5 mm / 150 mm per axis, summed over the two axes that tilt).
#include "deploy/robot/calibration.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <numbers>

#include "core/random.h"

namespace packtree::deploy::robot {
namespace {

Transform TrueFrame() {
  Transform t;
  t.r = MatMul(RotationZ(0.52), RotationFromVector({0.01, -0.02, 0}));  // yawed, slightly tilted
  t.t = {0.45, -0.12, 0.03};
  return t;
}

TaughtPoints PointsOf(const Transform& t) {
  return {Apply(t, {0, 0, 0}), Apply(t, {0.18, 0, 0}), Apply(t, {0.05, 0.15, 0})};
}

// Per process, so two builds' tests running at once do not share files.
std::string TempPath(const std::string& name) {
  return testing::TempDir() + "/robot_" + std::to_string(::getpid()) + "_" + name;
}

void WriteText(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

TEST(ContainerCalibrationTest, RecoversAKnownFrame) {
  const Transform truth = TrueFrame();
  StatusOr<ContainerFrame> f = ContainerFrameFromPoints(PointsOf(truth));
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_LT(RotationDistance(f->base_from_container.r, truth.r), 1e-12);
  EXPECT_LT(Norm(Sub(f->base_from_container.t, truth.t)), 1e-12);
  EXPECT_LT(RotationError(f->base_from_container.r), 1e-14);
}

TEST(ContainerCalibrationTest, NoisyPointsStayClose) {
  const Transform truth = TrueFrame();
  Rng rng(18, 4);
  double worst_angle = 0;
  for (int trial = 0; trial < 200; ++trial) {
    TaughtPoints p = PointsOf(truth);
    for (Vec3* v : {&p.origin, &p.x_point, &p.y_point})
      for (double& c : *v) c += (rng.NextDouble() - 0.5) * 0.001;  // +-0.5 mm
    StatusOr<ContainerFrame> f = ContainerFrameFromPoints(p);
    ASSERT_TRUE(f.ok()) << f.status().message();
    EXPECT_LT(Norm(Sub(f->base_from_container.t, truth.t)), 0.001);
    worst_angle = std::max(worst_angle, RotationDistance(f->base_from_container.r, truth.r));
    EXPECT_LT(RotationError(f->base_from_container.r), 1e-12);
  }
  EXPECT_LT(worst_angle, 0.012);
  EXPECT_GT(worst_angle, 0.0);  // the noise did reach the frame
}

TEST(ContainerCalibrationTest, RefusesDegeneratePoints) {
  const TaughtPoints good = PointsOf(TrueFrame());
  TaughtPoints same = good;
  same.x_point = Add(good.origin, {0.005, 0, 0});
  StatusOr<ContainerFrame> f = ContainerFrameFromPoints(same);
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.status().message().find("x point"), std::string::npos) << f.status().message();

  TaughtPoints collinear = good;
  collinear.y_point = Add(good.origin, Scale(Sub(good.x_point, good.origin), 0.5));
  f = ContainerFrameFromPoints(collinear);
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.status().message().find("collinear"), std::string::npos) << f.status().message();

  TaughtPoints mirrored = PointsOf(TrueFrame());
  mirrored.y_point = Apply(TrueFrame(), {0.05, -0.15, 0});  // on the -y side
  f = ContainerFrameFromPoints(mirrored);
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.status().message().find("+y side"), std::string::npos) << f.status().message();
}

TEST(CalibrationFilesTest, ContainerFrameRoundTrip) {
  ContainerFrame frame;
  frame.base_from_container = TrueFrame();
  const std::string path = TempPath("container.json");
  ASSERT_TRUE(WriteContainerFrame(path, frame).ok());
  StatusOr<ContainerFrame> back = ReadContainerFrame(path);
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_LT(RotationDistance(back->base_from_container.r, frame.base_from_container.r), 1e-12);
  EXPECT_LT(Norm(Sub(back->base_from_container.t, frame.base_from_container.t)), 1e-15);
}

TEST(CalibrationFilesTest, CellConfigRoundTrip) {
  CellConfig c;
  c.grid_unit_mm = 25;
  c.tcp_offset = {0, 0, 0.2, 0, 0, 0.1};
  c.linear_limit = {0.4, 1.5};
  c.gripper_close = "rq_close()\nsleep(0.1)";
  const std::string path = TempPath("cell.json");
  ASSERT_TRUE(WriteCellConfig(path, c).ok());
  StatusOr<CellConfig> back = ReadCellConfig(path);
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->grid_unit_mm, 25);
  EXPECT_EQ(back->tcp_offset.z, 0.2);
  EXPECT_EQ(back->tcp_offset.rz, 0.1);
  EXPECT_EQ(back->linear_limit.speed, 0.4);
  EXPECT_EQ(back->linear_limit.accel, 1.5);
  EXPECT_EQ(back->gripper_close, c.gripper_close);
  EXPECT_EQ(back->container_inner_mm, c.container_inner_mm);
}

// The message of reading `text` from a file names the file and contains `field`.
void ExpectCellError(const std::string& name, const std::string& text, const std::string& field) {
  const std::string path = TempPath(name);
  WriteText(path, text);
  StatusOr<CellConfig> c = ReadCellConfig(path);
  ASSERT_FALSE(c.ok()) << name;
  EXPECT_NE(c.status().message().find(path), std::string::npos) << c.status().message();
  EXPECT_NE(c.status().message().find(field), std::string::npos) << c.status().message();
}

TEST(CalibrationFilesTest, CellConfigErrorsNameFileAndField) {
  const std::string path = TempPath("cell_base.json");
  ASSERT_TRUE(WriteCellConfig(path, CellConfig{}).ok());
  std::ifstream in(path);
  const std::string good((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    const size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return s.replace(at, from.size(), to);
  };
  ExpectCellError("bad_type.json", replace("\"grid_unit_mm\": 20.0", "\"grid_unit_mm\": \"20\""),
                  "grid_unit_mm");
  ExpectCellError("bad_value.json", replace("\"grid_unit_mm\": 20.0", "\"grid_unit_mm\": -1"),
                  "grid_unit_mm");
  ExpectCellError("unknown.json", replace("\"grid_unit_mm\"", "\"grid_unit\""), "grid_unit");
  ExpectCellError("missing.json", replace("\"grid_unit_mm\": 20.0,", ""), "grid_unit_mm");
  ExpectCellError("short_array.json",
                  replace("\"container_inner_mm\": [\n    200.0,", "\"container_inner_mm\": ["),
                  "container_inner_mm");
  ExpectCellError("not_json.json", "{ nope", "not valid JSON");
  EXPECT_EQ(ReadCellConfig(TempPath("absent.json")).status().code(), StatusCode::kNotFound);
}

TEST(CalibrationFilesTest, ContainerFrameErrors) {
  const std::string path = TempPath("frame_bad.json");
  WriteText(path, R"({"base_from_container": [[1,0,0,0],[0,2,0,0],[0,0,1,0],[0,0,0,1]]})");
  StatusOr<ContainerFrame> f = ReadContainerFrame(path);
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.status().message().find("not a rotation"), std::string::npos);
  EXPECT_NE(f.status().message().find("base_from_container"), std::string::npos);
  WriteText(path, R"({"base_from_container": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,1,1]]})");
  f = ReadContainerFrame(path);
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.status().message().find("'base_from_container'[3]: the last row"), std::string::npos);
  WriteText(path, R"({"base_from_container": [[1,0,0,0],[0,1,0,0],[0,0,1,0]]})");
  EXPECT_FALSE(ReadContainerFrame(path).ok());
}

TEST(CalibrationFilesTest, TaughtPointsFile) {
  const std::string path = TempPath("points.json");
  WriteText(path, R"({"origin": [0.4, 0, 0.02], "x_point": [0.58, 0, 0.02],
                      "y_point": [0.45, 0.15, 0.02]})");
  StatusOr<TaughtPoints> p = ReadTaughtPoints(path);
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_EQ(p->x_point[0], 0.58);
  WriteText(path, R"({"origin": [0.4, 0], "x_point": [0.58, 0, 0.02], "y_point": [0, 1, 0]})");
  p = ReadTaughtPoints(path);
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().message().find("field 'origin'"), std::string::npos);
}

}  // namespace
}  // namespace packtree::deploy::robot
