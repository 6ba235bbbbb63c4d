// Environment: one episode of online packing on a Setting. The current item is shown with its
// candidate placements; Step(i) places candidate i, StepPlacement places an explicit placement
// (replays, tests). Reward per step: alpha * S_p - beta * S_w (core/setting.h).
//
// Two ways to feed items, one code path:
//  - online (ResetOnline, then Arrive(item) before each decision): the caller gives each item when
//    it arrives (a robot, a Python user). The episode ends at the first arrived item for which the
//    setting's candidate scheme offers no placement (that item is not packed), when the caller
//    calls EndEpisode (no more items), or on a capacity error.
//  - sequence (Reset(items)): a thin loop over the online path; Step feeds the next item of the
//    sequence itself and the episode also ends when the sequence is exhausted.
// The end rule is PCT's (the leaf nodes are the action space). Only the FC scheme at stride 1
// offers every feasible placement; under a stability rule the anchor schemes (EMS, EV, EP, CP) can
// end an episode while some stable position remains (docs/candidates.md).
//
// Phases of one decision (docs/architecture.md), callable separately; the fused calls compose them:
//   ApplyDecision / ApplyPlacement   place the current item        (phase kShowing ->
//   kAwaitingItem) SetNextItem                      the next item arrives          (kAwaitingItem
//   -> kItemArrived) GenerateSchemeCandidates         the scheme's candidates        (kItemArrived
//   -> kShowing | done) AdmitCandidates                  extra explicit candidates      (kShowing,
//   may be skipped) (observe: candidates(), or the batch observation writer) Arrive = SetNextItem +
//   GenerateSchemeCandidates;  Step = ApplyDecision + (sequence) Arrive(next)
// Misuse a caller can cause (an item given twice without a step, an item that fits no allowed
// orientation, a step with no item shown) returns a Status and leaves the episode unchanged.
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

enum class EnvPhase : uint8_t {
  kAwaitingItem,  // online: the last item was placed (or none came yet); SetNextItem / Arrive next
  kItemArrived,   // the current item is known, its candidates are not generated yet
  kShowing,       // the current item is shown with candidates(); a decision applies
  kDone,          // the episode is over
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
  // The same as ResetOnline(seed) followed by Arrive(items[0]), with Step feeding the rest.
  Status Reset(const ItemSequence& items, uint64_t seed);
  // Starts an online episode with no item: phase kAwaitingItem, nothing packed.
  void ResetOnline(uint64_t seed);

  // The next item arrives (online episodes only; a sequence episode feeds itself, see
  // SetNextItemFromSequence). FailedPrecondition when an item is already waiting to be placed or
  // the episode is over; InvalidArgument when the item fits the bin in no allowed orientation.
  // On error nothing changes.
  Status SetNextItem(const Item& item);
  // Sequence episodes, after a decision: the sequence's next item arrives; the episode ends (and
  // this returns OK) when the sequence is exhausted.
  Status SetNextItemFromSequence();
  // Generates the scheme's candidates for the item that arrived. With none, the episode ends
  // (done(); the item is not packed). A capacity error also ends it and is returned.
  Status GenerateSchemeCandidates();
  // SetNextItem + GenerateSchemeCandidates: the online "item arrives" call. OK with done() set
  // when the item has no candidate (the episode end).
  Status Arrive(const Item& item);
  // Offers explicit placements of the current item (e.g. a proposer's) after the scheme's
  // candidates are generated: each is admitted as a candidate with `source` when AdmitPlacement
  // accepts it (feasible, stable, new, below the cap). results (optional, (count)) receives each
  // outcome. Returns the number admitted; FailedPrecondition unless phase() == kShowing.
  // dry_run: every placement is tested alone against the scheme's candidates and none is kept
  // (the outcomes and the count say what would have been admitted; duplicates among the offered
  // placements themselves are not detected).
  StatusOr<int32_t> AdmitCandidates(const Box3* placements, int32_t count,
                                    CandidateSource source = CandidateSource::kProposer,
                                    AdmitResult* results = nullptr, bool dry_run = false);
  // Places candidate `i` / an explicit placement of the current item without feeding the next item
  // (phase kShowing -> kAwaitingItem; a sequence episode whose sequence is exhausted is done).
  StatusOr<StepResult> ApplyDecision(int32_t candidate);
  StatusOr<StepResult> ApplyPlacement(const Box3& placement, bool require_stable = true);
  // Online: ends the episode (no more items). Done at once; the packed boxes stay.
  void EndEpisode();
  // The end rule of scheme none (the diffusion-only arm): an item shown with no leaf after the
  // admission of explicit placements ends the episode (it is not packed), as an item without scheme
  // candidates does under every other scheme. Returns whether it ended the episode; a no-op with
  // leaves or outside kShowing.
  bool EndWithoutLeaves();

  bool done() const { return phase_ == EnvPhase::kDone; }
  EnvPhase phase() const { return phase_; }
  bool online() const { return online_; }
  bool awaiting_item() const { return phase_ == EnvPhase::kAwaitingItem; }
  // Index of the current item: items arrived so far - 1 (-1 online before the first arrival).
  int32_t item_index() const { return index_; }
  // The item that arrived last (the one shown, or for a finished episode the one that could not
  // be placed, or the last of an exhausted sequence). A zero-sized Item before the first arrival.
  const Item& current_item() const { return current_; }
  // The sequence given to Reset (empty for an online episode).
  const ItemSequence& items() const { return items_; }
  const CandidateSet& candidates() const { return candidates_; }

  // Places candidate `i` of candidates(), then (sequence episodes) feeds the next item and
  // generates its candidates. kOutOfRange for a bad index or a finished episode.
  StatusOr<StepResult> Step(int32_t candidate);
  // Places the current item at `placement` (size as placed), then as Step. kInvalidArgument,
  // naming what is wrong, unless the orientation is allowed, the placement lies in the bin at its
  // landing height, and (when require_stable) the setting's stability rule accepts it.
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
  Status CheckShowing(const char* what) const;
  Status FeedFromSequence(StatusOr<StepResult>& r);

  PackingState state_;
  std::unique_ptr<Workspace> owned_workspace_;
  Workspace* workspace_;
  CandidateSet candidates_;
  Rng rng_;
  ItemSequence items_;
  Item current_;
  int32_t index_ = 0;
  EnvPhase phase_ = EnvPhase::kDone;
  bool online_ = false;
  double return_ = 0.0;
};

}  // namespace packtree
