// The network's input: every state's packing configuration tree as a packed ragged batch, written
// straight into preallocated arrays that kernels/ reads (PolicyBatch), by EnvBatch (rollout/) for
// B live episodes, by NetworkPolicy for one, and by the replay buffer for stored ones. There
// is no padding: state b's nodes are rows [node_offsets[b], node_offsets[b+1]) in the order
// placed boxes, candidate placements, incoming item. Layout and features: docs/observation.md.
#pragma once

#include <cstdint>
#include <vector>

#include "core/environment.h"
#include "core/geometry.h"
#include "core/item_source.h"

namespace packtree::model {

inline constexpr int kBoxFeatures = 8;    // x1 y1 z1 x2 y2 z2 (/ bin sides), density, volume / V
inline constexpr int kCandFeatures = 10;  // x1 y1 z1 x2 y2 z2 (/ sides), rotated, volume / V,
                                          // support fraction, gap under the footprint
inline constexpr int kItemFeatures = 4;   // l w h (/ bin sides), density
// A network with the diffusion proposer reads one more candidate feature, the origin: 1 for a
// proposal (CandidateSource::kProposer), 0 for a scheme leaf. Networks without it read the first
// kCandFeatures columns, so every earlier checkpoint sees the rows it was trained on.
inline constexpr int kCandFeaturesWithOrigin = kCandFeatures + 1;

struct BatchObservation {
  int32_t num_states = 0;
  int32_t num_nodes = 0, num_boxes = 0, num_candidates = 0;  // totals over the batch
  std::vector<int32_t> node_offsets;                         // (B + 1)
  std::vector<int32_t> box_offsets;   // (B + 1) rows of box_features per state
  std::vector<int32_t> cand_offsets;  // (B + 1) rows of cand_features per state
  std::vector<float> box_features;    // (max_boxes_total x kBoxFeatures)
  std::vector<int32_t> box_node;      // (max_boxes_total) node row of each box row
  int32_t cand_dim = kCandFeatures;   // columns per candidate row (kCandFeatures[WithOrigin])
  std::vector<float> cand_features;   // (max_candidates_total x cand_dim)
  std::vector<int32_t> cand_node;     // (max_candidates_total) node row of each candidate
  std::vector<uint8_t> cand_source;   // (max_candidates_total) CandidateSource of each candidate
                                      // (core/candidates.h; not a network input feature)
  std::vector<float> item_features;   // (B x kItemFeatures)
  std::vector<int32_t> item_node;     // (B) node row of each state's incoming item
  std::vector<float> positions;       // (max_nodes_total x 3) node centres in bin units
};

// One state's raw content, from an Environment or from a stored transition.
struct StateView {
  int32_t num_boxes = 0;
  const int32_t *box_x = nullptr, *box_y = nullptr, *box_z = nullptr;  // (num_boxes)
  const int32_t *box_l = nullptr, *box_w = nullptr, *box_h = nullptr;  // (num_boxes)
  const float* box_density = nullptr;                                  // (num_boxes)
  int32_t num_candidates = 0;
  const int32_t *cand_x = nullptr, *cand_y = nullptr, *cand_z = nullptr;  // (num_candidates)
  const int32_t *cand_l = nullptr, *cand_w = nullptr, *cand_h = nullptr;  // (num_candidates)
  const int8_t* cand_orientation = nullptr;                               // (num_candidates)
  const uint8_t* cand_source = nullptr;  // (num_candidates) CandidateSource; nullptr: all scheme
  const float *cand_support = nullptr, *cand_gap = nullptr;  // (num_candidates)
  Item item;
};

// The view of an environment's current state (its packed boxes, candidates and current item).
StateView View(const Environment& env);
// Points view's candidate columns at `leaves` (e.g. a policy's own copy with proposals).
void SetLeaves(const CandidateSet& leaves, StateView* view);

// Sets obs->*_offsets for states with the given counts (a serial prefix sum) and the totals.
// counts: (n) boxes and candidates per state. Precondition: the arrays are large enough.
void LayoutObservation(int32_t n, const int32_t* num_boxes, const int32_t* num_candidates,
                       BatchObservation* obs);
// Writes state `b`'s rows at the offsets LayoutObservation set.
void WriteStateRows(const Size3& bin, int32_t b, const StateView& state, BatchObservation* obs);
// Sizes the arrays for n states of at most max_boxes boxes and max_candidates candidates each
// (a Setting's capacity.max_leaves()), with cand_dim columns per candidate row.
void AllocateObservation(int32_t n, int32_t max_boxes, int32_t max_candidates,
                         BatchObservation* obs, int32_t cand_dim = kCandFeatures);
// States [first, first + count) of src as a batch of their own in dst (rows copied, offsets and
// node rows rebased), so that a batch can be split over several models; each state's rows are
// the same bytes as in src. dst must be allocated for count states of src's sizes (checked).
void SliceObservation(const BatchObservation& src, int32_t first, int32_t count,
                      BatchObservation* dst);

}  // namespace packtree::model
