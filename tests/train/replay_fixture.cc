#include "tests/train/replay_fixture.h"

#include <cstdlib>
#include <nlohmann/json.hpp>
#include <vector>

#include "core/candidates.h"
#include "core/workspace.h"
#include "rollout/batch_policy.h"
#include "rollout/env_batch.h"

namespace packtree::train::testing {

StatusOr<RandomRun> FillWithRandomPolicy(
    const RandomRunOptions& o, const std::function<Status(int32_t, RandomRun&)>& after_step) {
  RandomRun run;
  PACKTREE_ASSIGN_OR_RETURN(run.setting, NamedSetting(o.setting));
  nlohmann::json config = {{"setting", o.setting}, {"overrides", nlohmann::json::array()},
                           {"seed", o.seed},       {"policy", "random"},
                           {"batch", o.batch},     {"steps", o.steps}};
  run.config_json = config.dump();
  ReplayCapacity cap;
  cap.transitions = int64_t{o.batch} * o.steps;
  cap.boxes = cap.transitions * run.setting.capacity.max_items;
  cap.candidates = cap.transitions * run.setting.capacity.max_candidates;
  run.buffer = std::make_unique<ReplayBuffer>(run.setting.bin, cap);

  rollout::EnvBatchOptions eo;
  eo.batch_size = o.batch;
  eo.seed = o.seed;
  eo.parallel = o.parallel;
  eo.grain = 4;
  rollout::EnvBatch batch(run.setting, eo);
  rollout::RandomBatchPolicy policy(o.seed);
  PACKTREE_RETURN_IF_ERROR(batch.Reset());
  std::vector<int32_t> actions(o.batch);
  Workspace ws(run.setting);
  std::vector<Box3> offers;
  std::vector<int32_t> offsets(o.batch + 1);
  for (int32_t k = 0; k < o.steps; ++k) {
    if (o.offer_proposals) {
      offers.clear();
      for (int32_t b = 0; b < o.batch; ++b) {
        offsets[b] = static_cast<int32_t>(offers.size());
        const Environment& env = batch.env(b);
        const CandidateSet& c = env.candidates();
        for (const Box3& p : AllFeasiblePlacements(env.state(), env.current_item(), ws)) {
          bool known = false;
          for (int32_t i = 0; i < c.n && !known; ++i) known = c.placement(i) == p;
          if (!known) {
            offers.push_back(p);
            break;
          }
        }
      }
      offsets[o.batch] = static_cast<int32_t>(offers.size());
      PACKTREE_RETURN_IF_ERROR(batch.AdmitCandidates(offers.data(), offsets.data()));
      batch.Observe();
    }
    PACKTREE_RETURN_IF_ERROR(policy.Act(batch, actions.data()));
    PACKTREE_ASSIGN_OR_RETURN(int64_t first, run.buffer->AppendFromBatch(
                                                 batch, actions.data(), nullptr, nullptr, nullptr));
    PACKTREE_RETURN_IF_ERROR(batch.Step(actions.data()));
    run.buffer->SetOutcomes(first, o.batch, batch.rewards(), batch.dones());
    for (const rollout::EpisodeStats& e : batch.TakeFinished())
      run.buffer->AddEpisode({e.episode_id, o.seed, e.utilization, e.num_packed, e.episode_return});
    if (after_step) PACKTREE_RETURN_IF_ERROR(after_step(k, run));
  }
  return run;
}

}  // namespace packtree::train::testing
