#include "train/replay_io.h"

#include <hdf5.h>
#include <sys/stat.h>

#include <algorithm>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <thread>

#include "core/environment.h"
#include "model/internal/hdf5_util.h"
#include "rollout/env_batch.h"

namespace packtree::train {
namespace {

static_assert(sizeof(Box3) == 6 * sizeof(int32_t), "Box3 is stored as 6 int32");

using model::internal::FileExists;
using model::internal::Handle;
using model::internal::ReadStringAttribute;
using model::internal::SilenceHdf5Errors;
using model::internal::WriteStringAttribute;

// The longest string attribute a replay file may claim (config_json is a few KiB).
constexpr uint64_t kMaxStringAttributeBytes = uint64_t{64} << 20;

// The four row spaces of a replay file.
enum Space { kTransitions = 0, kBoxes, kCandidates, kEpisodes, kNumSpaces };
const char* const kSpaceGroup[kNumSpaces] = {"transitions", "boxes", "candidates", "episodes"};

enum class Type { kI8, kU8, kI32, kI64, kU64, kF32, kF64 };
size_t TypeSize(Type t) {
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
hid_t MemoryType(Type t) {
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
hid_t FileType(Type t) {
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
  kCandSupport,
  kCandGap,
  kEpEpisodeId,
  kEpSeed,
  kEpUtilization,
  kEpNumPacked,
  kEpReturn,
  kNumColumns
};
const Column kColumns[kNumColumns] = {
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
    {kCandidates, "support", Type::kF32, 1},
    {kCandidates, "gap", Type::kF32, 1},
    {kEpisodes, "episode_id", Type::kI64, 1},
    {kEpisodes, "seed", Type::kU64, 1},
    {kEpisodes, "utilization", Type::kF64, 1},
    {kEpisodes, "num_packed", Type::kI32, 1},
    {kEpisodes, "return", Type::kF64, 1},
};

std::string ColumnPath(int c) {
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

Status WriteIntAttribute(hid_t object, const char* name, const int32_t* values, hsize_t n) {
  Handle space(H5Screate_simple(1, &n, nullptr), H5Sclose);
  Handle attr(H5Acreate2(object, name, H5T_STD_I32LE, space.get(), H5P_DEFAULT, H5P_DEFAULT),
              H5Aclose);
  if (!attr.valid() || H5Awrite(attr.get(), H5T_NATIVE_INT32, values) < 0)
    return IoError(std::string("cannot write attribute ") + name);
  return Status::Ok();
}

StatusOr<std::vector<int32_t>> ReadIntAttribute(hid_t object, const char* name) {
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

}  // namespace

// ---------------------------------------------------------------------------------------------
// ReplayWriter

struct ReplayWriter::Impl {
  std::string path;
  ReplayWriterOptions options;
  Handle file;
  Handle datasets[kNumColumns];
  Handle commit;

  // Producer side (the caller's thread): rows queued so far, for rebasing pool offsets.
  int64_t queued_rows[kNumSpaces] = {0, 0, 0, 0};

  // Writer thread side: rows written so far (not necessarily committed).
  int64_t written_rows[kNumSpaces] = {0, 0, 0, 0};
  int64_t commits_written = 0;

  struct Task {
    enum Kind { kChunk, kFlush, kStop } kind = kChunk;
    std::unique_ptr<Chunk> chunk;
  };
  mutable std::mutex mu;
  std::condition_variable cv_work, cv_done;
  std::deque<Task> queue;
  int64_t queued_chunks = 0;
  int64_t submitted = 0, completed = 0;  // tasks
  Status error;                          // first failure of the writer thread
  ReplayWriterStats committed;
  bool closed = false;
  Status close_status;
  std::thread thread;

  Status Create(const std::string& config_json, const Size3& bin);
  void Run();
  Status WriteChunk(const Chunk& chunk);
  Status Commit();
  Status Submit(Task task);
  Status WaitAll();
  std::string Where() const { return "replay " + path + ": "; }
};

Status ReplayWriter::Impl::Create(const std::string& config_json, const Size3& bin) {
  SilenceHdf5Errors();
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  // SWMR needs the latest file format; it is what keeps the last commit readable after a crash.
  H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
  Handle fcpl(H5Pcreate(H5P_FILE_CREATE), H5Pclose);
  H5Pset_obj_track_times(fcpl.get(), false);
  file = Handle(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get()), H5Fclose);
  if (!file.valid()) return IoError(Where() + "cannot create the file");
  const hid_t f = file.get();

  const int32_t schema = kReplaySchemaVersion;
  const int32_t bin_lwh[3] = {bin.l, bin.w, bin.h};
  PACKTREE_RETURN_IF_ERROR(WriteStringAttribute(f, "format", "packtree-replay"));
  PACKTREE_RETURN_IF_ERROR(WriteIntAttribute(f, "schema_version", &schema, 1));
  PACKTREE_RETURN_IF_ERROR(WriteIntAttribute(f, "bin", bin_lwh, 3));
  PACKTREE_RETURN_IF_ERROR(WriteStringAttribute(f, "config_json", config_json));

  Handle gcpl(H5Pcreate(H5P_GROUP_CREATE), H5Pclose);
  H5Pset_obj_track_times(gcpl.get(), false);
  Handle groups[kNumSpaces];
  for (int s = 0; s < kNumSpaces; ++s) {
    groups[s] =
        Handle(H5Gcreate2(f, kSpaceGroup[s], H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose);
    if (!groups[s].valid()) return IoError(Where() + "cannot create group " + kSpaceGroup[s]);
  }
  for (int c = 0; c < kNumColumns; ++c) {
    const Column& col = kColumns[c];
    const int rank = col.width == 1 ? 1 : 2;
    const hsize_t dims[2] = {0, static_cast<hsize_t>(col.width)};
    const hsize_t maxdims[2] = {H5S_UNLIMITED, static_cast<hsize_t>(col.width)};
    const int64_t rows = col.space == kBoxes || col.space == kCandidates
                             ? options.pool_chunk_rows
                             : options.transition_chunk_rows;
    const hsize_t chunk[2] = {static_cast<hsize_t>(std::max<int64_t>(1, rows)),
                              static_cast<hsize_t>(col.width)};
    Handle space(H5Screate_simple(rank, dims, maxdims), H5Sclose);
    Handle dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    H5Pset_obj_track_times(dcpl.get(), false);
    H5Pset_chunk(dcpl.get(), rank, chunk);
    if (options.deflate_level > 0) {
      H5Pset_shuffle(dcpl.get());
      H5Pset_deflate(dcpl.get(), static_cast<unsigned>(std::min(9, options.deflate_level)));
    }
    datasets[c] = Handle(H5Dcreate2(groups[col.space].get(), col.name, FileType(col.type),
                                    space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                         H5Dclose);
    if (!datasets[c].valid()) return IoError(Where() + "cannot create dataset " + ColumnPath(c));
  }
  {
    const hsize_t n = kCommitFields;
    Handle space(H5Screate_simple(1, &n, nullptr), H5Sclose);
    Handle dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    H5Pset_obj_track_times(dcpl.get(), false);
    H5Pset_alloc_time(dcpl.get(), H5D_ALLOC_TIME_EARLY);
    commit = Handle(
        H5Dcreate2(f, "commit", H5T_STD_I64LE, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
        H5Dclose);
    const int64_t zeros[kCommitFields] = {0, 0, 0, 0, 0};
    if (!commit.valid() ||
        H5Dwrite(commit.get(), H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, zeros) < 0)
      return IoError(Where() + "cannot create dataset /commit");
  }
  if (H5Fstart_swmr_write(f) < 0) return IoError(Where() + "cannot start SWMR writing");
  return Status::Ok();
}

Status ReplayWriter::Impl::WriteChunk(const Chunk& chunk) {
  for (int c = 0; c < kNumColumns; ++c) {
    const Column& col = kColumns[c];
    const int64_t rows = chunk.rows[col.space];
    if (rows == 0) continue;
    PACKTREE_CHECK(static_cast<int64_t>(chunk.bytes[c].size()) ==
                   rows * col.width * static_cast<int64_t>(TypeSize(col.type)));
    const hid_t ds = datasets[c].get();
    const int rank = col.width == 1 ? 1 : 2;
    const hsize_t start[2] = {static_cast<hsize_t>(written_rows[col.space]), 0};
    const hsize_t count[2] = {static_cast<hsize_t>(rows), static_cast<hsize_t>(col.width)};
    const hsize_t extent[2] = {start[0] + count[0], count[1]};
    if (H5Dset_extent(ds, extent) < 0) return IoError(Where() + "cannot extend " + ColumnPath(c));
    Handle file_space(H5Dget_space(ds), H5Sclose);
    Handle mem_space(H5Screate_simple(rank, count, nullptr), H5Sclose);
    if (H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start, nullptr, count, nullptr) < 0 ||
        H5Dwrite(ds, MemoryType(col.type), mem_space.get(), file_space.get(), H5P_DEFAULT,
                 chunk.bytes[c].data()) < 0)
      return IoError(Where() + "cannot write " + ColumnPath(c) + " (disk full?)");
  }
  for (int s = 0; s < kNumSpaces; ++s) written_rows[s] += chunk.rows[s];
  return Status::Ok();
}

Status ReplayWriter::Impl::Commit() {
  // The rows first, then the counts that make them visible, each followed by a flush: a reader
  // never sees counts that cover rows which are not on disk.
  if (H5Fflush(file.get(), H5F_SCOPE_GLOBAL) < 0) return IoError(Where() + "flush failed");
  const int64_t counts[kCommitFields] = {written_rows[kTransitions], written_rows[kBoxes],
                                         written_rows[kCandidates], written_rows[kEpisodes],
                                         commits_written + 1};
  if (H5Dwrite(commit.get(), H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, counts) < 0 ||
      H5Fflush(file.get(), H5F_SCOPE_GLOBAL) < 0)
    return IoError(Where() + "cannot write /commit");
  ++commits_written;
  std::lock_guard<std::mutex> lock(mu);
  committed.transitions = counts[kCommitTransitions];
  committed.box_rows = counts[kCommitBoxRows];
  committed.candidate_rows = counts[kCommitCandRows];
  committed.episodes = counts[kCommitEpisodes];
  committed.commits = commits_written;
  return Status::Ok();
}

void ReplayWriter::Impl::Run() {
  SilenceHdf5Errors();
  for (;;) {
    Task task;
    {
      std::unique_lock<std::mutex> lock(mu);
      cv_work.wait(lock, [&] { return !queue.empty(); });
      task = std::move(queue.front());
      queue.pop_front();
    }
    Status st;
    bool failed;
    {
      std::lock_guard<std::mutex> lock(mu);
      failed = !error.ok();
    }
    if (!failed) {
      if (task.kind == Task::kChunk) st = WriteChunk(*task.chunk);
      if (task.kind == Task::kFlush || task.kind == Task::kStop) st = Commit();
    }
    if (task.kind == Task::kStop) {
      for (auto& d : datasets) d.Reset();
      commit.Reset();
      if (file.valid() && H5Fclose(file.get()) < 0 && st.ok())
        st = IoError(Where() + "cannot close the file");
      file = Handle();
    }
    std::lock_guard<std::mutex> lock(mu);
    if (!st.ok() && error.ok()) error = st;
    if (task.kind == Task::kChunk) --queued_chunks;
    ++completed;
    cv_done.notify_all();
    if (task.kind == Task::kStop) return;
  }
}

Status ReplayWriter::Impl::Submit(Task task) {
  std::unique_lock<std::mutex> lock(mu);
  if (closed)
    return close_status.ok() ? FailedPrecondition(Where() + "writer is closed") : close_status;
  if (!error.ok()) return error;
  if (task.kind == Task::kChunk) {
    cv_done.wait(lock, [&] { return queued_chunks < options.max_queued_chunks || !error.ok(); });
    if (!error.ok()) return error;
    ++queued_chunks;
  }
  queue.push_back(std::move(task));
  ++submitted;
  cv_work.notify_one();
  return Status::Ok();
}

Status ReplayWriter::Impl::WaitAll() {
  std::unique_lock<std::mutex> lock(mu);
  const int64_t target = submitted;
  cv_done.wait(lock, [&] { return completed >= target; });
  return error;
}

ReplayWriter::ReplayWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

ReplayWriter::~ReplayWriter() {
  if (impl_) (void)Close();
}

StatusOr<std::unique_ptr<ReplayWriter>> ReplayWriter::Open(const std::string& path,
                                                           const std::string& config_json,
                                                           const Size3& bin,
                                                           const ReplayWriterOptions& options) {
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->options = options;
  if (options.max_queued_chunks < 1 || options.transition_chunk_rows < 1 ||
      options.pool_chunk_rows < 1)
    return InvalidArgument(impl->Where() + "writer options must be positive");
  Status st = impl->Create(config_json, bin);
  if (!st.ok()) {
    for (auto& d : impl->datasets) d.Reset();
    impl->commit.Reset();
    impl->file.Reset();
    std::remove(path.c_str());
    return st;
  }
  Impl* raw = impl.get();
  impl->thread = std::thread([raw] { raw->Run(); });
  return std::unique_ptr<ReplayWriter>(new ReplayWriter(std::move(impl)));
}

Status ReplayWriter::Append(const ReplayBuffer& buf, int64_t first_transition,
                            int64_t first_episode) {
  Impl& m = *impl_;
  const int64_t n = buf.size();
  const int64_t num_episodes = static_cast<int64_t>(buf.episodes().size());
  if (first_transition < 0 || first_transition > n || first_episode < 0 ||
      first_episode > num_episodes)
    return InvalidArgument(m.Where() + "Append range out of the buffer");
  auto chunk = std::make_unique<Chunk>();
  Chunk& k = *chunk;
  const int64_t f = first_transition, t = n - f;
  const int64_t box_from = t > 0 ? buf.box_begin()[f] : buf.box_rows();
  const int64_t cand_from = t > 0 ? buf.cand_begin()[f] : buf.cand_rows();
  const int64_t nb = buf.box_rows() - box_from, nc = buf.cand_rows() - cand_from;
  k.rows[kTransitions] = t;
  k.rows[kBoxes] = nb;
  k.rows[kCandidates] = nc;
  k.rows[kEpisodes] = num_episodes - first_episode;

  AppendBytes(k.bytes[kEpisodeId], buf.episode_id().data() + f, t);
  AppendBytes(k.bytes[kStep], buf.step().data() + f, t);
  AppendBytes(k.bytes[kAction], buf.action().data() + f, t);
  AppendBytes(k.bytes[kHeuristicAction], buf.heuristic_action().data() + f, t);
  AppendBytes(k.bytes[kReward], buf.reward().data() + f, t);
  AppendBytes(k.bytes[kDone], buf.done().data() + f, t);
  AppendBytes(k.bytes[kValue], buf.value().data() + f, t);
  AppendBytes(k.bytes[kLogProb], buf.log_prob().data() + f, t);
  AppendBytes(k.bytes[kPlacement], buf.placement().data() + f, t);
  AppendBytes(k.bytes[kNumBoxes], buf.num_boxes().data() + f, t);
  AppendBytes(k.bytes[kNumCandidates], buf.num_candidates().data() + f, t);
  std::vector<int32_t> sizes(3 * t);
  std::vector<float> densities(t);
  std::vector<int64_t> box_begin(t), cand_begin(t);
  for (int64_t i = 0; i < t; ++i) {
    const Item& item = buf.item()[f + i];
    sizes[3 * i] = item.size.l;
    sizes[3 * i + 1] = item.size.w;
    sizes[3 * i + 2] = item.size.h;
    densities[i] = item.density;
    box_begin[i] = buf.box_begin()[f + i] - box_from + m.queued_rows[kBoxes];
    cand_begin[i] = buf.cand_begin()[f + i] - cand_from + m.queued_rows[kCandidates];
  }
  AppendBytes(k.bytes[kItemSize], sizes.data(), 3 * t);
  AppendBytes(k.bytes[kItemDensity], densities.data(), t);
  AppendBytes(k.bytes[kBoxBegin], box_begin.data(), t);
  AppendBytes(k.bytes[kCandBegin], cand_begin.data(), t);

  // The pools, column by column from each transition's block (ReplayBuffer::View).
  constexpr int kBoxColumns[] = {kBoxX, kBoxY, kBoxZ, kBoxL, kBoxW, kBoxH, kBoxDensity};
  constexpr int kCandColumns[] = {kCandX, kCandY,           kCandZ,       kCandL,  kCandW,
                                  kCandH, kCandOrientation, kCandSupport, kCandGap};
  for (int c : kBoxColumns) k.bytes[c].reserve(static_cast<size_t>(nb) * 4);
  for (int c : kCandColumns) k.bytes[c].reserve(static_cast<size_t>(nc) * 4);
  for (int64_t i = 0; i < t; ++i) {
    const model::StateView v = buf.View(f + i);
    const int32_t q = v.num_boxes, r = v.num_candidates;
    AppendBytes(k.bytes[kBoxX], v.box_x, q);
    AppendBytes(k.bytes[kBoxY], v.box_y, q);
    AppendBytes(k.bytes[kBoxZ], v.box_z, q);
    AppendBytes(k.bytes[kBoxL], v.box_l, q);
    AppendBytes(k.bytes[kBoxW], v.box_w, q);
    AppendBytes(k.bytes[kBoxH], v.box_h, q);
    AppendBytes(k.bytes[kBoxDensity], v.box_density, q);
    AppendBytes(k.bytes[kCandX], v.cand_x, r);
    AppendBytes(k.bytes[kCandY], v.cand_y, r);
    AppendBytes(k.bytes[kCandZ], v.cand_z, r);
    AppendBytes(k.bytes[kCandL], v.cand_l, r);
    AppendBytes(k.bytes[kCandW], v.cand_w, r);
    AppendBytes(k.bytes[kCandH], v.cand_h, r);
    AppendBytes(k.bytes[kCandOrientation], v.cand_orientation, r);
    AppendBytes(k.bytes[kCandSupport], v.cand_support, r);
    AppendBytes(k.bytes[kCandGap], v.cand_gap, r);
  }

  for (int64_t e = first_episode; e < num_episodes; ++e) {
    const EpisodeRecord& r = buf.episodes()[e];
    AppendBytes(k.bytes[kEpEpisodeId], &r.episode_id, 1);
    AppendBytes(k.bytes[kEpSeed], &r.seed, 1);
    AppendBytes(k.bytes[kEpUtilization], &r.utilization, 1);
    AppendBytes(k.bytes[kEpNumPacked], &r.num_packed, 1);
    AppendBytes(k.bytes[kEpReturn], &r.episode_return, 1);
  }
  int64_t raw = 0;
  for (const auto& b : k.bytes) raw += static_cast<int64_t>(b.size());
  const int64_t rows[kNumSpaces] = {k.rows[0], k.rows[1], k.rows[2], k.rows[3]};
  Impl::Task task;
  task.kind = Impl::Task::kChunk;
  task.chunk = std::move(chunk);
  PACKTREE_RETURN_IF_ERROR(m.Submit(std::move(task)));
  for (int s = 0; s < kNumSpaces; ++s) m.queued_rows[s] += rows[s];
  std::lock_guard<std::mutex> lock(m.mu);
  m.committed.raw_bytes += raw;
  return Status::Ok();
}

Status ReplayWriter::Flush() {
  Impl::Task task;
  task.kind = Impl::Task::kFlush;
  return impl_->Submit(std::move(task));
}

Status ReplayWriter::Sync() {
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    if (impl_->closed) return impl_->close_status;
  }
  return impl_->WaitAll();
}

Status ReplayWriter::Close() {
  Impl& m = *impl_;
  {
    std::lock_guard<std::mutex> lock(m.mu);
    if (m.closed) return m.close_status;
    Impl::Task task;
    task.kind = Impl::Task::kStop;
    m.queue.push_back(std::move(task));  // also after an error: the thread must close the file
    ++m.submitted;
    m.cv_work.notify_one();
  }
  m.thread.join();
  std::lock_guard<std::mutex> lock(m.mu);
  m.closed = true;
  m.close_status = m.error;
  return m.close_status;
}

ReplayWriterStats ReplayWriter::stats() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->committed;
}

const std::string& ReplayWriter::path() const { return impl_->path; }

// ---------------------------------------------------------------------------------------------
// ReadReplay

namespace {

template <typename T>
Status ReadRows(hid_t file, int c, int64_t rows, std::vector<T>* out, const std::string& where) {
  const Column& col = kColumns[c];
  PACKTREE_CHECK(sizeof(T) == TypeSize(col.type) * (sizeof(T) / TypeSize(col.type)));
  const std::string name = ColumnPath(c);
  Handle ds(H5Dopen2(file, name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!ds.valid()) return DataLoss(where + "missing dataset " + name);
  Handle space(H5Dget_space(ds.get()), H5Sclose);
  const int rank = col.width == 1 ? 1 : 2;
  hsize_t dims[2] = {0, 0};
  if (!space.valid() || H5Sget_simple_extent_ndims(space.get()) != rank ||
      H5Sget_simple_extent_dims(space.get(), dims, nullptr) < 0 ||
      (rank == 2 && dims[1] != static_cast<hsize_t>(col.width)))
    return DataLoss(where + "dataset " + name + " has an unexpected shape");
  if (dims[0] < static_cast<hsize_t>(rows))
    return DataLoss(where + "dataset " + name + " has " + std::to_string(dims[0]) +
                    " rows but /commit counts " + std::to_string(rows));
  const size_t values = static_cast<size_t>(rows) * col.width;
  out->resize(values * TypeSize(col.type) / sizeof(T));
  if (rows == 0) return Status::Ok();
  const hsize_t start[2] = {0, 0};
  const hsize_t count[2] = {static_cast<hsize_t>(rows), static_cast<hsize_t>(col.width)};
  Handle mem(H5Screate_simple(rank, count, nullptr), H5Sclose);
  if (H5Sselect_hyperslab(space.get(), H5S_SELECT_SET, start, nullptr, count, nullptr) < 0 ||
      H5Dread(ds.get(), MemoryType(col.type), mem.get(), space.get(), H5P_DEFAULT, out->data()) < 0)
    return DataLoss(where + "cannot read dataset " + name + " (corrupt file?)");
  return Status::Ok();
}

}  // namespace

StatusOr<ReplayData> ReadReplay(const std::string& path) {
  SilenceHdf5Errors();
  const std::string where = "replay " + path + ": ";
  if (!FileExists(path)) return NotFound(where + "no such file");
  // SWMR read opens a file whose SWMR writer is still running or was killed; a file written
  // without SWMR (or closed) opens either way.
  // A SWMR reader retries a metadata read whose checksum fails (up to 100 times by default,
  // sleeping longer each time) in case a writer is mid-update; a corrupt file would hang it for
  // minutes. A few attempts are plenty for a file whose writer is gone or flushes per commit.
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  if (fapl.valid()) H5Pset_metadata_read_attempts(fapl.get(), 4);
  const hid_t access = fapl.valid() ? fapl.get() : H5P_DEFAULT;
  Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, access), H5Fclose);
  if (!file.valid()) file = Handle(H5Fopen(path.c_str(), H5F_ACC_RDONLY, access), H5Fclose);
  if (!file.valid()) return DataLoss(where + "not a readable HDF5 file (truncated or corrupt)");
  const hid_t f = file.get();
  ReplayData d;
  StatusOr<std::string> format = ReadStringAttribute(f, "format", kMaxStringAttributeBytes);
  if (!format.ok() || *format != "packtree-replay")
    return InvalidArgument(where + "not a packtree replay file (attribute format is not " +
                           "'packtree-replay')");
  StatusOr<std::vector<int32_t>> schema = ReadIntAttribute(f, "schema_version");
  if (!schema.ok()) return DataLoss(where + schema.status().message());
  d.schema_version = (*schema)[0];
  if (d.schema_version != kReplaySchemaVersion)
    return FailedPrecondition(where + "schema version " + std::to_string(d.schema_version) +
                              ", this build reads version " + std::to_string(kReplaySchemaVersion));
  StatusOr<std::vector<int32_t>> bin = ReadIntAttribute(f, "bin");
  if (!bin.ok() || bin->size() != 3) return DataLoss(where + "attribute 'bin' is missing or bad");
  d.bin = {(*bin)[0], (*bin)[1], (*bin)[2]};
  StatusOr<std::string> config = ReadStringAttribute(f, "config_json", kMaxStringAttributeBytes);
  if (!config.ok()) return DataLoss(where + config.status().message());
  d.config_json = *config;

  int64_t counts[kCommitFields];
  {
    Handle ds(H5Dopen2(f, "commit", H5P_DEFAULT), H5Dclose);
    Handle space(ds.valid() ? H5Dget_space(ds.get()) : -1, H5Sclose);
    if (!space.valid() || H5Sget_simple_extent_npoints(space.get()) != kCommitFields ||
        H5Dread(ds.get(), H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, counts) < 0)
      return DataLoss(where + "cannot read dataset /commit");
  }
  for (int i = 0; i < kCommitFields; ++i)
    if (counts[i] < 0) return DataLoss(where + "negative count in /commit");
  const int64_t rows[kNumSpaces] = {counts[kCommitTransitions], counts[kCommitBoxRows],
                                    counts[kCommitCandRows], counts[kCommitEpisodes]};
  d.commits = counts[kCommitCount];
  const int64_t n = rows[kTransitions];

  std::vector<int32_t> sizes;
  std::vector<float> densities;
  std::vector<int32_t> placement;
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kEpisodeId, n, &d.episode_id, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kStep, n, &d.step, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kAction, n, &d.action, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kHeuristicAction, n, &d.heuristic_action, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kReward, n, &d.reward, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kDone, n, &d.done, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kValue, n, &d.value, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kLogProb, n, &d.log_prob, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kPlacement, n, &placement, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kItemSize, n, &sizes, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kItemDensity, n, &densities, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kNumBoxes, n, &d.num_boxes, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kNumCandidates, n, &d.num_candidates, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kBoxBegin, n, &d.box_begin, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandBegin, n, &d.cand_begin, where));
  d.placement.resize(n);
  d.item.resize(n);
  for (int64_t t = 0; t < n; ++t) {
    const int32_t* p = placement.data() + 6 * t;
    d.placement[t] = {p[0], p[1], p[2], p[3], p[4], p[5]};
    d.item[t].size = {sizes[3 * t], sizes[3 * t + 1], sizes[3 * t + 2]};
    d.item[t].density = densities[t];
  }
  const int64_t nb = rows[kBoxes], nc = rows[kCandidates];
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kBoxX, nb, &d.box_x, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kBoxY, nb, &d.box_y, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kBoxZ, nb, &d.box_z, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kBoxL, nb, &d.box_l, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kBoxW, nb, &d.box_w, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kBoxH, nb, &d.box_h, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kBoxDensity, nb, &d.box_density, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandX, nc, &d.cand_x, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandY, nc, &d.cand_y, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandZ, nc, &d.cand_z, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandL, nc, &d.cand_l, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandW, nc, &d.cand_w, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandH, nc, &d.cand_h, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandOrientation, nc, &d.cand_orientation, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandSupport, nc, &d.cand_support, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kCandGap, nc, &d.cand_gap, where));

  const int64_t ne = rows[kEpisodes];
  std::vector<int64_t> ep_id;
  std::vector<uint64_t> ep_seed;
  std::vector<double> ep_util, ep_return;
  std::vector<int32_t> ep_packed;
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kEpEpisodeId, ne, &ep_id, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kEpSeed, ne, &ep_seed, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kEpUtilization, ne, &ep_util, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kEpNumPacked, ne, &ep_packed, where));
  PACKTREE_RETURN_IF_ERROR(ReadRows(f, kEpReturn, ne, &ep_return, where));
  d.episodes.resize(ne);
  for (int64_t e = 0; e < ne; ++e)
    d.episodes[e] = {ep_id[e], ep_seed[e], ep_util[e], ep_packed[e], ep_return[e]};

  // The offsets must stay inside the pools (a reader indexes them without further checks).
  for (int64_t t = 0; t < n; ++t) {
    if (d.num_boxes[t] < 0 || d.box_begin[t] < 0 || d.box_begin[t] + d.num_boxes[t] > nb ||
        d.num_candidates[t] < 0 || d.cand_begin[t] < 0 ||
        d.cand_begin[t] + d.num_candidates[t] > nc)
      return DataLoss(where + "transition " + std::to_string(t) +
                      " points outside the box or candidate pool");
  }
  return d;
}

model::StateView ReplayData::View(int64_t t) const {
  model::StateView v;
  const int64_t b = box_begin[t], c = cand_begin[t];
  v.num_boxes = num_boxes[t];
  v.box_x = box_x.data() + b;
  v.box_y = box_y.data() + b;
  v.box_z = box_z.data() + b;
  v.box_l = box_l.data() + b;
  v.box_w = box_w.data() + b;
  v.box_h = box_h.data() + b;
  v.box_density = box_density.data() + b;
  v.num_candidates = num_candidates[t];
  v.cand_x = cand_x.data() + c;
  v.cand_y = cand_y.data() + c;
  v.cand_z = cand_z.data() + c;
  v.cand_l = cand_l.data() + c;
  v.cand_w = cand_w.data() + c;
  v.cand_h = cand_h.data() + c;
  v.cand_orientation = cand_orientation.data() + c;
  v.cand_support = cand_support.data() + c;
  v.cand_gap = cand_gap.data() + c;
  v.item = item[t];
  return v;
}

// ---------------------------------------------------------------------------------------------
// Config and verification

StatusOr<Setting> SettingFromConfigJson(const std::string& config_json) {
  // Any writer's JSON (the trainer's TrainConfig, or a tool's own): only these fields are read.
  nlohmann::json config = nlohmann::json::parse(config_json, nullptr, /*allow_exceptions=*/false);
  if (config.is_discarded() || !config.is_object())
    return InvalidArgument("config JSON is not a JSON object");
  if (!config.contains("setting") || !config["setting"].is_string())
    return InvalidArgument("config JSON has no string field \"setting\"");
  std::vector<std::string> overrides;
  if (config.contains("overrides")) {
    const nlohmann::json& list = config["overrides"];
    if (!list.is_array())
      return InvalidArgument("config JSON field \"overrides\" is not a list of strings");
    for (const auto& o : list) {
      if (!o.is_string())
        return InvalidArgument("config JSON field \"overrides\" is not a list of strings");
      overrides.push_back(o.get<std::string>());
    }
  }
  std::string name = config["setting"].get<std::string>(), definition;
  if (config.contains("setting_definition") && config["setting_definition"].is_string())
    definition = config["setting_definition"].get<std::string>();
  if (definition.empty() && !RenamedPreset(name).empty()) name = RenamedPreset(name);
  PACKTREE_ASSIGN_OR_RETURN(Setting setting, ResolveSetting(name, overrides));
  if (!definition.empty() && definition != setting.Definition())
    return FailedPrecondition("config JSON: written on '" + definition + "', " + name +
                              " now resolves to '" + setting.Definition() +
                              "' (the preset changed meaning)");
  return setting;
}

namespace {

std::string Show(const Box3& b) {
  char s[96];
  std::snprintf(s, sizeof s, "(x=%d y=%d z=%d l=%d w=%d h=%d)", b.x, b.y, b.z, b.l, b.w, b.h);
  return s;
}

}  // namespace

StatusOr<ReplayVerification> VerifyReplay(const ReplayData& d) {
  PACKTREE_ASSIGN_OR_RETURN(Setting setting, SettingFromConfigJson(d.config_json));
  std::optional<uint64_t> run_seed;
  {
    nlohmann::json config = nlohmann::json::parse(d.config_json, nullptr, false);
    if (config.contains("seed") && config["seed"].is_number_unsigned())
      run_seed = config["seed"].get<uint64_t>();
  }
  if (!(setting.bin == d.bin)) return InvalidArgument("the config's setting has another bin");

  std::map<int64_t, std::vector<int64_t>> by_episode;  // episode id -> transitions, sorted by id
  for (int64_t t = 0; t < d.size(); ++t) by_episode[d.episode_id[t]].push_back(t);
  std::map<int64_t, const EpisodeRecord*> records;
  for (const auto& r : d.episodes) {
    if (!records.emplace(r.episode_id, &r).second)
      return DataLoss("episode " + std::to_string(r.episode_id) + " has two records");
    by_episode[r.episode_id];  // an episode that ended before its first step has no transitions
  }

  ReplayVerification v;
  auto fail = [&](int64_t e, int64_t step, const std::string& what) {
    v.ok = false;
    v.first_mismatch = "episode " + std::to_string(e) +
                       (step >= 0 ? " step " + std::to_string(step) : std::string()) + ": " + what;
    return v;
  };
  Environment env(setting);
  for (auto& [e, ts] : by_episode) {
    std::stable_sort(ts.begin(), ts.end(),
                     [&](int64_t a, int64_t b) { return d.step[a] < d.step[b]; });
    for (size_t k = 0; k < ts.size(); ++k)
      if (d.step[ts[k]] != static_cast<int32_t>(k))
        return fail(
            e, static_cast<int64_t>(k),
            "stored steps are not 0, 1, 2, ... (found step " + std::to_string(d.step[ts[k]]) + ")");
    auto rec = records.find(e);
    const EpisodeRecord* record = rec == records.end() ? nullptr : rec->second;
    if (!record && !run_seed) {
      ++v.skipped_episodes;  // no seed to rebuild the interception with
      continue;
    }
    const uint64_t seed = record ? record->seed : *run_seed;
    if (ts.empty()) {
      if (record->num_packed != 0)
        return fail(e, -1,
                    "record says " + std::to_string(record->num_packed) +
                        " items packed but no transitions are stored");
      ++v.episodes_checked;
      continue;
    }
    ItemSequence items;
    for (int64_t t : ts) items.push_back(d.item[t]);
    Status reset = env.Reset(items, EpisodeSeed(seed, e));
    if (!reset.ok()) return fail(e, 0, "cannot start the episode: " + reset.message());
    for (size_t k = 0; k < ts.size(); ++k) {
      const int64_t t = ts[k];
      const int64_t step = static_cast<int64_t>(k);
      if (env.done()) return fail(e, step, "the environment ended the episode before this step");
      const PackingState& st = env.state();
      if (st.num_boxes() != d.num_boxes[t])
        return fail(e, step,
                    "stored " + std::to_string(d.num_boxes[t]) +
                        " placed boxes, re-simulation has " + std::to_string(st.num_boxes()));
      for (int32_t i = 0; i < st.num_boxes(); ++i) {
        const Box3 got{st.box_x()[i], st.box_y()[i], st.box_z()[i],
                       st.box_l()[i], st.box_w()[i], st.box_h()[i]};
        const Box3 stored = d.box(d.box_begin[t] + i);
        if (!(got == stored))
          return fail(e, step,
                      "placed box " + std::to_string(i) + ": stored " + Show(stored) +
                          ", re-simulated " + Show(got));
      }
      const CandidateSet& c = env.candidates();
      if (c.n != d.num_candidates[t])
        return fail(e, step,
                    "stored " + std::to_string(d.num_candidates[t]) +
                        " candidates, re-simulation has " + std::to_string(c.n));
      for (int32_t i = 0; i < c.n; ++i) {
        const int64_t row = d.cand_begin[t] + i;
        if (!(c.placement(i) == d.candidate(row)) || c.orientation[i] != d.cand_orientation[row])
          return fail(e, step,
                      "candidate " + std::to_string(i) + ": stored " + Show(d.candidate(row)) +
                          ", re-simulated " + Show(c.placement(i)));
        if (c.support[i] != d.cand_support[row] || c.gap[i] != d.cand_gap[row]) {
          char s[160];
          std::snprintf(s, sizeof s,
                        "candidate %d: stored support %.9g gap %.9g, re-simulated support %.9g "
                        "gap %.9g",
                        i, d.cand_support[row], d.cand_gap[row], c.support[i], c.gap[i]);
          return fail(e, step, s);
        }
      }
      const int32_t a = d.action[t];
      if (a < 0 || a >= c.n)
        return fail(e, step,
                    "stored action " + std::to_string(a) + " is not a candidate index (" +
                        std::to_string(c.n) + " candidates)");
      if (!(c.placement(a) == d.placement[t]))
        return fail(e, step,
                    "placement mismatch: expected " + Show(d.placement[t]) + " (stored), action " +
                        std::to_string(a) + " selects " + Show(c.placement(a)));
      StatusOr<StepResult> r = env.Step(a);
      if (!r.ok()) return fail(e, step, "step failed: " + r.status().message());
      if (static_cast<float>(r->reward) != d.reward[t]) {
        char s[128];
        std::snprintf(s, sizeof s, "reward mismatch: stored %.9g, re-simulated %.9g", d.reward[t],
                      static_cast<float>(r->reward));
        return fail(e, step, s);
      }
      // The last stored step of a running episode exhausts the stored items: done is expected
      // from the re-simulation there but was not stored.
      const bool last = k + 1 == ts.size();
      if (record || !last) {
        if (static_cast<bool>(d.done[t]) != r->done)
          return fail(e, step,
                      std::string("done mismatch: stored ") + (d.done[t] ? "1" : "0") +
                          ", re-simulated " + (r->done ? "1" : "0"));
      }
      ++v.transitions_checked;
    }
    if (record) {
      if (env.num_packed() != record->num_packed)
        return fail(e, -1,
                    "record says " + std::to_string(record->num_packed) +
                        " items packed, re-simulation packed " + std::to_string(env.num_packed()));
      if (env.utilization() != record->utilization) {
        char s[160];
        std::snprintf(s, sizeof s, "final utilization mismatch: record %.17g, re-simulated %.17g",
                      record->utilization, env.utilization());
        return fail(e, -1, s);
      }
      ++v.episodes_checked;
    } else {
      ++v.partial_episodes;
    }
  }
  return v;
}

}  // namespace packtree::train
