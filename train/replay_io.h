// Replay files in HDF5 (layout field by field: docs/replay_format.md).
//
// ReplayWriter persists a ReplayBuffer's transitions and episode records from one background
// thread. Append copies a slice of the buffer into a queued chunk and returns at once (it waits
// only when `max_queued_chunks` chunks are already waiting, i.e. when the disk cannot keep up);
// the writer thread extends the file's datasets (chunked, deflate-compressed, unlimited).
// Flush() marks a commit point: once the writer reaches it, every row appended before it is on
// disk and the file's `/commit` counts cover it. The file is written in HDF5's single-writer
// multiple-reader (SWMR) mode and the counts are written only after the rows they cover have been
// flushed, so a reader — or a reader after the writer process was killed — sees exactly the last
// completed commit. Errors of the writer thread surface as the Status of the next call.
//
// Files are byte-identical for the same sequence of Append/Flush calls with the same content
// (object time tracking is off; nothing depends on timing).
//
// Typical use by a trainer (one writer per run, appends from the training thread):
//
//   PACKTREE_ASSIGN_OR_RETURN(auto writer, ReplayWriter::Open(dir + "/replay.h5", config_json,
//   bin));
//   ... collect into `buffer`, SetOutcomes, AddEpisode ...
//   PACKTREE_RETURN_IF_ERROR(writer->Append(buffer));  // before buffer.Clear()
//   PACKTREE_RETURN_IF_ERROR(writer->Flush());          // e.g. once per PPO iteration
//   ...
//   PACKTREE_RETURN_IF_ERROR(writer->Close());          // waits for the disk
//
// `config_json` should hold at least {"setting": NAME, "overrides": [KEY=VALUE, ...], "seed": S}
// so that `packtree replay verify` can rebuild the Setting (docs/replay_format.md).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/item_source.h"
#include "core/setting.h"
#include "core/status.h"
#include "train/replay_buffer.h"

namespace packtree::train {

// The schema this build writes, and the oldest it reads: version 1 files have no
// /candidates/source column and read as all-scheme candidates (docs/replay_format.md).
inline constexpr int kReplaySchemaVersion = 2;
inline constexpr int kReplayOldestSchemaVersion = 1;

struct ReplayWriterOptions {
  // Deflate level after the shuffle filter, 0 (store) .. 9. On pct-s2 rows 1 gives files ~7.6x
  // smaller than the rows at twice the speed of level 4 (~8.5x).
  int32_t deflate_level = 1;
  int64_t transition_chunk_rows = 8192;  // HDF5 chunk length of the transition columns
  int64_t pool_chunk_rows = 65536;       // HDF5 chunk length of the box and candidate pools
  int32_t max_queued_chunks = 8;         // Append waits when this many chunks are queued
};

struct ReplayWriterStats {
  int64_t transitions = 0, box_rows = 0, candidate_rows = 0, episodes = 0;  // committed
  int64_t commits = 0;
  int64_t raw_bytes = 0;  // uncompressed bytes of the rows queued so far (all Appends)
};

class ReplayWriter {
 public:
  // Creates `path` (replacing an existing file) and starts the writer thread. `bin` is the
  // setting's bin, stored so a reader can rebuild network inputs.
  static StatusOr<std::unique_ptr<ReplayWriter>> Open(const std::string& path,
                                                      const std::string& config_json,
                                                      const Size3& bin,
                                                      const ReplayWriterOptions& options = {});
  ~ReplayWriter();  // Close()s if still open, dropping its Status (call Close to see it)
  ReplayWriter(const ReplayWriter&) = delete;
  ReplayWriter& operator=(const ReplayWriter&) = delete;

  // Queues transitions [first_transition, buffer.size()) with their box and candidate rows, and
  // episode records [first_episode, buffer.episodes().size()). Their outcomes (SetOutcomes) must
  // already be set. Box and candidate offsets are rebased, so a buffer that is Clear()ed between
  // Appends continues the file's pools seamlessly.
  Status Append(const ReplayBuffer& buffer, int64_t first_transition = 0,
                int64_t first_episode = 0);
  // Queues a commit point; returns without waiting for the disk.
  Status Flush();
  // Waits until everything queued so far is on disk and committed.
  Status Sync();
  // Flushes, waits, closes the file and stops the thread. Later calls return the same Status.
  Status Close();

  // Counts of the last completed commit (thread-safe).
  ReplayWriterStats stats() const;
  const std::string& path() const;

 private:
  struct Impl;
  explicit ReplayWriter(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// The box and candidate pools of a replay file: columns of rows that the transitions index.
// Units: docs/replay_format.md.
struct ReplayPools {
  std::vector<int32_t> box_x, box_y, box_z, box_l, box_w, box_h;        // (box rows)
  std::vector<float> box_density;                                       // (box rows)
  std::vector<int32_t> cand_x, cand_y, cand_z, cand_l, cand_w, cand_h;  // (candidate rows)
  std::vector<int8_t> cand_orientation;                                 // (candidate rows)
  std::vector<uint8_t> cand_source;  // (candidate rows) core CandidateSource (0: the scheme)
  std::vector<float> cand_support, cand_gap;  // (candidate rows) fit descriptors
};

// The content of a replay file: the ReplayBuffer's columns and pools, as of the last commit.
// The pools (box_x ... cand_gap) are the ReplayPools fields.
struct ReplayData : ReplayPools {
  int32_t schema_version = 0;
  std::string config_json;
  Size3 bin;
  int64_t commits = 0;
  // ---- transitions (n) ----
  std::vector<int64_t> episode_id;
  std::vector<int32_t> step, action, heuristic_action;
  std::vector<float> reward, value, log_prob;
  std::vector<uint8_t> done;
  std::vector<Box3> placement;
  std::vector<Item> item;
  std::vector<int32_t> num_boxes, num_candidates;
  std::vector<int64_t> box_begin, cand_begin;
  std::vector<EpisodeRecord> episodes;  // (episodes)

  int64_t size() const { return static_cast<int64_t>(episode_id.size()); }
  Box3 box(int64_t row) const {
    return {box_x[row], box_y[row], box_z[row], box_l[row], box_w[row], box_h[row]};
  }
  Box3 candidate(int64_t row) const {
    return {cand_x[row], cand_y[row], cand_z[row], cand_l[row], cand_w[row], cand_h[row]};
  }
  // Transition t's raw state, for model::WriteStateRows (the network input, as
  // ReplayBuffer::Gather builds it).
  model::StateView View(int64_t t) const;
};

// Reads the last committed state of `path`, including a file whose writer was killed. One clear
// line naming the file on failure: missing, not HDF5 / truncated, not a packtree replay, wrong
// schema version, or inconsistent counts and offsets.
StatusOr<ReplayData> ReadReplay(const std::string& path);

// The Setting a replay's config JSON names: NamedSetting(config["setting"]) with every
// config["overrides"] entry applied in order (docs/replay_format.md).
StatusOr<Setting> SettingFromConfigJson(const std::string& config_json);

// The result of re-simulating a replay with the core Environment (packtree replay verify).
struct ReplayVerification {
  int64_t episodes_checked = 0;  // episodes with a record (final utilization checked too)
  int64_t partial_episodes = 0;  // episodes still running when the file was written
  int64_t skipped_episodes = 0;  // running episodes not checked: the config JSON has no "seed"
  int64_t transitions_checked = 0;
  bool ok = true;
  std::string first_mismatch;  // "episode E step K: ..." when !ok
};

// Re-simulates every stored episode: items from the stored `item` column in step order, the
// interception seed EpisodeSeed(record seed, episode id), the stored actions. Checks at each
// step the current item, the placed boxes, the candidate set, that the stored placement is the
// candidate the stored action selects, the reward and the done flag; at the end the number
// packed and the utilization of the episode record. Stops at the first mismatch. A non-OK Status
// means the check could not run (bad config, invalid item).
StatusOr<ReplayVerification> VerifyReplay(const ReplayData& data);

}  // namespace packtree::train
