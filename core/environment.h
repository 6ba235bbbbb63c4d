// Environment: one episode of online packing on a Setting. The current item is shown with its
// candidate placements; Step(i) places candidate i, StepPlacement places an explicit placement
// (replays, tests). An episode ends at the first item for which the setting's candidate scheme
// offers no placement (PCT's rule: the leaf nodes are the action space), or when the sequence is
// exhausted. Only the FC scheme at stride 1 offers every feasible placement; under a stability
// rule the anchor schemes (EMS, EV, EP, CP) can end an episode while some stable position
// remains (docs/candidates.md). Reward per step: alpha * S_p - beta * S_w (core/setting.h).
#pragma once

#include <cstdint>
#include <memory>

#include "core/candidates.h"
#include "core/item_source.h"
#include "core/packing_state.h"
#include "core/random.h"
#include "core/setting.h"
#include "core/status.h"
#include "core/workspace.h"

namespace packtree {

struct StepResult {
  Box3 placement;
  double reward = 0.0;
  bool done = false;
};

class Environment {
 public:
  // Keeps a pointer to `setting`, which must outlive the Environment (it is not copied: a batch
  // of thousands of environments shares one); a temporary Setting does not compile. Owns a
  // Workspace unless `workspace` is given. A batch of environments shares one workspace per thread
  // instead (BindWorkspace before stepping); the workspace holds no episode state.
  explicit Environment(const Setting& setting, Workspace* workspace = nullptr);
  // A temporary Setting would dangle: refused at compile time (keep the Setting in a variable).
  explicit Environment(const Setting&& setting, Workspace* workspace = nullptr) = delete;
  void BindWorkspace(Workspace* workspace) { workspace_ = workspace; }

  // Starts an episode on `items` (copied). `seed` drives the interception of candidates.
  // Fails when an item is invalid for the setting (non-positive, larger than the bin).
  Status Reset(const ItemSequence& items, uint64_t seed);

  bool done() const { return done_; }
  int32_t item_index() const { return index_; }  // index of the current item
  const Item& current_item() const { return items_[index_]; }
  const ItemSequence& items() const { return items_; }
  const CandidateSet& candidates() const { return candidates_; }

  // Places candidate `i` of candidates(). kOutOfRange for a bad index or a finished episode.
  StatusOr<StepResult> Step(int32_t candidate);
  // Places the current item at `placement` (size as placed). kInvalidArgument, naming what is
  // wrong, unless the orientation is allowed, the placement lies in the bin at its landing
  // height, and (when require_stable) the setting's stability rule accepts it.
  StatusOr<StepResult> StepPlacement(const Box3& placement, bool require_stable = true);

  const Setting& setting() const { return state_.setting(); }
  const PackingState& state() const { return state_; }
  Workspace& workspace() const { return *workspace_; }
  Rng& rng() { return rng_; }
  double utilization() const { return state_.Utilization(); }
  int32_t num_packed() const { return state_.num_boxes(); }
  double episode_return() const { return return_; }
  // Bytes of episode state (state, candidates, items), excluding the workspace.
  int64_t MemoryBytes() const;

 private:
  Status Advance();

  PackingState state_;
  std::unique_ptr<Workspace> owned_workspace_;
  Workspace* workspace_;
  CandidateSet candidates_;
  Rng rng_;
  ItemSequence items_;
  int32_t index_ = 0;
  bool done_ = true;
  double return_ = 0.0;
};

}  // namespace packtree
