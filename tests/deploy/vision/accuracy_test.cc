// The accuracy scenes keep their promises (by kind), a few are measured right end to end, and
// the summary's statistics are computed as documented.
#include "deploy/vision/accuracy.h"

#include <gtest/gtest.h>

#include <cmath>

namespace packtree::deploy::vision {
namespace {

const Intrinsics kIn = D435Intrinsics(640, 480);

bool OnGrid(double side_m) { return std::abs(side_m / 0.02 - std::round(side_m / 0.02)) < 1e-9; }

TEST(MakeRandomScene, IsDeterministicAndKeepsEachKindsPromise) {
  const MeasureOptions o;
  for (uint64_t i = 0; i < 40; ++i) {
    const SceneKind kind = static_cast<SceneKind>(i % kSceneKinds);
    const RandomScene a = MakeRandomScene(kind, kIn, o, 3, i),
                      b = MakeRandomScene(kind, kIn, o, 3, i);
    ASSERT_EQ(a.scene.boxes.size(), b.scene.boxes.size());
    for (size_t k = 0; k < a.scene.boxes.size(); ++k)
      EXPECT_EQ(a.scene.boxes[k].x, b.scene.boxes[k].x);
    const std::vector<SyntheticBox>& boxes = a.scene.boxes;
    SCOPED_TRACE(std::string(SceneKindName(kind)) + " " + std::to_string(i));
    switch (kind) {
      case SceneKind::kSingle:
        ASSERT_EQ(boxes.size(), 1u);
        EXPECT_TRUE(OnGrid(boxes[0].l) && OnGrid(boxes[0].w) && OnGrid(boxes[0].h));
        break;
      case SceneKind::kOffGrid: {
        ASSERT_EQ(boxes.size(), 1u);
        int off = 0;
        for (double s : {boxes[0].l, boxes[0].w, boxes[0].h}) {
          const double mm = s * 1e3, from_grid = std::abs(mm - 20 * std::round(mm / 20));
          if (!OnGrid(s)) {
            ++off;
            EXPECT_GE(from_grid, 8 - 1e-6);
            EXPECT_LE(from_grid, 10 + 1e-6);  // 8..12 mm off one size is 8..10 from the nearest
          }
        }
        EXPECT_EQ(off, 1);
        break;
      }
      case SceneKind::kTouching: {
        ASSERT_EQ(boxes.size(), 2u);
        EXPECT_NE(boxes[0].h, boxes[1].h);
        EXPECT_EQ(boxes[0].yaw_deg, boxes[1].yaw_deg);
        const double c = std::cos(boxes[0].yaw_deg * M_PI / 180),
                     s = std::sin(boxes[0].yaw_deg * M_PI / 180);
        const double along = (boxes[1].x - boxes[0].x) * c + (boxes[1].y - boxes[0].y) * s;
        EXPECT_NEAR(along, 0.5 * (boxes[0].l + boxes[1].l), 1e-12);  // face to face
        break;
      }
      case SceneKind::kStacked: {
        ASSERT_EQ(boxes.size(), 2u);
        const SyntheticBox &lower = boxes[0], &upper = boxes[1];
        EXPECT_EQ(upper.bottom, lower.h);
        const double c = std::cos(lower.yaw_deg * M_PI / 180),
                     s = std::sin(lower.yaw_deg * M_PI / 180);
        const double dx = (upper.x - lower.x) * c + (upper.y - lower.y) * s;
        const double dy = -(upper.x - lower.x) * s + (upper.y - lower.y) * c;
        EXPECT_GE(0.5 * (lower.l - upper.l) - std::abs(dx), 0.010 - 1e-9);  // inset >= 10 mm
        EXPECT_GE(0.5 * (lower.w - upper.w) - std::abs(dy), 0.010 - 1e-9);
        break;
      }
      case SceneKind::kClutter:
        ASSERT_GE(boxes.size(), 3u);
        for (size_t p = 0; p < boxes.size(); ++p)
          for (size_t q = p + 1; q < boxes.size(); ++q)
            EXPECT_GT(std::hypot(boxes[p].x - boxes[q].x, boxes[p].y - boxes[q].y),
                      0.5 * std::hypot(boxes[p].l, boxes[p].w) +
                          0.5 * std::hypot(boxes[q].l, boxes[q].w));
        break;
    }
  }
}

TEST(EvaluateScene, MeasuresEveryKindRight) {
  const MeasureOptions o;
  for (uint64_t i = 0; i < 2 * kSceneKinds; ++i) {
    const SceneKind kind = static_cast<SceneKind>(i % kSceneKinds);
    const SceneOutcome out = EvaluateScene(MakeRandomScene(kind, kIn, o, 5, i), kIn, o);
    EXPECT_EQ(out.result, SceneOutcome::kRight)
        << SceneKindName(kind) << " " << i << ": " << out.note;
    EXPECT_TRUE(out.matched);
    EXPECT_LT(std::abs(out.error_l_mm), 3);
    EXPECT_LT(std::abs(out.error_h_mm), 3);
  }
}

TEST(EvaluateScene, AWrongSnapIsCountedWrong) {
  // A snap tolerance of 15 mm lets the off-grid box (8..10 mm off) snap: that counts as wrong.
  MeasureOptions o;
  o.snap_tolerance_mm = 15;
  const SceneOutcome out =
      EvaluateScene(MakeRandomScene(SceneKind::kOffGrid, kIn, o, 5, 4), kIn, o);
  EXPECT_EQ(out.result, SceneOutcome::kWrong) << out.note;
}

TEST(SummarizeAccuracy, StatisticsAndShares) {
  std::vector<SceneOutcome> outcomes;
  for (int i = 1; i <= 20; ++i) {
    SceneOutcome o;
    o.kind = SceneKind::kSingle;
    o.matched = true;
    o.result = i == 20 ? SceneOutcome::kUnmeasurable : SceneOutcome::kRight;
    o.error_l_mm = i % 2 ? i : -i;  // |errors| 1..20
    outcomes.push_back(o);
  }
  SceneOutcome none;
  none.kind = SceneKind::kStacked;
  outcomes.push_back(none);
  const std::vector<AccuracyRow> rows = SummarizeAccuracy(outcomes);
  ASSERT_EQ(rows.size(), 3u);  // single, stacked, all
  EXPECT_EQ(rows[0].kind, "single");
  EXPECT_EQ(rows[0].l_median, 11);  // the upper median of 1..20
  EXPECT_EQ(rows[0].l_p95, 19);
  EXPECT_EQ(rows[0].l_max, 20);
  EXPECT_DOUBLE_EQ(rows[0].right, 19.0 / 20);
  EXPECT_DOUBLE_EQ(rows[0].unmeasurable, 1.0 / 20);
  EXPECT_EQ(rows[1].kind, "stacked");
  EXPECT_EQ(rows[1].none, 1);
  EXPECT_EQ(rows[1].matched, 0);
  EXPECT_EQ(rows[2].scenes, 21);
  EXPECT_NE(AccuracyMarkdown(rows).find("| all | 21 |"), std::string::npos);
}

}  // namespace
}  // namespace packtree::deploy::vision
