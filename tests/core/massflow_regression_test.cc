// pct-massflow regressions from the 10,000,000-step stress run (docs/reliability.md, cases 5, 7
// and 8). Each case is the pile of a replayed episode, given as its placements (hand state: no
// candidate generation, no random numbers), followed by the placement core accepted although the
// independent checker finds a lower box tipping.
//
// Root cause (all three): a stack whose centre of mass lies exactly on an edge of a contact
// rectangle. The exact centre is on the edge (the load from above arrives at the box's own centre,
// or at the contact centre on the same line), so by the rule no rectangle strictly contains it and
// the stack is split (lever rule / least squares). Core accumulates the stack moment
// incrementally; one unit in the last place put the centre strictly inside one rectangle, and that
// supporter took the whole stack. The checker snaps such decisions onto the boundary (the rule's
// exact answer); core now does the same (core/stability.h, docs/stability.md).
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "core/packing_state.h"
#include "core/setting.h"
#include "core/stability.h"
#include "core/workspace.h"
#include "tests/core/checker.h"

namespace packtree {
namespace {

struct Case {
  std::string setting;
  std::vector<Box3> pile;  // placements of steps 0 .. n-1 (density 1 in all three episodes)
  Box3 last;               // the placement of step n, which tips a lower box
  int32_t tipping_box;     // the box the checker reports
  // The checker reports the tipping box as borderline rather than as a violation (its plain
  // double pass disagrees with its snapped pass); the snapped pass, the rule's exact answer,
  // has it outside its shrunk hull.
  bool checker_borderline = false;
};

Setting MassflowSetting(const std::string& name) {
  StatusOr<Setting> s = NamedSetting(name);
  EXPECT_TRUE(s.ok()) << s.status().message();
  Setting st = *s;
  EXPECT_TRUE(ApplyOverride(st, "stability=pct-massflow").ok());
  return st;
}

// The checker's pile of `boxes` (density 1).
std::vector<testing::PileBox> PileOf(const std::vector<Box3>& boxes) {
  std::vector<testing::PileBox> pile;
  for (int32_t i = 0; i < static_cast<int32_t>(boxes.size()); ++i) {
    const testing::Support sup = testing::ComputeSupportFromBoxes(boxes, i, boxes[i]);
    pile.push_back(
        {boxes[i], static_cast<double>(boxes[i].Volume()), sup.supporters, sup.contacts});
  }
  return pile;
}

// Core's stored stacks against the checker's loads recomputed from scratch: the first box that
// differs (mass relative 1e-9, centre 1e-9 bin units), or "" when all agree.
std::string FirstStackMismatch(const PackingState& st, const std::vector<Box3>& boxes) {
  const testing::PileResult res = testing::EvaluatePile(PileOf(boxes), 1e-9);
  for (int32_t i = 0; i < st.num_boxes(); ++i) {
    const double m = st.stack_mass(i);
    const double cx = 0.5 * st.stack_moment_x(i) / m, cy = 0.5 * st.stack_moment_y(i) / m;
    if (std::abs(m - res.stack_mass[i]) > 1e-9 * (1.0 + std::abs(res.stack_mass[i])) ||
        std::abs(cx - res.com_x[i]) > 1e-9 || std::abs(cy - res.com_y[i]) > 1e-9)
      return "box " + std::to_string(i) + ": core stack " + std::to_string(m) + " at (" +
             std::to_string(cx) + ", " + std::to_string(cy) + "), checker " +
             std::to_string(res.stack_mass[i]) + " at (" + std::to_string(res.com_x[i]) + ", " +
             std::to_string(res.com_y[i]) + ")";
  }
  return "";
}

void RunCase(const Case& c) {
  const Setting s = MassflowSetting(c.setting);
  PackingState st(s);
  Workspace ws(s);
  std::vector<Box3> boxes;
  for (const Box3& b : c.pile) {
    ASSERT_TRUE(IsStable(st, b, 1.0f, ws)) << testing::BoxString(b);
    ASSERT_TRUE(st.Place(b, 1.0f, ws).ok()) << testing::BoxString(b);
    boxes.push_back(b);
    const std::string mismatch = FirstStackMismatch(st, boxes);
    ASSERT_EQ(mismatch, "") << "after step " << boxes.size() - 1;
  }
  // The checker: the pile so far is fine, the last placement tips `tipping_box`.
  ItemSequence items;
  for (const Box3& b : c.pile) items.push_back({{b.l, b.w, b.h}, 1.0f});
  items.push_back({{c.last.l, c.last.w, c.last.h}, 1.0f});
  testing::Checker checker(s, items);
  for (const Box3& b : c.pile) ASSERT_TRUE(checker.Place(b).ok()) << testing::BoxString(b);
  const testing::StepCheck check = checker.Evaluate(c.last);
  const std::string tipping = "box " + std::to_string(c.tipping_box) + " ";
  if (c.checker_borderline) {
    EXPECT_TRUE(check.violations.empty()) << check.ToString();
    ASSERT_EQ(check.borderline.size(), 1u) << check.ToString();
    EXPECT_NE(check.borderline[0].message.find(tipping), std::string::npos) << check.ToString();
  } else {
    ASSERT_EQ(check.violations.size(), 1u) << check.ToString();
    EXPECT_EQ(check.violations[0].kind, testing::ViolationKind::kPileStability);
    EXPECT_NE(check.violations[0].message.find("makes " + tipping), std::string::npos)
        << check.ToString();
    EXPECT_TRUE(check.borderline.empty()) << check.ToString();
  }
  // Core agrees (both paths).
  EXPECT_FALSE(IsStable(st, c.last, 1.0f, ws)) << testing::BoxString(c.last);
  EXPECT_FALSE(IsStableReference(st, c.last, 1.0f, ws)) << testing::BoxString(c.last);
  // Committed anyway (Place leaves stability to the caller), core's incremental loads are the
  // checker's snapped from-scratch loads, which put the tipping box outside its shrunk hull.
  ASSERT_TRUE(st.Place(c.last, 1.0f, ws).ok());
  boxes.push_back(c.last);
  EXPECT_EQ(FirstStackMismatch(st, boxes), "") << "after the last step";
  EXPECT_LT(testing::EvaluatePile(PileOf(boxes), 1e-9).margin[c.tipping_box], -0.1);
}

// Case 5: pct-s1, scheme=ev, seed 1, episode 2149. At step 17 box 17 loads box 15 (stack centre
// (7, 2.5)) at (7, 2.5): the centre stays on the edge x = 7 of box 15's contact with box 4, so
// box 15's stack is split over its 3 supporters by least squares and box 3 gets a negative load
// that already moves its centre out of its hull (x = 10.9, hull [7, 10]); core sent it all to
// box 4 and accepted step 17. The checker called box 3 borderline at step 17 (its plain double
// pass agreed with core) and reported the violation at step 22 (stack 0.57, centre x = 28.5),
// which its snapped pass had failed since step 17. Core now rejects step 17.
TEST(MassflowRegression, Case5CentreOnAContactEdgeOfThreeSupporters) {
  RunCase({"pct-s1",
           {{6, 0, 0, 4, 4, 1},
            {3, 3, 0, 3, 1, 4},
            {3, 5, 0, 2, 5, 2},
            {7, 3, 1, 3, 1, 4},
            {6, 2, 1, 1, 1, 4},
            {2, 5, 2, 4, 2, 5},
            {9, 5, 0, 1, 5, 5},
            {2, 3, 4, 3, 1, 5},
            {0, 5, 0, 2, 5, 4},
            {0, 1, 0, 5, 1, 1},
            {2, 0, 1, 5, 2, 4},
            {3, 5, 7, 4, 1, 2},
            {8, 1, 1, 1, 1, 5},
            {0, 9, 4, 3, 1, 1},
            {2, 7, 2, 4, 2, 2},
            {6, 0, 5, 2, 5, 1},
            {1, 7, 4, 5, 1, 5}},
           {6, 1, 6, 4, 3, 2},
           3,
           /*checker_borderline=*/true});
}

// Case 7: zhao-cut2-o1, scheme=cp, seed 1, episode 744. Step 16 loads box 11 (centre (5, 3), on
// the edge between its contacts with boxes 9 and 10) at (5, 3) through the lever rule: the
// centre stays on the edge, box 11's stack is split 50/50; core sent it all to box 10, so box 9's
// overload went unnoticed.
TEST(MassflowRegression, Case7CentreOnTheEdgeBetweenTwoSupporters) {
  RunCase({"zhao-cut2-o1",
           {{0, 0, 0, 3, 2, 2},
            {0, 0, 2, 5, 2, 2},
            {5, 2, 0, 2, 2, 2},
            {0, 2, 0, 2, 4, 2},
            {0, 6, 0, 2, 2, 4},
            {3, 8, 0, 3, 2, 2},
            {5, 0, 0, 3, 2, 2},
            {5, 0, 2, 2, 2, 2},
            {2, 4, 0, 5, 4, 2},
            {2, 2, 2, 3, 5, 2},
            {5, 2, 2, 3, 2, 2},
            {3, 2, 4, 4, 2, 2},
            {8, 6, 0, 2, 3, 5},
            {0, 0, 4, 5, 2, 2},
            {0, 4, 4, 3, 5, 2},
            {5, 4, 2, 3, 4, 2}},
           {2, 2, 6, 5, 4, 2},
           9});
}

// Case 8: seed-c1 (then named seed-e1), scheme=ems, seed 1, episode 824. Step 20 loads box 19
// (centre x = 56, the edge between its contacts with boxes 3 and 5) at x = 56: the centre stays on
// the edge, so the lever rule splits box 19's stack between boxes 3 and 5, and box 5 tips; core
// sent it all to box 3.
TEST(MassflowRegression, Case8CentreOnTheEdgeBetweenTwoSupportersLargeBin) {
  RunCase({"seed-c1",
           {{0, 89, 0, 22, 11, 49},   {22, 50, 0, 38, 50, 15},  {22, 0, 0, 48, 22, 15},
            {22, 0, 15, 34, 31, 19},  {22, 62, 15, 39, 38, 10}, {56, 0, 15, 10, 32, 19},
            {22, 0, 34, 24, 13, 25},  {0, 42, 0, 14, 47, 23},   {0, 67, 23, 20, 22, 18},
            {73, 30, 0, 27, 37, 22},  {24, 44, 25, 32, 45, 24}, {86, 13, 22, 14, 45, 49},
            {68, 67, 0, 32, 13, 23},  {1, 53, 41, 23, 36, 37},  {24, 58, 49, 40, 36, 23},
            {72, 21, 22, 14, 23, 29}, {85, 32, 71, 15, 26, 13}, {64, 58, 23, 19, 38, 45},
            {5, 27, 0, 17, 15, 20},   {40, 13, 34, 32, 28, 25}},
           {39, 0, 59, 47, 22, 20},
           5});
}

}  // namespace
}  // namespace packtree
