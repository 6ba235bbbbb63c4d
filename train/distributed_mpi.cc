// The MPI transport of train/distributed.h: non-blocking collectives waited on with a deadline
// (the watchdog), and an arrival note per collective from every rank to rank 0, so that a time-out
// names the ranks that never reached the collective. The only unit that includes <mpi.h>.
// The C interface only (OpenMPI's and MPICH's headers would pull in the deprecated C++ bindings).
#define OMPI_SKIP_MPICXX 1
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>
#include <sched.h>

#include <chrono>
#include <climits>
#include <cstdio>
#include <cstring>

#include "train/distributed.h"

namespace packtree::train {
namespace {

constexpr int kArrivalTag = 0x5a1;
constexpr int kExchangeTag = 0x5a2;

std::string Seconds(double s) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", s);
  return text;
}

class Mpi final : public Communicator {
 public:
  explicit Mpi(double timeout_s) : timeout_s_(timeout_s) {
    MPI_Comm_dup(MPI_COMM_WORLD, &data_);
    MPI_Comm_dup(MPI_COMM_WORLD, &notes_);
    MPI_Comm_rank(data_, &rank_);
    MPI_Comm_size(data_, &size_);
    arrived_.resize(size_);
    arrival_requests_.resize(size_);
  }
  ~Mpi() override {
    MPI_Comm_free(&notes_);
    MPI_Comm_free(&data_);
    MPI_Finalize();
  }
  int rank() const override { return rank_; }
  int size() const override { return size_; }

  Status AllGatherBytes(const std::string& mine, std::vector<std::string>* all,
                        const char* what) override {
    long long bytes = static_cast<long long>(mine.size());
    std::vector<long long> counts(size_);
    MPI_Request request;
    MPI_Iallgather(&bytes, 1, MPI_LONG_LONG, counts.data(), 1, MPI_LONG_LONG, data_, &request);
    Wait(&request, 1, MPI_STATUSES_IGNORE, what);
    std::vector<int> icounts(size_), displs(size_);
    PACKTREE_RETURN_IF_ERROR(Layout(counts, &icounts, &displs, what));
    std::string buffer(static_cast<size_t>(displs.back()) + icounts.back(), '\0');
    MPI_Iallgatherv(mine.data(), static_cast<int>(mine.size()), MPI_BYTE, buffer.data(),
                    icounts.data(), displs.data(), MPI_BYTE, data_, &request);
    Wait(&request, 1, MPI_STATUSES_IGNORE, what);
    all->resize(size_);
    for (int r = 0; r < size_; ++r) (*all)[r] = buffer.substr(displs[r], icounts[r]);
    return Status::Ok();
  }

  Status AllToAllBytes(const std::vector<std::string>& to, std::vector<std::string>* from,
                       const char* what) override {
    std::vector<long long> send_counts(size_), recv_counts(size_);
    for (int r = 0; r < size_; ++r) send_counts[r] = static_cast<long long>(to[r].size());
    MPI_Request request;
    MPI_Ialltoall(send_counts.data(), 1, MPI_LONG_LONG, recv_counts.data(), 1, MPI_LONG_LONG, data_,
                  &request);
    Wait(&request, 1, MPI_STATUSES_IGNORE, what);
    std::vector<int> sc(size_), sd(size_), rc(size_), rd(size_);
    PACKTREE_RETURN_IF_ERROR(Layout(send_counts, &sc, &sd, what));
    PACKTREE_RETURN_IF_ERROR(Layout(recv_counts, &rc, &rd, what));
    std::string send;
    for (const std::string& part : to) send += part;
    std::string recv(static_cast<size_t>(rd.back()) + rc.back(), '\0');
    MPI_Ialltoallv(send.data(), sc.data(), sd.data(), MPI_BYTE, recv.data(), rc.data(), rd.data(),
                   MPI_BYTE, data_, &request);
    Wait(&request, 1, MPI_STATUSES_IGNORE, what);
    from->resize(size_);
    for (int r = 0; r < size_; ++r) (*from)[r] = recv.substr(rd[r], rc[r]);
    return Status::Ok();
  }

  Status ExchangeBytes(int partner, std::string_view send, std::span<char> recv, int round,
                       const char* what) override {
    if (send.size() > INT_MAX || recv.size() > INT_MAX)
      return CapacityExceeded(std::string(what) + ": more than 2 GiB in one exchange");
    // One byte more than expected is room enough to notice a longer message.
    std::vector<char> landing(recv.size() + 1);
    MPI_Request requests[2];
    MPI_Irecv(landing.data(), static_cast<int>(landing.size()), MPI_BYTE, partner, kExchangeTag,
              data_, &requests[0]);
    MPI_Isend(send.data(), static_cast<int>(send.size()), MPI_BYTE, partner, kExchangeTag, data_,
              &requests[1]);
    MPI_Status statuses[2];
    Wait(requests, 2, statuses, what, /*notes=*/round == 0, partner);
    int got = 0;
    MPI_Get_count(&statuses[0], MPI_BYTE, &got);
    if (got != static_cast<int>(recv.size()))
      return DataLoss(std::string(what) + ": rank " + std::to_string(partner) + " sent " +
                      std::to_string(got) + " bytes in round " + std::to_string(round) +
                      ", expected " + std::to_string(recv.size()));
    if (got) std::memcpy(recv.data(), landing.data(), recv.size());
    return Status::Ok();
  }

  [[noreturn]] void Abort(int code) override {
    std::fflush(stdout);
    std::fflush(stderr);
    MPI_Abort(MPI_COMM_WORLD, code);
    std::_Exit(code);  // MPI_Abort does not return
  }

 private:
  // MPI counts are int: the byte counts and their offsets.
  Status Layout(const std::vector<long long>& counts, std::vector<int>* icounts,
                std::vector<int>* displs, const char* what) const {
    long long at = 0;
    for (int r = 0; r < size_; ++r) {
      if (counts[r] < 0 || at + counts[r] > INT_MAX)
        return CapacityExceeded(std::string(what) + ": more than 2 GiB in one collective");
      (*icounts)[r] = static_cast<int>(counts[r]);
      (*displs)[r] = static_cast<int>(at);
      at += counts[r];
    }
    return Status::Ok();
  }

  // Completes `requests` with the watchdog. With `notes`, the arrival notes of collective #seq_
  // go to rank 0 alongside, and past the deadline rank 0 names the ranks whose note is missing;
  // without (the later rounds of an exchange, partner >= 0), the message names the partner waited
  // for. Every rank that times out aborts the job (exit code 3).
  void Wait(MPI_Request* requests, int count, MPI_Status* statuses, const char* what,
            bool notes = true, int partner = -1) {
    ++seq_;
    MPI_Request note = MPI_REQUEST_NULL;
    if (notes && rank_ == 0) {
      for (int r = 1; r < size_; ++r)
        MPI_Irecv(&arrived_[r], 1, MPI_LONG_LONG, r, kArrivalTag, notes_, &arrival_requests_[r]);
    } else if (notes) {
      note_seq_ = seq_;
      MPI_Isend(&note_seq_, 1, MPI_LONG_LONG, 0, kArrivalTag, notes_, &note);
    }
    const auto start = std::chrono::steady_clock::now();
    int done = 0;
    for (;;) {
      if (!done) MPI_Testall(count, requests, &done, statuses);
      int notes_done = 1;
      if (notes && rank_ == 0)
        MPI_Testall(size_ - 1, arrival_requests_.data() + 1, &notes_done, MPI_STATUSES_IGNORE);
      else if (notes)
        MPI_Test(&note, &notes_done, MPI_STATUS_IGNORE);
      if (done && notes_done) return;
      const double waited =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (waited > timeout_s_) TimedOut(what, waited, notes, partner);
      sched_yield();
    }
  }

  [[noreturn]] void TimedOut(const char* what, double waited, bool notes, int partner) {
    std::string missing;
    if (notes && rank_ == 0) {
      for (int r = 1; r < size_; ++r) {
        int got = 0;
        MPI_Test(&arrival_requests_[r], &got, MPI_STATUS_IGNORE);
        if (!got) missing += (missing.empty() ? "" : ", ") + std::to_string(r);
      }
    }
    std::string message = "packtree: rank " + std::to_string(rank_) + ": the collective '" + what +
                          "' (#" + std::to_string(seq_) + ") did not complete within " +
                          std::to_string(static_cast<int>(waited)) +
                          " s (mpi_timeout_s = " + Seconds(timeout_s_) + "): ";
    if (!notes)
      message += "the exchange with rank " + std::to_string(partner) +
                 " did not finish (that rank, or one it waits for, died or hangs)";
    else if (rank_ != 0)
      message += "a rank died or hangs (rank 0 names it unless it is rank 0 itself)";
    else if (!missing.empty())
      message += "rank(s) " + missing + " never reached it (died or hang)";
    else
      message += "every rank reached it but the transfer did not finish";
    std::fprintf(stderr, "%s; aborting the job\n", message.c_str());
    Abort(3);
  }

  double timeout_s_;
  MPI_Comm data_ = MPI_COMM_NULL, notes_ = MPI_COMM_NULL;
  int rank_ = 0, size_ = 1;
  long long seq_ = 0, note_seq_ = 0;
  std::vector<long long> arrived_;
  std::vector<MPI_Request> arrival_requests_;
};

}  // namespace

namespace internal {

StatusOr<std::unique_ptr<Communicator>> MakeMpiCommunicator(double timeout_s) {
  int initialized = 0;
  MPI_Initialized(&initialized);
  if (initialized)
    return FailedPrecondition("MPI is already initialised: one communicator per process");
  int provided = 0;
  // The trainer calls MPI from one thread at a time (the thread running its task arena).
  if (MPI_Init_thread(nullptr, nullptr, MPI_THREAD_SERIALIZED, &provided) != MPI_SUCCESS)
    return FailedPrecondition("MPI_Init_thread failed");
  if (provided < MPI_THREAD_SERIALIZED) {
    MPI_Finalize();
    return FailedPrecondition("the MPI library does not provide MPI_THREAD_SERIALIZED");
  }
  return std::unique_ptr<Communicator>(std::make_unique<Mpi>(timeout_s));
}

}  // namespace internal
}  // namespace packtree::train
