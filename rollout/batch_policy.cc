#include "rollout/batch_policy.h"

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>

#include <string>

namespace packtree::rollout {

Status RandomBatchPolicy::Act(const EnvBatch& batch, int32_t* actions) {
  for (int32_t b = 0; b < batch.size(); ++b) {
    const Environment& env = batch.env(b);
    Rng rng(EpisodeSeed(seed_, batch.episode_id(b)), env.item_index());
    actions[b] = static_cast<int32_t>(rng.Below(static_cast<uint64_t>(env.candidates().n)));
  }
  return Status::Ok();
}

struct CorePolicyAdapter::Impl {
  std::unique_ptr<Policy> prototype;
  uint64_t seed;
  tbb::enumerable_thread_specific<std::unique_ptr<Policy>> clones;
};

CorePolicyAdapter::CorePolicyAdapter(std::unique_ptr<Policy> prototype, uint64_t seed)
    : impl_(new Impl{std::move(prototype), seed, {}}) {}
CorePolicyAdapter::~CorePolicyAdapter() = default;
std::string CorePolicyAdapter::name() const { return impl_->prototype->name(); }

Status CorePolicyAdapter::Act(const EnvBatch& batch, int32_t* actions) {
  std::vector<Status> status(batch.size());
  tbb::parallel_for(
      tbb::blocked_range<int32_t>(0, batch.size(), 16), [&](const tbb::blocked_range<int32_t>& r) {
        auto& policy = impl_->clones.local();
        if (!policy) policy = impl_->prototype->Clone();
        for (int32_t b = r.begin(); b < r.end(); ++b) {
          const Environment& env = batch.env(b);
          Rng rng(EpisodeSeed(impl_->seed, batch.episode_id(b)), env.item_index());
          StatusOr<int32_t> a =
              CandidateIndex(policy->Decide(env, rng), env.candidates(), policy->name());
          actions[b] = a.ok() ? *a : -1;
          if (!a.ok()) status[b] = a.status();
        }
      });
  for (const Status& s : status)
    if (!s.ok()) return s;
  return Status::Ok();
}

}  // namespace packtree::rollout
