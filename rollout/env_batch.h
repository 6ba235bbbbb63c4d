// EnvBatch: B episodes of one Setting stepped together on oneTBB.
//
// Each slot holds one episode (a core Environment: fixed-capacity struct-of-arrays, sized once).
// Step(actions) advances every slot by one item; a finished episode is recorded and its slot is
// reset at once with the next episode id, so every slot always shows a live state. Episode ids
// are slot + B * k (k = the slot's k-th episode): episode e plays GenerateSequence(setting, seed,
// e) with the interception seed EpisodeSeed(seed, e), so ReplayEpisode can replay any episode
// alone with the core Environment and get the same placements (tested).
//
// Online slots (options.online): the caller gives each slot's items (Arrive), as a robot cell or a
// Python user would; episode b + k * B is seeded EpisodeSeed(seed, id) as above.
//
// Phases (docs/architecture.md), each a parallel loop over the slots, callable separately:
//   ApplyActions        place every slot's chosen candidate (rewards)
//   GenerateCandidates  next item of each slot's sequence + the scheme's candidates; finished
//                       episodes are recorded and their slots reset (dones)   [generated slots]
//   Arrive(items)       the same with the caller's items                      [online slots]
//   AdmitCandidates     extra explicit candidates per slot (e.g. a proposer's), optional
//   Observe             the batch observation
// Step is the fused fast path: ApplyActions + GenerateCandidates + Observe in one loop (online:
// ApplyActions only; the next items come with Arrive).
//
// Work inside the parallel loop never throws: each slot records a Status, and Step returns the
// first failing slot's status (with its slot and episode id) after the loop. Scratch memory is one
// Workspace per thread. Results do not depend on the number of threads.
#pragma once

#include <oneapi/tbb/partitioner.h>

#include <cstdint>
#include <memory>
#include <vector>

#include "core/environment.h"
#include "core/setting.h"
#include "core/status.h"
#include "model/observation.h"

namespace packtree::rollout {

struct EpisodeStats {
  int64_t episode_id = 0;
  double utilization = 0.0;
  int32_t num_packed = 0;
  double episode_return = 0.0;
};

struct EnvBatchOptions {
  int32_t batch_size = 64;
  uint64_t seed = 1;
  bool parallel = true;            // false: the serial path (same per-episode kernel)
  bool write_observations = true;  // false: skip the observation tensors (pure env benchmarks)
  int32_t grain = 16;              // episodes per TBB task
  bool online = false;             // true: the caller gives every slot's items (Arrive)
  // Columns per candidate row of the observation (model::kCandFeatures, or
  // kCandFeaturesWithOrigin for a network with the diffusion proposer).
  int32_t cand_features = model::kCandFeatures;
  // Added to every episode id (slot b's k-th episode is first_episode_id + b + k * B): a batch
  // that plays episodes [first, first + B) of a larger set, e.g. a rank's share of a validation.
  int64_t first_episode_id = 0;
};

// Work done on each slot inside Step's parallel loop, just before the slot steps (it sees the
// state the action applies to, while that state is in the stepping thread's cache). Called once
// per slot from oneTBB tasks: distinct slots may run concurrently, so an implementation may only
// write per-slot destinations.
class SlotVisitor {
 public:
  virtual void BeforeStep(const Environment& env, int32_t slot) = 0;

 protected:
  ~SlotVisitor() = default;
};

inline constexpr int32_t kPendingLeaves = -1;

class EnvBatch {
 public:
  EnvBatch(const Setting& setting, const EnvBatchOptions& options);
  ~EnvBatch();
  EnvBatch(const EnvBatch&) = delete;
  EnvBatch& operator=(const EnvBatch&) = delete;

  // Starts episodes 0 .. B-1 in the slots (online: every slot awaits its first item).
  Status Reset();
  // actions: (B) a candidate index per slot, 0 <= actions[b] < env(b).candidates().n.
  // before_step (optional): called for every slot just before it steps (SlotVisitor).
  // The fused fast path: ApplyActions + GenerateCandidates + Observe (online: ApplyActions).
  Status Step(const int32_t* actions, SlotVisitor* before_step = nullptr);

  // Phase 1: places every slot's chosen candidate; sets rewards() and clears dones().
  Status ApplyActions(const int32_t* actions, SlotVisitor* before_step = nullptr);
  // Phase 2 (generated slots): each slot's next item and its scheme candidates; a slot whose
  // episode ended (sequence exhausted or no candidate) is recorded, reset, and shows the first
  // item of its next episode (dones()[b] = 1). FailedPrecondition for an online batch.
  Status GenerateCandidates();
  // Phase 2 (online slots): items (B): every slot awaiting an item (awaiting_item(b)) receives
  // items[b] and its scheme candidates (the other entries are ignored). A slot whose item has no
  // candidate ends its episode: recorded, reset online (dones()[b] = 1) and awaiting an item
  // again, so call Arrive until num_awaiting() == 0 before the next decision. Writes the
  // observation when no slot awaits (and options.write_observations). FailedPrecondition for a
  // generated batch.
  Status Arrive(const Item* items);
  // Phase 3 (optional): explicit placements per slot, ragged: slot b offers
  // placements[offsets[b] .. offsets[b+1]) for its shown item; each is admitted as a candidate
  // with `source` when feasible, stable, new and below the cap (Environment::AdmitCandidates).
  // results (optional, (offsets[B])) receives each outcome. Call Observe after.
  // dry_run: test only, nothing is admitted (Environment::AdmitCandidates).
  Status AdmitCandidates(const Box3* placements, const int32_t* offsets,
                         CandidateSource source = CandidateSource::kProposer,
                         AdmitResult* results = nullptr, bool dry_run = false);
  // Phase 3b (scheme none, the diffusion-only arm): a slot whose shown item has no leaf after the
  // admission ends its episode (Environment::EndWithoutLeaves): recorded, reset (a generated slot
  // shows the first item of its next episode, again without leaves; an online slot awaits an
  // item) and ended[b] = 1 (dones()[b] = 1 as well); ended[b] = 0 elsewhere. ended: (B). Returns
  // the number of slots that ended. A no-op under every other scheme. Call Observe after.
  StatusOr<int32_t> EndWithoutLeaves(uint8_t* ended);
  // Phase 4: writes the batch observation of every slot (after Step it is already written).
  void Observe();

  bool awaiting_item(int32_t b) const { return envs_[b]->awaiting_item(); }
  int32_t num_awaiting() const;

  // Rebuilds every slot exactly: slot b plays its episode_count[b]-th episode (id b + k * B)
  // with actions[b] already taken (a checkpoint of in-flight episodes). Finished-episode records
  // are cleared. Generated batches only.
  Status Restore(const std::vector<int64_t>& episode_count,
                 const std::vector<std::vector<int32_t>>& actions);
  // The same with the placements made instead of candidate indices (6 integers x y z l w h per
  // step): for a run whose candidates included proposals, which a replay does not regenerate.
  // A record {kPendingLeaves, n, 0, 0, 0, 0} followed by n placements ends a list: those are
  // admitted (source kProposer, in order) as the leaves of the slot's shown item instead of being
  // placed (a checkpoint taken with the decision's leaves already admitted, scheme none).
  Status RestorePlacements(const std::vector<int64_t>& episode_count,
                           const std::vector<std::vector<int32_t>>& placements);

  int32_t size() const { return options_.batch_size; }
  const Setting& setting() const { return setting_; }
  const EnvBatchOptions& options() const { return options_; }
  const Environment& env(int32_t b) const { return *envs_[b]; }
  // Binds `workspace` to slot b's environment and returns it, for code that runs a core Policy on
  // a slot between steps (e.g. the trainer's warm-start heuristic; a Policy's scratch is the
  // environment's workspace). The next Step, Reset or Restore binds the batch's own again.
  const Environment& BindWorkspace(int32_t b, Workspace* workspace) {
    envs_[b]->BindWorkspace(workspace);
    return *envs_[b];
  }
  int64_t episode_id(int32_t b) const { return episode_id_[b]; }
  // Of the last Step: reward (B) and done (B: the slot finished an episode and was reset).
  const float* rewards() const { return rewards_.data(); }
  const uint8_t* dones() const { return dones_.data(); }
  const model::BatchObservation& observation() const { return obs_; }
  // The episodes finished since the last call, in (step, slot) order.
  std::vector<EpisodeStats> TakeFinished();
  int64_t total_steps() const { return total_steps_; }

  // Bytes per slot owned by the episode state and its share of the observation arrays.
  int64_t MemoryBytesPerEpisode() const;

 private:
  Status ResetSlot(int32_t b, int64_t episode_id, Workspace& ws);
  Status AdmitPendingLeaves(int32_t b, const int32_t* record, size_t records_after);
  Status RestoreSlots(const std::vector<int64_t>& episode_count,
                      const std::vector<std::vector<int32_t>>& actions, bool placements);
  void ApplySlot(int32_t b, int32_t action, Workspace& ws, SlotVisitor* before_step);
  void GenerateSlot(int32_t b, Workspace& ws);
  void ArriveSlot(int32_t b, const Item& item, Workspace& ws);
  void FinishSlot(int32_t b, Workspace& ws);
  void WriteObservations();
  Workspace& ThreadWorkspace();
  void GrowWorkspaces();
  template <typename F>
  void ForEachSlot(F&& f, bool affinity);
  Status CollectStatus();

  Setting setting_;
  EnvBatchOptions options_;
  std::vector<std::unique_ptr<Environment>> envs_;      // (B)
  std::vector<ItemSequence> sequences_;                 // (B) scratch for the next episode's items
  std::vector<int64_t> episode_id_;                     // (B)
  std::vector<int64_t> episodes_started_;               // (B) k of the current episode
  std::vector<float> rewards_;                          // (B)
  std::vector<uint8_t> dones_;                          // (B)
  std::vector<EpisodeStats> finished_slot_;             // (B) stats of the episode that just ended
  std::vector<Status> status_;                          // (B)
  std::vector<EpisodeStats> finished_;                  // accumulated for TakeFinished
  std::vector<std::unique_ptr<Workspace>> workspaces_;  // one per thread slot of the arena
  model::BatchObservation obs_;
  std::vector<int32_t> count_boxes_, count_cands_;  // (B) scratch of WriteObservations
  std::vector<uint8_t> arrived_done_;               // (B) scratch of Arrive
  tbb::affinity_partitioner partitioner_;
  int64_t total_steps_ = 0;
};

// Replays episode `episode_id` of a run seeded `seed` alone on a core Environment, choosing
// actions[k] at step k; returns the placements.
StatusOr<std::vector<Box3>> ReplayEpisode(const Setting& setting, uint64_t seed, int64_t episode_id,
                                          const std::vector<int32_t>& actions);

}  // namespace packtree::rollout
