// An independent brute-force checker for packing episodes, written from the specifications only
// (DESIGN.md and the comments of core/*.h), never from core/*.cc. It shares nothing with the fast
// implementation beyond the plain header types (Box3, Size3, Item, Setting and its enums): every
// geometric predicate, the landing height, the orientation sets, the support statistics, the
// convex hulls and the pct-massflow load propagation are re-derived here in the simplest form.
//
// What it checks for every placement k (a placement is the front-left-bottom corner and the size
// as placed, Box3{x, y, z, l, w, h}):
//   sequence      placement k is item k (the packed items are a prefix of the sequence);
//   orientation   the size is item k in an allowed orientation (1: as given; 2: (l,w,h) or
//                 (w,l,h); 6: any permutation of the three sides);
//   containment   the box lies in [0, L) x [0, W) x [0, H) with positive sides;
//   overlap       no two boxes share volume (a voxel grid for bins of at most 64^3 units,
//                 pairwise interval tests otherwise);
//   landing       z is the highest top among earlier boxes whose footprint interiors overlap the
//                 box's footprint (0 on the floor): the item fell from above;
//   stability     the setting's rule at the time of placement (zhao-area, com-hull: the new box;
//                 pct-massflow: every box of the pile, loads recomputed from scratch top-down).
// and, for a whole episode, utilization = packed volume / bin volume against a reported value.
//
// Exactness. Everything is integer except the pct-massflow loads. A box carrying no load has its
// centre of mass at its footprint centre, a half-integer: its hull test is done in exact integer
// arithmetic (doubled coordinates; the 10% shrink toward the mean of n hull vertices is exact in
// coordinates scaled by 10n). A loaded box's centre of mass is a double: a decision closer than
// `tolerance` to a boundary (shrunk hull edge, contact-rectangle edge, the m != 0 test of the
// least-squares rows) is "near". The pile is then evaluated twice, once with near values snapped
// onto the boundary and once with plain double comparisons; a box whose verdict differs between
// the two, or whose own hull test is near, is reported as *borderline*, not as a violation.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/item_source.h"
#include "core/setting.h"

namespace packtree::testing {

enum class ViolationKind {
  kSequence,       // more placements than items
  kOrientation,    // size is not the item in an allowed orientation
  kContainment,    // outside the bin or non-positive size
  kOverlap,        // shares volume with an earlier box
  kLanding,        // z is not the landing height (floating or sunk)
  kStability,      // the new box fails the setting's stability rule
  kPileStability,  // pct-massflow: an earlier box tips under the new load
  kGripper,        // Setting::gripper: no room for the fingers beside the new box
  kUtilization,    // reported utilization differs from the checker's
};
const char* KindName(ViolationKind kind);

struct Violation {
  int32_t step = -1;  // placement index k (-1: the whole episode)
  ViolationKind kind = ViolationKind::kSequence;
  std::string message;
  std::string ToString() const;  // "step 7 [overlap] ..."
};

enum class Verdict { kPass, kFail, kBorderline };

// The outcome of checking one placement.
struct StepCheck {
  std::vector<Violation> violations;
  std::vector<Violation> borderline;  // stability decisions within rounding distance of a boundary
  bool ok() const { return violations.empty(); }
  std::string ToString() const;
};

struct CheckReport {
  std::vector<Violation> violations;
  std::vector<Violation> borderline;
  int32_t num_placements = 0;
  int64_t packed_volume = 0;
  double utilization = 0.0;
  bool ok() const { return violations.empty(); }
  // A readable summary listing up to `max_lines` violations (then borderline notes).
  std::string ToString(int max_lines = 20) const;
};

struct CheckerOptions {
  enum class OverlapMethod { kAuto, kVoxels, kPairwise };
  OverlapMethod overlap = OverlapMethod::kAuto;  // auto: voxels when the bin has <= 64^3 units
  // Distance in bin units under which a floating-point stability decision is "near"; 0 picks
  // 1e-9 x the bin's longest side.
  double tolerance = 0.0;
};

// ---- Low-level pieces, exposed for checker_test -------------------------------------------------

// True when `placed` is `item` in one of the orientations of an orientation set of size 1, 2, 6.
bool OrientationAllowed(const Size3& item, const Size3& placed, int orientation_count);
// The distinct sizes an item may take under an orientation set (1, 2 or 6 entries at most).
std::vector<Size3> AllowedSizes(const Size3& item, int orientation_count);

// Support of `b` at b.z by `boxes`: the footprint area resting on tops equal to b.z, how many of
// the footprint's 4 corner unit cells rest there (counted with multiplicity for 1-wide
// footprints), and the supporters with their contact rectangles (x, y, l, w; z = h = 0).
struct Support {
  int64_t area = 0;
  int corners = 0;
  std::vector<int32_t> supporters;
  std::vector<Box3> contacts;
};
Support ComputeSupportFromBoxes(const std::vector<Box3>& boxes, int32_t count, const Box3& b);

// Convex hull (counter-clockwise, no collinear vertices) of the corners of the rectangles.
std::vector<std::pair<int64_t, int64_t>> ContactHull(const std::vector<Box3>& rects);
// Exact: the point (px2 / 2, py2 / 2) strictly inside the hull of the rectangles shrunk by
// `shrink_tenths` / 10 toward the mean of the hull's vertices (0: unshrunk, 1: the 10% rule).
bool StrictlyInsideHullExact(const std::vector<Box3>& rects, int64_t px2, int64_t py2,
                             int shrink_tenths);
// Signed distance (bin units, > 0 inside) of the point (px, py) to the boundary of the hull of
// the rectangles shrunk 10% toward the mean of its vertices (the minimum over the edges).
double ShrunkHullMargin(const std::vector<Box3>& rects, double px, double py);

// pct-massflow over a pile given in full: box i with mass mass[i] rests on supporters[i] over
// contacts[i]. Loads are recomputed from scratch, top-down (decreasing z).
struct PileBox {
  Box3 box;
  double mass = 0.0;
  std::vector<int32_t> supporters;
  std::vector<Box3> contacts;
};
struct PileResult {
  std::vector<Verdict> verdict;      // (n) kPass for floor boxes
  std::vector<double> stack_mass;    // (n) own mass + loads from above
  std::vector<double> com_x, com_y;  // (n) stack centre of mass, bin units
  std::vector<double> margin;        // (n) signed distance to the shrunk hull (0 on the floor)
  std::vector<uint8_t> loaded;       // (n) 1 when some box passed load to it
};
PileResult EvaluatePile(const std::vector<PileBox>& pile, double tolerance);

// ---- The checker
// ---------------------------------------------------------------------------------

class Checker {
 public:
  Checker(const Setting& setting, const ItemSequence& items, CheckerOptions options = {});

  // What placing `b` as the next item (index num_placed()) would report; changes nothing.
  StepCheck Evaluate(const Box3& b) const;
  // Checks `b` as the next item, records its violations in report(), and appends it (whatever
  // the verdict, so an episode is checked to its end).
  StepCheck Place(const Box3& b);

  int32_t num_placed() const { return static_cast<int32_t>(boxes_.size()); }
  const std::vector<Box3>& placements() const { return boxes_; }
  const CheckReport& report() const { return report_; }
  // Adds a kUtilization violation unless `reported` equals packed volume / bin volume.
  void CheckUtilization(double reported);

  // Brute force over every allowed orientation and every integer (x, y): the placements of the
  // next item that lie in the bin at their landing height and pass the stability rule. Those
  // whose stability is borderline go to `*borderline` (when given) instead.
  std::vector<Box3> FeasiblePlacements(std::vector<Box3>* borderline = nullptr) const;
  // True when FeasiblePlacements would return a non-empty list (stops at the first).
  bool HasFeasiblePlacement() const;
  // The checker's landing height of a footprint, by scanning the placed boxes.
  int32_t LandingHeight(int32_t x, int32_t y, int32_t l, int32_t w) const;

  double tolerance() const { return tolerance_; }

 private:
  // Stability of `b` as the next box at its landing height (geometry assumed valid).
  // Appends violations / borderline notes when `out` is given; returns the verdict.
  Verdict Stability(const Box3& b, int32_t step, StepCheck* out) const;
  // Setting::gripper, cell by cell: room for the fingers along x or along y.
  bool GripperRoom(const Box3& b) const;

  Setting setting_;
  ItemSequence items_;
  double tolerance_;
  bool use_voxels_;
  std::vector<int32_t> voxels_;        // (L*W*H) owner index or -1, when use_voxels_
  std::vector<Box3> boxes_;            // (n) placements in order
  std::vector<PileBox> pile_;          // (n) the pile with supporters, for pct-massflow
  std::vector<Verdict> pile_verdict_;  // (n) verdict of each box after the last placement
  CheckReport report_;
};

// Checks a whole episode from scratch.
CheckReport CheckEpisode(const Setting& setting, const ItemSequence& items,
                         const std::vector<Box3>& placements, CheckerOptions options = {});
// The same, and compares the utilization with `reported_utilization`.
CheckReport CheckEpisode(const Setting& setting, const ItemSequence& items,
                         const std::vector<Box3>& placements, double reported_utilization,
                         CheckerOptions options = {});

// "x=1 y=2 z=0 2x3x4".
std::string BoxString(const Box3& b);

// Whether the setting's scheme offers every feasible placement, so that an episode may end only
// when nothing fits (docs/candidates.md): FC at stride 1 always; EMS, EV and CP under stability
// none without the gripper rule. EP is not complete even then (an extreme point can miss a free
// position), and a stability or gripper rule can accept a position between two anchors (a
// supported middle position, room for the fingers) that no anchor scheme generates.
bool SchemeIsComplete(const Setting& setting);

}  // namespace packtree::testing
