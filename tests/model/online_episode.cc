// A program that links only the model layer (packtree::model over core and kernels: no rollout/,
// train/ or oneTBB) and plays a committed model ONLINE, the way the robot cell and a Python user
// see boxes: Environment::ResetOnline, then for each box Arrive(box), Decide, ApplyPolicyDecision,
// until a box has no candidate (or EndEpisode when no box comes). The boxes here come from the
// generated test sequences of `packtree eval --seed 1`, one at a time.
//
//   model_online_episode MODELS_DIR            prints each case's utilization
//   model_online_episode MODELS_DIR --check    also compares them with `packtree eval` (exit 1)
//
// The expected numbers are what the CLI printed (`utilization` of --json) at commit 0a37329,
// before the model layer existed, for the same episodes (sequence k of seed 1, environment seed
// 1 * 1000003 + k, policy stream Rng(seed, 1), as rollout/evaluation.cc (packtree eval) and core
// RunEpisode use):
// (each command on one line):
//   packtree eval --setting pct-s1 --policy models/pct-s1.h5 --count 1 --seed 1
//     --set capacity.max_candidates=50 --json     -> utilization 0.749, num 22.0
//   packtree eval --setting pct-s1 --policy models/pct-s1.h5 --count 200 --seed 1
//     --set capacity.max_candidates=50 --json     -> utilization 0.7539149999999998, num 28.36
//   packtree eval --setting zhao-cut2 --policy models/zhao-cut2.h5 --count 200 --seed 1
//     --set capacity.max_candidates=50 --json     -> utilization 0.682235, num 18.35
// The comparison is exact: the same decisions, and Summarize's summation order.
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "core/environment.h"
#include "core/evaluate.h"
#include "core/item_source.h"
#include "core/setting.h"
#include "model/network_policy.h"

namespace {

using namespace packtree;

struct Case {
  const char* setting;
  const char* model;
  int episodes;
  double expected_utilization;  // packtree eval --json "utilization"
  double expected_items;        // packtree eval --json "num" (mean items packed)
};

// One online episode: the boxes of `boxes` arrive one at a time; the policy sees only the box
// that waits.
StatusOr<EpisodeResult> PlayOnline(Environment& env, Policy& policy, const ItemSequence& boxes,
                                   uint64_t seed) {
  env.ResetOnline(seed);
  Rng policy_rng(seed, 1);
  for (const Item& box : boxes) {
    PACKTREE_RETURN_IF_ERROR(env.Arrive(box));  // validates the box, generates its candidates
    if (env.done()) break;                      // no candidate for this box: the episode ends
    PACKTREE_RETURN_IF_ERROR(ApplyPolicyDecision(env, policy, policy_rng).status());
  }
  if (!env.done()) env.EndEpisode();  // no more boxes
  EpisodeResult r;
  r.utilization = env.utilization();
  r.num_packed = env.num_packed();
  r.episode_return = env.episode_return();
  return r;
}

int Run(const std::string& models, bool check) {
  const Case cases[] = {{"pct-s1", "pct-s1.h5", 1, 0.749, 22.0},
                        {"pct-s1", "pct-s1.h5", 200, 0.7539149999999998, 28.36},
                        {"zhao-cut2", "zhao-cut2.h5", 200, 0.682235, 18.35}};
  int failures = 0;
  for (const Case& c : cases) {
    StatusOr<Setting> setting = ResolveSetting(c.setting, {"capacity.max_candidates=50"});
    if (!setting.ok()) {
      std::fprintf(stderr, "model_online_episode: %s\n", setting.status().message().c_str());
      return 2;
    }
    const std::string path = models + "/" + c.model;
    StatusOr<std::unique_ptr<Policy>> policy = model::LoadNetworkPolicy(path, *setting);
    if (!policy.ok()) {
      std::fprintf(stderr, "model_online_episode: %s\n", policy.status().message().c_str());
      return 2;
    }
    Environment env(*setting);
    std::vector<EpisodeResult> results;
    for (int k = 0; k < c.episodes; ++k) {
      StatusOr<ItemSequence> boxes = GenerateSequence(*setting, 1, static_cast<uint64_t>(k));
      StatusOr<EpisodeResult> r = boxes.ok()
                                      ? PlayOnline(env, **policy, *boxes, TestEpisodeSeed(1, k))
                                      : StatusOr<EpisodeResult>(boxes.status());
      if (!r.ok()) {
        std::fprintf(stderr, "model_online_episode: %s episode %d: %s\n", path.c_str(), k,
                     r.status().message().c_str());
        return 2;
      }
      results.push_back(*r);
    }
    const EvalSummary s = Summarize(results);
    const bool ok =
        s.mean_utilization == c.expected_utilization && s.mean_packed == c.expected_items;
    std::printf("%s on %s, %d online episode(s): utilization %.17g, %.2f items%s\n", c.model,
                c.setting, c.episodes, s.mean_utilization, s.mean_packed,
                !check ? ""
                : ok   ? " (= packtree eval)"
                       : " MISMATCH");
    if (check && !ok) {
      std::fprintf(stderr,
                   "model_online_episode: %s: expected utilization %.17g and %.2f items "
                   "(packtree eval), got %.17g and %.2f\n",
                   path.c_str(), c.expected_utilization, c.expected_items, s.mean_utilization,
                   s.mean_packed);
      ++failures;
    }
  }
  return failures == 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3 || (argc == 3 && std::strcmp(argv[2], "--check") != 0)) {
    std::fprintf(stderr, "usage: model_online_episode MODELS_DIR [--check]\n");
    return 2;
  }
  return Run(argv[1], argc == 3);
}
