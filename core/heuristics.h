// Heuristic policies, each `heuristic:NAME` in `packtree eval` (the names: HeuristicNames()).
// Contract: every heuristic runs under the Setting's rules (in the bin, at the landing height,
// accepted by the stability rule); one that searches its own positions returns an explicit
// placement; when its own search finds nothing while the environment still has candidates it
// falls back to those in first-fit order and flags the decision Decision::fallback, so an
// episode ends exactly when the environment has no candidate. The grid heuristics (dbl, hm,
// macs) need the height map and refuse bins above kMaxHeightMapCells columns.
// Each rule's candidates, score, tie order and source: docs/heuristics.md.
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
