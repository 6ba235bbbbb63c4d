// The stability rules (none, zhao-area, pct-massflow, com-hull) behind one interface: may box
// `b`, already at its landing height, be placed on the current state? The definitions, the
// pct-massflow load propagation and its boundary snapping: docs/stability.md.
#pragma once

#include "core/geometry.h"
#include "core/packing_state.h"
#include "core/workspace.h"

namespace packtree {

// The fast path (height map where the bin has one).
bool IsStable(const PackingState& state, const Box3& b, float density, Workspace& ws);
// The reference path: box scans only, no height map. Tests compare the two.
bool IsStableReference(const PackingState& state, const Box3& b, float density, Workspace& ws);

// Support statistics of `b` at b.z: the area of the footprint resting on tops at b.z and the
// number of the footprint's 4 corner unit cells resting there (both 0 on the floor).
struct SupportStats {
  int64_t supported_area = 0;
  int supported_corners = 0;
};
SupportStats ComputeSupport(const PackingState& state, const Box3& b);
SupportStats ComputeSupportReference(const PackingState& state, const Box3& b);

// Strict point-in-convex-polygon for the contact hull shrunk by shrink_tenths / 10 toward the
// mean of its vertices, exposed for tests: the contact rectangles are (x, y, l, w) in bin units;
// the point is in doubled coordinates (2x). With margin 0: exact (integer arithmetic) when the
// point is integral in doubled coordinates, as every single box's centre is. With margin > 0
// (doubled coordinates): the point must lie farther than margin inside every edge.
bool InsideShrunkHull(const int32_t* rx, const int32_t* ry, const int32_t* rl, const int32_t* rw,
                      int n, double px2, double py2, int shrink_tenths, Workspace& ws,
                      double margin = 0.0);

}  // namespace packtree
