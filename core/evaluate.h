// Running a policy over sequences: one episode per sequence, the metrics of the evaluation
// protocol (docs/results.md): utilization, items packed, decision time per item.
#pragma once

#include <cstdint>
#include <vector>

#include "core/environment.h"
#include "core/policy.h"

namespace packtree {

struct EpisodeResult {
  double utilization = 0.0;
  int32_t num_packed = 0;
  double episode_return = 0.0;
  double decision_seconds = 0.0;  // policy + candidate generation, summed over the items
  std::vector<Box3> placements;   // (num_packed) when recorded
};

// Applies `policy`'s decision for the item env shows (a candidate index or an explicit placement,
// validated with the stability rule) without feeding a next item: one online decision.
// decision (optional) receives the Decision.
StatusOr<StepResult> ApplyPolicyDecision(Environment& env, Policy& policy, Rng& rng,
                                         Decision* decision = nullptr);

// Plays one episode of `items` with `policy`: an online episode (ResetOnline) fed one item at a
// time (Arrive, decide, ApplyPolicyDecision), so it runs exactly the path a caller that sees one
// item at a time runs, with the results of Environment::Reset(items) + Step. The environment's
// interception stream is seeded with `seed`, the policy's with Rng(seed, 1). With `end_on_fallback`
// the episode also ends, before placing, at the first decision flagged `Decision::fallback` (the
// episode end of the PCT repository's heuristic code, a diagnostic for comparing with its figures);
// otherwise the episode ends exactly when the environment has no candidate.
StatusOr<EpisodeResult> RunEpisode(Environment& env, Policy& policy, const ItemSequence& items,
                                   uint64_t seed, bool record_placements,
                                   bool end_on_fallback = false);

struct EvalSummary {
  int64_t episodes = 0;
  double mean_utilization = 0.0;
  double variance_utilization = 0.0;  // population variance of the utilization fraction
  double mean_packed = 0.0;
  double seconds_per_item = 0.0;
};
EvalSummary Summarize(const std::vector<EpisodeResult>& results);

}  // namespace packtree
