// ReplayBuffer: transitions in RAM as struct-of-arrays, enough to rebuild the network input of
// every stored state (placed boxes, candidates, current item) plus what the learners need (the
// chosen action, reward, done, value, log-probability, the heuristic's choice), and per-episode
// records. Appends are from one thread; reads (Gather) may run on many.
//
// Storage is ragged: transition t's boxes are rows [box_begin[t], box_begin[t] + num_boxes[t])
// of a logical box pool, its candidates rows [cand_begin[t], ...) of a logical candidate pool
// (the row numbers the HDF5 file stores). In RAM, each transition's rows are one contiguous
// block of an arena (its columns one after another, StateBlock below), so that gathering a
// random transition reads one run of memory instead of 16 short runs in 16 column arrays.
// Capacity is fixed at construction; when full, Append returns kCapacityExceeded (a trainer
// Clear()s it between PPO iterations; the HDF5 writer persists it before).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/random.h"
#include "core/status.h"
#include "model/observation.h"
#include "rollout/env_batch.h"

namespace packtree::train {

struct ReplayCapacity {
  int64_t transitions = 0;
  int64_t boxes = 0;       // sum over transitions of placed boxes
  int64_t candidates = 0;  // sum over transitions of candidates
};

// One finished episode.
struct EpisodeRecord {
  int64_t episode_id = 0;
  uint64_t seed = 0;  // the run seed: the items are GenerateSequence(setting, seed, episode_id)
  double utilization = 0.0;
  int32_t num_packed = 0;
  double episode_return = 0.0;
};

// One transition's rows in the arena, column after column: box x y z l w h (int32) and density
// (float) of its k boxes, then candidate x y z l w h (int32), support and gap (float),
// orientation (int8) and source (uint8, core CandidateSource) of its m candidates, padded to 4
// bytes.
struct StateBlock {
  static constexpr int64_t kBoxBytes = 28;   // 6 int32 + 1 float per box
  static constexpr int64_t kCandBytes = 32;  // 6 int32 + 2 float per candidate (+ 2 bytes)
  // The m orientation and m source bytes, padded so that the next block starts 4-byte aligned.
  static constexpr int64_t ByteColumnBytes(int64_t m) { return (2 * m + 3) & ~int64_t{3}; }
  static constexpr int64_t Bytes(int64_t k, int64_t m) {
    return kBoxBytes * k + kCandBytes * m + ByteColumnBytes(m);
  }
  // A view of the block at `p` (4-byte aligned) holding k boxes and m candidates.
  static model::StateView View(const unsigned char* p, int32_t k, int32_t m, const Item& item);
  // Copies a state into the block at `p` (StateBlock::Bytes(v.num_boxes, v.num_candidates)).
  static void Write(const model::StateView& v, unsigned char* p);
};

class ReplayBuffer {
 public:
  ReplayBuffer(const Size3& bin, const ReplayCapacity& capacity);

  void Clear();
  int64_t size() const { return n_; }
  const ReplayCapacity& capacity() const { return cap_; }

  // Appends the current state of every slot of `batch` with the chosen actions, the policy's
  // values and log-probabilities (null: 0), and the heuristic's choices (null: -1). Call before
  // batch.Step(actions); then SetOutcomes with the step's rewards and dones. Returns the index of
  // the first appended transition (slot b is first + b). One parallel pass over the slots; the
  // row offsets come from the batch's observation layout when it writes observations.
  StatusOr<int64_t> AppendFromBatch(const rollout::EnvBatch& batch, const int32_t* actions,
                                    const float* values, const float* log_probs,
                                    const int32_t* heuristic_actions);
  // The same append fused into the step: batch.Step(actions) with every slot's rows copied inside
  // the step's parallel loop just before the slot steps (rollout::SlotVisitor), while its state
  // is in that thread's cache, then SetOutcomes with the step's rewards and dones. The buffer
  // ends up identical to AppendFromBatch + Step + SetOutcomes (tested). Returns the first index.
  StatusOr<int64_t> AppendAndStep(rollout::EnvBatch& batch, const int32_t* actions,
                                  const float* values, const float* log_probs,
                                  const int32_t* heuristic_actions);
  void SetOutcomes(int64_t first, int32_t count, const float* rewards, const uint8_t* dones);
  void AddEpisode(const EpisodeRecord& record) { episodes_.push_back(record); }
  // Marks transition i as the last of its episode after the step (scheme none: the end shows at
  // the next decision's admission, after the step was stored).
  void MarkDone(int64_t i) { done_[i] = 1; }

  // Rebuilds the network input of transitions indices[0..n) into `out` (which must have been
  // sized by model::AllocateObservation for at least n states). Splits the states over oneTBB
  // threads when n >= 64; the rows are the same bytes whatever the thread count, and the same
  // as GatherReference's. scheme_leaves_only: each state with its scheme's leaves only (the
  // leading candidates of source kScheme; proposals are always admitted after them), the state
  // the first pass of a decision with the diffusion proposer saw.
  void Gather(const int64_t* indices, int32_t n, model::BatchObservation* out,
              bool scheme_leaves_only = false) const;
  // The simple serial path (model::LayoutObservation + model::WriteStateRows over View): the
  // reference the tests compare Gather with.
  void GatherReference(const int64_t* indices, int32_t n, model::BatchObservation* out,
                       bool scheme_leaves_only = false) const;

  // A seeded permutation of [0, size()) split into minibatches of `minibatch` (the last may be
  // shorter): the same seed gives the same batches whatever the thread count.
  std::vector<std::vector<int64_t>> ShuffledMinibatches(int32_t minibatch, Rng& rng) const;

  // Indices of the transitions whose episode's return is at least the given percentile (0-100)
  // of the stored episodes' returns: the high-quality experience the diffusion model learns from.
  std::vector<int64_t> SelectByReturnPercentile(double percentile) const;

  // ---- columns (n) ----
  const std::vector<int64_t>& episode_id() const { return episode_id_; }
  const std::vector<int32_t>& step() const { return step_; }
  const std::vector<int32_t>& action() const { return action_; }
  const std::vector<int32_t>& heuristic_action() const { return heuristic_action_; }
  const std::vector<float>& reward() const { return reward_; }
  const std::vector<uint8_t>& done() const { return done_; }
  const std::vector<float>& value() const { return value_; }
  const std::vector<float>& log_prob() const { return log_prob_; }
  const std::vector<Box3>& placement() const { return placement_; }  // the chosen candidate
  const std::vector<Item>& item() const { return item_; }
  const std::vector<int32_t>& num_boxes() const { return num_boxes_; }
  const std::vector<int32_t>& num_candidates() const { return num_cands_; }
  const std::vector<int64_t>& box_begin() const { return box_begin_; }
  const std::vector<int64_t>& cand_begin() const { return cand_begin_; }
  // ---- pools (logical rows; each transition's rows are read through View) ----
  int64_t box_rows() const { return nb_; }
  int64_t cand_rows() const { return nc_; }
  const std::vector<EpisodeRecord>& episodes() const { return episodes_; }

  model::StateView View(int64_t t) const;

 private:
  // The append in progress: where slot b's rows go (set by PrepareAppend, read by WriteSlot).
  struct AppendJob {
    const rollout::EnvBatch* batch = nullptr;
    const int32_t *actions = nullptr, *heuristic_actions = nullptr;
    const float *values = nullptr, *log_probs = nullptr;
    const int32_t *box_off = nullptr, *cand_off = nullptr;  // (B + 1) row offsets of the slots
    std::vector<int32_t> own_box_off, own_cand_off;  // when the batch has no observation layout
    std::vector<int64_t> pad_before;  // (B + 1) padded byte columns of the slots before b
    int64_t first = 0, box0 = 0, cand0 = 0, arena0 = 0;
  };
  // Checks the capacity, reserves the rows of every slot of `batch` and fills job_.
  Status PrepareAppend(const rollout::EnvBatch& batch, const int32_t* actions, const float* values,
                       const float* log_probs, const int32_t* heuristic_actions);
  // Copies slot b of the prepared append (thread-safe across slots).
  void WriteSlot(const Environment& env, int32_t b);

  // Sets out's offsets for transitions indices[0..n) (model::LayoutObservation).
  void LayoutGather(const int64_t* indices, int32_t n, model::BatchObservation* out,
                    bool scheme_leaves_only) const;
  // The view of transition t, with its scheme's leaves only when scheme_leaves_only.
  model::StateView GatherView(int64_t t, bool scheme_leaves_only) const;

  Size3 bin_;
  ReplayCapacity cap_;
  int64_t n_ = 0, nb_ = 0, nc_ = 0;
  std::vector<int64_t> episode_id_;
  std::vector<int32_t> step_, action_, heuristic_action_;
  std::vector<float> reward_, value_, log_prob_;
  std::vector<uint8_t> done_;
  std::vector<Box3> placement_;
  std::vector<Item> item_;
  std::vector<int32_t> num_boxes_, num_cands_;
  std::vector<int64_t> box_begin_, cand_begin_;
  std::vector<int64_t> block_begin_;  // (n) byte offset of each transition's StateBlock
  int64_t arena_used_ = 0;
  std::vector<unsigned char> arena_;  // the StateBlocks, in append order
  AppendJob job_;
  std::vector<EpisodeRecord> episodes_;
};

}  // namespace packtree::train
