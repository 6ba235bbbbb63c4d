// The CSV files packtree reads and writes (docs/formats.md).
//   Sequence file:   header `seq,idx,l,w,h` with an optional trailing `density` column.
//   Placements file: header `seq,idx,x,y,z,l,w,h`.
// Rows are grouped by seq (any integer ids, each group contiguous, in file order) with idx = 0, 1,
// 2, ... inside each group. Readers name the file and line of the first problem; writers write a
// temporary file and rename it, so a failed write leaves nothing half-written.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/item_source.h"
#include "core/status.h"

namespace packtree {

struct SequenceFile {
  std::vector<int64_t> ids;             // (n_seq) the seq column value of each sequence
  std::vector<ItemSequence> sequences;  // (n_seq)
  bool has_density = false;             // the file had a density column (else every density is 1)
};
StatusOr<SequenceFile> ReadSequenceCsv(const std::string& path);
// Writes the density column when any item has a density other than 1.
Status WriteSequenceCsv(const std::string& path, const SequenceFile& file);

struct PlacementFile {
  std::vector<int64_t> ids;                   // (n_seq)
  std::vector<std::vector<Box3>> placements;  // (n_seq) placements in packing order
};
StatusOr<PlacementFile> ReadPlacementsCsv(const std::string& path);
Status WritePlacementsCsv(const std::string& path, const PlacementFile& file);

// Writes `contents` to `path` through a temporary file in the same folder and a rename.
Status WriteFileAtomically(const std::string& path, const std::string& contents);

}  // namespace packtree
