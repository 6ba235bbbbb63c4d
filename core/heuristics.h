// Heuristic policies. Each is `heuristic:NAME` in `packtree eval`; the scoring rules, candidate
// sets, tie orders and sources are in docs/heuristics.md. All of them run under the Setting's
// rules: a placement is feasible when it lies in the bin at its landing height and the setting's
// stability rule accepts it. Heuristics that search their own positions (everything except random,
// first-fit and bestfit-ep) return an explicit placement; they score every geometric candidate
// first and test stability lazily, best first, so a decision costs one stability check per
// rejected leader. When a heuristic's own search finds nothing while the environment still has
// candidates (a scheme other than the documented one), it falls back to the environment's
// candidates in first-fit order, so an episode always ends exactly when the environment says so.
// Decisions outside the rule's own search are flagged Decision::fallback (RunEpisode's
// end_on_fallback then ends the episode there, as the PCT repository's heuristic code does).
//
//   random           uniform over env.candidates() (run with scheme=fc: uniform over all feasible
//                    grid placements, since the FC interception keeps a uniform subset).
//   first-fit        the candidate with the lowest (z, x, y); ties keep the lowest candidate index.
//   dbl              every grid position x orientation; minimize (z, x + y) (deepest-bottom-left).
//   hm               every grid position x orientation; minimize (sum of the height map after
//                    placing, x + y) (Wang and Hauser 2019).
//   lsah             4 bottom corners of every EMS the item fits; minimize the surface area of the
//                    bounding box of the pile after placing, then the tightest EMS fit (Hu 2017).
//   lsah-ref         the PCT reference port of lsah: front-left corner of every fitting EMS, box
//                    height = the new item's top instead of the pile's; a box equal to the whole
//                    bin is outside the reference's search (flagged as a fallback).
//   onlinebph-first  EMS in (z, y, x) order, front-left corner, first feasible orientation (the
//                    PCT reference implementation of Ha et al. 2017).
//   onlinebph        EMS in (z, y, x) order; in the first EMS that holds the item feasibly, the
//                    orientation with the smallest margin between item and EMS faces (Ha 2017).
//   macs             4 bottom corners of fitting EMS; maximize the sum over height levels of the
//                    largest empty rectangle of accessible cells after placing (Hu et al. 2020).
//   br               PCT reference port of the boundary rule: front-left corner of a fitting EMS,
//                    maximize EMS volume + item types that fit it + 10 if all fit (Zhao 2021).
//   br-paper         4 bottom corners of fitting EMS; maximize the same score summed over the
//                    spare cuboids (the EMS set) left after placing.
//   bestfit-ep       extreme-point candidates (scheme=ep required); the lowest point, then
//                    smallest x + y, then x (Crainic et al. 2008).
//   bmf              best match first: 4 bottom corners of fitting EMS; the smallest margin
//                    between item and EMS faces, then (z, y, x).
// Grid heuristics (dbl, hm, macs) need the height map and refuse bins with more than
// kMaxHeightMapCells columns (the continuous 1000^3 settings).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/policy.h"
#include "core/setting.h"
#include "core/status.h"

namespace packtree {

// `name` without the "heuristic:" prefix. kNotFound lists the known names; kInvalidArgument, naming
// the heuristic and the setting, when the heuristic cannot run on `setting`.
StatusOr<std::unique_ptr<Policy>> MakeHeuristic(const std::string& name, const Setting& setting);
std::vector<std::string> HeuristicNames();
// True for the heuristics that need the height-map grid (dbl, hm, macs).
bool IsGridHeuristic(const std::string& name);

// ---- kernels of the grid heuristics, exposed for tests ----

// out[x * (cols - w + 1) + y] = max of in[(x..x+l-1) * cols + (y..y+w-1)] for every window of
// l x w cells of the rows x cols grid `in` (x-major). `scratch` holds rows * cols int32 and
// `deque` max(rows, cols) int32. O(rows * cols) with monotone deques.
void SlidingWindowMax2D(int32_t rows, int32_t cols, const int32_t* in, int32_t l, int32_t w,
                        int32_t* out, int32_t* scratch, int32_t* deque);
void SlidingWindowMax2DReference(int32_t rows, int32_t cols, const int32_t* in, int32_t l,
                                 int32_t w, int32_t* out);

// Area of the largest axis-aligned rectangle of cells (x, y) of the rows x cols grid with
// height[x * cols + y] <= level, not counting the cells of the footprint `blocked` (x, y, l, w;
// l = 0 for none). `hist` and `stack` hold cols + 1 int32 each. When `where` is given it receives
// one largest rectangle (x, y, l, w; z = h = 0). O(rows * cols).
int64_t LargestAccessibleRectangle(int32_t rows, int32_t cols, const int32_t* height, int32_t level,
                                   const Box3& blocked, int32_t* hist, int32_t* stack,
                                   Box3* where = nullptr);
int64_t LargestAccessibleRectangleReference(int32_t rows, int32_t cols, const int32_t* height,
                                            int32_t level, const Box3& blocked);

}  // namespace packtree
