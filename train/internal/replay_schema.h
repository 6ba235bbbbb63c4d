// The layout of a replay file, shared by its writer (replay_writer.cc), reader (replay_reader.cc)
// and verifier (replay_verify.cc): the row spaces, the column table (docs/replay_format.md), the
// value types, the /commit fields and the small attribute helpers. Internal to train/.
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/status.h"
#include "model/internal/hdf5_util.h"

namespace packtree::train::internal {

static_assert(sizeof(Box3) == 6 * sizeof(int32_t), "Box3 is stored as 6 int32");

using model::internal::FileExists;
using model::internal::Handle;
using model::internal::ReadStringAttribute;
using model::internal::SilenceHdf5Errors;
using model::internal::WriteStringAttribute;

// The longest string attribute a replay file may claim (config_json is a few KiB).
inline constexpr uint64_t kMaxStringAttributeBytes = uint64_t{64} << 20;

// The four row spaces of a replay file.
enum Space { kTransitions = 0, kBoxes, kCandidates, kEpisodes, kNumSpaces };
inline const char* const kSpaceGroup[kNumSpaces] = {"transitions", "boxes", "candidates",
                                                    "episodes"};

enum class Type { kI8, kU8, kI32, kI64, kU64, kF32, kF64 };
inline size_t TypeSize(Type t) {
  switch (t) {
    case Type::kI8:
    case Type::kU8:
      return 1;
    case Type::kI32:
    case Type::kF32:
      return 4;
    default:
      return 8;
  }
}
inline hid_t MemoryType(Type t) {
  switch (t) {
    case Type::kI8:
      return H5T_NATIVE_INT8;
    case Type::kU8:
      return H5T_NATIVE_UINT8;
    case Type::kI32:
      return H5T_NATIVE_INT32;
    case Type::kI64:
      return H5T_NATIVE_INT64;
    case Type::kU64:
      return H5T_NATIVE_UINT64;
    case Type::kF32:
      return H5T_NATIVE_FLOAT;
    default:
      return H5T_NATIVE_DOUBLE;
  }
}
inline hid_t FileType(Type t) {
  switch (t) {
    case Type::kI8:
      return H5T_STD_I8LE;
    case Type::kU8:
      return H5T_STD_U8LE;
    case Type::kI32:
      return H5T_STD_I32LE;
    case Type::kI64:
      return H5T_STD_I64LE;
    case Type::kU64:
      return H5T_STD_U64LE;
    case Type::kF32:
      return H5T_IEEE_F32LE;
    default:
      return H5T_IEEE_F64LE;
  }
}

struct Column {
  Space space;
  const char* name;
  Type type;
  int width;  // values per row (1, 3 or 6)
};

// The datasets of a replay file, in a fixed order (docs/replay_format.md).
enum ColumnId {
  kEpisodeId,
  kStep,
  kAction,
  kHeuristicAction,
  kReward,
  kDone,
  kValue,
  kLogProb,
  kPlacement,
  kItemSize,
  kItemDensity,
  kNumBoxes,
  kNumCandidates,
  kBoxBegin,
  kCandBegin,
  kBoxX,
  kBoxY,
  kBoxZ,
  kBoxL,
  kBoxW,
  kBoxH,
  kBoxDensity,
  kCandX,
  kCandY,
  kCandZ,
  kCandL,
  kCandW,
  kCandH,
  kCandOrientation,
  kCandSource,
  kCandSupport,
  kCandGap,
  kEpEpisodeId,
  kEpSeed,
  kEpUtilization,
  kEpNumPacked,
  kEpReturn,
  kNumColumns
};
inline const Column kColumns[kNumColumns] = {
    {kTransitions, "episode_id", Type::kI64, 1},
    {kTransitions, "step", Type::kI32, 1},
    {kTransitions, "action", Type::kI32, 1},
    {kTransitions, "heuristic_action", Type::kI32, 1},
    {kTransitions, "reward", Type::kF32, 1},
    {kTransitions, "done", Type::kU8, 1},
    {kTransitions, "value", Type::kF32, 1},
    {kTransitions, "log_prob", Type::kF32, 1},
    {kTransitions, "placement", Type::kI32, 6},
    {kTransitions, "item_size", Type::kI32, 3},
    {kTransitions, "item_density", Type::kF32, 1},
    {kTransitions, "num_boxes", Type::kI32, 1},
    {kTransitions, "num_candidates", Type::kI32, 1},
    {kTransitions, "box_begin", Type::kI64, 1},
    {kTransitions, "cand_begin", Type::kI64, 1},
    {kBoxes, "x", Type::kI32, 1},
    {kBoxes, "y", Type::kI32, 1},
    {kBoxes, "z", Type::kI32, 1},
    {kBoxes, "l", Type::kI32, 1},
    {kBoxes, "w", Type::kI32, 1},
    {kBoxes, "h", Type::kI32, 1},
    {kBoxes, "density", Type::kF32, 1},
    {kCandidates, "x", Type::kI32, 1},
    {kCandidates, "y", Type::kI32, 1},
    {kCandidates, "z", Type::kI32, 1},
    {kCandidates, "l", Type::kI32, 1},
    {kCandidates, "w", Type::kI32, 1},
    {kCandidates, "h", Type::kI32, 1},
    {kCandidates, "orientation", Type::kI8, 1},
    {kCandidates, "source", Type::kU8, 1},
    {kCandidates, "support", Type::kF32, 1},
    {kCandidates, "gap", Type::kF32, 1},
    {kEpisodes, "episode_id", Type::kI64, 1},
    {kEpisodes, "seed", Type::kU64, 1},
    {kEpisodes, "utilization", Type::kF64, 1},
    {kEpisodes, "num_packed", Type::kI32, 1},
    {kEpisodes, "return", Type::kF64, 1},
};

inline std::string ColumnPath(int c) {
  return std::string("/") + kSpaceGroup[kColumns[c].space] + "/" + kColumns[c].name;
}

// The `/commit` dataset: int64 (5).
enum CommitField {
  kCommitTransitions,
  kCommitBoxRows,
  kCommitCandRows,
  kCommitEpisodes,
  kCommitCount,
  kCommitFields
};

// One Append's rows, column by column as raw little-endian bytes in row order.
struct Chunk {
  std::vector<char> bytes[kNumColumns];
  int64_t rows[kNumSpaces] = {0, 0, 0, 0};
};

template <typename T>
void AppendBytes(std::vector<char>& out, const T* data, int64_t count) {
  const size_t n = static_cast<size_t>(count) * sizeof(T);
  const size_t at = out.size();
  out.resize(at + n);
  if (n) std::memcpy(out.data() + at, data, n);
}

inline Status WriteIntAttribute(hid_t object, const char* name, const int32_t* values, hsize_t n) {
  Handle space(H5Screate_simple(1, &n, nullptr), H5Sclose);
  Handle attr(H5Acreate2(object, name, H5T_STD_I32LE, space.get(), H5P_DEFAULT, H5P_DEFAULT),
              H5Aclose);
  if (!attr.valid() || H5Awrite(attr.get(), H5T_NATIVE_INT32, values) < 0)
    return IoError(std::string("cannot write attribute ") + name);
  return Status::Ok();
}

inline StatusOr<std::vector<int32_t>> ReadIntAttribute(hid_t object, const char* name) {
  if (H5Aexists(object, name) <= 0) return NotFound(std::string("no attribute '") + name + "'");
  Handle attr(H5Aopen(object, name, H5P_DEFAULT), H5Aclose);
  Handle space(H5Aget_space(attr.get()), H5Sclose);
  const hssize_t n = space.valid() ? H5Sget_simple_extent_npoints(space.get()) : -1;
  if (n < 1 || n > 16) return DataLoss(std::string("attribute '") + name + "' has a bad shape");
  std::vector<int32_t> v(static_cast<size_t>(n));
  if (H5Aread(attr.get(), H5T_NATIVE_INT32, v.data()) < 0)
    return DataLoss(std::string("cannot read attribute '") + name + "'");
  return v;
}

}  // namespace packtree::train::internal
