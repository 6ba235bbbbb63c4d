// `packtree bench allreduce`: the time of one gradient reduction (Communicator::AllReduceSum,
// train/distributed.h) under mpirun / srun, for each reduction algorithm the job's rank count
// allows, at the gradient's size and at a small sum's. The two sizes give the network's terms of
// docs/cluster.md's cost model: the small sum is the latency term, the difference the bandwidth.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tools/cli_common.h"
#include "tools/commands.h"
#include "train/distributed.h"

namespace packtree::cli {
namespace {

struct BenchAllReduceOptions {
  int64_t floats = 51521;  // models/pct-s1.json's parameter count
  int64_t small = 16;
  int reps = 200;
  bool json = false;
};

int RunBenchAllReduce(const BenchAllReduceOptions& o) {
  if (o.floats <= 0 || o.small <= 0 || o.reps <= 0)
    return Fail(InvalidArgument("--floats, --small and --reps must be positive"));
  StatusOr<std::unique_ptr<train::Communicator>> made = train::MakeCommunicator(60.0);
  if (!made.ok()) return Fail(made.status());
  train::Communicator& comm = **made;
  const int ranks = comm.size();
  using Reduction = train::Communicator::Reduction;
  std::vector<Reduction> algorithms = {Reduction::kAllToAll};
  if ((ranks & (ranks - 1)) == 0) algorithms.insert(algorithms.begin(), Reduction::kHalving);
  nlohmann::json rows = nlohmann::json::array();
  if (ranks == 1) {
    std::printf("1 rank: a reduction is a no-op; run under mpirun -np N or srun\n");
    return 0;
  }
  if (comm.rank() == 0 && !o.json) {
    std::printf("%-9s %5s %10s %10s %10s %10s\n", "algorithm", "ranks", "floats", "median_us",
                "p90_us", "busbw_GB/s");
  }
  for (Reduction how : algorithms) {
    comm.set_reduction(how);
    for (int64_t n : {o.small, o.floats}) {
      std::vector<float> data(static_cast<size_t>(n), 1.0f);
      std::vector<double> us;
      for (int k = 0; k < o.reps + 5; ++k) {  // 5 warm-up reductions
        if (Status st = comm.Barrier("bench barrier"); !st.ok()) return Fail(st);
        const auto t0 = std::chrono::steady_clock::now();
        if (Status st = comm.AllReduceSum(std::span<float>(data), "bench"); !st.ok())
          return Fail(st);
        const double dt =
            std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0)
                .count();
        if (k >= 5) us.push_back(dt);
      }
      // The slowest rank's time of each reduction.
      std::vector<std::string> all;
      const std::string mine(reinterpret_cast<const char*>(us.data()), us.size() * sizeof(double));
      if (Status st = comm.AllGatherBytes(mine, &all, "bench times"); !st.ok()) return Fail(st);
      for (const std::string& theirs : all)
        for (size_t k = 0; k < us.size(); ++k) {
          double t;
          std::memcpy(&t, theirs.data() + k * sizeof(double), sizeof(double));
          us[k] = std::max(us[k], t);
        }
      std::sort(us.begin(), us.end());
      const double median = us[us.size() / 2], p90 = us[us.size() * 9 / 10];
      // The bytes each rank sends in a ring-optimal all-reduce, per second of the median.
      const double busbw =
          ranks > 1 ? 2.0 * (ranks - 1) / ranks * n * sizeof(float) / (median * 1e-6) / 1e9 : 0.0;
      if (comm.rank() != 0) continue;
      if (o.json) {
        rows.push_back({{"algorithm", train::ReductionName(how)},
                        {"ranks", ranks},
                        {"floats", n},
                        {"median_us", median},
                        {"p90_us", p90},
                        {"busbw_GBps", busbw}});
      } else {
        std::printf("%-9s %5d %10lld %10.1f %10.1f %10.3f\n", train::ReductionName(how), ranks,
                    static_cast<long long>(n), median, p90, busbw);
      }
    }
  }
  if (comm.rank() == 0 && o.json) std::printf("%s\n", rows.dump().c_str());
  return 0;
}

}  // namespace

void AddBenchAllReduceCommand(CLI::App& bench, std::function<int()>& run) {
  auto* cmd = bench.add_subcommand(
      "allreduce",
      "Time of one gradient reduction over the job's ranks (run under mpirun -np N or srun)");
  auto o = std::make_shared<BenchAllReduceOptions>();
  cmd->add_option("--floats", o->floats, "Floats per reduction (the gradient's size)")
      ->default_val(51521);
  cmd->add_option("--small", o->small, "Floats of the small sum (the latency term)")
      ->default_val(16);
  cmd->add_option("--reps", o->reps, "Timed reductions per algorithm and size")->default_val(200);
  cmd->add_flag("--json", o->json, "One JSON array of rows");
  cmd->callback([o, &run] { run = [o] { return RunBenchAllReduce(*o); }; });
}

}  // namespace packtree::cli
