// The measurement pipeline on synthetic depth images with a known answer.
// Tolerances: sides and heights within 3 mm of the truth (D435 noise at ~0.5 m, 640x480), yaw
// within 2 degrees, the grasp point within 3 mm, the plane's normal within 0.2 degrees and its
// offset within 1 mm.
#include "deploy/vision/measure.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/deploy/vision/vision_test_util.h"

namespace packtree::deploy::vision {
namespace {

using testing::BoxAt;
using testing::MakeTestCell;
using testing::Render;
using testing::TestCell;
using testing::TopCentreBase;
using testing::YawDistance;

constexpr double kSideTolMm = 3, kYawTolDeg = 2, kGraspTolM = 0.003;

NoiseModel Noisy(uint64_t seed) {
  NoiseModel n;
  n.seed = seed;
  return n;
}

MeasuredBox MeasureOk(const TestCell& cell, const NoiseModel& noise, MeasureOptions o = {}) {
  StatusOr<MeasuredBox> m = MeasureNextBox(Render(cell, noise), cell.capture, o);
  EXPECT_TRUE(m.ok()) << m.status().message();
  return m.ok() ? *m : MeasuredBox{};
}

void ExpectBox(const MeasuredBox& m, const SyntheticBox& truth, const TestCell& cell) {
  const double l = std::max(truth.l, truth.w) * 1e3, w = std::min(truth.l, truth.w) * 1e3;
  EXPECT_NEAR(m.length_mm, l, kSideTolMm);
  EXPECT_NEAR(m.width_mm, w, kSideTolMm);
  EXPECT_NEAR(m.height_mm, truth.h * 1e3, kSideTolMm);
  EXPECT_TRUE(m.measurable) << m.reason;
  EXPECT_EQ(m.length_units, std::lround(l / 20));
  EXPECT_EQ(m.width_units, std::lround(w / 20));
  EXPECT_EQ(m.height_units, std::lround(truth.h * 1e3 / 20));
  const Vec3 top = TopCentreBase(cell, truth);
  EXPECT_NEAR(Norm(m.grasp_position_base - top), 0, kGraspTolM);
  if (l - w > 5) {  // a square top has no long side
    const double truth_yaw = truth.l >= truth.w ? truth.yaw_deg : truth.yaw_deg + 90;
    EXPECT_LT(YawDistance(m.grasp_yaw_deg, truth_yaw), kYawTolDeg)
        << m.grasp_yaw_deg << " vs " << truth_yaw;
  }
}

TEST(FitPlane, RecoversNoisyTiltedPlanes) {
  for (double tilt : {0.0, 4.0, 10.0}) {
    TestCell cell = MakeTestCell(tilt);
    const DepthImage image = Render(cell, Noisy(7));
    std::vector<Vec3> points;
    for (int r = 0; r < image.intrinsics.height; ++r)
      for (int c = 0; c < image.intrinsics.width; ++c)
        if (image.at(r, c))
          points.push_back(Deproject(image.intrinsics, c, r, image.at(r, c) * 1e-3));
    const Transform camera_from_base = cell.capture.BaseFromCamera().Inverse();
    StatusOr<Plane> plane = FitPlane(points, camera_from_base.ApplyLinear({0, 0, 1}), {});
    ASSERT_TRUE(plane.ok()) << plane.status().message();
    // The truth: the plane frame's z axis and origin in the camera frame.
    const Transform camera_from_plane = camera_from_base * cell.scene.base_from_plane;
    const Vec3 n = camera_from_plane.ApplyLinear({0, 0, 1});
    const double offset = -Dot(n, camera_from_plane.t);
    EXPECT_LT(std::acos(std::min(1.0, Dot(n, plane->normal))) * 180 / M_PI, 0.2) << tilt;
    EXPECT_NEAR(plane->offset, offset, 1e-3) << tilt;
    EXPECT_GT(plane->inliers, static_cast<int>(points.size() * 0.9));
  }
}

TEST(FitPlane, IsDeterministicGivenTheSeed) {
  TestCell cell = MakeTestCell(3);
  cell.scene.boxes.push_back(BoxAt(cell, 100, 80, 60, 0, 0, 20));
  const DepthImage image = Render(cell, Noisy(3));
  const StatusOr<MeasuredBox> a = MeasureNextBox(image, cell.capture, {});
  const StatusOr<MeasuredBox> b = MeasureNextBox(image, cell.capture, {});
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->plane.normal.x, b->plane.normal.x);
  EXPECT_EQ(a->plane.offset, b->plane.offset);
  EXPECT_EQ(a->length_mm, b->length_mm);
}

TEST(FitPlane, FailsWithoutPoints) {
  EXPECT_FALSE(FitPlane({{0, 0, 1}, {0, 0.1, 1}}, {0, 0, -1}, {}).ok());
}

TEST(NormalizeRect, FollowsOpenCvsConventionToLengthAndYaw) {
  double l, w, yaw;
  NormalizeRect(20, 60, 90, &l, &w, &yaw);  // OpenCV 4.6 for an x-aligned 60 x 20 rectangle
  EXPECT_EQ(l, 60);
  EXPECT_EQ(w, 20);
  EXPECT_EQ(yaw, 0);
  NormalizeRect(60, 20, 45, &l, &w, &yaw);
  EXPECT_EQ(yaw, 45);
  NormalizeRect(20, 60, 10, &l, &w, &yaw);  // width side at 10 degrees: the long side at 100
  EXPECT_EQ(l, 60);
  EXPECT_EQ(yaw, 100);
}

TEST(SnapToGrid, SnapsWithinToleranceAndReportsOtherwise) {
  MeasureOptions o;  // 20 mm grid, 1..5 units, 5 mm tolerance
  EXPECT_EQ(SnapToGrid(41.0, "length", o).units, 2);
  EXPECT_EQ(SnapToGrid(36.0, "length", o).units, 2);
  EXPECT_EQ(SnapToGrid(103.5, "length", o).units, 5);
  const Snap off = SnapToGrid(50.0, "width", o);
  EXPECT_EQ(off.units, 0);
  EXPECT_NE(off.reason.find("width 50.0 mm is 10.0 mm from the nearest grid size"),
            std::string::npos)
      << off.reason;
  EXPECT_EQ(SnapToGrid(130.0, "height", o).units, 0);  // above the largest side
  EXPECT_EQ(SnapToGrid(8.0, "height", o).units, 0);    // below the smallest
  o.grid_mm = 10;
  o.max_units = 10;
  EXPECT_EQ(SnapToGrid(52.0, "length", o).units, 5);
}

TEST(MeasureNextBox, SingleBox) {
  TestCell cell = MakeTestCell();
  cell.scene.boxes.push_back(BoxAt(cell, 80, 40, 60, 10, -20, 30));
  const MeasuredBox m = MeasureOk(cell, Noisy(1));
  ExpectBox(m, cell.scene.boxes[0], cell);
  EXPECT_FALSE(m.stacked);
}

TEST(MeasureNextBox, RotatedBoxesAroundTheAngleConvention) {
  for (double yaw : {0.0, 0.5, 44.0, 45.0, 46.0, 89.0, 89.7, 90.0, 91.0, 135.0, 179.5}) {
    TestCell cell = MakeTestCell();
    cell.scene.boxes.push_back(BoxAt(cell, 100, 40, 40, 0, 0, yaw));
    SCOPED_TRACE(yaw);
    ExpectBox(MeasureOk(cell, Noisy(11)), cell.scene.boxes[0], cell);
  }
}

TEST(MeasureNextBox, TiltedTable) {
  TestCell cell = MakeTestCell(6);
  cell.scene.boxes.push_back(BoxAt(cell, 60, 60, 100, -30, 20, 10));
  ExpectBox(MeasureOk(cell, Noisy(2)), cell.scene.boxes[0], cell);
}

TEST(MeasureNextBox, TouchingPairPicksTheHigherAndMeasuresItAlone) {
  TestCell cell = MakeTestCell();
  // Two boxes side by side along their common yaw, faces touching.
  const double yaw = 25, c = std::cos(yaw * M_PI / 180), s = std::sin(yaw * M_PI / 180);
  cell.scene.boxes.push_back(BoxAt(cell, 60, 40, 40, 0, 0, yaw));
  cell.scene.boxes.push_back(BoxAt(cell, 40, 40, 80, 50 * c, 50 * s, yaw));  // 30 + 20 apart
  const MeasuredBox m = MeasureOk(cell, Noisy(4));
  ExpectBox(m, cell.scene.boxes[1], cell);
  EXPECT_FALSE(m.stacked);
  EXPECT_EQ(m.segments.size(), 2u);
}

TEST(MeasureNextBox, StackedPairMeasuresTheUpperFromTheLowersTop) {
  TestCell cell = MakeTestCell();
  cell.scene.boxes.push_back(BoxAt(cell, 100, 100, 40, 0, 0, 15));
  cell.scene.boxes.push_back(BoxAt(cell, 60, 40, 20, 5, -3, 40, /*bottom_mm=*/40));
  const MeasuredBox m = MeasureOk(cell, Noisy(5));
  ExpectBox(m, cell.scene.boxes[1], cell);
  EXPECT_TRUE(m.stacked);
  ASSERT_EQ(m.segments.size(), 2u);
  for (size_t k = 0; k < m.segments.size(); ++k) {
    if (static_cast<int>(k) != m.chosen) {
      EXPECT_FALSE(m.segments[k].rejected.empty());
    }
  }
}

TEST(MeasureNextBox, AmbiguousSupportIsReportedNotGuessed) {
  // A 60 x 60 box flush with three sides of a 70 x 60 box below it: only a 10 mm strip of the
  // lower top shows, which is no box by itself. Stacked, or standing beside a hidden box?
  TestCell cell = MakeTestCell();
  cell.scene.boxes.push_back(BoxAt(cell, 70, 60, 40, 0, 0, 0));
  cell.scene.boxes.push_back(BoxAt(cell, 60, 60, 20, -5, 0, 0, /*bottom_mm=*/40));
  const MeasuredBox m = MeasureOk(cell, Noisy(14));
  EXPECT_FALSE(m.measurable);
  EXPECT_NE(m.reason.find("ambiguous support"), std::string::npos) << m.reason;
}

TEST(MeasureNextBox, HolesDoNotChangeTheMeasurement) {
  TestCell cell = MakeTestCell();
  cell.scene.boxes.push_back(BoxAt(cell, 80, 60, 40, 0, 10, 60));
  NoiseModel holes = Noisy(6);
  holes.dropout = 0.08;
  holes.edge_dropout = 0.9;
  ExpectBox(MeasureOk(cell, holes), cell.scene.boxes[0], cell);
}

TEST(MeasureNextBox, BoxCutByTheImageBorderIsNotChosen) {
  TestCell cell = MakeTestCell();
  cell.scene.boxes.push_back(BoxAt(cell, 100, 100, 100, 330, 0, 0));  // past the image's x edge
  cell.scene.boxes.push_back(BoxAt(cell, 40, 40, 40, -40, 0, 0));
  const MeasuredBox m = MeasureOk(cell, Noisy(8));
  ExpectBox(m, cell.scene.boxes[1], cell);
  bool saw_cut = false;
  for (const Segment& s : m.segments) saw_cut |= s.rejected == "cut by the image border";
  EXPECT_TRUE(saw_cut);
  // Alone, the cut box is an error that says why.
  cell.scene.boxes.pop_back();
  StatusOr<MeasuredBox> none = MeasureNextBox(Render(cell, Noisy(8)), cell.capture, {});
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.status().message().find("cut by the image border"), std::string::npos)
      << none.status().message();
}

TEST(MeasureNextBox, OffGridBoxIsReportedUnmeasurable) {
  TestCell cell = MakeTestCell();
  cell.scene.boxes.push_back(BoxAt(cell, 70, 40, 40, 0, 0, 20));  // 3.5 units long
  const MeasuredBox m = MeasureOk(cell, Noisy(9));
  EXPECT_FALSE(m.measurable);
  EXPECT_EQ(m.length_units, 0);
  EXPECT_NE(m.reason.find("length"), std::string::npos) << m.reason;
  EXPECT_NEAR(m.length_mm, 70, kSideTolMm);  // the measurement itself is still reported
}

TEST(MeasureNextBox, OutsideThePickRegionIsNotChosen) {
  TestCell cell = MakeTestCell();
  cell.scene.boxes.push_back(BoxAt(cell, 60, 40, 80, -80, 0, 0));  // higher, but not reachable
  cell.scene.boxes.push_back(BoxAt(cell, 40, 40, 40, 60, 0, 0));
  MeasureOptions o;
  o.pick_region.x_min = TopCentreBase(cell, cell.scene.boxes[1]).x - 0.05;
  ExpectBox(MeasureOk(cell, Noisy(10), o), cell.scene.boxes[1], cell);
  ExpectBox(MeasureOk(cell, Noisy(10)), cell.scene.boxes[0], cell);  // unbounded: the higher
}

TEST(MeasureNextBox, GraspPoseFollowsTheArmPose) {
  // The same box seen from a turned and shifted arm: the grasp in the base frame is unchanged.
  for (double arm_yaw : {0.0, 30.0, -70.0}) {
    TestCell cell = MakeTestCell();
    cell.scene.boxes.push_back(BoxAt(cell, 100, 60, 40, 0, 0, 70));
    cell.capture.base_from_tool = DownwardToolPose({0.45 + 0.01, 0.03, 0.55}, arm_yaw, 3);
    SCOPED_TRACE(arm_yaw);
    const MeasuredBox m = MeasureOk(cell, Noisy(12));
    ExpectBox(m, cell.scene.boxes[0], cell);
    EXPECT_NEAR(m.base_from_top.Column(2).z, 1.0, 1e-3);  // z up
  }
}

TEST(MeasureNextBox, ErrorsNameTheProblem) {
  TestCell cell = MakeTestCell();
  DepthImage empty = Render(cell, Noisy(1));
  StatusOr<MeasuredBox> m = MeasureNextBox(empty, cell.capture, {});
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.status().message().find("no box above the table plane"), std::string::npos);
  empty.depth.pop_back();
  m = MeasureNextBox(empty, cell.capture, {});
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.status().message().find("pixels, the intrinsics say"), std::string::npos);
}

TEST(CheckContainer, DetectsAMovedBox) {
  // The container: 200 x 200 mm floor with 5 mm walls, 10 x 10 cells of 20 mm.
  TestCell cell = MakeTestCell(0, 0.75);
  const Transform base_from_container =
      cell.scene.base_from_plane *
      Transform::FromAxisAngle({0, 0, 1}, 0, {cell.cx - 0.1, cell.cy - 0.1, 0});
  auto place = [&](std::vector<SyntheticBox>* boxes, int x, int y, int l, int w, int h, int z) {
    boxes->push_back({l * 0.02, w * 0.02, h * 0.02, cell.cx - 0.1 + (x + 0.5 * l) * 0.02,
                      cell.cy - 0.1 + (y + 0.5 * w) * 0.02, 0, z * 0.02});
  };
  std::vector<int32_t> expected(100, 0);
  auto expect = [&](int x, int y, int l, int w, int top) {
    for (int i = x; i < x + l; ++i)
      for (int j = y; j < y + w; ++j) expected[i * 10 + j] = top;
  };
  std::vector<SyntheticBox> packed;
  place(&packed, 0, 0, 3, 2, 2, 0);
  expect(0, 0, 3, 2, 2);
  place(&packed, 4, 4, 2, 2, 3, 0);
  expect(4, 4, 2, 2, 3);
  place(&packed, 0, 0, 2, 2, 1, 2);  // stacked on the first
  expect(0, 0, 2, 2, 3);
  for (double a : {0.0, 90.0, 180.0, 270.0}) {  // the walls
    const double c = std::cos(a * M_PI / 180), s = std::sin(a * M_PI / 180);
    packed.push_back({0.21, 0.005, 0.2, cell.cx + 0.1025 * c, cell.cy + 0.1025 * s, a + 90, 0});
  }
  ContainerCheckOptions o;
  cell.scene.boxes = packed;
  StatusOr<ContainerCheck> ok =
      CheckContainer(Render(cell, Noisy(13)), cell.capture, base_from_container, expected, o);
  ASSERT_TRUE(ok.ok()) << ok.status().message();
  EXPECT_TRUE(ok->ok) << ok->message;
  EXPECT_LT(ok->unobserved, 10);
  // The box at (4, 4) slid by one cell in x.
  cell.scene.boxes[1].x += 0.02;
  StatusOr<ContainerCheck> moved =
      CheckContainer(Render(cell, Noisy(13)), cell.capture, base_from_container, expected, o);
  ASSERT_TRUE(moved.ok());
  EXPECT_FALSE(moved->ok);
  std::vector<int> want = {4 * 10 + 4, 4 * 10 + 5, 6 * 10 + 4, 6 * 10 + 5};
  EXPECT_EQ(moved->differing, want) << moved->message;
  EXPECT_NE(moved->message.find("(4,4) measured 0 mm, expected 60 mm"), std::string::npos)
      << moved->message;
  // A wrong-sized expected map is an error naming both sizes.
  expected.pop_back();
  StatusOr<ContainerCheck> bad =
      CheckContainer(Render(cell, Noisy(13)), cell.capture, base_from_container, expected, o);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("has 99 cells, the container 10x10"), std::string::npos);
}

}  // namespace
}  // namespace packtree::deploy::vision
