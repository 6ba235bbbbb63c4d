// Per-decision cost of the heuristic policies (Policy::Decide only; the environment's step and
// candidate generation are not timed). One iteration plays one whole episode of a generated
// sequence; items_per_second is decisions per second of Decide time.
//
//   ./build/tests/benchmark/heuristics_bench --benchmark_repetitions=5
//       --benchmark_report_aggregates_only=true       (one command line)
#include <benchmark/benchmark.h>

#include <chrono>
#include <string>

#include "core/environment.h"
#include "core/heuristics.h"
#include "core/item_source.h"

namespace packtree {
namespace {

void BM_Decide(benchmark::State& state, const std::string& setting_name,
               const std::string& heuristic) {
  StatusOr<Setting> s = NamedSetting(setting_name);
  if (!s.ok()) return state.SkipWithError(s.status().message().c_str());
  Setting setting = *s;
  setting.capacity.max_ems = 1024;
  if (heuristic == "random" || IsGridHeuristic(heuristic)) setting.scheme = CandidateScheme::kFc;
  if (heuristic == "macs") setting.scheme = CandidateScheme::kEms;
  if (heuristic == "bestfit-ep") {
    setting.scheme = CandidateScheme::kEp;
    setting.capacity.max_candidates = 1000;
  }
  StatusOr<std::unique_ptr<Policy>> p = MakeHeuristic(heuristic, setting);
  if (!p.ok()) return state.SkipWithError(p.status().message().c_str());
  Policy& policy = **p;
  Environment env(setting);
  std::vector<ItemSequence> seqs;
  for (int k = 0; k < 32; ++k) seqs.push_back(*GenerateSequence(setting, 1, k));
  int64_t decisions = 0, episode = 0;
  for (auto _ : state) {
    const ItemSequence& items = seqs[episode % seqs.size()];
    if (!env.Reset(items, episode).ok()) return state.SkipWithError("reset failed");
    Rng rng(episode, 1);
    double seconds = 0;
    while (!env.done()) {
      const auto t0 = std::chrono::steady_clock::now();
      const Decision d = policy.Decide(env, rng);
      seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      benchmark::DoNotOptimize(d);
      const auto r = d.candidate >= 0 ? env.Step(d.candidate) : env.StepPlacement(d.placement);
      if (!r.ok()) return state.SkipWithError(r.status().message().c_str());
      ++decisions;
    }
    state.SetIterationTime(seconds);
    ++episode;
  }
  state.SetItemsProcessed(decisions);
}

void Register() {
  const char* all[] = {"random",    "dbl",  "hm", "lsah",     "lsah-ref",   "onlinebph-first",
                       "onlinebph", "macs", "br", "br-paper", "bestfit-ep", "bmf"};
  for (const char* setting : {"pct-s1", "pct-s2", "seed-e1"})
    for (const char* h : all) {
      if (std::string(setting) == "seed-e1" && std::string(h) == "macs") {
        benchmark::RegisterBenchmark((std::string(setting) + "/" + h).c_str(), BM_Decide, setting,
                                     h)
            ->UseManualTime()
            ->Iterations(3);
        continue;
      }
      benchmark::RegisterBenchmark((std::string(setting) + "/" + h).c_str(), BM_Decide, setting, h)
          ->UseManualTime()
          ->MinTime(0.3);
    }
}

const int kRegistered = (Register(), 0);

}  // namespace
}  // namespace packtree
