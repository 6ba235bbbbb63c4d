// Communicator (train/distributed.h) without MPI: the single process, and the fixed-order sum over
// N in-process "ranks" (threads exchanging bytes through shared mailboxes) against its reference
// twin, the serial pairwise tree over the ranks' buffers, under both reduction algorithms.
#include <gtest/gtest.h>

#include <barrier>
#include <bit>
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
  Status ExchangeBytes(int partner, std::string_view send, std::span<char> recv, int,
                       const char*) override {
    ++exchanges;
    m_.boxes[rank_][partner] = std::string(send);
    m_.sync.arrive_and_wait();
    const std::string& got = m_.boxes[partner][rank_];
    Status status = got.size() == recv.size() ? Status::Ok() : DataLoss("wrong size");
    if (status.ok() && !got.empty()) std::memcpy(recv.data(), got.data(), got.size());
    m_.sync.arrive_and_wait();
    return status;
  }
  [[noreturn]] void Abort(int code) override { std::abort(); }
  int exchanges = 0;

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

using Reduction = Communicator::Reduction;

// body(comm) on `ranks` threads, each its own rank of one job.
template <typename Body>
void OnThreads(int ranks, Body body) {
  Mailboxes m(ranks);
  std::vector<std::thread> threads;
  for (int r = 0; r < ranks; ++r)
    threads.emplace_back([&, r] {
      ThreadRank comm(m, r);
      body(comm);
    });
  for (auto& t : threads) t.join();
}

// The ranks' results of AllReduceSum on RankValues; `exchanges` gets rank 0's ExchangeBytes calls.
std::vector<std::vector<float>> ReduceOnThreads(int ranks, int64_t n, Reduction how,
                                                int* exchanges = nullptr) {
  std::vector<std::vector<float>> out(ranks);
  OnThreads(ranks, [&](ThreadRank& comm) {
    const int r = comm.rank();
    comm.set_reduction(how);
    out[r] = RankValues(r, n);
    EXPECT_TRUE(comm.AllReduceSum(std::span<float>(out[r]), "test").ok());
    if (r == 0 && exchanges != nullptr) *exchanges = comm.exchanges;
  });
  return out;
}

TEST(Communicator, FixedOrderSumIsThePairwiseTreeOnEveryRank) {
  for (int ranks : {2, 3, 4, 5, 8, 16}) {
    const bool power_of_two = (ranks & (ranks - 1)) == 0;
    for (Reduction how : {Reduction::kAuto, Reduction::kHalving, Reduction::kAllToAll}) {
      if (how == Reduction::kHalving && !power_of_two) continue;
      for (int64_t n : {int64_t{1}, int64_t{7}, int64_t{1000}}) {
        const std::vector<float> want = TreeSum(ranks, n);
        int exchanges = -1;
        const auto got = ReduceOnThreads(ranks, n, how, &exchanges);
        for (int r = 0; r < ranks; ++r)
          EXPECT_EQ(std::memcmp(got[r].data(), want.data(), n * sizeof(float)), 0)
              << ranks << " ranks, n " << n << ", rank " << r << ", " << ReductionName(how);
        // Halving (the default on a power of two) is 2 log2 N pairwise rounds; all-to-all none.
        const bool halving =
            how == Reduction::kHalving || (how == Reduction::kAuto && power_of_two);
        EXPECT_EQ(exchanges, halving ? 2 * std::countr_zero(static_cast<unsigned>(ranks)) : 0)
            << ranks << " ranks, " << ReductionName(how);
      }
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

// Doubles and integers take the same paths.
TEST(Communicator, HalvingSumsDoublesAndIntegersLikeAllToAll) {
  for (int ranks : {2, 4}) {
    std::vector<std::vector<double>> d(ranks), d2(ranks);
    std::vector<std::vector<int64_t>> k(ranks);
    OnThreads(ranks, [&](ThreadRank& comm) {
      const int r = comm.rank();
      for (int i = 0; i < 9; ++i) {
        d[r].push_back(std::pow(10.0, (i * 7 + r * 3) % 17 - 8) * (r % 2 ? -1 : 1));
        k[r].push_back(int64_t{1} << (i + r));
      }
      d2[r] = d[r];
      comm.set_reduction(Reduction::kHalving);
      EXPECT_TRUE(comm.AllReduceSum(std::span<double>(d[r]), "test").ok());
      EXPECT_TRUE(comm.AllReduceSum(std::span<int64_t>(k[r]), "test").ok());
      comm.set_reduction(Reduction::kAllToAll);
      EXPECT_TRUE(comm.AllReduceSum(std::span<double>(d2[r]), "test").ok());
    });
    for (int r = 0; r < ranks; ++r) {
      EXPECT_EQ(std::memcmp(d[r].data(), d2[r].data(), 9 * sizeof(double)), 0) << r;
      for (int i = 0; i < 9; ++i) {
        int64_t want = 0;
        for (int q = 0; q < ranks; ++q) want += int64_t{1} << (i + q);
        EXPECT_EQ(k[r][i], want);
      }
    }
  }
}

// Ranks that disagree on the buffer's length (a caller's bug) get an error, not a sum.
TEST(Communicator, LengthsThatDifferBetweenRanksAreDataLoss) {
  for (Reduction how : {Reduction::kHalving, Reduction::kAllToAll}) {
    std::vector<Status> status(2);
    OnThreads(2, [&](ThreadRank& comm) {
      comm.set_reduction(how);
      std::vector<float> v(comm.rank() == 0 ? 10 : 12, 1.0f);
      status[comm.rank()] = comm.AllReduceSum(std::span<float>(v), "gradient");
    });
    for (const Status& s : status) EXPECT_EQ(s.code(), StatusCode::kDataLoss) << s.ToString();
  }
}

TEST(Communicator, HalvingOnThreeRanksIsRefused) {
  std::vector<Status> status(3);
  OnThreads(3, [&](ThreadRank& comm) {
    comm.set_reduction(Reduction::kHalving);
    std::vector<float> v(4, 1.0f);
    status[comm.rank()] = comm.AllReduceSum(std::span<float>(v), "gradient");
  });
  for (const Status& s : status)
    EXPECT_NE(s.message().find("gradient: the halving reduction needs a power-of-two number of "
                               "ranks, the job has 3"),
              std::string::npos)
        << s.message();
}

TEST(Communicator, ReductionFromTheEnvironment) {
  ::unsetenv("PACKTREE_REDUCTION");
  EXPECT_EQ(*ReductionFromEnvironment(), Reduction::kAuto);
  ::setenv("PACKTREE_REDUCTION", "alltoall", 1);
  EXPECT_EQ(*ReductionFromEnvironment(), Reduction::kAllToAll);
  ::setenv("PACKTREE_REDUCTION", "halving", 1);
  EXPECT_EQ(*ReductionFromEnvironment(), Reduction::kHalving);
  ::setenv("PACKTREE_REDUCTION", "ring", 1);
  const auto bad = ReductionFromEnvironment();
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("PACKTREE_REDUCTION=ring: expected auto, halving or "
                                        "alltoall"),
            std::string::npos);
  EXPECT_FALSE(MakeCommunicator(1.0).ok());
  ::unsetenv("PACKTREE_REDUCTION");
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
  std::vector<Status> status(3);
  OnThreads(3, [&](ThreadRank& comm) {
    std::vector<float> p(10, 1.0f);
    if (comm.rank() == 2) p[9] = std::nextafter(1.0f, 2.0f);
    status[comm.rank()] = comm.CheckSameParameters(p, 7);
  });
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

// srun tasks without --mpi=pmix: a message saying so, before MPI_Init could fail in the library.
// One launched task: the single process.
TEST(Communicator, SrunWithoutPmiIsRefusedAndOneTaskIsTheSingleProcess) {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMI_RANK", "PMIX_RANK"})
    ::unsetenv(name);
  ::setenv("SLURM_STEP_NUM_TASKS", "2", 1);
  const auto refused = MakeCommunicator(1.0);
  ASSERT_FALSE(refused.ok());
  const std::string want =
      MpiAvailable() ? "srun started 2 tasks without a PMI interface" : "built without MPI";
  EXPECT_NE(refused.status().message().find(want), std::string::npos) << refused.status().message();
  if (MpiAvailable()) {
    EXPECT_NE(refused.status().message().find("srun --mpi=pmix"), std::string::npos);
  }
  ::setenv("SLURM_STEP_NUM_TASKS", "1", 1);
  const auto one = MakeCommunicator(1.0);
  ASSERT_TRUE(one.ok()) << one.status().ToString();
  EXPECT_EQ((*one)->size(), 1);
  ::unsetenv("SLURM_STEP_NUM_TASKS");
}

}  // namespace
}  // namespace packtree::train
