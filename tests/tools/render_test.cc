// Pictures of packings: image sizes, and pixels of a known packing at a few places (the top face
// of a box in the isometric view, the empty floor, the height map inside and outside a box). No
// golden image: the expected colours come from the palette functions and the projection.
#include "tools/render.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>

namespace packtree::render {
namespace {

cv::Vec3b At(const cv::Mat& img, const cv::Point2d& p) {
  return img.at<cv::Vec3b>(static_cast<int>(std::lround(p.y)), static_cast<int>(std::lround(p.x)));
}

const Size3 kBin{10, 10, 10};
// Three boxes: a 5x5x5 cube at the origin, a 4x10x2 slab on the right, a 2x2x3 box on the cube.
const std::vector<Box3> kBoxes = {{0, 0, 0, 5, 5, 5}, {6, 0, 0, 4, 10, 2}, {1, 1, 5, 2, 2, 3}};

TEST(Render, PanelAndSheetSizes) {
  const cv::Mat one = RenderEpisode(kBin, kBoxes, "x");
  EXPECT_EQ(one.cols, kPanelWidth);
  EXPECT_EQ(one.rows, kPanelHeight);
  EXPECT_EQ(one.type(), CV_8UC3);
  const cv::Mat sheet = RenderSheet({one, RenderEpisode(kBin, {}, "y"), one});
  EXPECT_EQ(sheet.cols, 3 * kPanelWidth);
  EXPECT_EQ(sheet.rows, kPanelHeight);
}

TEST(Render, IsometricViewShowsTopFacesByArrivalAndTheFloor) {
  const cv::Mat img = RenderEpisode(kBin, kBoxes, "test");
  const PanelLayout lay(kBin);
  // Top face of the cube, away from the small box on it: arrival colour of box 0 of 3.
  EXPECT_EQ(At(img, lay.Iso(4.0, 4.0, 5)), ArrivalColor(0, 3));
  // Top of the small box (last to arrive) and of the slab.
  EXPECT_EQ(At(img, lay.Iso(2.0, 2.0, 8)), ArrivalColor(2, 3));
  EXPECT_EQ(At(img, lay.Iso(8.0, 5.0, 2)), ArrivalColor(1, 3));
  // Empty floor at the back left: no box lies on its line of sight (direction (1, 1, 1)).
  EXPECT_EQ(At(img, lay.Iso(3.0, 8.0, 0)), kFloorColor);
  // Outside the bin's silhouette: background.
  EXPECT_EQ(img.at<cv::Vec3b>(5, kIsoWidth - 5), kBackground);
  // Different arrival order, different colour: the ramp is not constant.
  EXPECT_NE(ArrivalColor(0, 3), ArrivalColor(2, 3));
}

TEST(Render, TopViewShowsTheHeightMap) {
  const cv::Mat img = RenderEpisode(kBin, kBoxes, "test");
  const PanelLayout lay(kBin);
  EXPECT_EQ(At(img, lay.Top(4.0, 4.0)), HeightColor(5, 10));  // cube
  EXPECT_EQ(At(img, lay.Top(2.0, 2.0)), HeightColor(8, 10));  // the box on the cube
  EXPECT_EQ(At(img, lay.Top(8.0, 7.0)), HeightColor(2, 10));  // slab
  EXPECT_EQ(At(img, lay.Top(2.5, 8.0)), HeightColor(0, 10));  // empty floor
  EXPECT_NE(HeightColor(8, 10), HeightColor(5, 10));
}

TEST(Render, DecisionColoursSchemeLeavesProposalsAndTheChoice) {
  const Size3 bin{10, 10, 10};
  const std::vector<Box3> packed = {{0, 0, 0, 5, 5, 5}};
  const std::vector<Leaf> leaves = {{{5, 0, 0, 3, 3, 2}, false, false},  // a scheme leaf
                                    {{0, 6, 0, 4, 4, 2}, true, false},   // a proposal
                                    {{6, 6, 0, 4, 4, 3}, true, true}};   // the chosen proposal
  const cv::Mat img = RenderDecision(bin, packed, leaves, "decision");
  const PanelLayout lay(bin);
  // Outlines 2 px wide on the footprints' edges; the chosen footprint is filled.
  EXPECT_EQ(At(img, lay.Top(6.5, 0.0) + cv::Point2d(0, -1)), kSchemeLeafColor);
  EXPECT_EQ(At(img, lay.Top(2.0, 10.0) + cv::Point2d(0, 1)), kProposalLeafColor);
  EXPECT_EQ(At(img, lay.Top(8.0, 8.0)), kChosenLeafColor);
  // Inside a non-chosen footprint the height map shows through.
  EXPECT_EQ(At(img, lay.Top(2.0, 8.0)), HeightColor(0, 10));
  EXPECT_EQ(At(img, lay.Top(2.5, 2.5)), HeightColor(5, 10));
}

TEST(Render, CaptionCountsItemsAndUtilization) {
  // 125 + 80 + 12 = 217 of 1000.
  EXPECT_EQ(EpisodeCaption(7, kBin, kBoxes), "seq 7: 3 items, utilization 21.7%");
}

TEST(Render, PngRoundTrip) {
  const cv::Mat img = RenderEpisode(kBin, kBoxes, "test");
  const std::string path = ::testing::TempDir() + "render_test.png";
  ASSERT_TRUE(cv::imwrite(path, img));
  const cv::Mat back = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_EQ(back.size(), img.size());
  EXPECT_EQ(cv::norm(back, img, cv::NORM_INF), 0.0);  // PNG is lossless
  std::remove(path.c_str());
}

}  // namespace
}  // namespace packtree::render
