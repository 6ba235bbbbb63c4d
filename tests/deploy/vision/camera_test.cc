// Transforms, deprojection, the calibration files and their errors, depth PNGs, the renderer.
#include "deploy/vision/camera.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>

#include "deploy/vision/synthetic.h"

namespace packtree::deploy::vision {
namespace {

std::string TempPath(const std::string& name) {
  return ::testing::TempDir() + "vision_" + std::to_string(::getpid()) + "_" + name;
}

void WriteText(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

TEST(Transform, ComposeInverseAndAxisAngle) {
  const Transform a = Transform::FromAxisAngle({1, 2, 3}, 37, {0.1, -0.2, 0.3});
  const Transform b = Transform::FromAxisAngle({0, 0, 1}, 90, {1, 0, 0});
  EXPECT_LT(MaxAbsDifference(a * a.Inverse(), Transform::Identity()), 1e-12);
  const Vec3 p{0.3, 0.4, -0.5};
  const Vec3 ab = (a * b).Apply(p), a_b = a.Apply(b.Apply(p));
  EXPECT_NEAR(Norm(ab - a_b), 0, 1e-12);
  const Vec3 q = b.ApplyLinear({1, 0, 0});  // 90 degrees about z: x -> y
  EXPECT_NEAR(q.y, 1, 1e-12);
  EXPECT_NEAR(RotationDistanceDegrees(a, a * Transform::FromAxisAngle({0, 1, 0}, 3)), 3, 1e-9);
}

TEST(Deproject, InvertsProject) {
  const Intrinsics in = D435Intrinsics(640, 480);
  const Vec3 p = Deproject(in, 100.25, 400.5, 0.6);
  EXPECT_EQ(p.z, 0.6);
  double u, v;
  Project(in, p, &u, &v);
  EXPECT_NEAR(u, 100.25, 1e-9);
  EXPECT_NEAR(v, 400.5, 1e-9);
  const Vec3 c = Deproject(in, in.ppx, in.ppy, 1.0);  // the principal point is on the axis
  EXPECT_EQ(c.x, 0);
  EXPECT_EQ(c.y, 0);
}

TEST(CalibrationFiles, RoundTrip) {
  const std::string ipath = TempPath("intrinsics.json"), tpath = TempPath("t.json");
  Intrinsics in = D435Intrinsics(424, 240);
  in.depth_scale = 0.0001;
  ASSERT_TRUE(WriteIntrinsicsJson(ipath, in).ok());
  StatusOr<Intrinsics> back = ReadIntrinsicsJson(ipath);
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->width, 424);
  EXPECT_EQ(back->fx, in.fx);
  EXPECT_EQ(back->depth_scale, 0.0001);
  const Transform t = Transform::FromAxisAngle({1, 1, 0}, 12, {0.01, 0.02, -0.03});
  ASSERT_TRUE(WriteTransformJson(tpath, "tool_from_camera", t, "a note").ok());
  StatusOr<Transform> tb = ReadTransformJson(tpath, "tool_from_camera");
  ASSERT_TRUE(tb.ok()) << tb.status().message();
  EXPECT_LT(MaxAbsDifference(*tb, t), 1e-15);
  std::remove(ipath.c_str());
  std::remove(tpath.c_str());
}

TEST(CalibrationFiles, ErrorsNameTheFileAndTheField) {
  const std::string p = TempPath("bad.json");
  struct Case {
    std::string text, want;
  };
  const std::vector<Case> intrinsics_cases = {
      {"{", "bad.json: not valid JSON"},
      {"[1]", "bad.json: expected a JSON object"},
      {R"({"width": 640, "height": 480, "fx": 600, "fy": 600, "ppx": 320, "ppy": 240})",
       "bad.json: missing field 'depth_scale'"},
      {R"({"width": 640.5, "height": 480, "fx": 600, "fy": 600, "ppx": 320, "ppy": 240,
          "depth_scale": 0.001})",
       "field 'width' must be an integer"},
      {R"({"width": 640, "height": 480, "fx": "600", "fy": 600, "ppx": 320, "ppy": 240,
          "depth_scale": 0.001})",
       "field 'fx' must be a number"},
      {R"({"width": 640, "height": 480, "fx": 600, "fy": 600, "ppx": 900, "ppy": 240,
          "depth_scale": 0.001})",
       "field 'ppx' must lie inside the image width"},
      {R"({"width": 640, "height": 480, "fx": 600, "fy": 600, "ppx": 320, "ppy": 240,
          "depth_scale": 0})",
       "field 'depth_scale' must be > 0"},
  };
  for (const Case& c : intrinsics_cases) {
    WriteText(p, c.text);
    StatusOr<Intrinsics> r = ReadIntrinsicsJson(p);
    ASSERT_FALSE(r.ok()) << c.text;
    EXPECT_NE(r.status().message().find(c.want), std::string::npos) << r.status().message();
    EXPECT_EQ(r.status().message().find(p), 0u) << "names the file: " << r.status().message();
  }
  const std::vector<Case> transform_cases = {
      {R"({"other": 1})", "missing field 'tool_from_camera'"},
      {R"({"tool_from_camera": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]})",
       "field 'tool_from_camera' must be a 4x4 matrix"},
      {R"({"tool_from_camera": [[1, 0, 0, 0], [0, 1, 0], [0, 0, 1, 0], [0, 0, 0, 1]]})",
       "row 1 must hold 4 numbers"},
      {R"({"tool_from_camera": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, "x"], [0, 0, 0, 1]]})",
       "row 2 entry 3 is not a finite number"},
      {R"({"tool_from_camera": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]})",
       "the last row must be [0, 0, 0, 1]"},
      {R"({"tool_from_camera": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1.01, 0], [0, 0, 0, 1]]})",
       "not orthonormal"},
      {R"({"tool_from_camera": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -1, 0], [0, 0, 0, 1]]})",
       "not orthonormal with determinant +1"},
  };
  for (const Case& c : transform_cases) {
    WriteText(p, c.text);
    StatusOr<Transform> r = ReadTransformJson(p, "tool_from_camera");
    ASSERT_FALSE(r.ok()) << c.text;
    EXPECT_NE(r.status().message().find(c.want), std::string::npos) << r.status().message();
  }
  std::remove(p.c_str());
  StatusOr<Intrinsics> missing = ReadIntrinsicsJson(TempPath("missing.json"));
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("cannot open"), std::string::npos);
}

TEST(DepthPng, RoundTripAndSizeCheck) {
  Intrinsics in = D435Intrinsics(64, 48);
  DepthImage image;
  image.intrinsics = in;
  for (int i = 0; i < 64 * 48; ++i) image.depth.push_back(static_cast<uint16_t>(i * 21 % 65536));
  const std::string p = TempPath("depth.png");
  ASSERT_TRUE(WriteDepthPng(p, image).ok());
  StatusOr<DepthImage> back = ReadDepthPng(p, in);
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->depth, image.depth);
  in.width = 65;
  StatusOr<DepthImage> wrong = ReadDepthPng(p, in);
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("image is 64x48, the intrinsics say 65x48"),
            std::string::npos);
  std::remove(p.c_str());
}

TEST(RenderDepth, ExactPlaneAndBoxDepthsAndNoiseStatistics) {
  const Intrinsics in = D435Intrinsics(160, 120);
  // The camera 0.5 m above a level plane, looking straight down.
  const Transform base_from_camera = Transform::FromAxisAngle({1, 0, 0}, 180, {0, 0, 0.5});
  SyntheticScene scene;
  scene.boxes.push_back({0.1, 0.1, 0.1, 0, 0, 0, 0});
  const std::vector<double> exact = RenderExactDepth(in, base_from_camera, scene);
  EXPECT_NEAR(exact[60 * 160 + 80], 0.4, 1e-12);  // the box's top
  EXPECT_NEAR(exact[5 * 160 + 5], 0.5, 1e-12);    // the plane (the corner ray is oblique:
                                                  // depth is along the axis, still 0.5)
  NoiseModel noise;
  noise.dropout = 0;
  noise.edge_dropout = 0;
  const DepthImage a = RenderDepth(in, base_from_camera, scene, noise);
  const DepthImage b = RenderDepth(in, base_from_camera, scene, noise);
  EXPECT_EQ(a.depth, b.depth);  // deterministic given the seed
  noise.seed = 2;
  EXPECT_NE(RenderDepth(in, base_from_camera, scene, noise).depth, a.depth);
  // On the plane (depth 0.5 m) the spread is sigma = 0.0025 * 0.25 = 0.625 mm before rounding.
  double sum = 0, sq = 0;
  int n = 0;
  for (int r = 0; r < 120; ++r)
    for (int c = 0; c < 20; ++c) {
      const double d = a.at(r, c) * 1e-3 - 0.5;
      sum += d;
      sq += d * d;
      ++n;
    }
  EXPECT_NEAR(sum / n, 0, 1e-4);
  EXPECT_NEAR(std::sqrt(sq / n), std::sqrt(0.000625 * 0.000625 + 1e-6 / 12), 1.5e-4);
  // Dropouts: the requested share of zeros, and the band at the box's edge.
  noise.dropout = 0.1;
  noise.edge_dropout = 1;
  const DepthImage holes = RenderDepth(in, base_from_camera, scene, noise);
  int zeros = 0;
  for (int r = 0; r < 120; ++r)
    for (int c = 0; c < 20; ++c) zeros += holes.at(r, c) == 0;
  EXPECT_NEAR(zeros / 2400.0, 0.1, 0.03);
  const int edge_col = 80 + static_cast<int>(std::floor(0.05 / 0.4 * in.fx));  // the top's edge
  EXPECT_EQ(holes.at(60, edge_col), 0);
}

}  // namespace
}  // namespace packtree::deploy::vision
