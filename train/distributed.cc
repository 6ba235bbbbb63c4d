#include "train/distributed.h"

#include <cstdlib>
#include <cstring>

namespace packtree::train {
namespace {

class SingleProcess final : public Communicator {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  Status AllGatherBytes(const std::string& mine, std::vector<std::string>* all,
                        const char*) override {
    all->assign(1, mine);
    return Status::Ok();
  }
  Status AllToAllBytes(const std::vector<std::string>& to, std::vector<std::string>* from,
                       const char*) override {
    *from = to;
    return Status::Ok();
  }
  Status ExchangeBytes(int partner, std::string_view send, std::span<char> recv, int,
                       const char* what) override {
    if (partner != 0 || send.size() != recv.size())
      return DataLoss(std::string(what) + ": the single process exchanged with rank " +
                      std::to_string(partner));
    if (!send.empty()) std::memcpy(recv.data(), send.data(), send.size());
    return Status::Ok();
  }
  [[noreturn]] void Abort(int code) override { std::exit(code); }
};

template <typename T>
std::string ToBytes(const T* data, int64_t n) {
  return std::string(reinterpret_cast<const char*>(data), static_cast<size_t>(n) * sizeof(T));
}

// The all-to-all algorithm (distributed.h): each rank owns the segment [SegmentBegin(n, r),
// SegmentBegin(n, r + 1)) and sums it over the ranks along the aligned pairwise tree.
template <typename T>
Status AllToAllSum(Communicator& comm, std::span<T> data, const char* what) {
  const int n_ranks = comm.size(), me = comm.rank();
  const int64_t n = static_cast<int64_t>(data.size());
  std::vector<std::string> to(n_ranks), from;
  for (int r = 0; r < n_ranks; ++r) {
    const int64_t b = comm.SegmentBegin(n, r), e = comm.SegmentBegin(n, r + 1);
    to[r] = ToBytes(data.data() + b, e - b);
  }
  PACKTREE_RETURN_IF_ERROR(comm.AllToAllBytes(to, &from, what));
  const int64_t b = comm.SegmentBegin(n, me), len = comm.SegmentBegin(n, me + 1) - b;
  std::vector<std::vector<T>> parts(n_ranks);
  for (int r = 0; r < n_ranks; ++r) {
    if (from[r].size() != static_cast<size_t>(len) * sizeof(T))
      return DataLoss(std::string(what) + ": rank " + std::to_string(r) + " sent " +
                      std::to_string(from[r].size()) + " bytes, expected " +
                      std::to_string(len * sizeof(T)));
    parts[r].resize(len);
    if (len) std::memcpy(parts[r].data(), from[r].data(), from[r].size());
  }
  for (int s = 1; s < n_ranks; s *= 2)
    for (int r = 0; r + s < n_ranks; r += 2 * s)
      for (int64_t i = 0; i < len; ++i) parts[r][i] += parts[r + s][i];
  std::vector<std::string> sums;
  PACKTREE_RETURN_IF_ERROR(comm.AllGatherBytes(ToBytes(parts[0].data(), len), &sums, what));
  for (int r = 0; r < n_ranks; ++r) {
    const int64_t rb = comm.SegmentBegin(n, r), re = comm.SegmentBegin(n, r + 1);
    if (sums[r].size() != static_cast<size_t>(re - rb) * sizeof(T))
      return DataLoss(std::string(what) + ": rank " + std::to_string(r) + " returned " +
                      std::to_string(sums[r].size()) + " bytes, expected " +
                      std::to_string((re - rb) * sizeof(T)));
    if (re > rb) std::memcpy(data.data() + rb, sums[r].data(), sums[r].size());
  }
  return Status::Ok();
}

// The halving algorithm (distributed.h), for a power-of-two number of ranks. Round k pairs rank r
// with r ^ 2^k; the range splits at its middle, the lower rank of the pair keeps the lower half.
template <typename T>
Status HalvingSum(Communicator& comm, std::span<T> data, const char* what) {
  const int n_ranks = comm.size(), me = comm.rank();
  struct Split {
    int64_t lo, mid, hi;
    bool lower;
  };
  std::vector<Split> splits;
  std::vector<T> incoming;
  int64_t lo = 0, hi = static_cast<int64_t>(data.size());
  int round = 0;
  auto bytes = [&](int64_t b, int64_t e) {
    return std::string_view(reinterpret_cast<const char*>(data.data() + b),
                            static_cast<size_t>(e - b) * sizeof(T));
  };
  for (int d = 1; d < n_ranks; d *= 2, ++round) {
    const Split s{lo, lo + (hi - lo) / 2, hi, (me & d) == 0};
    const int64_t keep_b = s.lower ? s.lo : s.mid, keep_e = s.lower ? s.mid : s.hi;
    incoming.resize(static_cast<size_t>(keep_e - keep_b));
    PACKTREE_RETURN_IF_ERROR(comm.ExchangeBytes(
        me ^ d, s.lower ? bytes(s.mid, s.hi) : bytes(s.lo, s.mid),
        std::span<char>(reinterpret_cast<char*>(incoming.data()), incoming.size() * sizeof(T)),
        round, what));
    // The tree adds the higher group's partial sum to the lower group's.
    for (int64_t i = keep_b; i < keep_e; ++i)
      data[i] = s.lower ? data[i] + incoming[i - keep_b] : incoming[i - keep_b] + data[i];
    splits.push_back(s);
    lo = keep_b;
    hi = keep_e;
  }
  for (int d = n_ranks / 2; d >= 1; d /= 2, ++round) {
    const Split s = splits.back();
    splits.pop_back();
    const int64_t other_b = s.lower ? s.mid : s.lo, other_e = s.lower ? s.hi : s.mid;
    PACKTREE_RETURN_IF_ERROR(
        comm.ExchangeBytes(me ^ d, bytes(lo, hi),
                           std::span<char>(reinterpret_cast<char*>(data.data() + other_b),
                                           static_cast<size_t>(other_e - other_b) * sizeof(T)),
                           round, what));
    lo = s.lo;
    hi = s.hi;
  }
  return Status::Ok();
}

template <typename T>
Status FixedOrderSum(Communicator& comm, std::span<T> data, const char* what) {
  const int n_ranks = comm.size();
  if (n_ranks == 1) return Status::Ok();
  switch (comm.EffectiveReduction()) {
    case Communicator::Reduction::kAuto:  // resolved by EffectiveReduction: never here
    case Communicator::Reduction::kAllToAll:
      return AllToAllSum(comm, data, what);
    case Communicator::Reduction::kHalving:
      if ((n_ranks & (n_ranks - 1)) != 0)
        return InvalidArgument(std::string(what) +
                               ": the halving reduction needs a power-of-two "
                               "number of ranks, the job has " +
                               std::to_string(n_ranks) + " (PACKTREE_REDUCTION=auto or alltoall)");
      return HalvingSum(comm, data, what);
  }
  return AllToAllSum(comm, data, what);
}

}  // namespace

Status Communicator::AllReduceSum(std::span<float> data, const char* what) {
  return FixedOrderSum(*this, data, what);
}
Status Communicator::AllReduceSum(std::span<double> data, const char* what) {
  return FixedOrderSum(*this, data, what);
}
Status Communicator::AllReduceSum(std::span<int64_t> data, const char* what) {
  return FixedOrderSum(*this, data, what);
}

Status Communicator::Broadcast(std::string* data, int root, const char* what) {
  std::vector<std::string> all;
  PACKTREE_RETURN_IF_ERROR(AllGatherBytes(rank() == root ? *data : std::string(), &all, what));
  *data = std::move(all[root]);
  return Status::Ok();
}

Status Communicator::Barrier(const char* what) {
  std::vector<std::string> all;
  return AllGatherBytes(std::string(), &all, what);
}

Status Communicator::CheckSameParameters(std::span<const float> params, int64_t update) {
  const uint64_t h = HashBytes(params.data(), params.size_bytes());
  std::vector<std::string> all;
  PACKTREE_RETURN_IF_ERROR(AllGatherBytes(ToBytes(&h, 1), &all, "parameter checksum"));
  std::string differ;
  for (int r = 1; r < size(); ++r)
    if (all[r] != all[0]) differ += (differ.empty() ? "" : ", ") + std::to_string(r);
  if (differ.empty()) return Status::Ok();
  return FailedPrecondition("parameter checksum after update " + std::to_string(update) +
                            ": rank(s) " + differ + " hold parameters that differ from rank 0's");
}

uint64_t HashBytes(const void* data, size_t bytes) {
  const auto* p = static_cast<const unsigned char*>(data);
  uint64_t h = 1469598103934665603ull;
  for (size_t i = 0; i < bytes; ++i) h = (h ^ p[i]) * 1099511628211ull;
  return h;
}

std::unique_ptr<Communicator> MakeSingleProcessCommunicator() {
  return std::make_unique<SingleProcess>();
}

int LaunchedRanks() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "SLURM_STEP_NUM_TASKS"})
    if (const char* v = std::getenv(name); v != nullptr && *v != '\0') return std::atoi(v);
  return 0;
}

#ifdef PACKTREE_HAVE_MPI
bool MpiAvailable() { return true; }
#else
bool MpiAvailable() { return false; }
namespace internal {
StatusOr<std::unique_ptr<Communicator>> MakeMpiCommunicator(double) {
  return std::unique_ptr<Communicator>();
}
}  // namespace internal
#endif

const char* ReductionName(Communicator::Reduction r) {
  switch (r) {
    case Communicator::Reduction::kAuto:
      return "auto";
    case Communicator::Reduction::kHalving:
      return "halving";
    case Communicator::Reduction::kAllToAll:
      return "alltoall";
  }
  return "?";
}

StatusOr<Communicator::Reduction> ReductionFromEnvironment() {
  const char* v = std::getenv("PACKTREE_REDUCTION");
  if (v == nullptr || *v == '\0') return Communicator::Reduction::kAuto;
  for (auto r : {Communicator::Reduction::kAuto, Communicator::Reduction::kHalving,
                 Communicator::Reduction::kAllToAll})
    if (std::string(v) == ReductionName(r)) return r;
  return InvalidArgument("PACKTREE_REDUCTION=" + std::string(v) +
                         ": expected auto, halving or alltoall");
}

StatusOr<std::unique_ptr<Communicator>> MakeCommunicator(double timeout_s) {
  StatusOr<Communicator::Reduction> reduction = ReductionFromEnvironment();
  if (!reduction.ok()) return reduction.status();
  // One launched rank is the single process (bit for bit the same run): no MPI_Init, so a
  // one-task srun step, or an interactive `srun --pty` shell, runs packtree like a plain shell.
  const int launched = LaunchedRanks();
  if (launched <= 1) return MakeSingleProcessCommunicator();
  if (!MpiAvailable())
    return FailedPrecondition(
        "the launcher started " + std::to_string(launched) +
        " ranks, but this packtree was built without MPI: rebuild with cmake -DPACKTREE_MPI=ON "
        "(needs an MPI library, e.g. Debian's libopenmpi-dev; docs/cluster.md)");
  // srun without a PMI plugin (Slurm's default MpiDefault=none) starts the tasks with nothing an
  // MPI library can join by; OpenMPI would fail inside MPI_Init with a message about its build.
  const auto set = [](const char* name) {
    const char* v = std::getenv(name);
    return v != nullptr && *v != '\0';
  };
  if (!set("OMPI_COMM_WORLD_SIZE") && !set("PMIX_RANK") && !set("PMI_RANK") && !set("PMI_SIZE"))
    return FailedPrecondition(
        "srun started " + std::to_string(launched) +
        " tasks without a PMI interface (no PMIX_RANK or PMI_RANK in the environment): run "
        "`srun --mpi=pmix ...` (Debian's OpenMPI joins through PMIx only), or mpirun inside the "
        "allocation (docs/cluster.md)");
  StatusOr<std::unique_ptr<Communicator>> comm = internal::MakeMpiCommunicator(timeout_s);
  if (comm.ok() && *comm) (*comm)->set_reduction(*reduction);
  return comm;
}

}  // namespace packtree::train
