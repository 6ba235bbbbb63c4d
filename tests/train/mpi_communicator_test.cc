// Communicator (train/distributed.h) without MPI: the single process, and the fixed-order sum over
// N in-process "ranks" (threads exchanging bytes through shared mailboxes) against its reference
// twin, the serial pairwise tree over the ranks' buffers.
#include <gtest/gtest.h>

#include <barrier>
#include <cmath>
#include <cstring>
#include <thread>
#include <vector>

#include "core/random.h"
#include "train/distributed.h"

namespace packtree::train {
namespace {

struct Mailboxes {
  explicit Mailboxes(int n) : ranks(n), sync(n), boxes(n, std::vector<std::string>(n)) {}
  int ranks;
  std::barrier<> sync;
  std::vector<std::vector<std::string>> boxes;  // boxes[from][to]
};

class ThreadRank final : public Communicator {
 public:
  ThreadRank(Mailboxes& m, int rank) : m_(m), rank_(rank) {}
  int rank() const override { return rank_; }
  int size() const override { return m_.ranks; }
  Status AllGatherBytes(const std::string& mine, std::vector<std::string>* all,
                        const char*) override {
    std::vector<std::string> to(m_.ranks, mine);
    return AllToAllBytes(to, all, "");
  }
  Status AllToAllBytes(const std::vector<std::string>& to, std::vector<std::string>* from,
                       const char*) override {
    for (int r = 0; r < m_.ranks; ++r) m_.boxes[rank_][r] = to[r];
    m_.sync.arrive_and_wait();
    from->resize(m_.ranks);
    for (int r = 0; r < m_.ranks; ++r) (*from)[r] = m_.boxes[r][rank_];
    m_.sync.arrive_and_wait();
    return Status::Ok();
  }
  [[noreturn]] void Abort(int code) override { std::abort(); }

 private:
  Mailboxes& m_;
  int rank_;
};

// Rank r's buffer: values of very different magnitudes, so that the order of the additions shows.
std::vector<float> RankValues(int r, int64_t n) {
  Rng rng(42, static_cast<uint64_t>(r));
  std::vector<float> v(n);
  for (float& x : v) x = static_cast<float>(rng.Normal() * std::pow(10.0, rng.Below(8)));
  return v;
}

// The reference twin: at stride s = 1, 2, 4, ... rank r (a multiple of 2s) adds rank r + s.
std::vector<float> TreeSum(int ranks, int64_t n) {
  std::vector<std::vector<float>> v;
  for (int r = 0; r < ranks; ++r) v.push_back(RankValues(r, n));
  for (int s = 1; s < ranks; s *= 2)
    for (int r = 0; r + s < ranks; r += 2 * s)
      for (int64_t i = 0; i < n; ++i) v[r][i] += v[r + s][i];
  return v[0];
}

// The ranks' results of AllReduceSum on RankValues.
std::vector<std::vector<float>> ReduceOnThreads(int ranks, int64_t n) {
  Mailboxes m(ranks);
  std::vector<std::vector<float>> out(ranks);
  std::vector<std::thread> threads;
  for (int r = 0; r < ranks; ++r)
    threads.emplace_back([&, r] {
      ThreadRank comm(m, r);
      out[r] = RankValues(r, n);
      EXPECT_TRUE(comm.AllReduceSum(std::span<float>(out[r]), "test").ok());
    });
  for (auto& t : threads) t.join();
  return out;
}

TEST(Communicator, FixedOrderSumIsThePairwiseTreeOnEveryRank) {
  for (int ranks : {2, 3, 4, 5, 8}) {
    for (int64_t n : {int64_t{1}, int64_t{7}, int64_t{1000}}) {
      const std::vector<float> want = TreeSum(ranks, n);
      const auto got = ReduceOnThreads(ranks, n);
      for (int r = 0; r < ranks; ++r)
        EXPECT_EQ(std::memcmp(got[r].data(), want.data(), n * sizeof(float)), 0)
            << ranks << " ranks, n " << n << ", rank " << r;
    }
  }
  // The order matters for these values: a left-to-right sum differs somewhere.
  std::vector<float> serial = RankValues(0, 1000);
  for (int r = 1; r < 5; ++r) {
    const std::vector<float> v = RankValues(r, 1000);
    for (int i = 0; i < 1000; ++i) serial[i] += v[i];
  }
  EXPECT_NE(serial, TreeSum(5, 1000));
}

TEST(Communicator, SingleProcessReturnsItsInput) {
  auto comm = MakeSingleProcessCommunicator();
  EXPECT_EQ(comm->rank(), 0);
  EXPECT_EQ(comm->size(), 1);
  std::vector<float> v = RankValues(0, 100);
  const std::vector<float> before = v;
  ASSERT_TRUE(comm->AllReduceSum(std::span<float>(v), "test").ok());
  EXPECT_EQ(v, before);
  std::string data = "abc";
  ASSERT_TRUE(comm->Broadcast(&data, 0, "test").ok());
  EXPECT_EQ(data, "abc");
  EXPECT_TRUE(comm->CheckSameParameters(v, 3).ok());
}

TEST(Communicator, ChecksumNamesTheRanksThatDiffer) {
  Mailboxes m(3);
  std::vector<Status> status(3);
  std::vector<std::thread> threads;
  for (int r = 0; r < 3; ++r)
    threads.emplace_back([&, r] {
      ThreadRank comm(m, r);
      std::vector<float> p(10, 1.0f);
      if (r == 2) p[9] = std::nextafter(1.0f, 2.0f);
      status[r] = comm.CheckSameParameters(p, 7);
    });
  for (auto& t : threads) t.join();
  for (int r = 0; r < 3; ++r) {
    EXPECT_FALSE(status[r].ok());
    EXPECT_NE(status[r].message().find("after update 7: rank(s) 2 hold"), std::string::npos)
        << status[r].message();
  }
}

TEST(Communicator, LaunchedRanksReadsTheLauncher) {
  ::unsetenv("OMPI_COMM_WORLD_SIZE");
  ::unsetenv("PMI_SIZE");
  ::unsetenv("SLURM_STEP_NUM_TASKS");
  EXPECT_EQ(LaunchedRanks(), 0);
  ::setenv("SLURM_STEP_NUM_TASKS", "4", 1);
  EXPECT_EQ(LaunchedRanks(), 4);
  ::setenv("OMPI_COMM_WORLD_SIZE", "2", 1);
  EXPECT_EQ(LaunchedRanks(), 2);
  ::unsetenv("OMPI_COMM_WORLD_SIZE");
  ::unsetenv("SLURM_STEP_NUM_TASKS");
}

}  // namespace
}  // namespace packtree::train
