// ReplayWriter: appends committed row blocks to a replay file on its own writer thread (SWMR).
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <mutex>
#include <optional>
#include <thread>

#include "train/internal/replay_schema.h"
#include "train/replay_io.h"

namespace packtree::train {

using namespace internal;  // NOLINT: the file layout's names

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
  constexpr int kCandColumns[] = {kCandX, kCandY,           kCandZ,      kCandL,       kCandW,
                                  kCandH, kCandOrientation, kCandSource, kCandSupport, kCandGap};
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
    AppendBytes(k.bytes[kCandSource], v.cand_source, r);  // StateBlock views always have it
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

}  // namespace packtree::train
