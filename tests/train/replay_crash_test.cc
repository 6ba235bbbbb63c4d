// Crash safety: a child process writes a replay file and commits (Flush + Sync) over and over;
// the parent kills it with SIGKILL while it is writing the next rows, then reads the file. The
// file must open and hold exactly the rows of a completed commit, at least the last one the child
// reported, with the right content.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include "tests/train/replay_fixture.h"
#include "train/replay_io.h"

namespace packtree::train {
namespace {

using testing::FillWithRandomPolicy;
using testing::RandomRun;
using testing::RandomRunOptions;

RandomRun MakeRun() {
  RandomRunOptions o;
  o.batch = 16;
  o.steps = 40;
  return std::move(FillWithRandomPolicy(o)).value();
}

// Child: append the whole buffer, commit, report the committed count on `fd`; repeat forever.
[[noreturn]] void WriteUntilKilled(const RandomRun& run, const std::string& path, int fd) {
  ReplayWriterOptions wo;
  wo.deflate_level = 1;
  wo.transition_chunk_rows = 1000;  // chunks straddle commits: partial chunks are rewritten
  wo.pool_chunk_rows = 7000;
  auto writer = std::move(ReplayWriter::Open(path, run.config_json, run.setting.bin, wo)).value();
  for (;;) {
    if (!writer->Append(*run.buffer).ok() || !writer->Flush().ok() || !writer->Sync().ok())
      _exit(3);
    const int64_t committed = writer->stats().transitions;
    if (write(fd, &committed, sizeof committed) != sizeof committed) _exit(4);
  }
}

TEST(ReplayCrash, LastCompleteCommitSurvivesSigkill) {
  const RandomRun run = MakeRun();
  const ReplayBuffer& b = *run.buffer;
  const int64_t n = b.size();
  const std::string dir = testing::TempDir("replay_crash");
  int killed_mid_write = 0;
  const int trials = 8;
  for (int trial = 0; trial < trials; ++trial) {
    const std::string path = dir + "/replay" + std::to_string(trial) + ".h5";
    int pipe_fd[2];
    ASSERT_EQ(pipe(pipe_fd), 0);
    const pid_t child = fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      close(pipe_fd[0]);
      WriteUntilKilled(run, path, pipe_fd[1]);
    }
    close(pipe_fd[1]);
    int64_t reported = 0, value = 0;
    const int want = 2 + trial;  // commits before the kill
    for (int k = 0; k < want; ++k) {
      ASSERT_EQ(read(pipe_fd[0], &value, sizeof value), static_cast<ssize_t>(sizeof value));
      reported = value;
    }
    // Kill at spread points of the next Append + commit (one takes about 4 ms here).
    std::this_thread::sleep_for(std::chrono::microseconds(500 * trial));
    kill(child, SIGKILL);
    int wstatus = 0;
    waitpid(child, &wstatus, 0);
    close(pipe_fd[0]);
    ASSERT_TRUE(WIFSIGNALED(wstatus) && WTERMSIG(wstatus) == SIGKILL) << "child exited early";

    StatusOr<ReplayData> d = ReadReplay(path);
    // Rows beyond the commit show that the kill hit the writer between extending the datasets and
    // committing them (or during the commit).
    {
      hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, H5P_DEFAULT);
      hid_t ds = H5Dopen2(f, "/transitions/step", H5P_DEFAULT);
      hid_t sp = H5Dget_space(ds);
      hsize_t rows = 0;
      H5Sget_simple_extent_dims(sp, &rows, nullptr);
      H5Sclose(sp);
      H5Dclose(ds);
      H5Fclose(f);
      if (d.ok() && static_cast<int64_t>(rows) > d->size()) ++killed_mid_write;
    }
    ASSERT_TRUE(d.ok()) << "trial " << trial << ": " << d.status().message();
    EXPECT_GE(d->size(), reported);
    ASSERT_EQ(d->size() % n, 0) << "a commit is all-or-nothing";
    EXPECT_EQ(d->size() / n, d->commits);
    EXPECT_EQ(static_cast<int64_t>(d->box_x.size()), d->commits * b.box_rows());
    EXPECT_EQ(static_cast<int64_t>(d->episodes.size()),
              d->commits * static_cast<int64_t>(b.episodes().size()));
    // Every committed copy is intact, boxes and candidates included.
    for (int64_t t = 0; t < d->size(); ++t) {
      const int64_t u = t % n;
      ASSERT_EQ(d->placement[t], b.placement()[u]) << "trial " << trial << " row " << t;
      ASSERT_EQ(d->action[t], b.action()[u]);
      ASSERT_EQ(d->num_boxes[t], b.num_boxes()[u]);
      const model::StateView v = b.View(u);
      for (int32_t i = 0; i < v.num_boxes; ++i)
        ASSERT_EQ(d->box_z[d->box_begin[t] + i], v.box_z[i]);
      for (int32_t i = 0; i < v.num_candidates; ++i)
        ASSERT_EQ(d->cand_x[d->cand_begin[t] + i], v.cand_x[i]);
    }
  }
  std::printf("killed with uncommitted rows on disk in %d of %d trials\n", killed_mid_write,
              trials);
}

}  // namespace
}  // namespace packtree::train
