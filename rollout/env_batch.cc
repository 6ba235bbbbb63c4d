#include "rollout/env_batch.h"

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <string>

#include "core/item_source.h"

namespace packtree::rollout {

uint64_t EpisodeSeed(uint64_t seed, int64_t episode_id) {
  uint64_t s = seed * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(episode_id);
  return SplitMix64(s);
}

EnvBatch::EnvBatch(const Setting& setting, const EnvBatchOptions& options)
    : setting_(setting), options_(options) {
  PACKTREE_CHECK(options_.batch_size > 0);
  PACKTREE_CHECK(options_.grain > 0);
  const int32_t n = options_.batch_size;
  // The slots share per-thread workspaces (bound before each use), so no slot owns one.
  workspaces_.push_back(std::make_unique<Workspace>(setting_));
  envs_.reserve(n);
  for (int32_t b = 0; b < n; ++b)
    envs_.push_back(std::make_unique<Environment>(setting_, workspaces_[0].get()));
  sequences_.resize(n);
  for (auto& s : sequences_) s.reserve(setting_.items.sequence_length);
  episode_id_.assign(n, 0);
  episodes_started_.assign(n, 0);
  rewards_.assign(n, 0.0f);
  dones_.assign(n, 0);
  finished_slot_.resize(n);
  status_.resize(n);
  finished_.reserve(n);
  count_boxes_.assign(n, 0);
  count_cands_.assign(n, 0);
  AllocateObservation(n, setting_.capacity.max_items, setting_.capacity.max_candidates, &obs_);
}

EnvBatch::~EnvBatch() = default;

Workspace& EnvBatch::ThreadWorkspace() {
  const int i = tbb::this_task_arena::current_thread_index();
  return *workspaces_[i >= 0 && i < static_cast<int>(workspaces_.size()) ? i : 0];
}

Status EnvBatch::ResetSlot(int32_t b, int64_t id, Workspace& ws) {
  episode_id_[b] = id;
  Environment& env = *envs_[b];
  env.BindWorkspace(&ws);
  PACKTREE_RETURN_IF_ERROR(
      GenerateSequenceInto(setting_, options_.seed, static_cast<uint64_t>(id), &sequences_[b]));
  return env.Reset(sequences_[b], EpisodeSeed(options_.seed, id));
}

void EnvBatch::StepSlot(int32_t b, int32_t action, Workspace& ws, SlotVisitor* before_step) {
  Environment& env = *envs_[b];
  if (before_step) before_step->BeforeStep(env, b);
  env.BindWorkspace(&ws);
  dones_[b] = 0;
  rewards_[b] = 0.0f;
  StatusOr<StepResult> r = env.Step(action);
  if (!r.ok()) {
    status_[b] = r.status();
    return;
  }
  rewards_[b] = static_cast<float>(r->reward);
  if (!r->done) return;
  dones_[b] = 1;
  finished_slot_[b] = {episode_id_[b], env.utilization(), env.num_packed(), env.episode_return()};
  const int64_t k = ++episodes_started_[b];
  status_[b] = ResetSlot(b, b + k * options_.batch_size, ws);
}

Status EnvBatch::CollectStatus() {
  for (int32_t b = 0; b < size(); ++b)
    if (!status_[b].ok())
      return Status(status_[b].code(), "slot " + std::to_string(b) + " episode " +
                                           std::to_string(episode_id_[b]) + ": " +
                                           status_[b].message());
  return Status::Ok();
}

Status EnvBatch::Reset() {
  while (static_cast<int>(workspaces_.size()) < tbb::this_task_arena::max_concurrency())
    workspaces_.push_back(std::make_unique<Workspace>(setting_));
  finished_.clear();
  total_steps_ = 0;
  auto body = [&](int32_t b) {
    episodes_started_[b] = 0;
    dones_[b] = 0;
    rewards_[b] = 0.0f;
    status_[b] = ResetSlot(b, b, ThreadWorkspace());
  };
  if (options_.parallel) {
    tbb::parallel_for(tbb::blocked_range<int32_t>(0, size(), options_.grain),
                      [&](const tbb::blocked_range<int32_t>& r) {
                        for (int32_t b = r.begin(); b < r.end(); ++b) body(b);
                      });
  } else {
    for (int32_t b = 0; b < size(); ++b) body(b);
  }
  PACKTREE_RETURN_IF_ERROR(CollectStatus());
  if (options_.write_observations) WriteObservations();
  return Status::Ok();
}

Status EnvBatch::Step(const int32_t* actions, SlotVisitor* before_step) {
  // Growing the workspaces is the only allocation, and only when the thread limit rises.
  while (static_cast<int>(workspaces_.size()) < tbb::this_task_arena::max_concurrency())
    workspaces_.push_back(std::make_unique<Workspace>(setting_));
  if (options_.parallel) {
    tbb::parallel_for(
        tbb::blocked_range<int32_t>(0, size(), options_.grain),
        [&](const tbb::blocked_range<int32_t>& r) {
          Workspace& ws = ThreadWorkspace();
          for (int32_t b = r.begin(); b < r.end(); ++b) StepSlot(b, actions[b], ws, before_step);
        },
        partitioner_);
  } else {
    Workspace& ws = *workspaces_[0];
    for (int32_t b = 0; b < size(); ++b) StepSlot(b, actions[b], ws, before_step);
  }
  total_steps_ += size();
  PACKTREE_RETURN_IF_ERROR(CollectStatus());
  for (int32_t b = 0; b < size(); ++b)
    if (dones_[b]) finished_.push_back(finished_slot_[b]);
  if (options_.write_observations) WriteObservations();
  return Status::Ok();
}

Status EnvBatch::Restore(const std::vector<int64_t>& episode_count,
                         const std::vector<std::vector<int32_t>>& actions) {
  if (static_cast<int32_t>(episode_count.size()) != size() ||
      static_cast<int32_t>(actions.size()) != size())
    return InvalidArgument("EnvBatch::Restore: expected " + std::to_string(size()) + " slots");
  Workspace& ws = *workspaces_[0];
  for (int32_t b = 0; b < size(); ++b) {
    episodes_started_[b] = episode_count[b];
    PACKTREE_RETURN_IF_ERROR(ResetSlot(b, b + episode_count[b] * size(), ws));
    for (size_t k = 0; k < actions[b].size(); ++k) {
      StatusOr<StepResult> r = envs_[b]->Step(actions[b][k]);
      if (!r.ok())
        return Status(r.status().code(), "slot " + std::to_string(b) + " step " +
                                             std::to_string(k) + ": " + r.status().message());
      if (r->done)
        return InvalidArgument("EnvBatch::Restore: slot " + std::to_string(b) +
                               " finishes its episode during the replay");
    }
    dones_[b] = 0;
    rewards_[b] = 0.0f;
  }
  finished_.clear();
  if (options_.write_observations) WriteObservations();
  return Status::Ok();
}

std::vector<EpisodeStats> EnvBatch::TakeFinished() {
  std::vector<EpisodeStats> out;
  out.swap(finished_);
  finished_.reserve(size());
  return out;
}

void EnvBatch::WriteObservations() {
  // Counts, then offsets (a serial prefix sum over B integers), then the rows in parallel.
  const int32_t n = size();
  for (int32_t b = 0; b < n; ++b) {
    count_boxes_[b] = envs_[b]->num_packed();
    count_cands_[b] = envs_[b]->candidates().n;
  }
  LayoutObservation(n, count_boxes_.data(), count_cands_.data(), &obs_);
  if (options_.parallel) {
    tbb::parallel_for(tbb::blocked_range<int32_t>(0, n, options_.grain),
                      [&](const tbb::blocked_range<int32_t>& r) {
                        for (int32_t b = r.begin(); b < r.end(); ++b)
                          WriteStateRows(setting_.bin, b, View(*envs_[b]), &obs_);
                      });
  } else {
    for (int32_t b = 0; b < n; ++b) WriteStateRows(setting_.bin, b, View(*envs_[b]), &obs_);
  }
}

StateView View(const Environment& env) {
  const PackingState& st = env.state();
  const CandidateSet& c = env.candidates();
  StateView v;
  v.num_boxes = st.num_boxes();
  v.box_x = st.box_x();
  v.box_y = st.box_y();
  v.box_z = st.box_z();
  v.box_l = st.box_l();
  v.box_w = st.box_w();
  v.box_h = st.box_h();
  v.box_density = st.box_density();
  v.num_candidates = c.n;
  v.cand_x = c.x.data();
  v.cand_y = c.y.data();
  v.cand_z = c.z.data();
  v.cand_l = c.l.data();
  v.cand_w = c.w.data();
  v.cand_h = c.h.data();
  v.cand_orientation = c.orientation.data();
  v.cand_support = c.support.data();
  v.cand_gap = c.gap.data();
  v.item = env.current_item();
  return v;
}

int64_t EnvBatch::MemoryBytesPerEpisode() const {
  int64_t bytes = envs_.empty() ? 0 : envs_[0]->MemoryBytes();
  bytes += static_cast<int64_t>(sequences_[0].capacity() * sizeof(Item));
  bytes += sizeof(int64_t) * 2 + sizeof(float) + 1 + sizeof(EpisodeStats) + sizeof(Status);
  const int64_t n = size();
  bytes += static_cast<int64_t>((obs_.box_features.size() + obs_.cand_features.size() +
                                 obs_.item_features.size() + obs_.positions.size()) *
                                sizeof(float)) /
           n;
  bytes += static_cast<int64_t>((obs_.box_node.size() + obs_.cand_node.size() +
                                 obs_.item_node.size() + 3 * (n + 1)) *
                                sizeof(int32_t)) /
           n;
  return bytes;
}

StatusOr<std::vector<Box3>> ReplayEpisode(const Setting& setting, uint64_t seed, int64_t episode_id,
                                          const std::vector<int32_t>& actions) {
  PACKTREE_ASSIGN_OR_RETURN(ItemSequence items,
                            GenerateSequence(setting, seed, static_cast<uint64_t>(episode_id)));
  Environment env(setting);
  PACKTREE_RETURN_IF_ERROR(env.Reset(items, EpisodeSeed(seed, episode_id)));
  std::vector<Box3> placements;
  for (int32_t a : actions) {
    if (env.done()) break;
    PACKTREE_ASSIGN_OR_RETURN(StepResult r, env.Step(a));
    placements.push_back(r.placement);
  }
  return placements;
}

}  // namespace packtree::rollout
