// Candidate placements (the leaf nodes of the packing configuration tree) for the current item.
// Every scheme proposes anchors (x, y, orientation); each anchor is dropped to its landing height,
// kept when it lies in the bin and passes the setting's stability rule, and deduplicated. When
// more than capacity.max_candidates are feasible, a uniform random subset of that size is kept
// (reservoir sampling from the Rng passed in, the paper's "interception"), in generation order.
// Scheme definitions are in docs/candidates.md. After generation, explicit placements from
// elsewhere (a proposer) can be admitted into the same set through the same feasibility and
// stability check (AdmitPlacement); every candidate records its source.
#pragma once

#include <cstdint>
#include <vector>

#include "core/geometry.h"
#include "core/item_source.h"
#include "core/packing_state.h"
#include "core/random.h"
#include "core/status.h"
#include "core/workspace.h"

namespace packtree {

// Where a candidate came from (CandidateSet::source).
enum class CandidateSource : uint8_t {
  kScheme = 0,    // the setting's candidate scheme (GenerateCandidates)
  kProposer = 1,  // an explicit placement admitted after generation (AdmitPlacement)
};

// (n) candidate placements; capacity fixed at construction.
struct CandidateSet {
  explicit CandidateSet(int32_t capacity);
  void Clear() {
    n = 0;
    feasible_total = 0;
  }
  Box3 placement(int32_t i) const { return {x[i], y[i], z[i], l[i], w[i], h[i]}; }
  // Copies the n candidates of `other` (every column, n and feasible_total); no allocation.
  // Precondition: capacity >= other.n.
  void CopyFrom(const CandidateSet& other);
  // Writes candidate i's placement, orientation and stream position (not its source).
  void Set(int32_t i, const Box3& b, int8_t orientation_id, int32_t stream_position) {
    x[i] = b.x;
    y[i] = b.y;
    z[i] = b.z;
    l[i] = b.l;
    w[i] = b.w;
    h[i] = b.h;
    orientation[i] = orientation_id;
    order[i] = stream_position;
  }

  int32_t n = 0;
  int32_t feasible_total = 0;  // feasible before interception (>= n)
  int32_t capacity = 0;
  std::vector<int32_t> x, y, z, l, w, h;  // (capacity) the placement as dropped
  std::vector<int8_t> orientation;        // (capacity) orientation id (core/geometry.h)
  std::vector<uint8_t> source;            // (capacity) CandidateSource of each candidate
  // Fit descriptors of each kept candidate (the network's inputs, docs/observation.md):
  std::vector<float>
      support;             // (capacity) footprint fraction resting on tops at z (1 on the floor)
  std::vector<float> gap;  // (capacity) empty volume under the footprint / (l * w * bin height)
  std::vector<int32_t> order;  // (capacity) scratch: stream position for interception
};

// Fills `out` with the candidates of `item` for `state` under the setting's scheme.
// kCapacityExceeded when the anchors examined exceed capacity.max_anchors.
Status GenerateCandidates(const PackingState& state, const Item& item, Workspace& ws, Rng& rng,
                          CandidateSet* out);

// The outcome of offering one explicit placement to AdmitPlacement.
enum class AdmitResult : uint8_t {
  kAdmitted = 0,
  kBadOrientation,  // the size is not the item in an orientation the setting allows
  kOutsideBin,      // the footprint leaves the bin
  kNotLanded,       // z is not the landing height under the footprint (items fall from above)
  kTooHigh,         // z + h exceeds the bin height
  kUnstable,        // the setting's stability rule rejects it
  kDuplicate,       // already a candidate (same position and size)
  kFull,            // the set holds capacity candidates already
};
const char* ToString(AdmitResult r);

// Offers `placement` (the item's front-left-bottom corner and size as placed) for `item` in
// `state`: admitted as candidate n with `source` (and its fit descriptors) when the orientation
// is allowed, it lies in the bin at its landing height, the stability rule accepts it (the same
// IsStable the schemes use), it is not already a candidate and the set is not full. No
// interception: admitted candidates are appended after the scheme's, feasible_total counts them.
AdmitResult AdmitPlacement(const PackingState& state, const Item& item, const Box3& placement,
                           Workspace& ws, CandidateSource source, CandidateSet* out);

// Every feasible placement by brute force over all grid positions (x, y) and orientations,
// deduplicated; no interception. The oracle for tests and the FC scheme's reference twin.
std::vector<Box3> AllFeasiblePlacements(const PackingState& state, const Item& item, Workspace& ws);

}  // namespace packtree
