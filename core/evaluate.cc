#include "core/evaluate.h"

#include <chrono>

namespace packtree {

StatusOr<StepResult> ApplyPolicyDecision(Environment& env, Policy& policy, Rng& rng,
                                         Decision* decision) {
  const Decision d = policy.Decide(env, rng);
  if (decision) *decision = d;
  return d.candidate >= 0 ? env.ApplyDecision(d.candidate) : env.ApplyPlacement(d.placement, true);
}

StatusOr<EpisodeResult> RunEpisode(Environment& env, Policy& policy, const ItemSequence& items,
                                   uint64_t seed, bool record, bool end_on_fallback) {
  using Clock = std::chrono::steady_clock;
  EpisodeResult r;
  auto t0 = Clock::now();
  PACKTREE_RETURN_IF_ERROR(ValidateSequenceForSetting(env.setting(), items, -1));
  env.ResetOnline(seed);
  Rng rng(seed, 1);
  for (const Item& item : items) {
    PACKTREE_RETURN_IF_ERROR(env.Arrive(item));
    if (env.done()) break;  // no candidate for this item: the episode end
    const Decision d = policy.Decide(env, rng);
    if (d.none() && env.EndWithoutLeaves()) break;  // scheme none: no placement was admitted
    if (end_on_fallback && d.fallback) break;
    StatusOr<StepResult> step =
        d.candidate >= 0 ? env.ApplyDecision(d.candidate) : env.ApplyPlacement(d.placement, true);
    if (!step.ok()) return step.status();
    if (record) r.placements.push_back(step->placement);
  }
  if (!env.done()) env.EndEpisode();  // the sequence is exhausted (or the fallback ended it)
  r.decision_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  r.utilization = env.utilization();
  r.num_packed = env.num_packed();
  r.episode_return = env.episode_return();
  return r;
}

EvalSummary Summarize(const std::vector<EpisodeResult>& results) {
  EvalSummary s;
  s.episodes = static_cast<int64_t>(results.size());
  if (results.empty()) return s;
  double items = 0, seconds = 0;
  for (const auto& r : results) {
    s.mean_utilization += r.utilization;
    s.mean_packed += r.num_packed;
    items += r.num_packed;
    seconds += r.decision_seconds;
  }
  s.mean_utilization /= s.episodes;
  s.mean_packed /= s.episodes;
  for (const auto& r : results) {
    const double d = r.utilization - s.mean_utilization;
    s.variance_utilization += d * d;
  }
  s.variance_utilization /= s.episodes;
  s.seconds_per_item = items > 0 ? seconds / items : 0.0;
  return s;
}

}  // namespace packtree
