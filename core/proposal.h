// Proposals -> placements: how a sample of the diffusion proposer (kernels/diffusion.h) becomes a
// leaf of the packing configuration tree. The world's job, so that training, evaluation, the
// replay check and the robot runtime see one rule (docs/diffusion.md).
//
// A sample is 6 numbers (x, y, z, l, w, h) in normalised units: each v in [-1, 1] stands for
// (v + 1) / 2 of the bin side along its axis; (x, y, z) is the front-left-bottom corner and
// (l, w, h) the size as placed. NormalizePlacement is the map from a placement, ProjectProposal
// the way back onto the grid of the current item's allowed placements.
#pragma once

#include <cstdint>

#include "core/geometry.h"
#include "core/item_source.h"
#include "core/packing_state.h"

namespace packtree {

inline constexpr int kProposalDim = 6;
// The stream id of the generators that draw proposals (Rng(seed, kProposalStream)).
inline constexpr uint64_t kProposalStream = 0x9d0f;

// A proposer of `samples` placements per state needs room beside the scheme's leaves: unless
// capacity.max_proposals was set (> 0), it becomes `samples`. The one rule for the trainer, the
// replay check and evaluation.
void ReserveProposalRoom(int32_t samples, Setting* setting);

// out (6): the placement in normalised units (exact inverse of the affine map above).
void NormalizePlacement(const Size3& bin, const Box3& placement, float* out);

// The placement of `item` nearest to `sample` (6 floats; non-finite values count as 0):
//  - the size: the allowed orientation (setting's orientation_count) whose (l, w, h) is nearest
//    to the sample's in normalised units (squared distance; ties: the lowest orientation id);
//  - x, y: the sample's corner rounded to the nearest integer bin unit, clamped so that the
//    footprint lies in the bin;
//  - z: the landing height under the footprint (items fall from above; the sample's z is only
//    part of the denoiser's target).
// The result lies in the bin's footprint at its landing height; whether it is low enough,
// stable and new is AdmitPlacement's test (core/candidates.h).
Box3 ProjectProposal(const PackingState& state, const Item& item, const float* sample);

}  // namespace packtree
