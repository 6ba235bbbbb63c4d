// The trainer's data-parallel parts (docs/cluster.md): figures summed over the ranks, the
// parameter checksum, and the fault injection the mpi tests use. On one rank every sum is the
// value itself and no collective runs, so a single process trains exactly as before.
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "train/internal/trainer_impl.h"

namespace packtree::train::internal {

void Trainer::Fatal(const Status& status) {
  std::fprintf(stderr, "packtree: rank %d: %s\n", rank_, status.ToString().c_str());
  comm_.Abort(4);
  std::abort();  // Abort does not return
}

void Trainer::SumOverRanks(std::span<double> values, const char* what) {
  if (ranks_ == 1) return;
  if (Status st = comm_.AllReduceSum(values, what); !st.ok()) Fatal(st);
}

void Trainer::SumOverRanks(std::span<int64_t> values, const char* what) {
  if (ranks_ == 1) return;
  if (Status st = comm_.AllReduceSum(values, what); !st.ok()) Fatal(st);
}

Status Trainer::CheckParameters() {
  if (ranks_ == 1) return Status::Ok();
  return comm_.CheckSameParameters(
      std::span<const float>(act_model_->store().data(), act_model_->store().size()),
      progress_.updates);
}

// PACKTREE_FAULT=<kind>:<rank>:<update> (tests only): before update <update> + 1, rank <rank>
// kills itself (kill: SIGKILL), hangs (hang: sleeps for ever) or nudges one parameter (corrupt:
// the next checksum fails).
void Trainer::InjectFault() {
  const char* spec = std::getenv("PACKTREE_FAULT");
  if (spec == nullptr || *spec == '\0') return;
  char kind[16] = {0};
  int rank = -1;
  long long update = -1;
  if (std::sscanf(spec, "%15[a-z]:%d:%lld", kind, &rank, &update) != 3) return;
  if (rank != rank_ || update != progress_.updates) return;
  const std::string k = kind;
  std::fprintf(stderr, "packtree: rank %d: PACKTREE_FAULT=%s\n", rank_, spec);
  std::fflush(stderr);
  if (k == "kill") std::raise(SIGKILL);
  if (k == "hang")
    for (;;) ::pause();
  if (k == "corrupt") act_model_->store().data()[0] += 1.0f;
}

}  // namespace packtree::train::internal
