// Communicator: the trainer's only view of the other ranks of a data-parallel run
// (docs/cluster.md). Two transports implement it: the single process (rank 0 of 1, every
// collective a copy) and MPI (train/distributed_mpi.cc, the only unit that includes <mpi.h>, built
// with -DPACKTREE_MPI=AUTO|ON when MPI is found).
//
// The transports move bytes only (AllGatherBytes, AllToAllBytes, ExchangeBytes); every arithmetic
// combination lives here, in a fixed order, so the results do not depend on the MPI library's
// algorithms. AllReduceSum adds the ranks' values along the aligned pairwise tree over the rank
// ids (at stride s = 1, 2, 4, ... rank r, a multiple of 2s, adds rank r + s: the rule of the
// trainer's gradient chunks, train/trainer_update.cc), whichever of two algorithms moves them:
//  - halving (N a power of two, the default there): recursive halving, then doubling. In round k
//    (distance d = 2^k) rank r and rank r ^ d split their current range in two, each keeps one
//    half and adds the partner's partial sum of it, lower group first: after round k every rank
//    holds its range's sum over its aligned group of 2d ranks, which is the tree's node at stride
//    d. The doubling rounds gather the ranges back. 2 log2 N messages per rank, each rank sending
//    2 (N-1)/N of the buffer.
//  - all-to-all (any N): element i's owner rank (the segment of i, see SegmentBegin) receives
//    every rank's value of i, sums them along the tree, and the sums are gathered back. The bytes
//    of a ring all-reduce, but 2 (N-1) messages per rank plus the count exchanges.
// Both give every rank the same bits, the same N gives the same bits on every run (and under both
// algorithms), and N = 1 returns its input unchanged.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace packtree::train {

class Communicator {
 public:
  virtual ~Communicator() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;

  // Every rank's `mine` (any length, may differ between ranks), in rank order, into all[r].
  // `what` names the collective in a time-out message.
  virtual Status AllGatherBytes(const std::string& mine, std::vector<std::string>* all,
                                const char* what) = 0;
  // to[r] goes to rank r; from[r] receives what rank r sent to this rank.
  virtual Status AllToAllBytes(const std::vector<std::string>& to, std::vector<std::string>* from,
                               const char* what) = 0;
  // One round of a pairwise exchange: `send` to rank `partner`, and exactly recv.size() bytes
  // from it into `recv` (DataLoss when it sent another count). Every rank of the job calls the
  // same rounds in the same order; `round` 0 opens a collective (the MPI transport's arrival notes
  // go with it, so a time-out names the ranks that never reached it).
  virtual Status ExchangeBytes(int partner, std::string_view send, std::span<char> recv, int round,
                               const char* what) = 0;
  // Ends every rank of the job now with `code` (MPI_Abort); the single process exits.
  [[noreturn]] virtual void Abort(int code) = 0;

  // Which algorithm AllReduceSum uses (above); kAuto: halving when size() is a power of two, else
  // all-to-all. The bits are the same either way.
  enum class Reduction { kAuto, kHalving, kAllToAll };
  void set_reduction(Reduction r) { reduction_ = r; }
  Reduction reduction() const { return reduction_; }
  // The algorithm AllReduceSum runs on size() ranks: kAuto resolved (kHalving refused on a size
  // that is not a power of two is kept, and AllReduceSum says so).
  Reduction EffectiveReduction() const {
    if (reduction_ != Reduction::kAuto) return reduction_;
    return (size() & (size() - 1)) == 0 ? Reduction::kHalving : Reduction::kAllToAll;
  }

  // Element-wise sum over the ranks in the fixed order above; every rank gets the same bits.
  // InvalidArgument when kHalving is asked for on a size() that is not a power of two.
  Status AllReduceSum(std::span<float> data, const char* what);
  Status AllReduceSum(std::span<double> data, const char* what);
  Status AllReduceSum(std::span<int64_t> data, const char* what);
  // Rank `root`'s bytes into every rank's `data` (resized).
  Status Broadcast(std::string* data, int root, const char* what);
  Status Barrier(const char* what);
  // FailedPrecondition naming the ranks whose parameters differ from rank 0's (by a 64-bit hash
  // of the bytes) and the update, on every rank alike.
  Status CheckSameParameters(std::span<const float> params, int64_t update);

  // The first element of rank r's segment of an n-element buffer (r = size(): n).
  int64_t SegmentBegin(int64_t n, int r) const { return n * r / size(); }

 private:
  Reduction reduction_ = Reduction::kAuto;
};

// The algorithm named by the environment variable PACKTREE_REDUCTION (auto, halving, alltoall;
// unset or empty: auto), or InvalidArgument naming the variable and its value.
StatusOr<Communicator::Reduction> ReductionFromEnvironment();
const char* ReductionName(Communicator::Reduction r);

// The single process: rank 0 of 1.
std::unique_ptr<Communicator> MakeSingleProcessCommunicator();

// The job's communicator: MPI when a launcher started more than one rank (mpirun, srun:
// LaunchedRanks() > 1), else the single process (one launched rank is the same run, without
// MPI_Init). With MPI, a collective that does not complete within timeout_s seconds (a rank died
// or hangs) prints which ranks had not reached it and aborts the job. Initialises MPI on first
// use; FailedPrecondition when the launcher asks for more than one rank on a build without MPI,
// or when srun started the tasks without a PMI interface (no --mpi=pmix). The reduction algorithm
// is the one PACKTREE_REDUCTION names (ReductionFromEnvironment).
StatusOr<std::unique_ptr<Communicator>> MakeCommunicator(double timeout_s);

// True when this build has the MPI transport (-DPACKTREE_MPI).
bool MpiAvailable();
// The rank count a launcher put in the environment (OMPI_COMM_WORLD_SIZE from mpirun, PMI_SIZE,
// then SLURM_STEP_NUM_TASKS from srun: set inside a job step only, not in the sbatch script), 0
// when there is none.
int LaunchedRanks();

// 64-bit FNV-1a of the bytes (the parameter checksum).
uint64_t HashBytes(const void* data, size_t bytes);

namespace internal {
// The MPI transport (train/distributed_mpi.cc); null in a build without MPI.
StatusOr<std::unique_ptr<Communicator>> MakeMpiCommunicator(double timeout_s);
}  // namespace internal

}  // namespace packtree::train
