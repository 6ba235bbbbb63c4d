#include "rollout/env_batch.h"

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <algorithm>
#include <string>

#include "core/item_source.h"

namespace packtree::rollout {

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
  arrived_done_.assign(n, 0);
  model::AllocateObservation(n, setting_.capacity.max_items, setting_.capacity.max_leaves(), &obs_,
                             options.cand_features);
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
  if (options_.online) {
    env.ResetOnline(EpisodeSeed(options_.seed, id));
    return Status::Ok();
  }
  PACKTREE_RETURN_IF_ERROR(
      GenerateSequenceInto(setting_, options_.seed, static_cast<uint64_t>(id), &sequences_[b]));
  return env.Reset(sequences_[b], EpisodeSeed(options_.seed, id));
}

void EnvBatch::ApplySlot(int32_t b, int32_t action, Workspace& ws, SlotVisitor* before_step) {
  Environment& env = *envs_[b];
  if (before_step) before_step->BeforeStep(env, b);
  env.BindWorkspace(&ws);
  dones_[b] = 0;
  rewards_[b] = 0.0f;
  StatusOr<StepResult> r = env.ApplyDecision(action);
  if (!r.ok()) {
    status_[b] = r.status();
    return;
  }
  rewards_[b] = static_cast<float>(r->reward);
}

void EnvBatch::FinishSlot(int32_t b, Workspace& ws) {
  const Environment& env = *envs_[b];
  dones_[b] = 1;
  finished_slot_[b] = {episode_id_[b], env.utilization(), env.num_packed(), env.episode_return()};
  const int64_t k = ++episodes_started_[b];
  status_[b] = ResetSlot(b, options_.first_episode_id + b + k * options_.batch_size, ws);
}

void EnvBatch::GenerateSlot(int32_t b, Workspace& ws) {
  if (!status_[b].ok()) return;
  Environment& env = *envs_[b];
  env.BindWorkspace(&ws);
  if (!env.done()) {
    Status st = env.SetNextItemFromSequence();
    if (st.ok() && !env.done()) st = env.GenerateSchemeCandidates();
    if (!st.ok()) {
      status_[b] = st;
      return;
    }
  }
  if (env.done()) FinishSlot(b, ws);
}

void EnvBatch::ArriveSlot(int32_t b, const Item& item, Workspace& ws) {
  Environment& env = *envs_[b];
  if (!status_[b].ok() || !env.awaiting_item()) return;
  env.BindWorkspace(&ws);
  Status st = env.Arrive(item);
  if (!st.ok()) {
    status_[b] = st;
    return;
  }
  if (env.done()) FinishSlot(b, ws);
}

Status EnvBatch::CollectStatus() {
  for (int32_t b = 0; b < size(); ++b)
    if (!status_[b].ok())
      return Status(status_[b].code(), "slot " + std::to_string(b) + " episode " +
                                           std::to_string(episode_id_[b]) + ": " +
                                           status_[b].message());
  return Status::Ok();
}

void EnvBatch::GrowWorkspaces() {
  // Growing the workspaces is the only allocation, and only when the thread limit rises.
  while (static_cast<int>(workspaces_.size()) < tbb::this_task_arena::max_concurrency())
    workspaces_.push_back(std::make_unique<Workspace>(setting_));
}

template <typename F>
void EnvBatch::ForEachSlot(F&& f, bool affinity) {
  if (!options_.parallel) {
    Workspace& ws = *workspaces_[0];
    for (int32_t b = 0; b < size(); ++b) f(b, ws);
    return;
  }
  auto body = [&](const tbb::blocked_range<int32_t>& r) {
    Workspace& ws = ThreadWorkspace();
    for (int32_t b = r.begin(); b < r.end(); ++b) f(b, ws);
  };
  const tbb::blocked_range<int32_t> range(0, size(), options_.grain);
  if (affinity)
    tbb::parallel_for(range, body, partitioner_);
  else
    tbb::parallel_for(range, body);
}

Status EnvBatch::Reset() {
  GrowWorkspaces();
  finished_.clear();
  total_steps_ = 0;
  ForEachSlot(
      [&](int32_t b, Workspace& ws) {
        episodes_started_[b] = 0;
        dones_[b] = 0;
        rewards_[b] = 0.0f;
        status_[b] = ResetSlot(b, options_.first_episode_id + b, ws);
      },
      /*affinity=*/false);
  PACKTREE_RETURN_IF_ERROR(CollectStatus());
  if (options_.write_observations && !options_.online) WriteObservations();
  return Status::Ok();
}

Status EnvBatch::Step(const int32_t* actions, SlotVisitor* before_step) {
  if (options_.online) return ApplyActions(actions, before_step);
  GrowWorkspaces();
  // The fused fast path: both per-slot phases while the slot is in the stepping thread's cache.
  ForEachSlot(
      [&](int32_t b, Workspace& ws) {
        ApplySlot(b, actions[b], ws, before_step);
        GenerateSlot(b, ws);
      },
      /*affinity=*/true);
  total_steps_ += size();
  PACKTREE_RETURN_IF_ERROR(CollectStatus());
  for (int32_t b = 0; b < size(); ++b)
    if (dones_[b]) finished_.push_back(finished_slot_[b]);
  if (options_.write_observations) WriteObservations();
  return Status::Ok();
}

Status EnvBatch::ApplyActions(const int32_t* actions, SlotVisitor* before_step) {
  GrowWorkspaces();
  ForEachSlot([&](int32_t b, Workspace& ws) { ApplySlot(b, actions[b], ws, before_step); },
              /*affinity=*/true);
  total_steps_ += size();
  return CollectStatus();
}

Status EnvBatch::GenerateCandidates() {
  if (options_.online)
    return FailedPrecondition("EnvBatch::GenerateCandidates on an online batch (use Arrive)");
  GrowWorkspaces();
  ForEachSlot([&](int32_t b, Workspace& ws) { GenerateSlot(b, ws); }, /*affinity=*/true);
  PACKTREE_RETURN_IF_ERROR(CollectStatus());
  for (int32_t b = 0; b < size(); ++b)
    if (dones_[b]) finished_.push_back(finished_slot_[b]);
  return Status::Ok();
}

Status EnvBatch::Arrive(const Item* items) {
  if (!options_.online)
    return FailedPrecondition(
        "EnvBatch::Arrive on a generated batch (its slots feed their own sequences; set "
        "EnvBatchOptions::online)");
  GrowWorkspaces();
  // A slot that ends here was not recorded by an earlier Arrive of this decision (it awaited).
  std::fill(arrived_done_.begin(), arrived_done_.end(), 0);
  ForEachSlot(
      [&](int32_t b, Workspace& ws) {
        const bool awaiting = envs_[b]->awaiting_item() && status_[b].ok();
        ArriveSlot(b, items[b], ws);
        arrived_done_[b] = awaiting && dones_[b] && envs_[b]->awaiting_item();
      },
      /*affinity=*/true);
  PACKTREE_RETURN_IF_ERROR(CollectStatus());
  for (int32_t b = 0; b < size(); ++b)
    if (arrived_done_[b]) finished_.push_back(finished_slot_[b]);
  if (options_.write_observations && num_awaiting() == 0) WriteObservations();
  return Status::Ok();
}

Status EnvBatch::AdmitCandidates(const Box3* placements, const int32_t* offsets,
                                 CandidateSource source, AdmitResult* results, bool dry_run) {
  GrowWorkspaces();
  ForEachSlot(
      [&](int32_t b, Workspace& ws) {
        if (!status_[b].ok()) return;
        const int32_t begin = offsets[b], count = offsets[b + 1] - offsets[b];
        if (count == 0) return;
        Environment& env = *envs_[b];
        env.BindWorkspace(&ws);
        StatusOr<int32_t> n = env.AdmitCandidates(placements + begin, count, source,
                                                  results ? results + begin : nullptr, dry_run);
        if (!n.ok()) status_[b] = n.status();
      },
      /*affinity=*/true);
  return CollectStatus();
}

StatusOr<int32_t> EnvBatch::EndWithoutLeaves(uint8_t* ended) {
  std::fill(ended, ended + size(), uint8_t{0});
  if (setting_.scheme != CandidateScheme::kNone) return 0;
  GrowWorkspaces();
  ForEachSlot(
      [&](int32_t b, Workspace& ws) {
        if (!status_[b].ok() || !envs_[b]->EndWithoutLeaves()) return;
        FinishSlot(b, ws);
        ended[b] = 1;
      },
      /*affinity=*/true);
  PACKTREE_RETURN_IF_ERROR(CollectStatus());
  int32_t n = 0;
  for (int32_t b = 0; b < size(); ++b)
    if (ended[b]) {
      finished_.push_back(finished_slot_[b]);
      ++n;
    }
  return n;
}

void EnvBatch::Observe() { WriteObservations(); }

int32_t EnvBatch::num_awaiting() const {
  int32_t n = 0;
  for (const auto& e : envs_) n += e->awaiting_item();
  return n;
}

Status EnvBatch::Restore(const std::vector<int64_t>& episode_count,
                         const std::vector<std::vector<int32_t>>& actions) {
  return RestoreSlots(episode_count, actions, false);
}

Status EnvBatch::RestorePlacements(const std::vector<int64_t>& episode_count,
                                   const std::vector<std::vector<int32_t>>& placements) {
  for (const auto& p : placements)
    if (p.size() % 6 != 0)
      return InvalidArgument("EnvBatch::RestorePlacements: a slot's list is not 6 integers a step");
  return RestoreSlots(episode_count, placements, true);
}

Status EnvBatch::RestoreSlots(const std::vector<int64_t>& episode_count,
                              const std::vector<std::vector<int32_t>>& actions, bool placements) {
  if (options_.online)
    return FailedPrecondition("EnvBatch::Restore on an online batch (its items come from outside)");
  if (static_cast<int32_t>(episode_count.size()) != size() ||
      static_cast<int32_t>(actions.size()) != size())
    return InvalidArgument("EnvBatch::Restore: expected " + std::to_string(size()) + " slots");
  Workspace& ws = *workspaces_[0];
  const size_t per_step = placements ? 6 : 1;
  for (int32_t b = 0; b < size(); ++b) {
    episodes_started_[b] = episode_count[b];
    PACKTREE_RETURN_IF_ERROR(
        ResetSlot(b, options_.first_episode_id + b + episode_count[b] * size(), ws));
    const size_t steps = actions[b].size() / per_step;
    for (size_t k = 0; k < steps; ++k) {
      const int32_t* a = actions[b].data() + k * per_step;
      if (placements && a[0] == kPendingLeaves) {
        PACKTREE_RETURN_IF_ERROR(AdmitPendingLeaves(b, a, steps - k - 1));
        break;
      }
      StatusOr<StepResult> r = placements
                                   ? envs_[b]->StepPlacement({a[0], a[1], a[2], a[3], a[4], a[5]})
                                   : envs_[b]->Step(a[0]);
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

Status EnvBatch::AdmitPendingLeaves(int32_t b, const int32_t* record, size_t records_after) {
  const int32_t n = record[1];
  const std::string where = "EnvBatch::RestorePlacements: slot " + std::to_string(b) + ": ";
  if (n < 0 || static_cast<size_t>(n) != records_after)
    return InvalidArgument(where + "the pending leaves' record announces " + std::to_string(n) +
                           " leaves but " + std::to_string(records_after) + " records follow");
  std::vector<Box3> boxes(n);
  for (int32_t i = 0; i < n; ++i) {
    const int32_t* p = record + 6 * (i + 1);
    boxes[i] = {p[0], p[1], p[2], p[3], p[4], p[5]};
  }
  std::vector<AdmitResult> results(n);
  StatusOr<int32_t> admitted =
      envs_[b]->AdmitCandidates(boxes.data(), n, CandidateSource::kProposer, results.data());
  if (!admitted.ok()) return Status(admitted.status().code(), where + admitted.status().message());
  if (*admitted != n)
    return InvalidArgument(where + "only " + std::to_string(*admitted) + " of its " +
                           std::to_string(n) + " pending leaves are admissible again");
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
  model::LayoutObservation(n, count_boxes_.data(), count_cands_.data(), &obs_);
  if (options_.parallel) {
    tbb::parallel_for(tbb::blocked_range<int32_t>(0, n, options_.grain),
                      [&](const tbb::blocked_range<int32_t>& r) {
                        for (int32_t b = r.begin(); b < r.end(); ++b)
                          model::WriteStateRows(setting_.bin, b, model::View(*envs_[b]), &obs_);
                      });
  } else {
    for (int32_t b = 0; b < n; ++b)
      model::WriteStateRows(setting_.bin, b, model::View(*envs_[b]), &obs_);
  }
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
  bytes += static_cast<int64_t>(obs_.cand_source.size()) / n;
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
