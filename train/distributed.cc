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
  [[noreturn]] void Abort(int code) override { std::exit(code); }
};

template <typename T>
std::string ToBytes(const T* data, int64_t n) {
  return std::string(reinterpret_cast<const char*>(data), static_cast<size_t>(n) * sizeof(T));
}

// The fixed-order sum (distributed.h): each rank owns the segment [SegmentBegin(n, r),
// SegmentBegin(n, r + 1)) and sums it over the ranks along the aligned pairwise tree.
template <typename T>
Status FixedOrderSum(Communicator& comm, std::span<T> data, const char* what) {
  const int n_ranks = comm.size(), me = comm.rank();
  if (n_ranks == 1) return Status::Ok();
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

StatusOr<std::unique_ptr<Communicator>> MakeCommunicator(double timeout_s) {
  const int launched = LaunchedRanks();
  if (launched > 0 && MpiAvailable()) return internal::MakeMpiCommunicator(timeout_s);
  if (launched > 1)
    return FailedPrecondition(
        "the launcher started " + std::to_string(launched) +
        " ranks, but this packtree was built without MPI: rebuild with cmake -DPACKTREE_MPI=ON "
        "(needs an MPI library, e.g. Debian's libopenmpi-dev; docs/cluster.md)");
  return MakeSingleProcessCommunicator();
}

}  // namespace packtree::train
