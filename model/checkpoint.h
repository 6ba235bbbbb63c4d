// Checkpoints in HDF5 (docs/checkpoint_format.md), one unit of the model layer: `packtree train`
// writes them, every reader of a trained network (NetworkPolicy, the coming deploy runtime)
// loads them without the trainer. Parameters, optimizer state, step counters,
// the generators' state, the resolved config as JSON, a schema version, and a checksum over the
// parameter bytes. Written atomically (temporary file, then rename).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"

namespace packtree::model {

// The schema this build writes, and the oldest it reads (docs/checkpoint_format.md: version 1
// kept the trainer's state in one positional `counters` list, read by its two layouts).
inline constexpr int kCheckpointSchemaVersion = 2;
inline constexpr int kCheckpointOldestSchemaVersion = 1;

struct Checkpoint {
  std::string config_json;               // the resolved TrainConfig and Setting, as JSON text
  std::vector<std::string> param_names;  // (k) tensor names, in buffer order
  std::vector<int32_t> param_rows, param_cols;  // (k) shapes
  std::vector<float> params;                    // flat parameter buffer (sum of rows * cols)
  std::vector<float> adam_m, adam_v;            // optimizer moments (same size as params, or empty)
  int64_t adam_step = 0;
  int64_t env_steps = 0;            // environment steps so far
  int64_t updates = 0;              // optimizer updates so far
  int64_t episodes = 0;             // finished episodes so far
  double best_validation = 0.0;     // best greedy validation utilization so far
  std::vector<uint64_t> rng_state;  // generators' raw state words (trainer-defined order)
  // The rollout in flight (packtree train; both empty when there is none): for each of the
  // num_envs slots, the count k of its current episode (episode id slot + k * num_envs) and the
  // actions taken so far in that episode.
  std::vector<int64_t> slot_episodes;
  std::vector<std::vector<int32_t>> slot_actions;
  // The run's wall time so far and its rollout, update and validation parts, which cover the
  // wall time from the second split_since on (milliseconds). A version 1 checkpoint of the first
  // counters layout records only the wall time: it loads with split_since_ms = wall_ms and the
  // parts 0 (the split counts from the resume).
  int64_t wall_ms = 0, rollout_ms = 0, update_ms = 0, validation_ms = 0, split_since_ms = 0;
  // The update after which the diffusion proposer's placements joined the candidates (the
  // feasibility gate of docs/diffusion.md opened); -1 while they have not (and in every file
  // written before the proposer existed). A policy evaluated from the file admits proposals only
  // when it is >= 0.
  int64_t proposals_from_update = -1;
};

// The file trailer (docs/checkpoint_format.md): the last kCheckpointTrailerBytes of every
// checkpoint are the magic "PKTRCKPT", the byte length of the HDF5 part before the trailer
// (uint64 LE), the CRC-32 of those bytes (uint32 LE) and the trailer version (uint32 LE). HDF5
// ignores bytes past its end of file, so the HDF5 part is an ordinary HDF5 file; the loader checks
// the trailer before libhdf5 parses one byte, so a truncated or damaged file is refused without
// reaching HDF5's parser (which is not hardened against damaged input: libFuzzer found a
// use-after-free inside HDF5 1.10's H5Aexists on a damaged object header).
inline constexpr size_t kCheckpointTrailerBytes = 24;
inline constexpr uint32_t kCheckpointTrailerVersion = 1;

// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320), the zlib / PNG checksum: zlib's crc32.
uint32_t Crc32(const void* data, size_t n);

// Appends the trailer to an HDF5 file at `path` (replacing an existing one). SaveCheckpoint calls
// it; tools that edit a checkpoint with the HDF5 API call it again after their edit.
Status SealCheckpointFile(const std::string& path);

// Writes `path` atomically. The checksum (CRC-32 of the parameter bytes) is computed here.
Status SaveCheckpoint(const std::string& path, const Checkpoint& checkpoint);

// Reads and verifies `path` (schema versions kCheckpointOldestSchemaVersion ..
// kCheckpointSchemaVersion; a version 1 file's positional counters are read into the named
// fields). One clear line on failure, naming the file: missing or truncated file (trailer), file
// checksum mismatch, unknown schema version, parameter checksum mismatch. If
// expected_names is non-empty, also rejects a changed parameter layout (names or shapes differ),
// naming the first differing tensor.
StatusOr<Checkpoint> LoadCheckpoint(const std::string& path,
                                    const std::vector<std::string>& expected_names = {},
                                    const std::vector<int32_t>& expected_rows = {},
                                    const std::vector<int32_t>& expected_cols = {});

}  // namespace packtree::model
