// Item sources: seeded, deterministic sequences of boxes for a Setting, and the sequence CSV.
// Sequence `index` of seed `seed` is always the same sequence, whatever else is generated.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/random.h"
#include "core/setting.h"
#include "core/status.h"

namespace packtree {

struct Item {
  Size3 size;
  float density = 1.0f;
  bool operator==(const Item&) const = default;
};

using ItemSequence = std::vector<Item>;

// The result of cutting the bin into items: the sequence and, for each item, the position it was
// cut from (as placed, orientation 0), so the sequence can be packed back to exactly 100%.
struct CutSequence {
  ItemSequence items;
  std::vector<Box3> positions;  // (n) positions[i] is where items[i] was cut from
};

// Cuts the bin into boxes with sides in [side_min, side_max] (precondition, checked:
// side_max >= 2 * side_min - 1 and every bin side >= side_min; Setting::Validate enforces it for
// the cut settings) (a box side longer than side_max is
// split at a uniform position that leaves both parts >= side_min). order_by_dependency = false
// gives CUT-1 (sorted by bottom z, ties in random order); true gives CUT-2 (a random order in which
// every item comes after all the items it rests on).
CutSequence GenerateCut(const Size3& bin, int32_t side_min, int32_t side_max,
                        bool order_by_dependency, Rng& rng);

// Sequence `index` of the setting's generated source (uniform set, continuous, cut1, cut2),
// drawn from Rng(seed, index). kFile settings are refused (read them with ReadSequenceCsv).
StatusOr<ItemSequence> GenerateSequence(const Setting& setting, uint64_t seed, uint64_t index);
// The same into `out`, reusing its capacity (no allocation for uniform and continuous sources
// once `out` holds sequence_length items; the cut generators allocate).
Status GenerateSequenceInto(const Setting& setting, uint64_t seed, uint64_t index,
                            ItemSequence* out);

// Checks that every item fits the bin in at least one allowed orientation; the message names the
// sequence and item.
Status ValidateSequenceForSetting(const Setting& setting, const ItemSequence& seq, int64_t seq_id);

}  // namespace packtree
